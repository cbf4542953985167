"""Input checks shared by the trajectory generators (private)."""

from __future__ import annotations

from typing import Any

import numpy as np

from arm.errors import InvalidInput, check_finite_vector
from arm.limits import JointLimits


def joint_vector(
    field: str, value: Any, dof: int | None, limits: JointLimits | None = None
) -> np.ndarray:
    """A finite joint vector [rad] of length ``dof``, inside ``limits`` when given."""
    q = check_finite_vector(field, value, dof)
    if limits is not None:
        if q.shape[0] != limits.dof:
            raise InvalidInput(field, q, f"a vector of {limits.dof} numbers (the arm's joints)")
        outside = np.flatnonzero((q < limits.lower) | (q > limits.upper))
        if outside.size:
            j = int(outside[0])
            raise InvalidInput(
                f"{field}[{j}]",
                float(q[j]),
                f"a joint value within [{limits.lower[j]:.6g}, {limits.upper[j]:.6g}] rad",
            )
    return q


def boundary(field: str, value: Any, dof: int, bound: np.ndarray | None = None) -> np.ndarray:
    """A boundary velocity/acceleration (zeros when None), within ``bound`` when given."""
    if value is None:
        return np.zeros(dof)
    v = check_finite_vector(field, value, dof)
    if bound is not None:
        over = np.flatnonzero(np.abs(v) > bound * (1 + 1e-12))
        if over.size:
            j = int(over[0])
            raise InvalidInput(f"{field}[{j}]", float(v[j]), f"|value| <= limit {bound[j]:.6g}")
    return v


def duration(value: Any) -> float:
    """A positive, finite duration [s]."""
    try:
        t = float(value)
    except (TypeError, ValueError):
        raise InvalidInput("duration", value, "a positive duration [s]") from None
    if not (np.isfinite(t) and t > 0):
        raise InvalidInput("duration", value, "a positive duration [s]")
    return t


def waypoint_array(field: str, value: Any, limits: JointLimits | None) -> np.ndarray:
    """Waypoints (M, dof), M >= 2, finite, inside ``limits`` when given."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(field, value, "an (M, dof) array of joint values") from None
    dof = limits.dof if limits is not None else (array.shape[1] if array.ndim == 2 else None)
    if array.ndim != 2 or array.shape[0] < 2 or (dof is not None and array.shape[1] != dof):
        raise InvalidInput(field, f"shape {array.shape}", f"shape (M >= 2, {dof or 'dof'})")
    for i, q in enumerate(array):
        joint_vector(f"{field}[{i}]", q, array.shape[1], limits)
    return array


def drop_repeats(waypoints: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
    """Waypoints without consecutive duplicates (max-norm step <= tolerance [rad])."""
    keep = [0]
    for i in range(1, waypoints.shape[0]):
        if np.max(np.abs(waypoints[i] - waypoints[keep[-1]])) > tolerance:
            keep.append(i)
    if len(keep) == 1:
        return waypoints[[0]]
    if keep[-1] != waypoints.shape[0] - 1:
        keep[-1] = waypoints.shape[0] - 1
    return waypoints[keep]
