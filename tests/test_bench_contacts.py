"""``bench orchard``'s soft-contact measurement against hand-placed bodies, and its hard re-check.

Bodies are placed in the TCP frame T of a fixed pose, so the expected depths are plain
arithmetic on the gripper's geometry (body capsule on T's z axis from 0.035 to 0.115 m, radius
0.035 m): a sphere whose centre is 0.067 m off the axis at z = 0.075 m with radius 0.04 m is
0.035 + 0.04 - 0.067 = 8 mm deep; a leaf box whose near face is 0.032 m off the axis is
0.035 - 0.032 = 3 mm deep. The TCP speed at contact is compared with |J_v(q) qd| from the arm's
Jacobian (Pinocchio), a second method.
"""

from __future__ import annotations

import numpy as np
import pytest

from arm.model import load_arm
from arm.trajectory import Trajectory
from planning.picking.bench_contacts import soft_contacts
from planning.picking.gripper import Gripper
from planning.scene import Fruit, Scene, box, plane

Q0 = np.array([0.3, -1.4, 1.5, -1.7, -1.57, 0.2])
GRIP = Gripper()


@pytest.fixture(scope="module")
def arm():
    return load_arm("ur5e")


def _doc():
    return {"gripper": {"body": GRIP.body(), "held": GRIP.held_fruit(0.04)}}


def _in_T(X_BT, p_T):
    return X_BT[:3, :3] @ np.asarray(p_T, dtype=float) + X_BT[:3, 3]


def _segment(traj: Trajectory, name: str) -> dict:
    return {"name": name, **traj.to_dict(), "allowed": [], "attached": []}


def _still(q, seconds=0.2) -> Trajectory:
    z = np.zeros((2, 6))
    return Trajectory.from_dict({"t": [0.0, seconds], "q": [q, q], "qd": z, "qdd": z})


def test_depths_by_hand_and_the_stage_rules(arm):
    X_BT = arm.fk(Q0)
    X_leaf = np.eye(4)
    X_leaf[:3, :3] = X_BT[:3, :3]
    X_leaf[:3, 3] = _in_T(X_BT, [-0.034, 0.0, 0.075])  # faces at x = -0.032 and -0.036
    scene = Scene(
        [plane("ground", [0, 0, 1], -2.0), box("leaf0", [0.004, 0.06, 0.06], X_leaf)],
        [Fruit("n", "apple", _in_T(X_BT, [0.067, 0.0, 0.075]), 0.04)],
    )
    fruit = {"segments": [_segment(_still(Q0), "approach"), _segment(_still(Q0), "transit")]}
    found = {(c.body, c.stage): c for c in soft_contacts(arm, scene, _doc(), fruit)}
    assert set(found) == {(b, s) for b in ("fruit:n", "leaf0") for s in ("approach", "transit")}
    assert found["fruit:n", "approach"].depth == pytest.approx(0.008, abs=1e-9)
    assert found["leaf0", "approach"].depth == pytest.approx(0.003, abs=1e-9)
    assert found["fruit:n", "approach"].within_rules  # 8 mm <= the fruit's 20 mm budget
    assert not found["fruit:n", "transit"].within_rules  # no soft contact in a fast stage
    assert found["leaf0", "approach"].speed == pytest.approx(0.0, abs=1e-12)
    # the ground plane is hard, never a soft contact; an allowed body is not measured
    fruit["segments"][0]["allowed"] = ["fruit:n"]
    found = {(c.body, c.stage) for c in soft_contacts(arm, scene, _doc(), fruit)}
    assert ("fruit:n", "approach") not in found and ("leaf0", "approach") in found


def test_too_deep_breaks_the_rules(arm):
    X_BT = arm.fk(Q0)
    scene = Scene([], [Fruit("n", "apple", _in_T(X_BT, [0.045, 0.0, 0.075]), 0.04)])
    (c,) = soft_contacts(arm, scene, _doc(), {"segments": [_segment(_still(Q0), "detach")]})
    assert c.depth == pytest.approx(0.03, abs=1e-9) and not c.within_rules  # 30 > 20 mm


def test_speed_at_contact_matches_the_jacobian(arm):
    q1 = Q0 + np.array([0.2, -0.1, 0.15, 0.0, 0.1, 0.0])
    T = 1.0
    t = np.linspace(0.0, T, 11)
    s = 3 * (t / T) ** 2 - 2 * (t / T) ** 3  # cubic rest-to-rest
    sd = (6 * t / T - 6 * (t / T) ** 2) / T
    sdd = (6 - 12 * t / T) / T**2
    d = q1 - Q0
    traj = Trajectory.from_dict(
        {"t": t, "q": Q0 + s[:, None] * d, "qd": sd[:, None] * d, "qdd": sdd[:, None] * d}
    )
    # one big soft sphere round the whole motion: every sample is in contact
    centre = arm.fk(Q0)[:3, 3]
    scene = Scene([], [Fruit("bush", "apple", centre, 0.5)])
    (c,) = soft_contacts(arm, scene, _doc(), {"segments": [_segment(traj, "approach")]})
    sample = traj.sample(traj.sample_times(100.0))
    pairs = zip(sample.q, sample.qd, strict=True)
    expected = max(np.linalg.norm(arm.jacobian(q)[:3] @ qd) for q, qd in pairs)
    assert c.speed == pytest.approx(expected, rel=0.02)
