"""Output files (arm/io/write.py): checked before any work, written whole or not at all.

The full-disk case is real: the CLI runs in a subprocess whose file-size limit (RLIMIT_FSIZE)
makes the write fail part-way, as a full disk does.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from arm.errors import HarvestArmError, InvalidInput
from arm.io.write import atomic_open, check_output, check_outputs, write_text
from arm.trajectory.io import load_trajectory

ROOT = Path(__file__).resolve().parents[1]


def _names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_an_error_while_writing_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "plan.json"
    target.write_text("old")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_open(target) as handle:
            handle.write("new, half written")
            raise RuntimeError("boom")
    assert target.read_text() == "old" and _names(tmp_path) == ["plan.json"]
    write_text(target, "new")
    assert target.read_text() == "new" and _names(tmp_path) == ["plan.json"]


def test_a_replaced_file_keeps_its_permissions(tmp_path):
    target = tmp_path / "log.csv"
    target.write_text("old")
    target.chmod(0o640)
    write_text(target, "new")
    assert (target.stat().st_mode & 0o777) == 0o640


def test_a_symlink_is_refused_and_its_target_untouched(tmp_path):
    real = tmp_path / "real.json"
    real.write_text("keep")
    (tmp_path / "link.json").symlink_to(real)
    with pytest.raises(InvalidInput, match=r"^--out: .*symbolic link"):
        check_output("--out", tmp_path / "link.json")
    assert real.read_text() == "keep"


def test_inputs_other_outputs_devices_and_unwritable_folders_are_refused(tmp_path):
    scene = tmp_path / "s.yaml"
    scene.write_text("obstacles: []\n")
    with pytest.raises(InvalidInput, match=r"^--out: .*the input --scene"):
        check_output("--out", tmp_path / "." / "s.yaml", inputs=[("--scene", str(scene))])
    hard = tmp_path / "hard.yaml"
    os.link(scene, hard)  # the same file under another name
    with pytest.raises(InvalidInput, match="the input --scene"):
        check_output("--out", hard, inputs=[("--scene", str(scene))])
    with pytest.raises(InvalidInput, match=r"^--plot: .*--log's"):
        check_outputs([("--log", tmp_path / "x"), ("--plot", str(tmp_path / "x"))])
    with pytest.raises(InvalidInput, match="device or pipe"):
        check_output("--out", "/dev/null")
    with pytest.raises(InvalidInput, match="writable folder"):
        check_output("--log", "/proc/x.csv")
    assert check_output("--out", tmp_path / "new" / "deeper" / "p.json").name == "p.json"
    assert _names(tmp_path) == ["hard.yaml", "s.yaml"]  # the checks made nothing


def _limited(limit: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def test_a_full_disk_keeps_the_previous_output_whole(tmp_path):
    """The new trajectory (500 Hz CSV, ~100 kB) cannot fit under a 20 kB file-size limit."""
    out = tmp_path / "t.csv"
    out.write_text("t,q1\n0,0\n")
    before = out.read_bytes()
    proc = subprocess.run(
        [sys.executable, "-m", "planning.cli", "trajectory", "ur5e", "--from", "0,0,0,0,0,0",
         "--to", "0,0,0,0,0,1", "--profile", "quintic", "--rate", "500", "--out", str(out)],
        capture_output=True, text=True, cwd=tmp_path, preexec_fn=_limited(20_000),
        env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=300,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert f"{out}: not written (File too large)" in proc.stderr
    assert out.read_bytes() == before and _names(tmp_path) == ["t.csv"]
    proc = subprocess.run(  # the same command without the limit writes the whole file
        [sys.executable, "-m", "planning.cli", "trajectory", "ur5e", "--from", "0,0,0,0,0,0",
         "--to", "0,0,0,0,0,1", "--profile", "quintic", "--rate", "500", "--out", str(out),
         "--json"],
        capture_output=True, text=True, cwd=tmp_path,
        env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    duration = json.loads(proc.stdout)["duration_s"]
    back = load_trajectory(out)  # the whole file: it reads back and ends at the end
    assert abs(back.duration - duration) < 2e-3 and out.stat().st_size > 20_000


def test_an_unwritable_target_folder_is_one_line(tmp_path):
    with pytest.raises(HarvestArmError, match=r"not written"):
        write_text("/proc/harvest-arm-test.json", "x")
