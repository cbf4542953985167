"""Orchard coverage: how much of a fruit zone an arm reaches from a base pose, and base
placement: the base pose that reaches the most."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arm.errors import InvalidInput
from arm.io.sizes import MAX_PLACE_CELLS
from arm.workspace import _kernel
from arm.workspace.analysis import Workspace
from arm.workspace.zone import FruitZone

DEFAULT_CONE = np.radians(30.0)  # [rad] half-angle around the picking direction


def base_pose(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """X_WB: base at (x, y, z) [m] in W, rotated by ``yaw`` [rad] about W's z axis, 4x4."""
    c, s = np.cos(yaw), np.sin(yaw)
    X = np.eye(4)
    X[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    X[:3, 3] = [x, y, z]
    return X


@dataclass(frozen=True)
class Coverage:
    """Coverage of a fruit zone from one base pose.

    Attributes:
        X_WB: base pose in the world, 4x4.
        reachable: zone points inside the sampled workspace, shape (M,) bool.
        in_cone: zone points reachable with a sampled approach inside the picking cone, (M,).
        cone: cone half-angle [rad].
    """

    X_WB: np.ndarray
    reachable: np.ndarray
    in_cone: np.ndarray
    cone: float

    @property
    def fraction(self) -> float:
        """Fraction of zone points reachable."""
        return float(self.reachable.mean())

    @property
    def cone_fraction(self) -> float:
        """Fraction of zone points reachable with an approach inside the cone."""
        return float(self.in_cone.mean())


def _check_cone(cone: float) -> float:
    if not np.isfinite(cone) or not 0 < cone <= np.pi:
        raise InvalidInput("cone", np.degrees(cone), "a half-angle in (0, 180] deg")
    return float(cone)


def zone_coverage(
    ws: Workspace, zone: FruitZone, X_WB: np.ndarray, *, cone: float = DEFAULT_CONE
) -> Coverage:
    """Coverage of ``zone`` by the workspace ``ws`` with the arm base at ``X_WB`` (4x4).

    A point counts as reachable when its occupancy voxel holds a sample, and as reachable
    within the cone when its reachability voxel holds a sample whose approach direction bin
    lies within ``cone`` [rad] of the point's picking direction.
    """
    cone = _check_cone(cone)
    X_WB = np.asarray(X_WB, dtype=float)
    R_BW = X_WB[:3, :3].T
    p_B = (zone.points_W - X_WB[:3, 3]) @ R_BW.T
    a_B = zone.approach_W @ R_BW.T
    reachable = ws.reachable(p_B)
    rm = ws.reach_map
    flat = rm.grid.flat_index(p_B)
    hits = rm.reached(np.maximum(flat, 0)) & (flat >= 0)[:, None]
    in_cone = reachable & np.any(hits & rm.directions.within_cone(a_B, cone), axis=1)
    return Coverage(X_WB=X_WB, reachable=reachable, in_cone=in_cone, cone=cone)


@dataclass(frozen=True)
class PlacementOptions:
    """The base poses to try.

    Attributes:
        height: base height above the ground (platform) [m].
        step: grid step of the coverage map of base positions [m]; the best cell is then
            refined on a grid ``refine`` times finer around it.
        refine: refinement factor (1: none).
        margin: how far beyond the zone's bounding box (plus the arm reach) to search [m].
        yaws: yaw angles to try [rad]; None tries 8 when joint 1 turns less than a full turn
            and only 0 otherwise (the workspace is then symmetric about the base axis).
        cone: picking cone half-angle [rad].
        objective: ``cone`` (reachable within the cone) or ``reach`` (reachable).
    """

    height: float = 1.0
    step: float = 0.2
    refine: int = 4
    margin: float = 0.0
    yaws: tuple[float, ...] | None = None
    cone: float = DEFAULT_CONE
    objective: str = "cone"


@dataclass(frozen=True)
class Placement:
    """Best base pose for a zone and the coverage map around it.

    Attributes:
        X_WB: best base pose, 4x4.
        coverage: coverage at the best pose.
        xs, ys: candidate base positions of the map [m], shapes (NX,), (NY,).
        yaws: candidate yaws [rad], shape (Y,).
        reach_map: reachable fraction per map position, best yaw, shape (NX, NY)
            (NaN where the base would stand in the keep-out region).
        cone_map: reachable-within-cone fraction per map position, shape (NX, NY).
        objective: what was maximised.
        candidates: base poses evaluated (map and refinement, times yaws).
    """

    X_WB: np.ndarray
    coverage: Coverage
    xs: np.ndarray
    ys: np.ndarray
    yaws: np.ndarray
    reach_map: np.ndarray
    cone_map: np.ndarray
    objective: str
    candidates: int = 0


class _Scanner:
    """Runs the compiled coverage scan of one zone over grids of base positions."""

    def __init__(self, ws: Workspace, zone: FruitZone, yaws: np.ndarray, cone: float, height):
        order = np.argsort(zone.points_W[:, 0], kind="stable")
        self.P_W = np.ascontiguousarray(zone.points_W[order])
        rm = ws.reach_map
        self.masks = np.empty((yaws.size, zone.count, rm.directions.words), dtype=np.uint64)
        for c, yaw in enumerate(yaws):
            cy, sy = np.cos(yaw), np.sin(yaw)
            R_BW = np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]])
            a_B = zone.approach_W[order] @ R_BW.T
            self.masks[c] = rm.directions.pack(rm.directions.within_cone(a_B, cone))
        self.ws, self.zone, self.yaws, self.height = ws, zone, yaws, float(height)

    def scan(self, xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reach and cone fractions (NX, NY, Y) and the keep-out mask (NX, NY)."""
        ws, rm = self.ws, self.ws.reach_map
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        blocked = self.zone.blocked(X, Y)
        out_reach = np.zeros((xs.size, ys.size, self.yaws.size))
        out_cone = np.zeros_like(out_reach)
        _kernel.coverage_scan(
            self.P_W,
            self.masks,
            xs,
            ys,
            self.height,
            np.cos(self.yaws),
            np.sin(self.yaws),
            blocked,
            ws.extents.r_max + 1e-9,
            ws.occupancy.lo,
            1.0 / ws.occupancy.h,
            np.array(ws.occupancy.shape, dtype=np.int64),
            ws.counts,
            rm.grid.lo,
            1.0 / rm.grid.h,
            np.array(rm.grid.shape, dtype=np.int64),
            rm.bits,
            out_reach,
            out_cone,
        )
        return out_reach, out_cone, blocked


def _best(score: np.ndarray, blocked: np.ndarray) -> tuple[int, int, int, float]:
    """Index (a, b, c) and value of the best unblocked candidate (ties: smallest index)."""
    masked = np.where(blocked[:, :, None], -1.0, score)
    a, b, c = np.unravel_index(int(np.argmax(masked)), masked.shape)
    return int(a), int(b), int(c), float(masked[a, b, c])


def search_base_placement(
    ws: Workspace, zone: FruitZone, options: PlacementOptions | None = None
) -> Placement:
    """Grid search over base position (x, y) at a fixed height and yaw for the best coverage.

    The coverage map is computed on a grid of ``options.step`` over the zone's bounding box
    grown by the arm's reach; the best cell is refined on a grid ``options.refine`` times
    finer over the neighbouring cells. Base positions inside the zone's keep-out region (the
    canopy footprint) are excluded.
    """
    options = options or PlacementOptions()
    if options.objective not in ("cone", "reach"):
        raise InvalidInput("objective", options.objective, "'cone' or 'reach'")
    if not np.isfinite(options.step) or options.step <= 0:
        raise InvalidInput("place step", options.step, "a positive step [m]")
    if not np.isfinite(options.height):
        raise InvalidInput("place height", options.height, "a finite height [m]")
    if (
        isinstance(options.refine, bool)
        or not isinstance(options.refine, int)
        or options.refine < 1
    ):
        raise InvalidInput("place refine", options.refine, "an integer >= 1")
    cone = _check_cone(options.cone)
    if options.yaws is None:
        full_turn = ws.limits_upper[0] - ws.limits_lower[0] >= 2 * np.pi - 1e-9
        yaws = np.array([0.0]) if full_turn else np.linspace(0, 2 * np.pi, 8, endpoint=False)
    else:
        yaws = np.asarray(options.yaws, dtype=float)
    reach = ws.extents.r_max + options.margin
    lo = zone.points_W[:, :2].min(axis=0) - reach
    hi = zone.points_W[:, :2].max(axis=0) + reach
    cells = float(np.prod(np.floor((hi - lo) / options.step) + 1))
    if cells > MAX_PLACE_CELLS:
        raise InvalidInput(
            "place step", options.step, f"a step giving at most {MAX_PLACE_CELLS:,} base "
            f"positions over this zone (this one gives {cells:,.0f})"
        )  # fmt: skip
    xs = np.arange(lo[0], hi[0] + 1e-9, options.step)
    ys = np.arange(lo[1], hi[1] + 1e-9, options.step)
    scanner = _Scanner(ws, zone, yaws, cone, options.height)
    out_reach, out_cone, blocked = scanner.scan(xs, ys)
    pick = 0 if options.objective == "reach" else 1
    a, b, c, value = _best((out_reach, out_cone)[pick], blocked)
    best = (xs[a], ys[b], yaws[c], value)
    candidates = out_reach.size
    if options.refine > 1:
        fine = options.step / options.refine
        offsets = np.arange(-options.refine, options.refine + 1) * fine
        fx, fy = xs[a] + offsets, ys[b] + offsets
        f_reach, f_cone, f_blocked = scanner.scan(fx, fy)
        fa, fb, fc, f_value = _best((f_reach, f_cone)[pick], f_blocked)
        candidates += f_reach.size
        if f_value > value:
            best = (fx[fa], fy[fb], yaws[fc], f_value)
    best_yaw = np.argmax(out_cone if pick else out_reach, axis=2)[:, :, None]
    reach_map = np.where(blocked, np.nan, np.take_along_axis(out_reach, best_yaw, axis=2)[..., 0])
    cone_map = np.where(blocked, np.nan, np.take_along_axis(out_cone, best_yaw, axis=2)[..., 0])
    X_WB = base_pose(best[0], best[1], options.height, best[2])
    return Placement(
        X_WB=X_WB,
        coverage=zone_coverage(ws, zone, X_WB, cone=cone),
        xs=xs,
        ys=ys,
        yaws=yaws,
        reach_map=reach_map,
        cone_map=cone_map,
        objective=options.objective,
        candidates=candidates,
    )
