"""UR-type geometry: recognise it in any chain and express it as a canonical DH table.

An arm has the UR-type geometry when joints 2, 3 and 4 have parallel axes, axis 1 meets axis 2
at a right angle, and axes 4, 5, 6 meet pairwise at right angles (UR3/5/10/e-Series, AUBO i-series
and many others). Such a chain, whatever its convention (standard DH, modified DH, URDF), equals

    X_BT = X_B0 * T1(th1) * ... * T6(th6) * X_6T,   th_i = s_i * q_i + theta_offset_i,

with standard DH links T_i = Rz(th_i) Tz(d_i) Tx(a_i) Rx(alpha_i) of the canonical form
alpha = (pi/2, 0, 0, pi/2, -pi/2, 0), a = (0, a2, a3, 0, 0, 0), d = (d1, 0, 0, d4, d5, 0).
:func:`ur_geometry` derives that form from the joint axes at q = 0 (line geometry on the chain
constants) and then checks it numerically against the chain's FK on random configurations;
only a verified geometry is ever used by the analytic solver.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from arm.model import ArmModel
from arm.transforms import invert, rot_x, rot_z, trans

ALPHA = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)
AXIS_TOL = 1e-9  # [rad]-like: tolerance on parallel / perpendicular axes
MEET_TOL = 1e-9  # [m]: tolerance on intersecting axes
VERIFY_TOL = 1e-9  # [m] / [rad]: FK agreement required on random configurations


@dataclass(frozen=True)
class UrGeometry:
    """Canonical UR-type DH description of a chain (see module docstring).

    Attributes:
        d1, a2, a3, d4, d5: the canonical DH lengths [m] (signed).
        sign: s_i, +1 or -1 per joint, shape (6,).
        theta_offset: offsets [rad], shape (6,).
        X_B0: base -> DH frame 0, 4x4.
        X_6F: DH frame 6 -> flange, 4x4.
    """

    d1: float
    a2: float
    a3: float
    d4: float
    d5: float
    sign: np.ndarray
    theta_offset: np.ndarray
    X_B0: np.ndarray
    X_6F: np.ndarray

    @property
    def params(self) -> np.ndarray:
        """(d1, a2, a3, d4, d5) [m], shape (5,)."""
        return np.array([self.d1, self.a2, self.a3, self.d4, self.d5])

    def fk_flange(self, q: np.ndarray) -> np.ndarray:
        """X_BF at joint positions ``q`` [rad], shape (6,), through the canonical DH table."""
        a = (0.0, self.a2, self.a3, 0.0, 0.0, 0.0)
        d = (self.d1, 0.0, 0.0, self.d4, self.d5, 0.0)
        X = self.X_B0.copy()
        for i in range(6):
            theta = self.sign[i] * q[i] + self.theta_offset[i]
            X = X @ rot_z(theta) @ trans(z=d[i]) @ trans(x=a[i]) @ rot_x(ALPHA[i])
        return X @ self.X_6F


class NotUrType(Exception):
    """Internal: the chain does not have the UR-type geometry (message says why)."""


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _meet(p1: np.ndarray, z1: np.ndarray, p2: np.ndarray, z2: np.ndarray, what: str):
    """The intersection point of two non-parallel lines, or NotUrType when they miss."""
    n = np.cross(z1, z2)
    nn = float(n @ n)
    w = p2 - p1
    t1 = np.cross(w, z2) @ n / nn
    t2 = np.cross(w, z1) @ n / nn
    c1, c2 = p1 + t1 * z1, p2 + t2 * z2
    if np.linalg.norm(c1 - c2) > MEET_TOL:
        raise NotUrType(f"{what} do not intersect (miss by {np.linalg.norm(c1 - c2):.3g} m)")
    return (c1 + c2) / 2


def _angle_about(x_from: np.ndarray, x_to: np.ndarray, z: np.ndarray) -> float:
    return float(np.arctan2(np.cross(x_from, x_to) @ z, x_from @ x_to))


def _perpendicular(z1: np.ndarray, z2: np.ndarray, what: str) -> None:
    if abs(float(z1 @ z2)) > AXIS_TOL:
        raise NotUrType(f"{what} are not perpendicular")


def _derive(C: np.ndarray) -> UrGeometry:
    """Canonical UR-type DH table from chain constants C (7, 4, 4) (flange at the end)."""
    frames = [C[0]]
    for i in range(1, 7):
        frames.append(frames[-1] @ C[i])
    p = [f[:3, 3] for f in frames[:6]]  # a point on each joint axis at q = 0
    z = [f[:3, 2] for f in frames[:6]]  # each joint's +rotation axis
    sign = np.ones(6)
    for j in (2, 3):
        if np.linalg.norm(np.cross(z[j], z[1])) > AXIS_TOL:
            raise NotUrType(f"axes 2 and {j + 1} are not parallel")
        sign[j] = np.sign(z[j] @ z[1])
    _perpendicular(z[0], z[1], "axes 1 and 2")
    _perpendicular(z[3], z[4], "axes 4 and 5")
    _perpendicular(z[4], z[5], "axes 5 and 6")

    # DH frames k = 0..6 as (origin, x, z) in B at q = 0.
    zd = [z[0], z[1], sign[2] * z[2], sign[3] * z[3], z[4], z[5], z[5]]
    o0, x0 = p[0], frames[0][:3, 0]
    o1 = _meet(p[0], z[0], p[1], z[1], "axes 1 and 2")
    x1 = _unit(np.cross(zd[0], zd[1]))
    o2 = p[2] + ((o1 - p[2]) @ zd[2]) * zd[2]
    o3 = p[3] + ((o2 - p[3]) @ zd[3]) * zd[3]
    a2, a3 = float(np.linalg.norm(o2 - o1)), float(np.linalg.norm(o3 - o2))
    if a2 < 1e-6 or a3 < 1e-6:
        raise NotUrType("axes 2, 3, 4 are not spread apart (a2 or a3 is zero)")
    x2, x3 = (o2 - o1) / a2, (o3 - o2) / a3
    o4 = _meet(o3, zd[3], p[4], z[4], "axes 4 and 5")
    x4 = _unit(np.cross(zd[3], zd[4]))
    o5 = _meet(o4, zd[4], p[5], z[5], "axes 5 and 6")
    x5 = _unit(-np.cross(zd[4], zd[5]))
    d1 = float((o1 - o0) @ zd[0])
    d4 = float((o4 - o3) @ zd[3])
    d5 = float((o5 - o4) @ zd[4])
    xs = [x0, x1, x2, x3, x4, x5]
    offset = np.array([_angle_about(xs[i], xs[i + 1], zd[i]) for i in range(5)] + [0.0])
    X_B0 = np.eye(4)
    X_B0[:3, :3] = np.column_stack([x0, np.cross(zd[0], x0), zd[0]])
    X_B0[:3, 3] = o0
    X_B6 = np.eye(4)
    X_B6[:3, :3] = np.column_stack([x5, np.cross(zd[5], x5), zd[5]])
    X_B6[:3, 3] = o5
    X_6F = invert(X_B6) @ frames[6]
    return UrGeometry(d1, a2, a3, d4, d5, sign, offset, X_B0, X_6F)


def _verify(geometry: UrGeometry, arm: ArmModel, samples: int = 25) -> float:
    """Largest FK disagreement (position [m] or rotation-matrix entry) over random q."""
    rng = np.random.default_rng(12345)
    lo = np.maximum(arm.limits.lower, -np.pi)
    hi = np.minimum(arm.limits.upper, np.pi)
    worst = 0.0
    for q in rng.uniform(lo, hi, size=(samples, 6)):
        X_ref = arm.fk(q, "flange")
        X = geometry.fk_flange(q)
        worst = max(worst, float(np.abs(X[:3, :] - X_ref[:3, :]).max()))
    return worst


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def ur_geometry(arm: ArmModel) -> tuple[UrGeometry | None, str]:
    """The verified canonical UR-type geometry of ``arm``, or (None, why not).

    The result is cached per arm object.
    """
    if arm in _CACHE:
        return _CACHE[arm]
    if arm.dof != 6:
        result: tuple[UrGeometry | None, str] = (None, f"{arm.dof} joints, not 6")
    else:
        try:
            geometry = _derive(np.asarray(arm.chain.C, dtype=float))
            error = _verify(geometry, arm)
            if error > VERIFY_TOL:
                result = (None, f"canonical UR-type table disagrees with FK by {error:.3g}")
            else:
                result = (geometry, "UR-type geometry (verified against FK)")
        except NotUrType as why:
            result = (None, f"not UR-type: {why}")
    _CACHE[arm] = result
    return result
