"""Mount contacts: a ground plane at the arm base height, bodies on the fixed base, joint-1
contacts that cannot change with q1, and permanent contacts that are refused.

References are independent of the collision module: capsule end points from the arm spec's
collision list placed by forward kinematics (``arm.fk`` of the link frames), and closed-form
signed distances of capsules and boxes to half-spaces.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
import yaml
from cli_command import HARVEST_ARM

from arm.errors import InvalidInput
from arm.model import load_arm
from planning.collision import Attached, CollisionChecker
from planning.scene import Scene, box, plane, sphere

ARM = load_arm("ur5e")
RNG = np.random.default_rng(11)
GROUND = plane("ground", [0, 0, 1], 0.0)


def _capsules(q: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray, float]]:
    """(body name, end a, end b, radius) in the base frame of every spec capsule at q."""
    out = []
    for k, g in enumerate(ARM.spec.collision):
        X = ARM.fk(q, f"link{g.link}")
        a = X[:3, :3] @ g.p_from + X[:3, 3]
        b = X[:3, :3] @ g.p_to + X[:3, 3]
        out.append((f"link{g.link}#{k}", a, b, g.radius))
    return out


def _capsule_above(a, b, r, n=(0, 0, 1), offset=0.0) -> float:
    """Signed distance [m] of a capsule above the half-space n.p <= offset (closed form)."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    return float(min(n @ a, n @ b) - offset - r)


def _box_above(X_BO, size, n, offset) -> float:
    """Signed distance [m] of a box above the half-space n.p <= offset (closed form)."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    return float(n @ X_BO[:3, 3] - offset - np.abs(X_BO[:3, :3].T @ n) @ (np.asarray(size) / 2))


def _in_link1(X_BO_at_zero: np.ndarray) -> np.ndarray:
    """A pose given in the base at q = 0 as a pose in the link1 frame (attached geometry)."""
    return np.linalg.inv(ARM.fk(np.zeros(6), "link1")) @ X_BO_at_zero


def _pose(xyz) -> np.ndarray:
    X = np.eye(4)
    X[:3, 3] = xyz
    return X


def test_link1_distance_to_the_ground_does_not_change_with_q1():
    """The proof's premise, numerically: link 1's capsule turns about an axis parallel to the
    plane normal, so its signed distance to the plane is the same at every q1 (-radius)."""
    for q1 in (-5.0, -2.0, -0.4, 0.0, 0.9, 2.5, 6.0):
        q = RNG.uniform(-3, 3, 6)
        q[0] = q1
        name, a, b, r = _capsules(q)[0]
        assert name == "link1#0"
        assert _capsule_above(a, b, r) == pytest.approx(-0.05525, abs=1e-12)


def test_ground_at_the_base_is_a_mount_contact_and_other_links_stay_checked():
    checker = CollisionChecker(ARM, Scene([GROUND]))
    assert checker.mount_contacts == [("link1#0", "ground")]
    assert checker.static_hits == []
    up = np.array([0.0, -np.pi / 2, 0, -np.pi / 2, 0, 0])
    assert not checker.in_collision(up)
    # every link but link 1 against the plane, at seeded configurations: the checker names
    # (link, ground) exactly when the closed form puts the capsule into the plane
    tested = {True: 0, False: 0}
    for _ in range(60):
        q = RNG.uniform(-np.pi, np.pi, 6)
        pairs = set(checker.colliding_pairs(q))
        for name, a, b, r in _capsules(q)[1:]:
            d = _capsule_above(a, b, r)
            if abs(d) < 1e-6:
                continue
            assert ((name, "ground") in pairs) == (d < 0), (q, name, d)
            tested[d < 0] += 1
        assert ("link1#0", "ground") not in pairs
    assert tested[True] > 10 and tested[False] > 10


def test_upper_arm_swung_into_the_ground_is_rejected_and_a_move_above_it_certified():
    checker = CollisionChecker(ARM, Scene([GROUND]))
    up = np.array([0.0, -np.pi / 2, 0, -np.pi / 2, 0, 0])
    down = up.copy()
    down[1] = np.pi / 2  # upper arm straight down from the shoulder at 0.1625 m
    assert checker.in_collision(down)
    assert ("link2#1", "ground") in checker.colliding_pairs(down)
    bad = checker.certify_path(np.array([up, down]))
    assert not bad.ok and "ground" in bad.reason
    level = up.copy()
    level[1] = -0.2
    ts = np.linspace(0, 1, 201)
    lowest = min(
        _capsule_above(a, b, r) for t in ts for _, a, b, r in _capsules(up + t * (level - up))[1:]
    )
    assert lowest > 0.02  # the reference: every link but link 1 stays above the ground
    good = checker.certify_path(np.array([up, level]))
    assert good.ok, good.reason


def test_box_overlapping_link2_at_every_configuration_is_refused_by_name():
    """A small box at the shoulder (joint 2's origin, on joint 1's axis) lies inside link 2's
    capsule end at every q: not a provable mount contact, so a one-line error names both."""
    collar = box("collar", [0.02, 0.02, 0.02], _pose([0, 0, 0.1625]))
    for q in RNG.uniform(-np.pi, np.pi, (20, 6)):  # the premise, by the closed form
        _, a, b, r = _capsules(q)[1]
        assert np.linalg.norm(a - [0, 0, 0.1625]) < 1e-9 and r > 0.02
    with pytest.raises(InvalidInput, match=r"collar.*link2#1"):
        CollisionChecker(ARM, Scene([GROUND, collar]))


def test_body_on_the_fixed_base_touching_a_table_is_a_mount_contact():
    plate = Attached("plate", "base_link", box("plate", [0.3, 0.3, 0.02], _pose([0, 0, -0.01])))
    table = box("table", [1.0, 1.0, 0.1], _pose([0.3, 0, -0.06]))  # top at z = -0.01
    checker = CollisionChecker(ARM, Scene([table]), attached=[plate])
    assert ("plate", "table") in checker.mount_contacts
    up = np.array([0.0, -np.pi / 2, 0, -np.pi / 2, 0, 0])
    assert not checker.in_collision(up)
    down = up.copy()
    down[1] = np.pi / 2
    assert ("link2#1", "table") in checker.colliding_pairs(down)


def test_off_axis_joint1_body_in_the_ground_is_a_mount_contact():
    """A bracket on link 1, off joint 1's axis, half below the ground: its height along the
    axis (hence its plane distance) is the same at every q1, proved by the plane rule."""
    X0 = _pose([0.15, 0.0, 0.0])
    bracket = Attached("bracket", "link1", box("bracket", [0.06, 0.06, 0.06], _in_link1(X0)))
    for q1 in (-2.0, 0.0, 1.3, 3.0):  # the premise: -0.03 at every q1
        q = np.zeros(6)
        q[0] = q1
        X = ARM.fk(q, "link1") @ _in_link1(X0)
        assert _box_above(X, [0.06] * 3, [0, 0, 1], 0.0) == pytest.approx(-0.03, abs=1e-9)
    checker = CollisionChecker(ARM, Scene([GROUND]), attached=[bracket])
    assert set(checker.mount_contacts) == {("link1#0", "ground"), ("bracket", "ground")}
    up = np.array([0.0, -np.pi / 2, 0, -np.pi / 2, 0, 0])
    assert not checker.in_collision(up)
    # far from the bracket's turn, an obstacle is fine; within it, it is refused by name
    CollisionChecker(
        ARM, Scene([GROUND, sphere("far", [0.8, 0.8, 0.05], 0.05)]), attached=[bracket]
    )
    post = sphere("post", [0.15 / np.sqrt(2), 0.15 / np.sqrt(2), 0.02], 0.02)
    with pytest.raises(InvalidInput, match=r"post.*bracket"):
        CollisionChecker(ARM, Scene([GROUND, post]), attached=[bracket])


def test_contact_that_changes_with_q1_stays_checked():
    """A tilted plane touches the off-axis bracket at q1 = 0 but not at q1 = pi: that pair is
    no mount contact and is checked like any other."""
    X0 = _pose([0.15, 0.0, 0.1])
    size = [0.06] * 3
    bracket = Attached("bracket", "link1", box("bracket", size, _in_link1(X0)))
    n, offset = np.array([-0.5, 0.0, 1.0]), 0.05
    tilted = plane("tilted", n, offset)
    checker = CollisionChecker(ARM, Scene([tilted]), attached=[bracket])
    assert ("bracket", "tilted") not in checker.mount_contacts
    for q1, touching in ((0.0, True), (np.pi, False)):
        q = np.array([q1, -np.pi / 2, 0, -np.pi / 2, 0, 0])
        X = ARM.fk(q, "link1") @ _in_link1(X0)
        assert (_box_above(X, size, n, offset) < 0) == touching  # the reference
        assert (("bracket", "tilted") in checker.colliding_pairs(q)) == touching


def test_urdf_arm_on_the_ground():
    """The UR5 URDF (spheres and cylinders, decided by coal): the shoulder sphere sits on the
    ground at every q; an elbow 0.26 m below the ground is still caught."""
    arm = load_arm("urdf/ur5.urdf")
    checker = CollisionChecker(arm, Scene([GROUND]))
    assert ("link1_1", "ground") in checker.mount_contacts
    up = np.array([0.0, -np.pi / 2, 0, -np.pi / 2, 0, 0])
    down = up.copy()
    down[1] = np.pi / 2
    assert arm.fk(down, "link3")[2, 3] < -0.2 and arm.fk(up, "link3")[2, 3] > 0.3
    assert not checker.in_collision(up)
    assert checker.in_collision(down)




def _plan(tmp_path, obstacles):
    scene = {
        "obstacles": obstacles,
        "fruits": [{"id": "a1", "kind": "apple", "center": [0.5, 0.2, 0.5], "radius": 0.04}],
    }
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(scene))
    return subprocess.run(
        [*HARVEST_ARM, "plan", "--arm", "ur5e", "--scene", str(tmp_path / "scene.yaml")]
        + ["--out", str(tmp_path / "plan.json"), "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_plan_with_ground_at_base_height(tmp_path):
    ground = {"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": 0}
    run = _plan(tmp_path, [ground])
    assert run.returncode == 0, run.stderr
    assert '"planned"' in run.stdout
    assert "link1#0 touches ground" in run.stderr


def test_plan_with_an_obstacle_stuck_in_link2_names_it(tmp_path):
    ground = {"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": 0}
    collar = {"name": "collar", "type": "box", "size": [0.02] * 3, "xyz": [0, 0, 0.1625]}
    run = _plan(tmp_path, [ground, collar])
    assert run.returncode == 2, run.stderr
    lines = [line for line in run.stderr.splitlines() if line.startswith("error")]
    assert len(lines) == 1 and "collar" in lines[0] and "link2#1" in lines[0]
