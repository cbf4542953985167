"""``harvest-arm trajectory`` end to end, in a subprocess (the console script)."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from cli_command import HARVEST_ARM

from arm.trajectory import Trajectory

FROM = "0,-90,90,-90,-90,0"
VIA = "30,-80,70,-100,-90,20"
TO = "60,-60,30,-120,-90,45"
UR5E_V, UR5E_A, UR5E_J = np.radians(180), np.radians(400), np.radians(4000)


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*HARVEST_ARM, *args], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("profile", ["cubic", "quintic", "lspb", "toppra", "ruckig"])
def test_every_profile_writes_a_verified_trajectory(tmp_path, profile):
    out = tmp_path / "traj.json"
    plot = tmp_path / "traj.png"
    done = run(
        "trajectory", "ur5e", "--from", FROM, "--via", VIA, "--to", TO, "--deg",
        "--profile", profile, "--out", str(out), "--plot", str(plot), "--json",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    check = summary["verification"]
    assert check["ok"] and check["reasons"] == []
    assert check["max_velocity_ratio"] <= 1 + 1e-6
    assert check["max_acceleration_ratio"] <= 1 + 1e-6
    data = json.loads(out.read_text())
    assert data["t"][0] == 0.0 and data["t"][-1] == pytest.approx(summary["duration_s"])
    np.testing.assert_allclose(data["q"][0], np.radians([float(v) for v in FROM.split(",")]))
    np.testing.assert_allclose(data["q"][-1], np.radians([float(v) for v in TO.split(",")]))
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The file alone rebuilds a trajectory within the UR5e limits (independent numbers).
    traj = Trajectory.from_dict(data)
    s = traj.sample(traj.sample_times(1000.0))
    assert np.abs(s.qd).max() <= UR5E_V * (1 + 1e-6)
    assert np.abs(s.qdd).max() <= UR5E_A * (1 + 1e-6)
    if profile == "ruckig":
        assert np.abs(s.qddd).max() <= UR5E_J * (1 + 1e-6)


def test_csv_at_a_fixed_rate(tmp_path):
    out = tmp_path / "traj.csv"
    done = run(
        "trajectory", "ur5e", "--from", "-0.5,0,0,0,0,0", "--to", "1,0.5,-0.5,0,0,0.2",
        "--profile", "quintic", "--duration", "2", "--rate", "125", "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "quintic: 2.0000 s" in done.stdout
    lines = out.read_text().splitlines()
    assert lines[0].startswith("t,q1,q2,q3,q4,q5,q6,qd1")
    assert len(lines) == 1 + 251  # 0 .. 2 s at 125 Hz
    assert float(lines[-1].split(",")[0]) == 2.0
    assert float(lines[1].split(",")[1]) == -0.5  # a leading minus sign is a value


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--from", "0,0,0,0,0"], 2, "error: --from: got '0,0,0,0,0', expected 6 finite numbers"),
        (["--from", "0,0,nan,0,0,0"], 2, "error: --from: got '0,0,nan,0,0,0', expected 6 finite"),
        (["--to", "1,1,4,1,1,1"], 2, "error: --to[3]: got 4.0, expected within joint 3's limits"),
        (["--duration", "0"], 2, "error: --duration: got 0.0, expected a positive duration [s]"),
        (["--duration", "0.3"], 1, "error: quintic trajectory rejected: joint 1 velocity"),
        (["--out", "x.txt"], 2, "error: --out: got 'x.txt', expected a .json or .csv file name"),
    ],
)
def test_bad_input_is_one_line(tmp_path, args, code, message):
    base = {"--from": "0,0,0,0,0,0", "--to": "1,1,1,1,1,1", "--out": str(tmp_path / "t.json")}
    for flag, value in zip(args[::2], args[1::2], strict=True):
        base[flag] = value
    flat = [item for pair in base.items() for item in pair]
    done = run("trajectory", "ur5e", "--profile", "quintic", *flat)
    assert done.returncode == code
    assert done.stderr.startswith(message)
    assert len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "t.json").exists()


def test_bench_on_a_core_this_process_may_not_use_exits_2(tmp_path):
    import os

    allowed = sorted(os.sched_getaffinity(0))
    core = max(allowed) + 64
    out = tmp_path / "b.json"
    done = run("bench", "trajectory", "--repeats", "1", "--paths", "1", "--core", str(core),
               "--out", str(out))  # fmt: skip
    assert done.returncode == 2
    assert done.stderr == (
        f"error: core: got {core}, expected one of the allowed cores "
        + ", ".join(map(str, allowed))
        + "\n"
    )
    assert not out.exists()


def test_degrees_without_deg_are_named(tmp_path):
    done = run("trajectory", "ur5e", "--from", "0,-90,90,-90,-90,0", "--to", "0,0,0,0,0,0",
               "--profile", "quintic", "--out", str(tmp_path / "t.json"))  # fmt: skip
    assert done.returncode == 2
    assert done.stderr == (
        "error: --from[2]: got -90.0, expected within joint 2's limits [-6.28319, 6.28319] rad "
        "(these look like degrees: add --deg)\n"
    )


def test_bench_trajectory_json_prints_what_it_writes(tmp_path):
    # before: bench trajectory had no --json (DESIGN: every printing command takes --json)
    out = tmp_path / "b.json"
    done = run("bench", "trajectory", "--repeats", "1", "--paths", "1", "--json", "--out", str(out))
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout)
    assert printed == json.loads(out.read_text())
    assert {"toppra", "ruckig", "durations"} <= set(printed)
