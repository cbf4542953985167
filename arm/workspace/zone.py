"""Fruit zones: where the fruit hangs, as points in the world (orchard) frame W.

The default follows the apple-harvesting study the design replaces: about 80% of the apples
hang 1 to 2 m above the ground and 1 to 2 m from the trunk axis, a cylinder shell about the
trunk (W: z up, ground at z = 0, trunk axis through the origin unless moved).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arm.errors import InvalidInput
from arm.io.sizes import MAX_ZONE_POINTS

DEFAULT_SPACING = 0.1  # [m] between zone sample points


@dataclass(frozen=True)
class FruitZone:
    """Points of a fruit zone and the picking direction at each.

    Attributes:
        kind: ``cylinder``, ``box`` or ``points``.
        points_W: zone points [m], shape (M, 3).
        approach_W: unit picking directions (the tool z axis when picking), shape (M, 3).
        params: the numbers that define the zone (for the report).
        keep_out_xy: a region a base must not stand in (the canopy), as
            ``("disc", cx, cy, r)`` or ``("rect", x0, y0, x1, y1)``, or None.
    """

    kind: str
    points_W: np.ndarray
    approach_W: np.ndarray
    params: dict
    keep_out_xy: tuple | None = None

    @property
    def count(self) -> int:
        """Number of zone points M."""
        return int(self.points_W.shape[0])

    def blocked(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether base positions (x, y) [m] lie in the keep-out region (broadcast shapes)."""
        if self.keep_out_xy is None:
            return np.zeros(np.broadcast(x, y).shape, dtype=bool)
        if self.keep_out_xy[0] == "disc":
            _, cx, cy, r = self.keep_out_xy
            return np.hypot(x - cx, y - cy) < r
        _, x0, y0, x1, y1 = self.keep_out_xy
        return (x > x0) & (x < x1) & (y > y0) & (y < y1)


def _check_range(field: str, lo: float, hi: float, minimum: float | None = None) -> None:
    if not (np.isfinite(lo) and np.isfinite(hi)) or not lo < hi:
        raise InvalidInput(field, [lo, hi], "lo < hi (finite numbers)")
    if minimum is not None and lo < minimum:
        raise InvalidInput(field, [lo, hi], f"lo >= {minimum}")


def _check_spacing(spacing: float) -> float:
    if not np.isfinite(spacing) or spacing <= 0:
        raise InvalidInput("zone spacing", spacing, "a positive spacing [m]")
    return float(spacing)


def _check_grid(h: float, sides: list[float]) -> None:
    """Refuse a zone grid of more than ``MAX_ZONE_POINTS`` points before building it."""
    count = math.prod(max(1.0, math.ceil(side / h)) for side in sides)
    if count > MAX_ZONE_POINTS:
        raise InvalidInput(
            "zone spacing", h, f"a spacing giving at most {MAX_ZONE_POINTS:,} zone points "
            f"(this one gives {count:,.0f})"
        )  # fmt: skip


def _approach(points_W: np.ndarray, approach, trunk_xy: np.ndarray) -> np.ndarray:
    """Picking directions: ``"trunk"`` (horizontal, towards the vertical axis through
    ``trunk_xy``), ``"outward"`` (horizontal, away from it) or one fixed vector."""
    if isinstance(approach, str):
        if approach not in ("trunk", "outward"):
            raise InvalidInput("approach", approach, "'trunk', 'outward' or a direction x,y,z")
        sign = 1.0 if approach == "trunk" else -1.0
        d = np.zeros_like(points_W)
        d[:, :2] = sign * (trunk_xy - points_W[:, :2])
        norm = np.linalg.norm(d, axis=1, keepdims=True)
        d = np.where(norm > 1e-9, d / np.maximum(norm, 1e-12), np.array([0.0, 0.0, -1.0]))
        return d
    v = np.asarray(approach, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) < 1e-9:
        raise InvalidInput("approach", approach, "a non-zero direction x,y,z")
    return np.broadcast_to(v / np.linalg.norm(v), points_W.shape).copy()


def cylinder_shell_zone(
    *,
    r_in: float = 1.0,
    r_out: float = 2.0,
    z_lo: float = 1.0,
    z_hi: float = 2.0,
    trunk_xy: tuple[float, float] = (0.0, 0.0),
    spacing: float = DEFAULT_SPACING,
    approach: str | np.ndarray = "trunk",
) -> FruitZone:
    """A cylinder shell about a vertical trunk axis, sampled on a regular grid.

    Args:
        r_in, r_out: radial range from the trunk axis [m].
        z_lo, z_hi: height range above the ground [m].
        trunk_xy: trunk axis position in W [m].
        spacing: grid spacing of the zone points [m].
        approach: picking direction, ``"trunk"`` or a fixed unit vector in W.
    """
    _check_range("zone radius", r_in, r_out, minimum=0.0)
    _check_range("zone height", z_lo, z_hi)
    h = _check_spacing(spacing)
    _check_grid(h, [2 * r_out, 2 * r_out, z_hi - z_lo])
    c = np.asarray(trunk_xy, dtype=float)
    g = np.arange(-r_out + h / 2, r_out, h)
    z = np.arange(z_lo + h / 2, z_hi, h)
    x, y, zz = np.meshgrid(g, g, z, indexing="ij")
    r = np.hypot(x, y)
    keep = (r >= r_in) & (r <= r_out)
    P = np.column_stack([x[keep] + c[0], y[keep] + c[1], zz[keep]])
    return FruitZone(
        kind="cylinder",
        points_W=P,
        approach_W=_approach(P, approach, c),
        params={
            "r_in": r_in,
            "r_out": r_out,
            "z_lo": z_lo,
            "z_hi": z_hi,
            "trunk_xy": c.tolist(),
            "spacing": h,
            "approach": approach if isinstance(approach, str) else np.asarray(approach).tolist(),
        },
        keep_out_xy=("disc", float(c[0]), float(c[1]), float(r_out)),
    )


def box_zone(
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    spacing: float = DEFAULT_SPACING,
    approach: str | np.ndarray = "trunk",
    trunk_xy: tuple[float, float] = (0.0, 0.0),
) -> FruitZone:
    """An axis-aligned box in W [m], corners ``lo`` and ``hi`` (3,), sampled on a grid."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    for k, name in enumerate("xyz"):
        _check_range(f"zone box {name}", float(lo[k]), float(hi[k]))
    h = _check_spacing(spacing)
    _check_grid(h, [float(hi[k] - lo[k]) for k in range(3)])
    axes = [np.arange(lo[k] + h / 2, hi[k], h) for k in range(3)]
    axes = [a if a.size else np.array([(lo[k] + hi[k]) / 2]) for k, a in enumerate(axes)]
    P = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return FruitZone(
        kind="box",
        points_W=P,
        approach_W=_approach(P, approach, np.asarray(trunk_xy, dtype=float)),
        params={
            "lo": lo.tolist(),
            "hi": hi.tolist(),
            "spacing": h,
            "approach": approach if isinstance(approach, str) else np.asarray(approach).tolist(),
        },
        keep_out_xy=("rect", float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])),
    )


def points_zone(
    points_W: np.ndarray,
    *,
    approach: str | np.ndarray = "outward",
    trunk_xy: tuple[float, float] = (0.0, 0.0),
    source: str = "",
) -> FruitZone:
    """A zone given as points [m], shape (M, 3) (fruit centres from a scene file).

    The default picking direction, ``outward`` from the vertical axis through ``trunk_xy``
    (the base origin for a scene in the base frame), reaches each fruit from the arm's side.
    """
    P = np.atleast_2d(np.asarray(points_W, dtype=float))
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] == 0 or not np.all(np.isfinite(P)):
        raise InvalidInput("zone points", f"shape {P.shape}", "at least one finite point x,y,z")
    return FruitZone(
        kind="points",
        points_W=P,
        approach_W=_approach(P, approach, np.asarray(trunk_xy, dtype=float)),
        params={
            "count": int(P.shape[0]),
            "source": source,
            "trunk_xy": np.asarray(trunk_xy, dtype=float).tolist(),
            "approach": approach if isinstance(approach, str) else np.asarray(approach).tolist(),
        },
        keep_out_xy=None,
    )
