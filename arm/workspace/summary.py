"""Every figure of a workspace report as plain, JSON-ready dictionaries (SI units)."""

from __future__ import annotations

import numpy as np

from arm.workspace.analysis import Workspace
from arm.workspace.coverage import Coverage, Placement
from arm.workspace.spot_check import SpotCheck
from arm.workspace.zone import FruitZone


def _f(x: float, digits: int = 6) -> float:
    return round(float(x), digits)


def _v(x: np.ndarray, digits: int = 6) -> list[float]:
    return [round(float(v), digits) for v in np.ravel(x)]


def workspace_summary(ws: Workspace) -> dict:
    """Sampling, extents, shape, volumes and reachability-map figures of ``ws``."""
    o = ws.options
    rm = ws.reach_map
    occupied = rm.occupied
    ri = rm.index()[occupied]
    manip = rm.best_manipulability[occupied]
    counts = rm.counts[occupied]
    e = ws.extents
    return {
        "arm": ws.arm,
        "sampling": {
            "samples": ws.samples,
            "fk_samples": ws.fk_samples,
            "rotations_per_fk_sample": ws.copies,
            "seed": o.seed,
            "method": "uniform in joint position limits (numpy PCG64)"
            + (
                f"; each FK sample binned at {ws.copies} rotations about the joint 1 axis "
                "(q1 stratified)"
                if ws.copies > 1
                else ""
            ),
            "limits_lower_rad": _v(ws.limits_lower),
            "limits_upper_rad": _v(ws.limits_upper),
            "seconds": _f(ws.seconds, 4),
            "frame": f"{o.frame} in base frame B",
        },
        "extents": {
            "min_m": _v(e.lo),
            "max_m": _v(e.hi),
            "size_m": _v(e.size),
            "distance_from_base_origin_m": [_f(e.r_min), _f(e.r_max)],
        },
        "ellipsoid": {
            "method": "moment fit of occupied voxel centres (uniform solid: var = a^2 / 5)",
            "center_m": _v(ws.ellipsoid.center),
            "semi_axes_m": _v(ws.ellipsoid.semi_axes),
            "axes": [_v(ws.ellipsoid.axes[:, k]) for k in range(3)],
            "volume_m3": _f(ws.ellipsoid.volume),
        },
        "volume": {
            "voxel_m": o.voxel,
            "occupied_voxels": int(ws.occupied.sum()),
            "voxel_volume_m3": _f(ws.voxel_volume),
            "convex_hull_m3": _f(ws.hull_volume),
            "footprint_xy_m2": _f(ws.footprint_area),
        },
        "azimuth_span_deg": _f(np.degrees(ws.azimuth_span), 2),
        "convergence": [
            {
                "samples": m["samples"],
                "voxel_volume_m3": _f(m["voxel_volume_m3"]),
                "index_mean": _f(m["index_mean"], 4),
            }
            for m in ws.convergence
        ],
        "reachability": {
            "reference": "Zacharias, Borst, Hirzinger 2007",
            "voxel_m": o.ri_voxel,
            "directions": rm.directions.count,
            "direction_spacing_deg": _f(np.degrees(rm.directions.spacing), 2),
            "approach_axis": "TCP z" if o.frame == "tcp" else "flange z",
            "occupied_voxels": int(occupied.size),
            "samples_per_voxel_median": _f(np.median(counts) if counts.size else 0, 1),
            "samples_per_voxel_min": int(counts.min()) if counts.size else 0,
            "index_mean": _f(ri.mean() if ri.size else 0, 4),
            "index_median": _f(np.median(ri) if ri.size else 0, 4),
            "index_max": _f(ri.max() if ri.size else 0, 4),
            "fraction_voxels_index_ge_0_5": _f((ri >= 0.5).mean() if ri.size else 0, 4),
            "manipulability": "Yoshikawa sqrt(det(J J^T)) = |det J|, 6x6 TCP Jacobian [m^3]",
            "manipulability_max": _f(manip.max() if manip.size else 0, 6),
            "manipulability_median_of_voxel_best": _f(np.median(manip) if manip.size else 0, 6),
        },
    }


def voxel_summary(ws: Workspace) -> dict:
    """The occupied reachability voxels (for ``harvest-arm view --workspace``): centres in the
    base frame B [m] and reachability index in [0, 1], one entry per voxel."""
    rm = ws.reach_map
    occupied = rm.occupied
    return {
        "voxel_m": ws.options.ri_voxel,
        "frame": "B",
        "centers_m": np.round(rm.grid.centers(occupied), 5).tolist(),
        "index": np.round(rm.index()[occupied], 4).tolist(),
    }


def spot_check_summary(s: SpotCheck) -> dict:
    """The IK spot check as a dictionary."""
    return {
        "solver": s.solver,
        "rolls_per_direction": s.rolls,
        "target": "voxel centre, TCP z along the direction",
        "hits": s.hits,
        "hits_confirmed_by_ik": s.hits_confirmed,
        "hit_precision": None if not s.hits else _f(s.precision, 4),
        "misses": s.misses,
        "misses_reachable_by_ik": s.misses_reachable,
        "miss_false_negative_rate": None if not s.misses else _f(s.false_negative_rate, 4),
    }


def zone_summary(zone: FruitZone) -> dict:
    """The fruit zone definition."""
    return {"kind": zone.kind, "points": zone.count, **zone.params}


def pose_summary(X_WB: np.ndarray) -> dict:
    """A base pose as position [m] and yaw [deg] (plus the matrix)."""
    yaw = np.degrees(np.arctan2(X_WB[1, 0], X_WB[0, 0]))
    return {"xyz_m": _v(X_WB[:3, 3]), "yaw_deg": _f(yaw, 3), "X_WB": [_v(r) for r in X_WB]}


def coverage_summary(c: Coverage) -> dict:
    """Coverage fractions at one base pose."""
    return {
        "base": pose_summary(c.X_WB),
        "cone_half_angle_deg": _f(np.degrees(c.cone), 3),
        "reachable_fraction": _f(c.fraction, 4),
        "reachable_in_cone_fraction": _f(c.cone_fraction, 4),
        "reachable_points": int(c.reachable.sum()),
        "in_cone_points": int(c.in_cone.sum()),
    }


def placement_summary(p: Placement) -> dict:
    """Best base pose and the search grid."""
    return {
        "objective": p.objective,
        "best": coverage_summary(p.coverage),
        "grid": {
            "x_m": [_f(p.xs[0]), _f(p.xs[-1]), p.xs.size],
            "y_m": [_f(p.ys[0]), _f(p.ys[-1]), p.ys.size],
            "yaws_deg": _v(np.degrees(p.yaws), 3),
            "height_m": _f(p.X_WB[2, 3]),
            "candidates_evaluated": int(p.candidates),
        },
    }
