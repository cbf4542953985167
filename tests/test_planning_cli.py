"""``harvest-arm bench mbm`` end to end (subprocess)."""

from __future__ import annotations

import json
import subprocess

import pytest
from cli_command import HARVEST_ARM

from planning.mbm import DEFAULT_DIR


@pytest.mark.skipif(not (DEFAULT_DIR / "problems.tar.bz2").exists(), reason="MBM data absent")
def test_bench_mbm_one_problem(tmp_path):
    out = tmp_path / "mbm.json"
    run = subprocess.run(
        [
            *HARVEST_ARM,
            "bench",
            "mbm",
            "--families",
            "bookshelf_tall",
            "--limit",
            "1",
            "--timeout",
            "5",
            "--out",
            str(out),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    assert "leaked" not in run.stderr
    payload = json.loads(run.stdout)
    overall = payload["summary"][-1]
    assert overall["family"] == "all" and overall["problems"] == 1
    assert overall["in_collision"] == 0
    assert json.loads(out.read_text())["problems"][0]["family"] == "bookshelf_tall"


def test_bench_mbm_bad_input_is_one_line():
    run = subprocess.run(
        [*HARVEST_ARM, "bench", "mbm", "--limit", "0"], capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0 and "--limit" in run.stderr
