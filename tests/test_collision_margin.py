"""Certification with a clearance margin (CollisionChecker.certify_edge / certify_path margin=).

Reference: a ball held 0.15 m beyond the TCP of the UR5e spec arm turns about joint 1 past a
box whose inner face is c beyond the ball's circle. In the (radial u, tangential v, axial a)
frame the ball's centre is (rho cos t, rho sin t, 0) and the box spans u >= rho + r + c,
|v| <= w, |a| <= h, so the ball's gap to the box is rho + r + c - rho cos t >= c while
|rho sin t| <= w (larger otherwise): the smallest gap along the chord is c, at t = 0.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arm.errors import InvalidInput
from planning.collision.checker import CollisionChecker
from planning.collision.robot import Attached
from planning.scene import Scene, box, sphere

GAP = 0.02  # [m] c: the ball's closest approach to the box
BALL_R = 0.03  # [m]
SWING = 0.3  # [rad] joint 1 turns from -SWING to +SWING about q0


Q0 = np.array([0.3, -1.2, 1.1, -1.4, -1.57, 0.2])


def _ball_offset(arm, q0):
    """(joint 1's axis a, a point o on it, the TCP's radial direction u, the ball's centre in
    the TCP frame): the ball sits 0.15 m radially outward of the TCP at q0."""
    X_B1 = arm.fk(q0, "link1")
    a, o = X_B1[:3, 2], X_B1[:3, 3]  # joint 1's axis (the z axis of its frame)
    X_BT = arm.fk(q0, "tcp")
    r_vec = X_BT[:3, 3] - o
    r_vec -= (r_vec @ a) * a
    u = r_vec / np.linalg.norm(r_vec)
    return a, o, u, X_BT[:3, :3].T @ (0.15 * u)


@pytest.fixture(scope="module")
def swing():
    """(checker, qa, qb, q0) with the closed-form smallest gap GAP along qa -> qb."""
    from arm.model import load_arm

    arm = load_arm("ur5e")
    q0 = Q0.copy()
    a, o, u, ball_T = _ball_offset(arm, q0)
    X_BT = arm.fk(q0, "tcp")
    held = Attached("held", "tcp", sphere("held", ball_T, BALL_R), touches=())
    p = X_BT[:3, 3] + 0.15 * u
    rho = float(np.linalg.norm((p - o) - ((p - o) @ a) * a))
    foot = o + ((p - o) @ a) * a
    X_BO = np.eye(4)
    X_BO[:3, :3] = np.column_stack([u, np.cross(a, u), a])
    X_BO[:3, 3] = foot + (rho + BALL_R + GAP + 0.05) * u
    wall = box("wall", [0.1, 0.04, 0.1], X_BO)
    checker = CollisionChecker(arm, Scene([wall]), attached=[held], self_collision=False)
    qa, qb = q0.copy(), q0.copy()
    qa[0] -= SWING
    qb[0] += SWING
    return checker, qa, qb, q0


def test_the_reference_scene_has_the_closed_form_gap(swing):
    # a second method (dense exact FCL clearance) agrees with the closed form: the ball is
    # the closest body and its smallest gap is GAP, at the middle of the chord
    checker, qa, qb, q0 = swing
    assert checker.clearance(q0) == pytest.approx(GAP, abs=2e-4)
    t = np.linspace(0.0, 1.0, 61)
    dense = [checker.clearance(qa + s * (qb - qa)) for s in t]
    assert min(dense) == pytest.approx(GAP, abs=2e-4)


@pytest.mark.parametrize("margin", [0.0, 0.005, 0.015, 0.018])
def test_margin_below_the_gap_certifies(swing, margin):
    checker, qa, qb, _ = swing
    edge = checker.certify_edge(qa, qb, margin=margin)
    assert edge.ok, edge.reason
    # the bound left beyond the margin, met at the walk's checked configurations (which need
    # not include the closest one): positive, and below what the margin leaves at the ends
    end_gap = min(checker.clearance(qa), checker.clearance(qb))
    assert 0.0 < edge.clearance <= end_gap - margin + 1e-9
    path = checker.certify_path(np.array([qa, qb]), margin=margin)
    assert path.ok and 0.0 < path.min_clearance <= end_gap - margin + 1e-9


@pytest.mark.parametrize("margin", [0.021, 0.03, 0.2])
def test_margin_above_the_gap_is_rejected(swing, margin):
    checker, qa, qb, _ = swing
    edge = checker.certify_edge(qa, qb, margin=margin)
    assert not edge.ok
    assert "margin" in edge.reason or "contact" in edge.reason, edge.reason
    assert 0.0 <= edge.t <= 1.0
    path = checker.certify_path(np.array([qa, qb]), margin=margin)
    assert not path.ok and path.bad_segment == 0


def test_margin_zero_is_the_plain_certificate(swing):
    checker, qa, qb, _ = swing
    plain, zero = checker.certify_edge(qa, qb), checker.certify_edge(qa, qb, margin=0.0)
    assert plain == zero
    # a state alone: the padded state check agrees with the exact clearance GAP at q0
    _, _, _, q0 = swing
    assert checker.certify_path(q0[None], margin=0.015).ok
    assert not checker.certify_path(q0[None], margin=0.025).ok


def test_half_the_chord_past_the_box_rejects_only_with_a_margin_above_its_gap(swing):
    # from qa to q0 the ball ends at the closest approach: same closed-form gap
    checker, qa, _, q0 = swing
    assert checker.certify_edge(qa, q0, margin=0.015).ok
    assert not checker.certify_edge(qa, q0, margin=0.025).ok


@pytest.mark.parametrize("bad", [-1e-3, float("nan"), float("inf")])
def test_bad_margin_is_invalid_input(swing, bad):
    checker, qa, qb, _ = swing
    with pytest.raises(InvalidInput):
        checker.certify_edge(qa, qb, margin=bad)
    with pytest.raises(InvalidInput):
        checker.certify_path(np.array([qa, qb]), margin=bad)


def _bent_swing(qa, qb, duration=1.0, bend=1.5):
    """Joint 1 from qa to qb in ``duration`` [s]; joint 2 leaves and returns to its value with
    a start velocity ``bend`` [rad/s], so the joint path bends away from its chords."""
    from arm.trajectory import quintic_point_to_point

    qd0 = np.zeros(6)
    qd0[1] = bend
    return quintic_point_to_point(qa, qb, duration=duration, qd_start=qd0)


def test_chord_bound_covers_the_measured_workspace_deviation(swing):
    # second method: the held ball's and every frame's distance between the trajectory and
    # the chord through its samples, measured densely, stays within the chord bound
    from planning.picking.join import certify_sampled

    checker, qa, qb, _ = swing
    arm = checker.arm
    traj = _bent_swing(qa, qb)
    dt = 0.05
    cert = certify_sampled(checker, traj, dt)
    times = traj.sample_times(1.0 / dt)
    Q = traj.sample(times).q
    t = np.linspace(traj.t_start, traj.t_end, 1201)
    on_traj = traj.sample(t).q
    chord = np.column_stack([np.interp(t, times, Q[:, j]) for j in range(6)])
    ball = np.append(_ball_offset(arm, Q0)[3], 1.0)  # the held ball's centre, a body point
    worst = 0.0
    for qt, qc in zip(on_traj, chord, strict=True):
        points = [
            (arm.fk(qt, "tcp") @ ball)[:3] - (arm.fk(qc, "tcp") @ ball)[:3],
            arm.fk(qt, "link6")[:3, 3] - arm.fk(qc, "link6")[:3, 3],
            arm.fk(qt, "link4")[:3, 3] - arm.fk(qc, "link4")[:3, 3],
        ]
        worst = max(worst, *(float(np.linalg.norm(d)) for d in points))
    assert 0.0 < worst <= cert.chord_bound


def test_certify_sampled_rejects_when_the_chord_bound_exceeds_the_gap(swing):
    from planning.picking.join import certify_sampled

    checker, qa, qb, _ = swing
    traj = _bent_swing(qa, qb, bend=0.0)  # the ball passes the wall at the closed-form GAP
    fine = certify_sampled(checker, traj, 0.01)
    assert fine.ok and fine.chord_bound < GAP, fine.reason
    coarse = certify_sampled(checker, traj, 0.25)
    assert coarse.chord_bound > GAP and not coarse.ok


def test_self_pairs_keep_twice_the_margin_on_the_ur5_meshes():
    # UR5 meshes, base turning 2.4 rad with the wrist folded: the closest pair is link4-link6
    # at a nearly constant gap g (dense exact FCL clearance, the second method); the obstacle
    # is far. Bodies inflated by m keep pairs 2 m apart: m = 0.45 g certifies, 0.55 g does not.
    X = np.eye(4)
    X[:3, 3] = (0.45, 0.0, 0.3)
    urdf = Path(__file__).resolve().parents[1] / "urdf" / "ur5.urdf"
    checker = CollisionChecker(urdf, Scene([box("b", [0.1, 0.6, 0.6], X)]))
    qa = np.array([-1.2, -1.3, 1.2, -1.4, -1.57, 0.0])
    qb = qa.copy()
    qb[0] = 1.2
    gap = min(checker.clearance(qa + s * (qb - qa)) for s in np.linspace(0.0, 1.0, 41))
    assert 0.003 < gap < 0.02
    assert checker.certify_edge(qa, qb, margin=0.45 * gap).ok
    bad = checker.certify_edge(qa, qb, margin=0.55 * gap)
    assert not bad.ok and "twice" in bad.reason and "link4" in bad.reason
