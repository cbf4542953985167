"""Interior-centred mesh covers: containment (soundness) and the outward excess (tightness),
each checked by an independent method (surface sampling, closed forms, python-fcl distances,
ray parity), never by the construction's own bookkeeping."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
from scipy.spatial import cKDTree

from arm.errors import InvalidInput
from arm.model import load_arm
from planning.collision.robot import arm_bodies, mesh_tolerance
from planning.collision.spheres import MESH_TOLERANCE, cover_mesh
from planning.mbm import DEFAULT_DIR

RNG = np.random.default_rng(11)
UR5 = DEFAULT_DIR / "ur5.urdf"


def _surface_points(V: np.ndarray, T: np.ndarray, n: int) -> np.ndarray:
    """n points uniform on the triangles' area, plus every triangle corner."""
    tri = V[T]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    pick = RNG.choice(len(T), n, p=area / area.sum())
    bary = RNG.dirichlet([1, 1, 1], n)
    return np.concatenate([np.einsum("nk,nkd->nd", bary, tri[pick]), V[np.unique(T)]])


def _outside_union(points: np.ndarray, spheres: np.ndarray, chunk: int = 2000) -> int:
    """Number of points in no sphere (brute force)."""
    bad = 0
    for a in range(0, len(points), chunk):
        p = points[a : a + chunk]
        d2 = ((p[:, None, :] - spheres[None, :, :3]) ** 2).sum(axis=2)
        bad += int((d2 > spheres[None, :, 3] ** 2).all(axis=1).sum())
    return bad


def _box_mesh(size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A closed, outward-oriented box of edge lengths ``size`` centred at the origin."""
    V = (np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]) - 0.5) * size
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    T = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return V, np.array(T)


def _inside_by_parity(points: np.ndarray, V: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Inside a closed mesh: odd number of crossings of a ray in a fixed skew direction."""
    d = np.array([0.5773, 0.5774, 0.5775])
    d /= np.linalg.norm(d)
    a, b, c = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    e1, e2 = b - a, c - a
    h = np.cross(d, e2)
    det = np.einsum("td,td->t", e1, h)
    ok = np.abs(det) > 1e-18
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    out = np.zeros(len(points), bool)
    for i, p in enumerate(points):
        s = p - a
        u = np.einsum("td,td->t", s, h) * inv
        q = np.cross(s, e1)
        v = (q @ d) * inv
        t = np.einsum("td,td->t", e2, q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        out[i] = hit.sum() % 2 == 1
    return out


def test_box_mesh_cover_contains_the_box_and_pokes_out_at_most_the_tolerance():
    """Closed form: for a centre inside a box the distance to its surface is the smallest
    (half edge - |coordinate|); each sphere's excess r - d must stay within the tolerance."""
    size = np.array([0.06, 0.04, 0.025])
    V, T = _box_mesh(size)
    tol = 0.002
    S = cover_mesh(V, T, tol)
    assert _outside_union(_surface_points(V, T, 20000), S) == 0
    half = size / 2
    inside = (np.abs(S[:, :3]) < half).all(axis=1)
    assert inside.all()
    d = (half - np.abs(S[:, :3])).min(axis=1)
    assert (S[:, 3] - d).max() <= tol * (1 + 1e-6) + 1e-9
    # far fewer spheres than surface spheres of radius tol would need (area / (pi tol^2))
    area = 2 * (size[0] * size[1] + size[1] * size[2] + size[0] * size[2])
    assert len(S) < area / (np.pi * tol**2) / 3


def test_triangle_soup_is_contained_although_it_encloses_nothing():
    """Soundness never depends on the inside test: a random, self-intersecting soup."""
    V = RNG.normal(size=(30, 3)) * 0.02
    T = RNG.integers(0, 30, (40, 3))
    S = cover_mesh(V, T, 0.004)
    assert _outside_union(_surface_points(V, T, 8000), S) == 0


def test_bad_tolerance_is_rejected():
    V, T = _box_mesh(np.array([0.1, 0.1, 0.1]))
    with pytest.raises(InvalidInput):
        cover_mesh(V, T, 0.0)


@pytest.fixture(scope="module")
def ur5_meshes():
    if not UR5.exists():
        pytest.skip("MBM UR5 model absent")
    arm = load_arm(UR5)
    return arm, [b for b in arm_bodies(arm) if b.kind == "mesh"]


def _in_geometry_frame(body) -> np.ndarray:
    """The body's cover moved from its prefix frame back into its mesh frame G."""
    X_GP = np.linalg.inv(body.X_PG)
    return np.column_stack([body.spheres[:, :3] @ X_GP[:3, :3].T + X_GP[:3, 3], body.spheres[:, 3]])


def test_ur5_mesh_covers_contain_every_triangle(ur5_meshes):
    """Random points on every triangle of every UR5 collision mesh (arm and gripper) lie in
    the union of their body's spheres."""
    _, bodies = ur5_meshes
    assert len(bodies) >= 7
    for body in bodies:
        S = _in_geometry_frame(body)
        points = _surface_points(body.vertices, body.triangles, 6000)
        assert _outside_union(points, S) == 0, body.name


def test_ur5_mesh_cover_excess_is_bounded_by_the_tolerance(ur5_meshes):
    """Exact (python-fcl) distance from every sphere centre to its mesh: r - d <= tolerance,
    and every sphere larger than the tolerance is centred inside its (closed) arm link, so
    it pokes out of the link by at most the tolerance."""
    arm, bodies = ur5_meshes
    tol = mesh_tolerance(0.015)
    assert tol == pytest.approx(MESH_TOLERANCE)
    worst = 0.0
    for body in bodies:
        S = _in_geometry_frame(body)
        mesh = fcl.BVHModel()
        mesh.beginModel(len(body.vertices), len(body.triangles))
        mesh.addSubModel(body.vertices, body.triangles)
        mesh.endModel()
        mesh_obj = fcl.CollisionObject(mesh, fcl.Transform())
        pick = RNG.choice(len(S), min(len(S), 150), replace=False)
        for *c, r in S[pick]:
            point = fcl.CollisionObject(fcl.Sphere(1e-9), fcl.Transform(np.eye(3), np.array(c)))
            res = fcl.DistanceResult()
            d = fcl.distance(point, mesh_obj, fcl.DistanceRequest(), res)
            worst = max(worst, r - max(d, 0.0))
        closed = np.unique(np.sort(body.triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), 1), axis=0)
        if len(closed) * 2 == 3 * len(body.triangles):  # every edge in two triangles
            big = S[S[:, 3] > tol * 1.001]
            sub = big[RNG.choice(len(big), min(len(big), 60), replace=False)]
            assert _inside_by_parity(sub[:, :3], body.vertices, body.triangles).all(), body.name
    assert worst <= tol * (1 + 1e-6) + 2e-6


def test_ur5_covers_are_tighter_than_the_surface_covers(ur5_meshes):
    """Independent sampled measure: the largest distance from a cover sphere's far side to
    the mesh surface (r - distance of the centre to dense surface samples) is at most the
    tolerance, where the old surface covers reached about a centimetre."""
    _, bodies = ur5_meshes
    body = next(b for b in bodies if b.link == "forearm_link")
    S = _in_geometry_frame(body)
    points = _surface_points(body.vertices, body.triangles, 200000)
    d, _ = cKDTree(points).query(S[:, :3])
    assert (S[:, 3] - d).max() <= mesh_tolerance(0.015) * (1 + 1e-6) + 1e-9
    old = cover_mesh(body.vertices, body.triangles, cell=0.015)
    d_old, _ = cKDTree(points).query(old[:, :3])
    assert (old[:, 3] - d_old).max() > 0.005
