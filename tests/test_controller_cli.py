"""``harvest-arm execute`` end to end in a subprocess: plans, bare trajectories, scenes, UR."""

from __future__ import annotations

import csv
import json
import re
import subprocess

import numpy as np
import pytest
from cli_command import HARVEST_ARM

from arm.controller.demo_motion import PICK_WAYPOINTS, quintic_duration, quintic_segment
from arm.kinematics import fk_batch
from arm.model import load_arm
from arm.trajectory import Trajectory

NAMES = ["transit", "approach", "grasp", "retreat", "place", "release"]


@pytest.fixture(scope="module")
def arm():
    return load_arm("ur5e")


def segments(arm, speed=1.0):
    out = []
    for name, q_a, q_b in zip(NAMES, PICK_WAYPOINTS[:-1], PICK_WAYPOINTS[1:], strict=True):
        if np.allclose(q_a, q_b):
            traj = Trajectory.hold(q_a, 0.3)
        else:
            traj = quintic_segment(q_a, q_b, quintic_duration(q_b - q_a, arm.limits, speed))
        seg = {"name": name, **traj.to_dict(rate_hz=100)}
        if name in ("grasp", "release"):
            seg["gripper"] = "close" if name == "grasp" else "open"
        out.append(seg)
    return out


def write_plan(path, arm, **extra):
    plan = {
        "arm": "ur5e",
        "fruits": [
            {"id": "a1", "status": "planned", "reason": "", "order": 0, "segments": segments(arm)},
            {"id": "a2", "status": "unreachable", "reason": "far", "order": None, "segments": []},
        ],
        "summary": {},
        **extra,
    }
    path.write_text(json.dumps(plan))
    return path


def run(*args, timeout=120):
    return subprocess.run(
        [*HARVEST_ARM, "execute", *map(str, args)], capture_output=True, text=True, timeout=timeout
    )


def test_plan_on_dynamic_sim_writes_summary_csv_and_png(tmp_path, arm):
    plan = write_plan(tmp_path / "plan.json", arm)
    log, png = tmp_path / "log.csv", tmp_path / "plot.png"
    out = run(plan, "--backend", "sim", "--log", log, "--plot", png, "--json")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["status"] == "completed"
    assert [s["name"] for s in result["segments"]] == [f"a1/{n}" for n in NAMES]
    assert result["tracking"]["max_tcp_mm"] < 1.5
    assert result["collision_check"].startswith("skipped")
    rows = list(csv.DictReader(log.open()))
    assert len(rows) == result["cycles"]["count"]
    # the logged TCP error is the FK distance of the logged joint values
    q_ref = np.array([[float(r[f"q_ref{j}"]) for j in range(1, 7)] for r in rows])
    q = np.array([[float(r[f"q{j}"]) for j in range(1, 7)] for r in rows])
    err = np.linalg.norm(fk_batch(arm, q_ref)[:, :3, 3] - fk_batch(arm, q)[:, :3, 3], axis=1)
    assert np.allclose(err, [float(r["tcp_error"]) for r in rows], atol=1e-8)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bare_trajectory_text_summary(tmp_path, arm):
    traj = tmp_path / "traj.json"
    traj.write_text(json.dumps(segments(arm)[1]))
    out = run(traj, "--backend", "sim", "--mode", "kinematic")
    assert out.returncode == 0, out.stderr
    assert "status: completed" in out.stdout
    assert "TCP max" in out.stdout and "collision re-check: skipped" in out.stdout


def test_scene_collision_recheck_refuses_a_motion_through_an_obstacle(tmp_path, arm):
    segs = segments(arm)
    q = np.array(segs[0]["q"])
    p = fk_batch(arm, q[len(q) // 2][None, :])[0, :3, 3]
    scene = tmp_path / "scene.yaml"
    scene.write_text(
        f"obstacles:\n  - {{type: sphere, center: [{p[0]}, {p[1]}, {p[2]}], radius: 0.05}}\n"
    )
    plan = write_plan(tmp_path / "plan.json", arm, scene="scene.yaml")
    out = run(plan, "--backend", "sim", "--mode", "kinematic", "--json")
    assert out.returncode == 1
    result = json.loads(out.stdout)
    assert result["status"] == "refused"
    assert "collision" in result["reason"]
    assert result["collision_check"].startswith("scene")
    assert result["cycles"]["count"] == 0  # nothing moved


def test_scene_collision_recheck_passes_a_free_plan(tmp_path, arm):
    scene = tmp_path / "scene.yaml"
    scene.write_text("obstacles:\n  - {type: sphere, center: [2.0, 2.0, 2.0], radius: 0.05}\n")
    plan = write_plan(tmp_path / "plan.json", arm, scene=str(scene))
    out = run(plan, "--backend", "sim", "--mode", "kinematic", "--json")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["status"] == "completed"
    assert "timed curve certified" in result["preflight"]["collision"]


def test_bad_inputs_exit_2_with_one_line(tmp_path):
    missing = run(tmp_path / "nope.json")
    assert missing.returncode == 2 and len(missing.stderr.strip().splitlines()) == 1
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"t": [0, 1], "q": [[0] * 6]}))
    out = run(bad)
    assert out.returncode == 2 and "q" in out.stderr


def _outside_the_loop(fault: str) -> bool:
    """True for a fault line (``kind: message``) that a loaded machine caused, not the code:
    a late cycle whose own work fitted its period (held up from outside the loop), or stale
    state while the loop's cycles stayed within 1.5 periods (the state did not come)."""
    work = re.search(r"late_cycle: .*period ([0-9.]+) ms.*the loop's own work ([0-9.]+) ms", fault)
    if work:
        return float(work[2]) < float(work[1])
    stale = re.search(r"communication_lost: .*\(the longest ([0-9.]+) ms, period ([0-9.]+)", fault)
    return bool(stale and float(stale[1]) <= 1.5 * float(stale[2]))


def test_execute_on_the_loopback_ur_simulator(tmp_path, arm):
    from arm.controller.ursim import URSimulator

    traj = tmp_path / "traj.json"
    traj.write_text(json.dumps(segments(arm, speed=0.5)[1]))
    with URSimulator(host="127.0.0.44") as sim:  # starts at the UR5e home, not the start
        held = []
        for _ in range(3):  # again (from where it stopped) while held up from outside
            # the default stops; the loop under SCHED_FIFO where permitted, as on a robot PC
            out = run(
                traj, "--backend", "ur", "--host", "127.0.0.44", "--move-to-start",
                "--rt-priority", "10", "--json",
            )  # fmt: skip
            result = json.loads(out.stdout)
            first = result["faults"][0] if result["faults"] else {"kind": "", "message": ""}
            if not _outside_the_loop(first["kind"] + ": " + first["message"]):
                break
            held.append(first["message"])
        else:
            pytest.skip(f"stopped from outside the loop, 3 tries: {' | '.join(held)}")
        assert result["status"] == "completed", result
        assert out.returncode == 0
        assert np.allclose(sim.actual_q, PICK_WAYPOINTS[2], atol=5e-3)


def test_scene_recheck_attaches_the_held_fruit_only_while_holding(tmp_path, arm):
    segs = segments(arm)[:1]  # transit: the tool moves sideways, not along its axis
    q = np.array(segs[0]["q"])
    X = arm.fk(q[len(q) // 2])
    p = X[:3, :3] @ [0.0, 0.0, 0.19] + X[:3, 3]  # where the held fruit's centre passes
    scene = tmp_path / "scene.yaml"
    scene.write_text(
        f"obstacles:\n  - {{type: sphere, center: [{p[0]}, {p[1]}, {p[2]}], radius: 0.01}}\n"
    )
    gripper = {
        "body": {"name": "gripper", "type": "capsule", "frame": "tcp",
                 "from": [0, 0, 0.035], "to": [0, 0, 0.115], "radius": 0.035},
        "held": {"name": "held_fruit", "type": "sphere", "frame": "tcp",
                 "center": [0, 0, 0.19], "radius": 0.04},
    }  # fmt: skip
    for holding, code in ((False, 0), (True, 1)):
        segs[0]["attached"] = ["a1"] if holding else []
        plan = {
            "arm": "ur5e",
            "scene": str(scene),
            "gripper": gripper,
            "fruits": [{"id": "a1", "status": "planned", "order": 0, "segments": segs}],
        }
        path = tmp_path / f"plan_{holding}.json"
        path.write_text(json.dumps(plan))
        out = run(path, "--mode", "kinematic", "--json")
        assert out.returncode == code, out.stdout + out.stderr
        result = json.loads(out.stdout)
        assert "held fruit attached" in result["collision_check"]
        if holding:
            assert result["status"] == "refused" and "collision" in result["reason"]


@pytest.mark.parametrize(("value", "shown"), [("nan", "nan"), ("-2", "-2.0"), ("-1", "-1.0")])
def test_a_mass_error_that_is_no_plant_exits_2(tmp_path, arm, value, shown):
    # -1 would make every link massless, below it negative: Pinocchio refused with a traceback
    plan = write_plan(tmp_path / "plan.json", arm)
    done = run(plan, "--mass-error", value, "--mode", "dynamic")
    assert done.returncode == 2
    assert done.stderr == (
        f"error: --mass-error: got {shown}, expected a finite fraction > -1 (0.1: heavier)\n"
    )


def test_sim_arm_refuses_a_massless_plant():
    from arm.controller import SimOptions, SimulatedArm
    from arm.errors import InvalidInput

    with pytest.raises(InvalidInput, match=r"^sim\.mass_error: got -1\.5, expected a finite"):
        SimulatedArm("ur5e", options=SimOptions(mass_error=-1.5))


def test_bench_controller_names_every_value_it_refuses():
    done = subprocess.run(
        [*HARVEST_ARM, "bench", "controller", "--repeats", "0"],
        capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr == (
        "error: --rate/--seconds/--repeats: got [500.0, 5.0, 0], expected positive (repeats >= 1)\n"
    )


@pytest.mark.parametrize("value", ["0.05", "150", "nan", "-1"])
def test_bench_controller_refuses_a_slice_the_kernel_would_clamp(value):
    done = subprocess.run(
        [*HARVEST_ARM, "bench", "controller", "--slice-ms", value],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr == (
        f"error: --slice-ms: got {float(value)}, expected 0 (the kernel's default) or "
        "0.1..100 [ms]\n"
    )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "got 'an empty file', expected a plan or trajectory JSON"),
        ('{"t": [0, 1', "got \"line 1 column 12: Expecting ',' delimiter\", expected valid JSON"),
    ],
)
def test_an_empty_or_truncated_plan_says_where(tmp_path, text, message):
    # before: a truncated file said only "got 'line 1'"
    path = tmp_path / "plan.json"
    path.write_text(text)
    done = run(path)
    assert done.returncode == 2
    assert done.stderr == f"error: {path}: {message}\n"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        # before: the simulator started at -90 rad (degrees read as radians)
        (["--q0", "0,-90,90,-90,-90,0"],
         "--q0[2]: got -90.0, expected within joint 2's limits [-6.28319, 6.28319] rad "
         "(these look like degrees: add --deg)"),
        # before: a negative priority was silently normal scheduling
        (["--realtime-priority", "-3"],
         "--realtime-priority: got -3, expected 1..99, or 0 for normal scheduling"),
    ],
)  # fmt: skip
def test_sim_ur_refuses_bad_start_options(args, message):
    done = subprocess.run(
        [*HARVEST_ARM, "sim-ur", "--host", "127.0.0.41", *args],
        capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr == f"error: {message}\n"


def test_execute_refuses_a_negative_rt_priority(tmp_path, arm):
    plan = write_plan(tmp_path / "plan.json", arm)
    done = run(plan, "--rt-priority", "-1")
    assert done.returncode == 2
    assert (
        done.stderr == "error: --rt-priority: got -1, expected 1..99, or 0 for normal scheduling\n"
    )


def test_execute_refuses_a_late_limit_that_is_not_a_positive_time(tmp_path, arm):
    plan = write_plan(tmp_path / "plan.json", arm)
    done = run(plan, "--late-limit-ms", "0")
    assert done.returncode == 2
    assert done.stderr == "error: --late-limit-ms: got 0.0, expected a positive time [ms]\n"


def test_a_trajectory_for_another_joint_count_is_named(tmp_path):
    # before: "q0: got [0., 0., 0., 0., 0.], expected a vector of 6 numbers" (which q0?)
    path = tmp_path / "five.json"
    rows = [[0.0] * 5, [0.1] * 5]
    path.write_text(json.dumps({"t": [0, 1], "q": rows, "qd": [[0.0] * 5] * 2, "qdd": rows}))
    done = run(path)
    assert done.returncode == 2
    assert done.stderr == (
        f"error: {path}: segment 0 (trajectory) q: got '5 joints', expected 6 joints, one per "
        "joint of ur5e\n"
    )


def test_bench_controller_json_prints_what_it_writes(tmp_path):
    # before: bench controller had no --json (DESIGN: every printing command takes --json)
    out = tmp_path / "b.json"
    done = subprocess.run(
        [*HARVEST_ARM, "bench", "controller", "--repeats", "1", "--mode", "kinematic", "--json",
         "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout)
    assert printed == json.loads(out.read_text())
    assert printed["benchmark"] == "controller" and len(printed["runs"]) == 1
    assert printed["runs"][0]["status"] == "completed" and printed["period_ms"] == 2.0


def test_a_plan_whose_scene_is_missing_is_refused_unless_no_scene(tmp_path, arm):
    # before: "collision re-check: skipped: scene file ... not found" and the arm moved, exit 0
    plan = write_plan(tmp_path / "plan.json", arm, scene=str(tmp_path / "gone.yaml"))
    done = run(plan, "--mode", "kinematic")
    assert done.returncode == 2
    assert done.stderr == (
        f"error: scene: got '{tmp_path / 'gone.yaml'}', expected an existing scene file for the "
        "collision re-check (or --no-scene)\n"
    )
    done = run(plan, "--mode", "kinematic", "--no-scene")
    assert done.returncode == 0, done.stderr
    assert "collision re-check: skipped (--no-scene)" in done.stdout


@pytest.mark.parametrize(
    ("extra", "segment", "message"),
    [
        # each was an AttributeError or TypeError traceback
        ({"gripper": "big"}, {}, "gripper: got 'big', expected a mapping (close_time_s, "),
        ({"scene": 5}, {}, "scene: got 5, expected the scene file path (a string) or absent"),
        ({"gripper": {"close_time_s": -1}}, {}, "gripper.close_time_s: got -1, expected a time"),
        ({}, {"allowed": 5}, "fruits[0].segments[0].allowed: got 5, expected a list of names"),
    ],
)
def test_malformed_plan_fields_are_named(tmp_path, arm, extra, segment, message):
    path = write_plan(tmp_path / "plan.json", arm, **extra)
    doc = json.loads(path.read_text())
    doc["fruits"][0]["segments"][0].update(segment)
    path.write_text(json.dumps(doc))
    done = run(path, "--mode", "kinematic")
    assert done.returncode == 2
    assert done.stderr.startswith(f"error: {path}:{message}")
