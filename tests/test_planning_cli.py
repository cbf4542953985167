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


@pytest.mark.skipif(not (DEFAULT_DIR / "problems.tar.bz2").exists(), reason="MBM data absent")
def test_bench_mbm_same_seed_gives_the_same_paths(tmp_path):
    def bench(*extra):
        out = tmp_path / f"mbm{len(extra)}.json"
        run = subprocess.run(
            [
                *HARVEST_ARM,
                "bench",
                "mbm",
                "--problems",
                str(DEFAULT_DIR),
                "--families",
                "table_pick",
                "--limit",
                "2",
                "--timeout",
                "5",
                "--out",
                str(out),
                "--json",
                *extra,
            ],  # fmt: skip
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert run.returncode == 0, run.stderr
        return out, json.loads(run.stdout)

    first, payload = bench("--paths")
    rates = payload["rates"]
    assert rates["state_checks_per_s"] > 0 and rates["edge_checks_per_s"] > 0
    paths = [r["path"] for r in payload["problems"] if r.get("status") == "ok"]
    assert len(paths) == 2 and all(len(p) >= 2 for p in paths)
    _, again = bench("--compare-paths", str(first))
    assert again["compared_paths"]["same"] == 2 and again["compared_paths"]["different"] == []
    assert all("path" not in r for r in again["problems"])  # kept only with --paths


def test_bench_mbm_compare_paths_needs_paths(tmp_path):
    bad = tmp_path / "old.json"
    bad.write_text(json.dumps({"problems": [{"family": "cage", "index": 0}]}))
    run = subprocess.run(
        [*HARVEST_ARM, "bench", "mbm", "--compare-paths", str(bad)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0 and "--paths" in run.stderr
