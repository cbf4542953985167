"""Soft contact in collision checking: the eroded bodies and the soft-contact checker.

References are independent of the collision module: closed-form sphere-sphere distances from
forward kinematics and the gripper's own geometry, and point-to-box / point-to-cylinder
distances computed here.
"""

from __future__ import annotations

import numpy as np
import pytest

from arm.model import load_arm
from planning.collision.soft import SoftContactChecker, eroded
from planning.picking.checking import make_checker
from planning.picking.gripper import Gripper
from planning.scene import Fruit, Primitive, Scene, box, capsule, plane, sphere

ARM = load_arm("ur5e")
GRIP = Gripper()
Q = np.array([0.6, -1.2, 1.35, -1.75, -1.571, 0.6])
HELD = 0.04  # [m] held-fruit radius


def _box_distance(p: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Distance [m] of points p (N, 3) (box frame) to an axis-aligned box of half extents."""
    return np.linalg.norm(np.maximum(np.abs(p) - half, 0.0), axis=1)


def test_eroded_box_dilated_by_the_depth_contains_the_box():
    rng = np.random.default_rng(0)
    for _ in range(20):
        half = rng.uniform(0.002, 0.05, 3)
        d = rng.uniform(0.001, 0.06)
        o = box("leaf", 2 * half, contact="soft", max_depth=d)
        inner = eroded(o).size / 2
        # the worst points of the box: its corners, and random points inside
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        pts = np.vstack([corners * half, rng.uniform(-half, half, (500, 3))])
        assert np.all(_box_distance(pts, inner) <= d + 1e-12)
        assert np.all(inner <= half)  # and it is inside the box


def test_eroded_cylinder_dilated_by_the_depth_contains_the_cylinder():
    rng = np.random.default_rng(1)
    for _ in range(20):
        r, half_len, d = rng.uniform(0.005, 0.05), rng.uniform(0.005, 0.1), rng.uniform(0, 0.05)
        o = Primitive(
            "shoot",
            "cylinder",
            np.eye(4),
            radius=r,
            length=2 * half_len,
            contact="soft",
            max_depth=d,
        )
        e = eroded(o)
        # rim points (radius r, |z| = half length) are the farthest from the eroded one
        theta = rng.uniform(0, 2 * np.pi, 200)
        z = rng.choice([-half_len, half_len], 200)
        radial = np.maximum(r - e.radius, 0.0)
        axial = np.maximum(np.abs(z) - e.length / 2, 0.0)
        assert np.all(np.hypot(radial, axial) <= d + 1e-12)
        assert np.isfinite(theta).all()


def test_eroded_sphere_capsule_and_plane_shift_the_surface_by_the_depth():
    s = eroded(sphere("fruit:b", [1, 0, 0], 0.04, contact="soft", max_depth=0.015))
    assert s.radius == pytest.approx(0.025) and s.name == "fruit:b"
    c = eroded(capsule("twig", [0, 0, 0], [0, 0, 1], 0.008, contact="soft", max_depth=0.005))
    assert c.radius == pytest.approx(0.003) and c.length == pytest.approx(1.0)
    p = eroded(
        Primitive(**{**plane("mat", [0, 0, 1], 0.2).__dict__, "contact": "soft", "max_depth": 0.03})
    )
    assert p.X_BO[2, 3] == pytest.approx(0.17)
    hard = box("post", [0.1, 0.1, 1.0])
    assert eroded(hard) is hard  # hard bodies are kept as they are


def _held_centre(q: np.ndarray) -> np.ndarray:
    """Centre [m] of the held-fruit sphere of radius HELD at q (the gripper's geometry)."""
    X = ARM.fk(q)
    return X[:3, :3] @ [0, 0, GRIP.length + GRIP.surface_offset + HELD] + X[:3, 3]


def _checkers(scene: Scene):
    attached = [GRIP.body(), GRIP.held_fruit(HELD)]
    hard = make_checker(ARM, scene, attached=attached, allowed=())
    soft = make_checker(ARM, scene, attached=attached, allowed=(), hard=hard)
    return hard, soft


@pytest.mark.parametrize("depth", [0.005, 0.012, 0.018, 0.025])
def test_held_fruit_may_push_into_a_soft_fruit_up_to_its_budget(depth):
    """A neighbouring fruit straight ahead of the held one, overlapping it by ``depth``
    (sphere-sphere, measured here): allowed while depth < 0.02 m (its budget)."""
    X = ARM.fk(Q)
    r = 0.035
    c = _held_centre(Q) + X[:3, 2] * (HELD + r - depth)
    scene = Scene([], [Fruit("n", "apple", c, r)])  # a fruit: soft, 0.02 m
    sd = np.linalg.norm(c - _held_centre(Q)) - HELD - r  # the reference signed distance
    assert sd == pytest.approx(-depth)
    hard, soft = _checkers(scene)
    assert isinstance(soft, SoftContactChecker)
    assert hard.in_collision(Q)
    assert soft.in_collision(Q) == (sd < -0.02)
    assert soft.in_collision_batch(Q[None])[0] == (sd < -0.02)
    if sd >= -0.02:
        # what is left of the budget (against the eroded sphere, radius r - 0.02) bounds the
        # clearance (the gripper body may be nearer still)
        assert 0.0 < soft.clearance(Q) <= sd + 0.02 + 2e-4
    else:
        assert ("held_fruit", "fruit:n") in soft.colliding_pairs(Q)


def test_a_hard_fruit_and_the_arm_links_get_no_budget():
    X = ARM.fk(Q)
    c = _held_centre(Q) + X[:3, 2] * (HELD + 0.035 - 0.005)
    hard_fruit = Fruit("n", "apple", c, 0.035, contact="hard", max_depth=0.0)
    assert _checkers(Scene([], [hard_fruit]))[1].in_collision(Q)
    # a soft leaf touching the wrist (link 5's origin), far from the gripper: still a collision
    import pinocchio as pin

    data = ARM.model.createData()
    pin.forwardKinematics(ARM.model, data, Q)
    p_wrist = np.array(data.oMi[5].translation)
    leaf = box(
        "leaf9",
        [0.03, 0.03, 0.01],
        np.block([[np.eye(3), p_wrist[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]]),
    )
    assert leaf.contact == "soft" and leaf.max_depth == 0.05
    hard, soft = _checkers(Scene([leaf], []))
    assert hard.in_collision(Q) and soft.in_collision(Q)
    pairs = soft.colliding_pairs(Q)
    assert pairs and all(o == "leaf9" and b not in ("gripper", "held_fruit") for b, o in pairs)


def test_certified_segment_keeps_the_soft_bound_all_along():
    """A straight joint segment moving the held fruit into a soft fruit: certified when the
    deepest point of the whole segment (dense sphere-sphere reference) is within the budget,
    refused when it is not; with a margin m, the bound is budget - m."""
    from arm.ik import ik

    X = ARM.fk(Q)
    r = 0.035
    c = _held_centre(Q) + X[:3, 2] * (HELD + r + 0.01)  # 1 cm clear at Q
    _, soft = _checkers(Scene([], [Fruit("n", "apple", c, r)]))
    outcomes = []
    for forward in (0.02, 0.028, 0.04):
        X_b = X.copy()
        X_b[:3, 3] += forward * X[:3, 2]
        qb = ik(ARM, X_b, Q).solutions[0]
        samples = np.linspace(0, 1, 2001)[:, None] * (qb - Q) + Q
        deepest = max(-(np.linalg.norm(_held_centre(q) - c) - HELD - r) for q in samples)
        cert = soft.certify_path(np.vstack([Q, qb]))
        assert cert.ok == (deepest <= 0.02 - 1e-4) or abs(deepest - 0.02) < 1e-4
        margin = soft.certify_path(np.vstack([Q, qb]), margin=0.004)
        assert not margin.ok or deepest <= 0.016 + 1e-9
        outcomes.append((round(deepest, 3), cert.ok, margin.ok))
    # 1 cm in: certified, also with a 4 mm margin; 1.8 cm: only without; 3 cm: refused
    assert outcomes == [(0.01, True, True), (0.018, True, False), (0.03, False, False)]


def test_soft_contact_is_allowed_only_on_slow_cartesian_stages():
    from arm.controller.demo_motion import quintic_segment
    from planning.picking.recheck import soft_allowed
    from planning.picking.soft_contacts import tcp_speeds

    qb = Q.copy()
    qb[0] += 0.1
    for duration in (2.0, 0.3):
        traj = quintic_segment(Q, qb, duration)
        s = traj.sample(np.linspace(0, duration, 2001))
        # the reference speed: finite differences of the TCP positions
        p = np.array([ARM.fk(q)[:3, 3] for q in s.q])
        ref = np.max(np.linalg.norm(np.diff(p, axis=0), axis=1) / (duration / 2000))
        assert np.max(tcp_speeds(ARM, s.q, s.qd)) == pytest.approx(ref, rel=1e-3)
        slow = ref <= 0.35
        assert slow == (duration == 2.0)  # the premise: one slow, one fast
        for name in ("approach", "grasp", "detach", "retreat"):
            assert soft_allowed(ARM, name, traj, 0.0, duration) == slow
        for name in ("transit", "place", "release", "transit+approach"):
            assert not soft_allowed(ARM, name, traj, 0.0, duration)


def test_reasons_name_the_blocker_and_its_class():
    from collections import Counter

    from planning.picking.checking import describe_blockers, label_reason
    from planning.picking.session import fruit_blockers

    classes = {"branch3": "hard", "fruit:a3": "soft", "leaf7": "soft"}
    assert (
        describe_blockers(Counter({"branch3": 3, "fruit:a3": 1}), "fruit:t", classes)
        == "branch3 (hard) (and fruit a3 (soft))"
    )
    reason = "approach line blocked: collision between gripper and branch3 at t=0.2"
    assert label_reason(reason, classes).endswith("gripper and branch3 (hard) at t=0.2")
    assert label_reason("touches fruit:a3 and leaf7.", classes) == (
        "touches fruit:a3 (soft) and leaf7 (soft)."
    )
    labelled = "blocked by branch3 (hard)"
    assert label_reason(labelled, classes) == labelled  # not labelled twice
    assert label_reason("branch30 and xbranch3", classes) == "branch30 and xbranch3"
    assert fruit_blockers("gripper and fruit:a3; every approach blocked by fruit b-1") == {
        "fruit:a3",
        "fruit:b-1",
    }
