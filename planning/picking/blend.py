"""Corner blends: a planned joint path's corners rounded so toppra can keep speed through them.

A planned transit is a polyline in joint space whose straight segments are certified
collision-free. Timed along a spline through its few waypoints it is fast but strays far from
the segments (and often fails its certificate); through the polyline densified it hugs them
but must nearly stop at each corner. :func:`blended_path` keeps the straight segments and
replaces the corner at each interior waypoint P_i by a quadratic Bezier curve from A_i (on the
segment before, ``fraction`` of the shorter neighbouring segment's length from P_i) to B_i (as
far on the segment after), with control point P_i: tangent to both segments where it joins
them, inside the triangle A_i P_i B_i; its midpoint, the curve's point nearest P_i, cuts the
corner by ``|A_i + B_i - 2 P_i| / 4`` (:func:`corner_deviation`), and no point of the curve
is farther than that from the polyline. The blend sizes are a trade: larger corners are
faster, smaller ones stay nearer the certified segments. The timed result is proven free
like every other transit (:func:`planning.picking.checking.certify_trajectory`), so the blend
needs no proof of its own.
"""

from __future__ import annotations

import numpy as np

#: Blend sizes tried (fraction of the shorter neighbouring segment, at most 0.5 so that the
#: blends of two consecutive corners never overlap), largest first (0.5 added: on bench orchard
#: it was the fastest that passes for several places whose splines failed).
BLEND_FRACTIONS = (0.5, 0.4, 0.15)
#: Points per blend curve, and the most spacing [rad] (max-norm) of points on straight parts.
BLEND_POINTS = 9
LINE_STEP = 0.1


def _corner(p_prev: np.ndarray, p: np.ndarray, p_next: np.ndarray, fraction: float):
    """(A, B) of the blend at corner ``p`` (see the module docstring)."""
    u, w = p - p_prev, p_next - p
    lu, lw = float(np.linalg.norm(u)), float(np.linalg.norm(w))
    d = fraction * min(lu, lw)
    return p - d * u / lu, p + d * w / lw


def corner_deviation(path: np.ndarray, fraction: float) -> np.ndarray:
    """How far [rad] (Euclidean) each interior corner's blend cuts it: the distance from the
    waypoint P to the curve's midpoint ``(A + 2 P + B) / 4``, i.e. ``|A + B - 2 P| / 4``,
    shape (K - 2,)."""
    path = np.asarray(path, dtype=float)
    out = []
    for k in range(1, path.shape[0] - 1):
        a, b = _corner(path[k - 1], path[k], path[k + 1], fraction)
        out.append(float(np.linalg.norm(a + b - 2.0 * path[k])) / 4.0)
    return np.array(out)


def blended_path(path: np.ndarray, fraction: float) -> np.ndarray:
    """``path`` (K, dof) [rad] with each interior corner replaced by a quadratic Bezier blend.

    Args:
        path: joint waypoints, shape (K, dof), no two consecutive ones equal.
        fraction: blend size, in (0, 0.5]: the blend starts and ends this fraction of the
            shorter neighbouring segment from the corner.

    Returns:
        points along the blended curve, shape (N, dof): the straight parts every
        ``LINE_STEP`` rad or closer, each blend at ``BLEND_POINTS`` points; first and last
        waypoints unchanged. A path of two waypoints is returned as it is.
    """
    path = np.asarray(path, dtype=float)
    if not 0.0 < fraction <= 0.5:
        raise ValueError(f"fraction {fraction} not in (0, 0.5]")
    if path.shape[0] <= 2:
        return path.copy()
    corners = [
        _corner(path[k - 1], path[k], path[k + 1], fraction) for k in range(1, path.shape[0] - 1)
    ]
    out = [path[0]]
    start = path[0]
    s = np.linspace(0.0, 1.0, BLEND_POINTS)[:, None]
    for k, (a, b) in enumerate(corners, start=1):
        out.extend(_line(start, a)[1:])
        p = path[k]
        curve = (1 - s) ** 2 * a + 2 * s * (1 - s) * p + s**2 * b
        out.extend(curve[1:])
        start = b
    out.extend(_line(start, path[-1])[1:])
    out[-1] = path[-1]
    return np.array(out)


def _line(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    n = max(1, int(np.ceil(np.max(np.abs(b - a)) / LINE_STEP)))
    return a + (b - a) * np.linspace(0.0, 1.0, n + 1)[:, None]
