"""Test-session rules shared by every test file.

With ``HARVEST_ARM_STRICT_SKIPS=1`` (``.ci/run`` sets it) a test skipped because a package it
needs could not be imported (``pytest.importorskip``: the independent references OpenCV and
roboticstoolbox-python, which the ``test`` extra installs) fails the run: CI must not turn green
by not running a reference check. Other skips (benchmark data absent) stay skips; ``-rs`` in
pyproject's addopts prints every skip's reason.
"""

from __future__ import annotations

import os

import pytest

MISSING_PACKAGE = "could not import"  # how pytest.importorskip words its skip reason


def _missing_package_skips(config: pytest.Config) -> list[str]:
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is None:
        return []
    found = []
    for report in reporter.stats.get("skipped", []):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        if MISSING_PACKAGE in reason:
            found.append(f"{report.nodeid}: {reason}")
    return found


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if os.environ.get("HARVEST_ARM_STRICT_SKIPS") != "1":
        return
    skipped = _missing_package_skips(session.config)
    if not skipped:
        return
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    reporter.write_sep(
        "=", f"HARVEST_ARM_STRICT_SKIPS=1: {len(skipped)} skipped for a missing package", red=True
    )
    for line in skipped:
        reporter.write_line(f"  {line}", red=True)
    session.exitstatus = pytest.ExitCode.TESTS_FAILED
