"""The screen's outer bounds (bounding capsules, the inline pair and body pre-tests) only prune
what is truly that far: the pruned bounds equal a brute-force minimum over the fine spheres."""

from __future__ import annotations

import numpy as np
import pytest
from planning_cases import wall_checker

from planning.collision import kernels as K
from planning.collision.packing import bounding_capsule
from planning.mbm import DEFAULT_DIR


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances [m] of points p (N, 3) to the segment a-b, in closed form."""
    u = b - a
    uu = float(u @ u)
    t = np.zeros(len(p)) if uu == 0.0 else np.clip((p - a) @ u / uu, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * u), axis=1)


@pytest.mark.parametrize("seed", range(6))
def test_bounding_capsule_contains_every_point_of_every_sphere(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    axis = rng.normal(size=3)
    # an elongated cloud, as a link's cover is (seed 0: a single sphere)
    centres = rng.normal(size=(n, 3)) * 0.02 + rng.uniform(-0.3, 0.3, (n, 1)) * axis
    radii = rng.uniform(0.001, 0.05, n)
    (a, ra), (b, rb) = [(np.array(r[:3]), r[3]) for r in bounding_capsule(np.c_[centres, radii])]
    assert ra == rb
    u = rng.normal(size=(n, 200, 3))
    u /= np.linalg.norm(u, axis=2, keepdims=True)  # points on each sphere's surface
    pts = (centres[:, None] + radii[:, None, None] * u).reshape(-1, 3)
    assert _segment_distance(pts, a, b).max() <= ra
    # and it is tight: some sphere touches the capsule's surface
    assert np.max(_segment_distance(centres, a, b) + radii) == pytest.approx(ra, rel=1e-9)


def _brute_pairs(checker, q: np.ndarray, cap: float) -> np.ndarray:
    """min(cap, smallest fine-sphere distance) of every self pair, over all sphere pairs [m]."""
    m = checker.cover_model
    cov = m.covers
    W = np.empty((len(cov.local), 5))
    K.place_all(q, m.bodies.C, cov, W, np.empty((m.bodies.C.shape[0], 4, 4)))
    out = []
    for a, b in m.pairs[:, :2]:
        fa = W[cov.c_first[cov.b_first[a]] : cov.c_first[cov.b_first[a + 1]]]
        fb = W[cov.c_first[cov.b_first[b]] : cov.c_first[cov.b_first[b + 1]]]
        d = np.linalg.norm(fa[:, None, :3] - fb[None, :, :3], axis=2) - fa[:, None, 3] - fb[:, 3]
        out.append(min(cap, d.min()))
    return np.array(out)


def _checkers():
    out = [pytest.param(wall_checker, id="ur5e-capsules")]
    urdf = DEFAULT_DIR / "ur5.urdf"
    mark = pytest.mark.skipif(not urdf.exists(), reason="MBM UR5 model absent")

    def mbm():
        from planning.collision import CollisionChecker

        return CollisionChecker(urdf)

    out.append(pytest.param(mbm, id="mbm-ur5-meshes", marks=mark))
    return out


@pytest.mark.parametrize("make", _checkers())
def test_pruned_pair_bounds_equal_the_brute_force_minimum(make):
    checker = make()
    states = 60 if checker.sphere_count < 2000 else 3  # the mesh covers: a slow brute force
    m = checker.cover_model
    rng = np.random.default_rng(3)
    lo, hi = checker.arm.limits.lower, checker.arm.limits.upper
    cap = 0.05
    M = np.empty((len(checker.bodies), len(checker.obstacles)))
    D = np.empty(len(m.pairs))
    near = 0
    for q in lo + rng.random((states, checker.arm.dof)) * (hi - lo):
        K.bound_matrix(np.ascontiguousarray(q), m, M, D, cap)
        brute = _brute_pairs(checker, q, cap)
        touch = brute <= 0.0  # the search stops at the first contact: some value <= 0
        assert np.all(D[touch] <= 0.0)
        np.testing.assert_allclose(D[~touch], brute[~touch], rtol=0, atol=1e-12)
        near += int((brute < cap).sum())
    assert near > 0  # some pairs come within the cap, so the bounds below it were compared


@pytest.mark.parametrize("make", _checkers())
def test_state_verdict_with_the_inline_pre_tests_equals_the_full_bounds(make):
    # states_free prunes pairs and bodies inline; state_bounds searches every item
    checker = make()
    rng = np.random.default_rng(4)
    lo, hi = checker.arm.limits.lower, checker.arm.limits.upper
    Q = np.ascontiguousarray(lo + rng.random((400, checker.arm.dof)) * (hi - lo))
    free = np.empty(len(Q), np.bool_)
    K.states_free(Q, checker.cover_model, free)
    assert np.array_equal(free, checker.cover_bounds(Q, 1e-9) > 0.0)
    assert 0 < free.sum() < len(Q)
