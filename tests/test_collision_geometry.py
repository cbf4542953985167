"""Collision queries against hand-computed cases, cover containment, screen soundness."""

from __future__ import annotations

import numpy as np
import pytest

from planning.collision import CollisionChecker
from planning.collision import kernels as K
from planning.collision.exact import ExactModel
from planning.collision.robot import RobotBody
from planning.collision.spheres import cover_box, cover_mesh, cover_segment
from planning.scene import Scene, box, capsule, cylinder, plane, sphere

RNG = np.random.default_rng(7)


def _params(p):
    prm = np.zeros(3)
    if p.type == "box":
        prm[:] = p.size / 2
    elif p.type == "sphere":
        prm[0] = p.radius
    elif p.type in ("cylinder", "capsule"):
        prm[:2] = (p.radius, p.length / 2)
    code = {"box": 0, "sphere": 1, "cylinder": 2, "capsule": 3, "plane": 4}[p.type]
    return code, np.linalg.inv(p.X_BO), prm


@pytest.mark.parametrize(
    "prim, point, expected",
    [
        # capsule along z from (0,0,0) to (0,0,1), radius 0.1: side, above the end cap, inside
        (capsule("c", [0, 0, 0], [0, 0, 1], 0.1), [0.5, 0, 0.5], 0.4),
        (capsule("c", [0, 0, 0], [0, 0, 1], 0.1), [0, 0.3, 1.4], 0.5 - 0.1),
        (capsule("c", [0, 0, 0], [0, 0, 1], 0.1), [0.05, 0, 0.5], -0.05),
        # unit box centred at (1, 0, 0): face, edge (3-4-5 triangle) and corner distances
        (
            box(
                "b", [1, 1, 1], np.array([[1, 0, 0, 1], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
            ),
            [1, 0, 0.8],
            0.3,
        ),
        (
            box(
                "b", [1, 1, 1], np.array([[1, 0, 0, 1], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
            ),
            [1.8, 0.9, 0],
            0.5,
        ),
        (
            box(
                "b", [1, 1, 1], np.array([[1, 0, 0, 1], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
            ),
            [1.6, 0.6, 0.6],
            np.sqrt(3) * 0.1,
        ),
        (sphere("s", [0, 0, 1], 0.2), [0, 0.5, 1], 0.3),
        (cylinder("y", 0.1, 0.4, np.eye(4)), [0.4, 0, 0.5], np.hypot(0.3, 0.3)),
        (plane("g", [0, 0, 1], -0.2), [3, 4, 0.3], 0.5),
    ],
)
def test_point_distance_matches_closed_form(prim, point, expected):
    code, inv, prm = _params(prim)
    assert K.point_distance(*map(float, point), code, inv, prm) == pytest.approx(
        expected, abs=1e-12
    )


def test_fcl_sphere_body_to_capsule_obstacle_distance():
    """A sphere of radius 0.05 at 0.3 m from a capsule axis of radius 0.1: distance 0.15."""
    body = RobotBody(
        "ball", "ball", 1, np.eye(4), "sphere", np.array([[0, 0, 0, 0.05]]), radius=0.05
    )
    model = ExactModel([body], [capsule("branch", [0, -1, 0], [0, 1, 0], 0.1)])
    P = np.tile(np.eye(4), (2, 1, 1))
    P[1, :3, 3] = (0.3, 0.5, 0.0)
    model.set_pose(P)
    assert model.distance_obstacle(0, 0) == pytest.approx(0.15, abs=1e-6)
    assert not model.collide_obstacle(0, 0)
    P[1, :3, 3] = (0.12, 0.0, 0.0)  # 0.02 m overlap
    model.set_pose(P)
    assert model.collide_obstacle(0, 0)
    assert model.distance_obstacle(0, 0) == 0.0


def _points_in_union(points: np.ndarray, spheres: np.ndarray) -> bool:
    d = np.linalg.norm(points[:, None, :] - spheres[None, :, :3], axis=2) - spheres[None, :, 3]
    return bool((d.min(axis=1) <= 1e-12).all())


def test_covers_contain_their_geometry():
    """Random points of a capsule, a box and a triangle mesh all lie inside their covers."""
    p0, p1, r = np.array([0.0, 0, 0]), np.array([0.3, 0.1, -0.2]), 0.04
    t = RNG.uniform(0, 1, 3000)
    u = RNG.normal(size=(3000, 3))
    u *= (RNG.uniform(0, 1, 3000) ** (1 / 3) * r / np.linalg.norm(u, axis=1))[:, None]
    assert _points_in_union(p0 + t[:, None] * (p1 - p0) + u, cover_segment(p0, p1, r))
    size = np.array([0.2, 0.07, 0.13])
    assert _points_in_union(RNG.uniform(-0.5, 0.5, (3000, 3)) * size, cover_box(size, 0.05))
    # an irregular mesh: a random "star" polyhedron's faces
    V = RNG.normal(size=(40, 3)) * 0.1
    T = RNG.integers(0, 40, (60, 3))
    bary = RNG.dirichlet([1, 1, 1], 4000)
    tri = T[RNG.integers(0, 60, 4000)]
    points = np.einsum("nk,nkd->nd", bary, V[tri])
    assert _points_in_union(points, cover_mesh(V, T, cell=0.03))


@pytest.fixture(scope="module")
def ur5e_table():
    X = np.eye(4)
    X[:3, 3] = (0.0, 0.0, -0.15)
    table = box("table", [2.0, 2.0, 0.1], X)  # top face at z = -0.1 (below the base)
    return CollisionChecker("ur5e", Scene([table]))


def test_link_pushed_into_a_ball_is_detected_and_named(ur5e_table):
    """A ball beyond the wrist capsule's end: 3 cm away is free with clearance 3 cm, pushed
    1 cm into the capsule it collides and the pair is named."""
    checker = ur5e_table
    arm = checker.arm
    q = np.array([0.3, -1.2, 1.1, -1.4, -1.57, 0.2])
    link6 = [g for g in arm.spec.collision if g.link == 6][-1]
    X_B6 = arm.fk(q, "link6")
    tip = X_B6[:3, :3] @ link6.p_to + X_B6[:3, 3]
    axis = X_B6[:3, :3] @ (link6.p_to - link6.p_from)
    axis /= np.linalg.norm(axis)
    ball_r = 0.02
    for gap, hit in ((0.03, False), (-0.01, True)):
        ball = sphere("ball", tip + axis * (link6.radius + ball_r + gap), ball_r)
        checker2 = CollisionChecker(
            arm, Scene([*checker.scene.obstacles, ball]), self_collision=False
        )
        assert checker2.in_collision(q) is hit
        if hit:
            assert any(
                other == "ball" and name.startswith("link6")
                for name, other in checker2.colliding_pairs(q)
            )
        else:
            assert checker2.clearance(q) == pytest.approx(gap, abs=2e-4)


def test_configuration_driven_into_the_table_is_rejected(ur5e_table):
    checker = ur5e_table
    arm = checker.arm
    q_up = np.array([0.0, -1.57, 0.0, -1.57, 0.0, 0.0])
    assert not checker.in_collision(q_up)
    # shoulder lift turned down until the elbow is well under the table top
    q_down = q_up.copy()
    for lift in np.linspace(-1.57, 1.57, 300):
        q_down[1] = lift
        if arm.fk(q_down, "link3")[2, 3] < -0.2:
            break
    assert arm.fk(q_down, "link3")[2, 3] < -0.2
    assert checker.in_collision(q_down)
    assert "table" in {o for _, o in checker.colliding_pairs(q_down)}
    assert not checker.certify_path(np.array([q_up, q_down])).ok


def test_screen_never_clears_a_colliding_state(ur5e_table):
    X = np.eye(4)
    X[:3, 3] = (-0.4, -0.2, 0.3)
    checker = CollisionChecker(
        "ur5e", Scene([*ur5e_table.scene.obstacles, box("crate", [0.3, 0.3, 0.3], X)])
    )
    Q = RNG.uniform(-np.pi, np.pi, (400, 6))
    exact = checker.in_collision_batch(Q)
    screen = checker.screen_batch(Q)
    assert exact.any() and (~exact).any()
    assert not np.any(exact & ~screen)
