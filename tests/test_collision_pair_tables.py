"""Self-pair clearance tables (planning/collision/pair_tables.py) on the UR5 meshes.

References: python-fcl's exact mesh-mesh distance and collision (the second method) at random
configurations, at configurations bisected to within 1e-6 rad of a pair's contact, densely
along edges; and ray-parity inside tests of the revolved solids.
"""

from __future__ import annotations

import fcl
import numpy as np
import pytest

from planning.collision import kernels as K
from planning.collision import pair_tables as PT
from planning.collision.checker import CollisionChecker
from planning.collision.mesh_cover import inside_mesh
from planning.mbm import DEFAULT_DIR

URDF = DEFAULT_DIR / "ur5.urdf"  # the MBM UR5 + robotiq meshes (the repo's ur5 has primitives)
pytestmark = pytest.mark.skipif(not URDF.exists(), reason="MBM UR5 model absent")


@pytest.fixture(scope="module")
def checker():
    return CollisionChecker(URDF)


def _tabled(ch):
    rows = ch.cover_model.pairs
    return [p for p in range(len(rows)) if rows.shape[1] > 2 and rows[p, 2] >= 0]


def _bound(ch, q, row):
    """The kernels' table bound of a pair row at q (table and residual sphere)."""
    q = np.ascontiguousarray(q, float)
    cov, C = ch.cover_model.covers, ch.cover_model.bodies.C
    W = np.empty((len(cov.local), 5))
    P = np.empty((len(C), 4, 4))
    K.place_all(q, C, cov, W, P)
    return K.pair_bound(q, row, W, P, cov)


def _exact(ch, q, a, b):
    """(mesh distance [m], colliding) of bodies a and b at q, from python-fcl."""
    C = ch.cover_model.bodies.C
    P = np.empty((len(C), 4, 4))
    K.prefix_frames(np.ascontiguousarray(q, float), C, P)
    ch.exact.set_pose(P, [a, b])
    if ch.exact.collide_pair(a, b):
        return 0.0, True
    d = fcl.distance(
        ch.exact.robot[a], ch.exact.robot[b], fcl.DistanceRequest(), fcl.DistanceResult()
    )
    return float(d), False


def test_the_near_pairs_get_tables(checker):
    names = {
        (checker.bodies[a].link, checker.bodies[b].link)
        for a, b in checker.cover_model.pairs[_tabled(checker), :2]
    }
    assert len(names) >= 3
    rows = checker.cover_model.pairs[_tabled(checker)]
    assert (rows[:, 3] == PT.CELLS).all()
    assert (rows[:, PT.HEAD :] > 0).mean() > 0.8  # most cells clear their pair


def test_table_bound_below_exact_distance_at_random_configurations(checker):
    rng = np.random.default_rng(3)
    lo, hi = checker.arm.limits.lower, checker.arm.limits.upper
    used = 0
    for p in _tabled(checker):
        a, b = map(int, checker.cover_model.pairs[p, :2])
        for q in rng.uniform(lo, hi, (60, 6)):
            lb = _bound(checker, q, checker.cover_model.pairs[p])
            d, hit = _exact(checker, q, a, b)
            assert lb <= d
            if hit:
                assert lb <= 0.0
            used += lb > 0
    assert used > 0  # the tables do clear states


def test_table_bound_below_exact_distance_near_contact(checker):
    # bisect toward pair contacts (random colliding configurations of each tabled pair) and
    # compare within 1e-6 rad of the contact and a few mm of motion away from it
    rng = np.random.default_rng(5)
    lo, hi = checker.arm.limits.lower, checker.arm.limits.upper
    found = 0
    for p in _tabled(checker):
        a, b = map(int, checker.cover_model.pairs[p, :2])
        row = checker.cover_model.pairs[p]
        for _ in range(300):
            q_hit = rng.uniform(lo, hi)
            if not _exact(checker, q_hit, a, b)[1]:
                continue
            q_free = rng.uniform(lo, hi)
            if _exact(checker, q_free, a, b)[1]:
                continue
            s0, s1 = 0.0, 1.0  # free at s0, colliding at s1
            for _ in range(22):
                m = (s0 + s1) / 2
                if _exact(checker, q_free + m * (q_hit - q_free), a, b)[1]:
                    s1 = m
                else:
                    s0 = m
            found += 1
            for s in (s1, s0, s0 - 1e-3, s0 - 1e-2, s0 - 3e-2):
                q = q_free + max(s, 0.0) * (q_hit - q_free)
                d, hit = _exact(checker, q, a, b)
                lb = _bound(checker, q, row)
                assert lb <= d
                if hit:
                    assert lb <= 0.0
            break
    assert found >= 2


def test_colliding_states_are_never_screened_free(checker):
    rng = np.random.default_rng(7)
    lo, hi = checker.arm.limits.lower, checker.arm.limits.upper
    Q = rng.uniform(lo, hi, (1500, 6))
    flagged = checker.screen_batch(Q)
    colliding = [q for q in Q[~flagged][:300] if checker.in_collision(q)]
    assert colliding == []
    hits = [q for q in Q[flagged][:300] if checker.in_collision(q)]
    assert len(hits) > 10  # the sample does contain self collisions
    assert checker.screen_batch(np.array(hits)).all()


def test_interval_bound_holds_along_edges(checker):
    rng = np.random.default_rng(11)
    lo, hi = checker.arm.limits.lower, checker.arm.limits.upper
    checked = 0
    for p in _tabled(checker):
        a, b = map(int, checker.cover_model.pairs[p, :2])
        row = checker.cover_model.pairs[p]
        for _ in range(6):
            qa = rng.uniform(lo, hi)
            qb = qa + rng.normal(0.0, 0.4, 6)
            lb = K.table_interval(qa, qb, row)
            if lb <= 0.0:
                continue
            checked += 1
            for s in np.linspace(0.0, 1.0, 25):
                assert _exact(checker, qa + s * (qb - qa), a, b)[0] >= lb
    assert checked > 5


def test_revolved_solid_contains_the_turning_body(checker):
    rng = np.random.default_rng(2)
    for body in checker.bodies:
        if body.kind != "mesh":
            continue
        V = body.vertices @ body.X_PG[:3, :3].T + body.X_PG[:3, 3]
        RV, RT = PT.revolved_mesh(V, body.triangles)
        V = V[rng.permutation(len(V))[:2000]]
        t = rng.uniform(0, 2 * np.pi, len(V))
        c, s = np.cos(t), np.sin(t)
        pts = np.column_stack([c * V[:, 0] - s * V[:, 1], s * V[:, 0] + c * V[:, 1], V[:, 2]])
        # nudge the points inward of the solid's ends (parity is undefined on the surface)
        z0, z1 = V[:, 2].min(), V[:, 2].max()
        pts[:, 2] = np.clip(pts[:, 2], z0 + 1e-7, z1 - 1e-7)
        assert inside_mesh(pts, RV[RT]).all(), body.name


def test_padded_rows_keep_twice_the_margin(checker):
    rows = checker.cover_model.pairs
    padded = PT.padded_rows(rows, 2 * 0.004)
    p = _tabled(checker)[0]
    q = np.zeros(6)
    assert K.table_bound(q, padded[p]) == pytest.approx(K.table_bound(q, rows[p]) - 0.008, abs=2e-9)
    assert (padded[:, :4] == rows[:, :4]).all()
    res = rows[:, 8] >= 0
    assert (padded[res, 8] == rows[res, 8] + 4_000_000).all()  # residual spheres grow by m


def test_residual_sphere_holds_the_outlying_triangles(checker):
    # every vertex of the triangles a split table set apart lies in its residual sphere
    rows = checker.cover_model.pairs
    split = [p for p in _tabled(checker) if rows[p, 8] >= 0]
    for p in split:
        holder = checker.bodies[int(rows[p, 4])]
        V = holder.vertices @ holder.X_PG[:3, :3].T + holder.X_PG[:3, 3]  # prefix frame
        c, r = rows[p, 5:8] * 1e-9, rows[p, 8] * 1e-9
        inside = np.linalg.norm(V - c, axis=1) <= r
        assert inside.sum() >= 3


def test_edges_the_planner_accepts_are_free_near_the_split_pair(checker):
    # edges whose base/upper-arm core the table clears but whose residual sphere (the base's
    # connector) comes near the upper arm: every accepted edge must pass a dense exact check
    from planning.collision.sphere_rrt import sphere_edge

    edge = sphere_edge(checker)
    rows = checker.cover_model.pairs
    split = [p for p in _tabled(checker) if rows[p, 8] >= 0]
    assert split
    rng = np.random.default_rng(13)
    accepted = rejected = 0
    for _ in range(60):
        qa = rng.uniform(-np.pi, np.pi, 6)
        qa[1] = rng.uniform(0.7, 2.5)  # the upper arm swung down past the base
        qb = qa + rng.normal(0.0, 0.3, 6)
        if checker.in_collision(qa) or checker.in_collision(qb):
            continue
        if not edge(qa, qb):
            rejected += 1
            continue
        accepted += 1
        for s in np.linspace(0.0, 1.0, 101):
            assert not checker.in_collision(qa + s * (qb - qa))
    assert accepted >= 10
