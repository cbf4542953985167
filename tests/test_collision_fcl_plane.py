"""python-fcl against planes and half-spaces, each query run in a subprocess.

A segmentation fault in FCL would kill pytest; here it only ends the child, and the test
sees the signal. Every shape the checker uses (capsule, cylinder, box, sphere, a mesh) is
placed at seeded orientations and at heights that make it clear of, touching, or sunk into a
tilted plane, and FCL's ``collide`` and ``distance`` answers are compared with closed forms:
for a convex shape with centre c, the half-space ``n.p <= d`` is at signed distance
``n.c - d - s(n)``, ``s`` the shape's support half-width along n (sphere r, capsule
``h|n.z| + r``, cylinder ``h|n.z| + r sqrt(1 - (n.z)^2)``, box ``sum_i h_i |n.R_i|``, a mesh
its extreme vertex).

Findings with python-fcl 0.7.0.11 (this venv): ``collide`` against ``Halfspace`` is right
for every shape, and against the two-sided ``Plane`` for every shape but the cylinder (an
upright cylinder of length 0.4 m still "collides" 0.2 m above it: a strict expected failure;
nothing here uses ``fcl.Plane``); ``distance`` against either crashes the process with
SIGSEGV for every shape (upstream: flexible-collision-library/fcl issue 623, no GJK support
for half-spaces). The distance tests are therefore strict expected failures on that crash:
they fail if the answer is wrong, and they XPASS (failing, strict) once FCL stops crashing,
the signal to retire the work-arounds: closed-form half-space distances in
``planning.collision.exact.ExactModel.plane_distance`` (the checker never hands a half-space
to ``fcl.distance``) and coal's 200 m box in ``planning.collision.coal_exact``. The 40 m box
of ``planning.picking.checking.fcl_safe_scene`` is not needed by the checker; the last test
shows the checker's clearance is the same with the plane and with that box.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys

import numpy as np
import pytest

from arm.model import load_arm
from planning.collision import CollisionChecker
from planning.collision.exact import ExactModel
from planning.collision.robot import RobotBody
from planning.scene import Scene, box, plane

N = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])  # tilted plane normal
D = 0.1  # [m] plane offset: the half-space n.p <= D
GAPS = (0.2, 1e-3, 0.0, -0.01, -0.3)  # signed distances of the poses [m]
TET = np.array([[0, 0, 0], [0.2, 0, 0], [0, 0.15, 0], [0.05, 0.05, 0.25]], float)
TRIS = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
SHAPES = {
    "capsule": {"radius": 0.1, "length": 0.4},
    "cylinder": {"radius": 0.1, "length": 0.4},
    "box": {"size": [0.2, 0.3, 0.4]},
    "sphere": {"radius": 0.1},
    "mesh": {"vertices": TET.tolist(), "triangles": TRIS.tolist()},
}

CHILD = r"""
import json, sys
import numpy as np
import fcl

job = json.loads(sys.argv[1])
s = job["shape"]
kind = job["kind"]
if kind == "capsule":
    g = fcl.Capsule(s["radius"], s["length"])
elif kind == "cylinder":
    g = fcl.Cylinder(s["radius"], s["length"])
elif kind == "box":
    g = fcl.Box(*s["size"])
elif kind == "sphere":
    g = fcl.Sphere(s["radius"])
else:
    g = fcl.BVHModel()
    V, T = np.array(s["vertices"], float), np.array(s["triangles"], int)
    g.beginModel(len(V), len(T))
    g.addSubModel(V, T)
    g.endModel()
n = np.array(job["normal"], float)
other = (fcl.Halfspace if job["other"] == "halfspace" else fcl.Plane)(n, job["offset"])
wall = fcl.CollisionObject(other, fcl.Transform())
for X in job["poses"]:
    X = np.array(X, float)
    obj = fcl.CollisionObject(g, fcl.Transform(X[:3, :3], X[:3, 3]))
    if job["query"] == "collide":
        value = fcl.collide(obj, wall, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
    else:
        value = fcl.distance(obj, wall, fcl.DistanceRequest(), fcl.DistanceResult())
    print(json.dumps(value), flush=True)
"""


class FclCrashed(RuntimeError):
    """The child process running the FCL query was killed by a signal."""


def _rotation(rng) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    return Q if np.linalg.det(Q) > 0 else -Q


def _support(kind: str, R: np.ndarray) -> tuple[float, float]:
    """(largest, smallest) n.(p - c) over the shape at rotation R, origin at the centre c."""
    s = SHAPES[kind]
    if kind == "mesh":
        h = TET @ R.T @ N
        return float(h.max()), float(h.min())
    if kind == "sphere":
        w = s["radius"]
    elif kind == "box":
        w = float(np.abs(R.T @ N) @ (np.array(s["size"]) / 2))
    else:
        c = abs(float(N @ R[:, 2]))
        side = s["radius"] if kind == "capsule" else s["radius"] * np.sqrt(max(0.0, 1 - c * c))
        w = s["length"] / 2 * c + side
    return w, -w


def _poses(kind: str, seed: int = 3) -> tuple[list, list]:
    """Poses (4x4) and their closed-form signed distance above the half-space n.p <= D."""
    rng = np.random.default_rng(seed)
    poses, gaps = [], []
    for _ in range(3):
        R = _rotation(rng)
        lowest = _support(kind, R)[1]
        lateral = rng.normal(size=3)
        lateral -= (lateral @ N) * N
        for gap in GAPS:
            X = np.eye(4)
            X[:3, :3] = R
            X[:3, 3] = lateral + N * (D + gap - lowest)  # lowest point at height D + gap
            poses.append(X.tolist())
            gaps.append(gap)
    return poses, gaps


def _run(kind: str, other: str, query: str) -> tuple[list, list]:
    poses, gaps = _poses(kind)
    job = {
        "kind": kind,
        "shape": SHAPES[kind],
        "other": other,
        "normal": N.tolist(),
        "offset": D,
        "query": query,
        "poses": poses,
    }
    out = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(job)], capture_output=True, text=True, timeout=60
    )
    if out.returncode < 0:
        raise FclCrashed(
            f"fcl.{query}({kind}, {other}) killed by {signal.Signals(-out.returncode).name}"
        )
    assert out.returncode == 0, out.stderr
    values = [json.loads(line) for line in out.stdout.split()]
    assert len(values) == len(poses)
    return values, gaps


def _plane_gap(kind: str, gap: float, pose) -> float:
    """Distance of the shape to the plane surface n.p = D (two-sided): its extent along n
    is [D + gap, D + gap + (largest - smallest) support]."""
    R = np.array(pose)[:3, :3]
    top, bottom = _support(kind, R)
    if gap >= 0:
        return gap
    return max(0.0, -(gap + top - bottom))  # sunk below the plane entirely, or straddling


CYLINDER_PLANE_BUG = pytest.mark.xfail(
    raises=AssertionError,
    strict=True,
    reason="python-fcl 0.7.0.11: a cylinder up to ~length/2 above a two-sided Plane collides",
)
COLLIDE_CASES = [
    pytest.param(kind, other, marks=CYLINDER_PLANE_BUG)
    if (kind, other) == ("cylinder", "plane")
    else (kind, other)
    for kind in SHAPES
    for other in ("halfspace", "plane")
]


@pytest.mark.parametrize("kind, other", COLLIDE_CASES)
def test_fcl_collide_with_plane_matches_closed_form(kind, other):
    values, gaps = _run(kind, other, "collide")
    poses = _poses(kind)[0]
    for value, gap, pose in zip(values, gaps, poses, strict=True):
        ref = gap if other == "halfspace" else _plane_gap(kind, gap, pose)
        if gap == 0.0:
            continue  # exact touching: either answer is right; the query must not crash
        assert value == (ref <= 0), (kind, other, gap, value)


@pytest.mark.xfail(
    raises=FclCrashed,
    strict=True,
    reason="python-fcl 0.7.0.11: distance to a Halfspace or Plane segfaults (fcl issue 623)",
)
@pytest.mark.parametrize("other", ["halfspace", "plane"])
@pytest.mark.parametrize("kind", list(SHAPES))
def test_fcl_distance_to_plane_matches_closed_form(kind, other):
    values, gaps = _run(kind, other, "distance")
    poses = _poses(kind)[0]
    for value, gap, pose in zip(values, gaps, poses, strict=True):
        ref = gap if other == "halfspace" else _plane_gap(kind, gap, pose)
        if ref > 0:
            assert value == pytest.approx(ref, abs=1e-6), (kind, other, gap)
        else:
            assert value <= 1e-9, (kind, other, gap)


def _body(kind: str) -> RobotBody:
    s = SHAPES[kind]
    cover = np.zeros((1, 4))  # not used by the exact model
    if kind == "mesh":
        return RobotBody(kind, kind, 1, np.eye(4), "mesh", cover, TET, TRIS)
    if kind == "box":
        return RobotBody(kind, kind, 1, np.eye(4), "box", cover, size=np.array(s["size"]))
    return RobotBody(
        kind, kind, 1, np.eye(4), kind, cover, radius=s["radius"], length=s.get("length", 0.0)
    )


@pytest.mark.parametrize("kind", list(SHAPES))
def test_checker_half_space_closed_forms(kind):
    """The work-around the checker relies on: ExactModel's half-space distance and contact
    for every body kind, against the same closed forms (no FCL distance call)."""
    model = ExactModel([_body(kind)], [plane("ground", N, D)])
    poses, gaps = _poses(kind, seed=5)
    P = np.tile(np.eye(4), (2, 1, 1))
    for pose, gap in zip(poses, gaps, strict=True):
        P[1] = np.array(pose)
        model.set_pose(P)
        assert model.plane_distance(0, 0) == pytest.approx(gap, abs=1e-12)
        assert model.distance_obstacle(0, 0) == pytest.approx(max(gap, 0.0), abs=1e-12)
        if gap != 0.0:
            assert model.collide_obstacle(0, 0) == (gap < 0)


def test_checker_clearance_same_with_plane_and_picking_box():
    """The UR5e over a ground 0.3 m below its base (self pairs off): the checker's clearance
    equals the closed-form capsule-plane distance of the lowest link, with the half-space and
    with picking's 40 m box in its place."""
    arm = load_arm("ur5e")
    X = np.eye(4)
    X[2, 3] = -0.3 - 20.0
    scenes = [Scene([plane("ground", [0, 0, 1], -0.3)]), Scene([box("ground", [40] * 3, X)])]
    checkers = [CollisionChecker(arm, s, self_collision=False) for s in scenes]
    rng = np.random.default_rng(2)
    done = 0
    for _ in range(40):
        q = rng.uniform(-np.pi, np.pi, 6)
        ref = np.inf
        for g in arm.spec.collision:
            Xl = arm.fk(q, f"link{g.link}")
            a, b = Xl[:3, :3] @ g.p_from + Xl[:3, 3], Xl[:3, :3] @ g.p_to + Xl[:3, 3]
            ref = min(ref, min(a[2], b[2]) + 0.3 - g.radius)
        if not 0.005 < ref < 0.04:
            continue  # keep poses near the ground
        for checker in checkers:
            assert checker.clearance(q) == pytest.approx(ref, abs=1e-6)
        done += 1
    assert done >= 1
