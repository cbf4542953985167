"""The first-use notice: one line when numba compiles, nothing when every kernel is cached."""

from __future__ import annotations

import io
import os
import subprocess
import time

import numba
from cli_command import HARVEST_ARM
from numba.core import event

from arm.compile_notice import CompileNotice


class _Listener(CompileNotice, event.Listener):
    pass


def _listen(spinner: bool) -> tuple[_Listener, io.StringIO]:
    stream = io.StringIO()
    notice = _Listener(stream, spinner=spinner)
    event.register("numba:compile", notice)
    return notice, stream


def test_one_line_for_many_compiles_and_none_without():
    notice, stream = _listen(spinner=False)
    try:
        assert stream.getvalue() == ""  # nothing compiled yet: nothing said

        @numba.njit(cache=False)
        def twice(x):
            return 2 * x

        @numba.njit(cache=False)
        def thrice(x):
            return 3 * x

        assert twice(2) == 4 and thrice(2.0) == 6.0 and twice(1.5) == 3.0
    finally:
        event.unregister("numba:compile", notice)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1 and lines[0].startswith("compiling numba kernels (first use")
    assert "harvest-arm warmup" in lines[0]
    assert notice.compiles >= 3  # three signatures compiled, one line


def test_spinner_line_is_closed_with_the_time():
    notice, stream = _listen(spinner=True)
    try:

        @numba.njit(cache=False)
        def add(a, b):
            return a + b

        assert add(1, 2) == 3
        deadline = time.monotonic() + 10
        while "done in" not in stream.getvalue() and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        event.unregister("numba:compile", notice)
        notice.close()
    text = stream.getvalue()
    assert text.startswith("\rcompiling numba kernels") and text.count("done in") == 1
    assert text.endswith(" s\n")


def test_cli_says_it_compiles_on_a_cold_cache_only(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    cmd = [*HARVEST_ARM, "ik", "ur5e", "-0.5", "-0.2", "0.3", "3.14159", "0", "0", "--json"]
    cold = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    warm = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert cold.returncode == 0 and warm.returncode == 0, cold.stderr + warm.stderr
    assert cold.stderr.count("compiling numba kernels") == 1
    assert "compiling" not in warm.stderr
    assert cold.stdout == warm.stdout  # same answer from the cached kernels


def test_an_in_process_run_leaves_no_listener_on_a_closed_stream(monkeypatch):
    """planning.cli.run in-process (as test_cli_arguments does) under a stderr that is then
    closed: later compiles in the same process must not write to it (they raised before)."""
    from arm import compile_notice
    from planning.cli import run

    stream = io.StringIO()
    monkeypatch.setattr("sys.stderr", stream)
    assert run(["arms", "--json"]) == 0
    stream.close()
    assert compile_notice._INSTALLED == []

    @numba.njit(cache=False)
    def plus(x):
        return x + 1

    assert plus(1) == 2
