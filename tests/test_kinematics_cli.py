"""End-to-end: `harvest-arm arms | fk | ik | urdf | bench kinematics` in a subprocess."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from cli_command import HARVEST_ARM

from arm.model import URDF_DIR, load_arm
from arm.transforms import rotvec_from_rotation


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*HARVEST_ARM, *args], capture_output=True, text=True, timeout=120)


def test_arms_json_lists_shipped_arms():
    run = cli("arms", "--json")
    assert run.returncode == 0, run.stderr
    rows = {row["name"]: row for row in json.loads(run.stdout)["arms"]}
    assert {"ur5e", "ur5", "aubo_i5"} <= set(rows)
    assert all(rows[name]["ik"] == "analytic" for name in ("ur5e", "ur5", "aubo_i5"))


def test_fk_json_ur5e_zero_is_the_published_flange_pose():
    run = cli("fk", "ur5e", "0", "0", "0", "0", "0", "0", "--json")
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["frame"] == "flange"
    assert np.allclose(np.array(out["matrix"])[:3, 3], [-0.8172, -0.2329, 0.0628], atol=1e-12)


def test_fk_degrees_equal_radians():
    deg = json.loads(
        cli("fk", "ur5", "10", "-80", "70", "-90", "-90", "0", "--deg", "--json").stdout
    )
    q = np.radians([10, -80, 70, -90, -90, 0])
    rad = json.loads(cli("fk", "ur5", *[repr(float(v)) for v in q], "--json").stdout)
    assert np.allclose(deg["matrix"], rad["matrix"], atol=1e-12)


@pytest.mark.parametrize(
    "args",
    [
        ("fk", "ur5e", "0", "0", "0", "0", "0"),  # 5 joints
        ("fk", "nosucharm", "0", "0", "0", "0", "0", "0"),
        ("ik", "ur5e", "0.3", "0.1", "0.4", "0", "nan", "0"),
        ("ik", "ur5e", "0.3", "0.1", "0.4", "0", "0", "0", "--ref", "1,2,3"),
    ],
)
def test_bad_input_exits_2_with_one_line(args):
    run = cli(*args)
    assert run.returncode == 2
    assert len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr


def test_ik_json_solutions_reproduce_the_pose():
    arm = load_arm("ur5e")
    q = np.array([0.4, -1.1, 1.3, -1.7, 1.2, 0.3])
    X = arm.fk(q)
    pose = [*X[:3, 3], *rotvec_from_rotation(X[:3, :3])]
    ref = ",".join(repr(float(v)) for v in q)
    run = cli("ik", "ur5e", *[repr(float(v)) for v in pose], "--ref", ref, "--json")
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["solver"] == "analytic"
    solutions = np.array(out["solutions"])
    assert solutions.shape == (4, 6)  # this pose has 4 (see the in-process IK tests)
    assert np.abs(solutions[0] - q).max() < 1e-9  # sorted by distance to --ref
    for s in solutions:
        assert np.abs(arm.fk(s) - X).max() < 1e-9


def test_ik_degrees_flag():
    run = cli("ik", "ur5e", "-0.5", "-0.2", "0.3", "180", "0", "0", "--deg", "--json")
    assert run.returncode == 0, run.stderr
    arm = load_arm("ur5e")
    solutions = np.array(json.loads(run.stdout)["solutions"])
    assert solutions.shape == (8, 6)
    for s in solutions:
        X = arm.fk(s)
        assert np.allclose(X[:3, 3], [-0.5, -0.2, 0.3], atol=1e-9)
        assert np.allclose(X[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-9)


def test_ik_unreachable_exits_1_with_the_distance():
    run = cli("ik", "ur5e", "3", "0", "0.2", "0", "0", "0")
    assert run.returncode == 1
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "m beyond reach" in lines[0]


def test_urdf_writes_the_checked_in_file(tmp_path):
    out = tmp_path / "aubo.urdf"
    run = cli("urdf", "aubo_i5", "-o", str(out))
    assert run.returncode == 0, run.stderr
    assert out.read_text() == (URDF_DIR / "aubo_i5.urdf").read_text()
    again = cli("urdf", str(out), "-o", str(tmp_path / "x.urdf"))
    assert again.returncode == 2


def test_bench_kinematics_quick_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    run = cli("bench", "kinematics", "--quick", "--out", str(out))
    assert run.returncode == 0, run.stderr
    result = json.loads(out.read_text())
    assert result["fk"]["numba_pose"]["median_per_s"] > 0
    assert 0.0 <= result["numeric_ik"]["success_rate"] <= 1.0
    assert result["analytic_ik"]["batched_poses_per_s"] > 0
    assert "FK pose, numba batch" in run.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        # the README's fk example without --deg: -90 rad is outside every UR joint's limits
        (
            ("fk", "ur5e", "0", "-90", "90", "-90", "-90", "0"),
            "error: Q[2]: got -90.0, expected within joint 2's limits [-6.28319, 6.28319] rad "
            "(these look like degrees: add --deg)",
        ),
        (
            ("ik", "ur5e", "0.5", "0", "0.3", "0", "0", "0", "--ref", "0,-90,90,-90,-90,0"),
            "error: --ref[2]: got -90.0, expected within joint 2's limits [-6.28319, 6.28319] "
            "rad (these look like degrees: add --deg)",
        ),
        (
            ("ik", "ur5e", "0.5", "0", "0.3", "180", "0", "0"),
            "error: RX RY RZ: got '180 0 0', expected a rotation vector [rad] of norm <= 2 pi "
            "(norm 180: degrees? add --deg)",
        ),
        (
            ("ik", "ur5e", "0.5", "0", "0.3", "0", "0", "0", "--solver", "numeric", "--seed", "-1"),
            "error: --seed: got -1, expected an integer >= 0",
        ),
        (
            ("urdf", str(URDF_DIR / "ur5e.urdf"), "-o", "x.urdf"),
            f"error: arm: got '{URDF_DIR / 'ur5e.urdf'}', expected a shipped name or spec YAML "
            "(this is already a URDF)",
        ),
    ],
)
def test_degrees_and_other_slips_are_named(args, message):
    run = cli(*args)
    assert run.returncode == 2
    assert run.stderr == message + "\n"


def test_the_same_values_with_deg_are_accepted():
    # 180 deg about x equals pi rad about x: the same solutions either way
    deg = cli("ik", "ur5e", "0.5", "0", "0.3", "180", "0", "0", "--deg", "--json")
    rad = cli("ik", "ur5e", "0.5", "0", "0.3", repr(np.pi), "0", "0", "--json")
    assert deg.returncode == 0 and rad.returncode == 0, deg.stderr + rad.stderr
    X = load_arm("ur5e").fk(np.array(json.loads(deg.stdout)["solutions"][0]))
    np.testing.assert_allclose(X[:3, 3], [0.5, 0, 0.3], atol=1e-9)
    np.testing.assert_allclose(X[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-9)
    np.testing.assert_allclose(
        json.loads(deg.stdout)["solutions"], json.loads(rad.stdout)["solutions"], atol=1e-9
    )


def test_urdf_creates_missing_folders(tmp_path):
    out = tmp_path / "new" / "dir" / "ur5e.urdf"
    run = cli("urdf", "ur5e", "-o", str(out))
    assert run.returncode == 0, run.stderr
    assert out.read_text() == (URDF_DIR / "ur5e.urdf").read_text()


@pytest.mark.parametrize(
    ("edit", "reason"),
    [
        (lambda t: t.replace('type="revolute"', 'type="weird"', 1),
         "Joint [joint1] has no known type [weird]"),
        (lambda t: t.replace('<joint name="joint3"', '<joint name="joint2"', 1),
         "joint 'joint2' is not unique."),
        (lambda t: "", "an empty file"),  # the text reader's check, before urdfdom's
    ],
)  # fmt: skip
def test_a_malformed_urdf_is_one_line_with_the_parser_reason(tmp_path, edit, reason):
    # before: urdfdom printed 4-6 lines of C++ errors above a line that only said "invalid"
    path = tmp_path / "arm.urdf"
    path.write_text(edit((URDF_DIR / "ur5e.urdf").read_text()))
    run = cli("fk", str(path), "0", "0", "0", "0", "0", "0")
    assert run.returncode == 2
    assert run.stderr == f"error: {path}: got {reason!r}, expected a valid URDF file\n"
