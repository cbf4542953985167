"""Rectified stereo: triangulation from disparity, box matching, depth uncertainty.

For a rectified pair with the left camera as frame C (baseline b along +x to the right camera)::

    d = uL - uR [px],  Z = fx b / d,  X = Z (uL - cx) / fx,  Y = Z (vL - cy) / fy

and a disparity uncertainty sigma_d [px] gives ``sigma_Z = Z^2 / (fx b) * sigma_d``.

Box matching follows the grape-picking paper: a left and a right box show the same object when
the class is the same, their pixel areas differ by less than 2% and their centre rows differ by
less than 1% (both as ``|a - b| / max(|a|, |b|)``); the thresholds are options.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arm.errors import InvalidInput

__all__ = [
    "BoxMatchOptions",
    "box_area",
    "box_centre",
    "box_match_reason",
    "depth_sigma_from_disparity",
    "match_boxes",
    "stereo_jacobian",
    "triangulate",
]


@dataclass(frozen=True)
class BoxMatchOptions:
    """Thresholds of the stereo box matching rule (fractions, 0.02 = 2%)."""

    max_area_difference: float = 0.02
    max_row_difference: float = 0.01
    same_class: bool = True


def box_centre(bbox: np.ndarray) -> np.ndarray:
    """Centre (u, v) [px] of a box [u1, v1, u2, v2]."""
    u1, v1, u2, v2 = bbox
    return np.array([(u1 + u2) / 2.0, (v1 + v2) / 2.0])


def box_area(bbox: np.ndarray) -> float:
    """Area [px^2] of a box [u1, v1, u2, v2]."""
    u1, v1, u2, v2 = bbox
    return float((u2 - u1) * (v2 - v1))


def _relative_difference(a: float, b: float) -> float:
    scale = max(abs(a), abs(b))
    return 0.0 if scale == 0 else abs(a - b) / scale


def box_match_reason(
    left: np.ndarray,
    right: np.ndarray,
    options: BoxMatchOptions | None = None,
    left_class: str | None = None,
    right_class: str | None = None,
) -> str:
    """Why two boxes do not match under the rule, or ``""`` when they do."""
    options = options or BoxMatchOptions()
    if options.same_class and left_class != right_class:
        return f"classes differ ({left_class!r} vs {right_class!r})"
    area = _relative_difference(box_area(left), box_area(right))
    if area >= options.max_area_difference:
        return (
            f"box areas differ by {100 * area:.2f}% "
            f"(limit {100 * options.max_area_difference:.2f}%)"
        )
    row = _relative_difference(box_centre(left)[1], box_centre(right)[1])
    if row >= options.max_row_difference:
        limit = 100 * options.max_row_difference
        return f"centre rows differ by {100 * row:.2f}% (limit {limit:.2f}%)"
    return ""


def match_boxes(
    left: list[np.ndarray],
    right: list[np.ndarray],
    left_classes: list[str] | None = None,
    right_classes: list[str] | None = None,
    options: BoxMatchOptions | None = None,
) -> list[tuple[int, int]]:
    """Pair left and right boxes that satisfy the rule and have positive disparity.

    Greedy on a cost (relative area difference + relative row difference), each box used once.

    Returns:
        (left index, right index) pairs sorted by left index.
    """
    left_classes = left_classes or [None] * len(left)
    right_classes = right_classes or [None] * len(right)
    candidates = []
    for i, bl in enumerate(left):
        for j, br in enumerate(right):
            if box_match_reason(bl, br, options, left_classes[i], right_classes[j]):
                continue
            if box_centre(bl)[0] - box_centre(br)[0] <= 0:
                continue
            cost = _relative_difference(box_area(bl), box_area(br)) + _relative_difference(
                box_centre(bl)[1], box_centre(br)[1]
            )
            candidates.append((cost, i, j))
    used_l, used_r, pairs = set(), set(), []
    for _, i, j in sorted(candidates):
        if i not in used_l and j not in used_r:
            used_l.add(i)
            used_r.add(j)
            pairs.append((i, j))
    return sorted(pairs)


def triangulate(
    uv_left: np.ndarray,
    u_right: np.ndarray | float,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    baseline: float,
) -> np.ndarray:
    """Points in the left camera frame [m] from rectified pixel pairs.

    Args:
        uv_left: left pixels (uL, vL), shape (2,) or (N, 2).
        u_right: right columns uR [px], scalar or (N,).
        fx, fy, cx, cy: rectified intrinsics [px].
        baseline: distance between the optical centres [m] (> 0).

    Returns:
        p_C, shape (3,) or (N, 3).

    Raises:
        InvalidInput: a disparity uL - uR <= 0 (the point would be at or beyond infinity).
    """
    uv_left = np.asarray(uv_left, dtype=float)
    disparity = uv_left[..., 0] - np.asarray(u_right, dtype=float)
    if not baseline > 0:
        raise InvalidInput("baseline", baseline, "a positive baseline [m]")
    if np.any(~(disparity > 0)):
        raise InvalidInput("disparity", disparity, "uL - uR > 0 [px]")
    Z = fx * baseline / disparity
    X = Z * (uv_left[..., 0] - cx) / fx
    Y = Z * (uv_left[..., 1] - cy) / fy
    return np.stack([X, Y, Z], axis=-1)


def stereo_jacobian(
    uv_left: np.ndarray,
    disparity: float,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    baseline: float,
) -> np.ndarray:
    """d p_C / d(uL, vL, disparity), shape (3, 3), of :func:`triangulate` at one point."""
    uL, vL = uv_left
    Z = fx * baseline / disparity
    dZ = -Z / disparity
    return np.array(
        [
            [Z / fx, 0.0, dZ * (uL - cx) / fx],
            [0.0, Z / fy, dZ * (vL - cy) / fy],
            [0.0, 0.0, dZ],
        ]
    )


def depth_sigma_from_disparity(
    depth: np.ndarray | float, fx: float, baseline: float, disparity_sigma: float
) -> np.ndarray | float:
    """sigma_Z = Z^2 / (fx b) * sigma_d [m] for depth Z [m], fx [px], b [m], sigma_d [px].

    Raises:
        InvalidInput: fx or the baseline not positive (the depth would have no finite sigma).
    """
    if not fx > 0:
        raise InvalidInput("fx", fx, "a positive focal length [px]")
    if not baseline > 0:
        raise InvalidInput("baseline", baseline, "a positive baseline [m]")
    return np.asarray(depth, dtype=float) ** 2 / (fx * baseline) * disparity_sigma
