"""Grasp candidates: TCP poses that grasp one fruit, and their pre-grasp stand-off poses.

Apple / citrus (and any round fruit): the tool z axis (the approach axis ``a``) points at the
fruit centre c; the grasp point G stops at the fruit surface plus the gripper's surface offset,
``p_BG = c - (r + offset) a``, and the TCP is ``gripper.reach`` behind it. The rotation about
the approach axis is free: ``n_rolls`` values are tried. Approach directions fill a cone around
the nominal direction (from the arm's shoulder, or a given point, toward the fruit).

Grape clusters: the cutter's grasp point G reaches the stem cut point with its blade across the
stem: tool y is parallel to the stem axis, so the approach axis (tool z) and the blade (tool x)
are both perpendicular to it. Approach directions are sampled in the plane perpendicular to the
stem, within the cone half angle of the nominal direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planning.picking.gripper import Gripper


@dataclass(frozen=True)
class GraspCandidate:
    """One way to grasp a fruit.

    Attributes:
        direction: unit approach axis in B (tool z, pointing at the fruit), shape (3,).
        roll: rotation about the approach axis [rad].
        angle: angle between ``direction`` and the nominal direction [rad].
        X_BT: arm TCP pose at the grasp, 4x4.
        X_BT_pre: arm TCP pose at the pre-grasp (``standoff`` back along the axis), 4x4.
    """

    direction: np.ndarray
    roll: float
    angle: float
    X_BT: np.ndarray
    X_BT_pre: np.ndarray


def cross(a: np.ndarray, b) -> np.ndarray:
    """Cross product of two 3-vectors (faster than ``np.cross`` for single vectors)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def unit(v: np.ndarray) -> np.ndarray:
    """``v / |v|`` (``v`` nonzero), shape (3,)."""
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def perpendicular(a: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to unit ``a``: horizontal when ``a`` is not vertical."""
    x = cross(a, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-6:
        x = cross(a, [1.0, 0.0, 0.0])
    return unit(x)


def frame_from_axes(z: np.ndarray, x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """4x4 pose with unit z axis ``z``, x axis ``x`` (made orthogonal to z), origin ``p``."""
    x = unit(x - (x @ z) * z)
    X = np.eye(4)
    X[:3, 0] = x
    X[:3, 1] = cross(z, x)
    X[:3, 2] = z
    X[:3, 3] = p
    return X


def cone_directions(axis: np.ndarray, half_angle: float, n: int) -> np.ndarray:
    """``n`` unit directions filling a cone around unit ``axis``, the axis itself first.

    A Fibonacci spiral over the spherical cap of the cone, so the directions are near-uniform
    in solid angle and ordered by increasing angle from the axis. Shape (n, 3).
    """
    axis = unit(axis)
    e1 = perpendicular(axis)
    e2 = cross(axis, e1)
    out = [axis]
    m = n - 1
    golden = np.pi * (3.0 - np.sqrt(5.0))
    for i in range(m):
        cos_t = 1.0 - (1.0 - np.cos(half_angle)) * (i + 0.5) / m
        sin_t = np.sqrt(max(0.0, 1.0 - cos_t * cos_t))
        phi = golden * i
        out.append(cos_t * axis + sin_t * (np.cos(phi) * e1 + np.sin(phi) * e2))
    return np.array(out[:n])


def nominal_direction(center: np.ndarray, approach_from: np.ndarray) -> np.ndarray:
    """Unit direction from ``approach_from`` to the fruit ``center`` (both in B)."""
    d = np.asarray(center, dtype=float) - np.asarray(approach_from, dtype=float)
    if np.linalg.norm(d) < 1e-9:
        return np.array([1.0, 0.0, 0.0])
    return unit(d)


def round_fruit_grasps(
    center: np.ndarray,
    radius: float,
    gripper: Gripper,
    *,
    nominal: np.ndarray,
    half_angle: float,
    n_directions: int,
    n_rolls: int,
    standoff: float,
) -> list[GraspCandidate]:
    """Grasp candidates for a round fruit, ordered by angle from ``nominal``, then roll.

    Args:
        center: fruit centre in B [m], shape (3,).
        radius: fruit radius [m].
        gripper: the gripper (its length and surface offset place the TCP).
        nominal: unit nominal approach direction, shape (3,).
        half_angle: cone half angle [rad].
        n_directions: directions in the cone.
        n_rolls: rotations about each direction, evenly spread over a half turn (the
            gripper is symmetric under a half turn).
        standoff: pre-grasp distance along the approach axis [m].
    """
    center = np.asarray(center, dtype=float)
    candidates = []
    for a in cone_directions(nominal, half_angle, n_directions):
        angle = float(np.arccos(np.clip(a @ unit(nominal), -1.0, 1.0)))
        p_BG = center - (radius + gripper.surface_offset) * a
        p_BT = p_BG - gripper.reach * a
        x0 = perpendicular(a)
        y0 = cross(a, x0)
        for k in range(n_rolls):
            roll = np.pi * k / n_rolls
            x = np.cos(roll) * x0 + np.sin(roll) * y0
            X_BT = frame_from_axes(a, x, p_BT)
            X_pre = X_BT.copy()
            X_pre[:3, 3] = p_BT - standoff * a
            candidates.append(GraspCandidate(a, roll, angle, X_BT, X_pre))
    return candidates


def stem_cut_grasps(
    point: np.ndarray,
    axis: np.ndarray,
    gripper: Gripper,
    *,
    nominal: np.ndarray,
    half_angle: float,
    n_directions: int,
    standoff: float,
) -> list[GraspCandidate]:
    """Cutter poses at a stem cut point, blade across the stem, ordered by angle from nominal.

    Args:
        point: stem cut point in B [m], shape (3,).
        axis: stem axis in B (unit), shape (3,).
        gripper: the cutter (G is its blade; its surface offset is ignored).
        nominal: unit nominal approach direction; its part perpendicular to the stem is used.
        half_angle: most angle of an approach from the nominal one, in the stem's normal plane.
        n_directions: directions sampled in that plane (both blade sides each).
        standoff: pre-grasp distance along the approach axis [m].
    """
    point = np.asarray(point, dtype=float)
    s = unit(axis)
    n0 = np.asarray(nominal, dtype=float) - (np.asarray(nominal) @ s) * s
    n0 = unit(n0) if np.linalg.norm(n0) > 1e-6 else perpendicular(s)
    side = cross(s, n0)
    angles = [0.0]
    for k in range(1, n_directions):
        step = half_angle * ((k + 1) // 2) / max(1, (n_directions - 1 + 1) // 2)
        angles.append(step if k % 2 else -step)
    candidates = []
    for angle in angles:
        a = np.cos(angle) * n0 + np.sin(angle) * side
        p_BT = point - gripper.reach * a
        for flip in (1.0, -1.0):
            x = flip * cross(s, a)  # blade across the stem: tool y parallel to the stem
            X_BT = frame_from_axes(a, x, p_BT)
            X_pre = X_BT.copy()
            X_pre[:3, 3] = p_BT - standoff * a
            candidates.append(
                GraspCandidate(a, 0.0 if flip > 0 else np.pi, abs(angle), X_BT, X_pre)
            )
    return candidates
