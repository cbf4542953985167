"""Measurements behind ``harvest-arm bench trajectory`` (the CLI pins, prints and writes JSON).

- toppra retiming time for 2, 8, 32 random waypoints: toppra at its documented default settings
  (proposed grid, interpolation-scheme acceleration constraint, its own output spline) against
  :func:`toppra_retime` over grid sizes and in-interval checks, with the worst limit ratio of
  each output and its motion duration relative to the time-optimal bound;
- ruckig time per calculation (``Ruckig.calculate``) and per verified motion;
- motion durations of every profile on straight rest-to-rest moves vs the closed-form
  time-optimal bound along the straight line.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from arm.benchmark import median, time_repeats
from arm.limits import JointLimits
from arm.trajectory.lspb import lspb_point_to_point
from arm.trajectory.polynomial import cubic_point_to_point, quintic_point_to_point
from arm.trajectory.ruckig_motion import _input, ruckig_point_to_point
from arm.trajectory.toppra_retime import ToppraOptions, _spline_path, toppra_retime
from arm.trajectory.verify import verify_trajectory

log = logging.getLogger(__name__)

DEG = np.pi / 180.0


def ur5e_limits() -> JointLimits:
    """UR5e limits as shipped (urdf/ur5e.yaml): +-360 deg (elbow +-180), 180 deg/s,
    400 deg/s^2, 4000 deg/s^3 — built here so the benchmark needs no arm model."""
    lower = -2 * np.pi * np.ones(6)
    lower[2] = -np.pi
    return JointLimits(
        lower, -lower, 180 * DEG * np.ones(6), 400 * DEG * np.ones(6), 4000 * DEG * np.ones(6)
    )


@dataclass(frozen=True)
class BenchOptions:
    """Settings of :func:`run_benchmark`."""

    repeats: int = 7
    paths: int = 5
    seed: int = 0
    waypoint_counts: tuple[int, ...] = (2, 8, 32)
    per_segment: tuple[int, ...] = (6, 10, 14, 20)
    checks: tuple[int, ...] = (0, 4)
    straight_moves: int = 20
    ruckig_cases: int = 200


def time_both(fn: Callable[[], Any], repeats: int, warmup: int = 1) -> tuple[float, float]:
    """Median wall time and median CPU time of ``fn()`` [s] over ``repeats`` runs.

    On a shared machine the CPU time of this (pinned, single-threaded) process is the better
    estimate of the time on an idle one; both are reported.
    """
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return median(wall), median(cpu)


def random_paths(count: int, waypoints: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Random joint paths inside +-2 rad (every UR5e joint, the elbow included)."""
    return [rng.uniform(-2.0, 2.0, (waypoints, 6)) for _ in range(count)]


def straight_line_bound(q0: np.ndarray, q1: np.ndarray, limits: JointLimits) -> float:
    """Time-optimal rest-to-rest duration [s] along the straight line q0 -> q1."""
    d = np.abs(q1 - q0)
    moving = d > 0
    v = np.min(limits.velocity[moving] / d[moving])
    a = np.min(limits.acceleration[moving] / d[moving])
    return float(1 / v + v / a if v * v / a <= 1 else 2 * np.sqrt(1 / a))


def toppra_default(waypoints: np.ndarray, limits: JointLimits) -> tuple[Any, Any]:
    """toppra as its documentation shows it, on our chord-length spline path."""
    import toppra.algorithm as algorithm
    import toppra.constraint as constraint

    path, *_ = _spline_path(waypoints, np.zeros(6), np.zeros(6))
    v, a = limits.velocity, limits.acceleration
    instance = algorithm.TOPPRA(
        [
            constraint.JointVelocityConstraint(np.column_stack([-v, v])),
            constraint.JointAccelerationConstraint(np.column_stack([-a, a])),
        ],
        path,
    )
    return instance.compute_trajectory(0, 0), instance


def _toppra_default_ratio(output, limits: JointLimits) -> tuple[float, float]:
    """Worst |qd|/limit and |qdd|/limit of toppra's own output spline, sampled at 1 kHz."""
    t = np.linspace(0.0, output.duration, int(output.duration * 1000) + 1)
    qd = np.abs(output(t, 1)) / limits.velocity
    qdd = np.abs(output(t, 2)) / limits.acceleration
    return float(qd.max()), float(qdd.max())


def bench_toppra(options: BenchOptions, limits: JointLimits) -> list[dict[str, Any]]:
    """One row per (waypoint count, configuration), medians over paths of per-path medians."""
    rng = np.random.default_rng(options.seed)
    rows = []
    for m in options.waypoint_counts:
        paths = random_paths(options.paths, m, rng)
        row, bounds = _default_row(paths, limits, options.repeats)
        rows.append({"waypoints": m, **row})
        for per in options.per_segment:
            for checks in options.checks:
                row = _ours_row(paths, bounds, limits, per, checks, options.repeats)
                rows.append({"waypoints": m, **row})
                log.info("toppra m=%d per-segment=%d checks=%d done", m, per, checks)
    return rows


def _default_row(paths, limits: JointLimits, repeats: int) -> tuple[dict[str, Any], list]:
    """toppra's own default retiming of ``paths``: its row and each path's duration [s] (the
    time-optimal bound the other rows are compared with)."""
    bounds = []
    default_times, default_v, default_a, default_n = [], [], [], []
    for path in paths:
        output, instance = toppra_default(path, limits)
        bounds.append(float(output.duration))
        default_times.append(time_both(lambda p=path: toppra_default(p, limits), repeats))
        rv, ra = _toppra_default_ratio(output, limits)
        default_v.append(rv)
        default_a.append(ra)
        default_n.append(len(instance.gridpoints))
    row = {
        "config": "toppra default",
        "grid": int(median(default_n)),
        "checks": "interp",
        "retime_ms": median([w for w, _ in default_times]) * 1e3,
        "retime_cpu_ms": median([c for _, c in default_times]) * 1e3,
        "with_verify_ms": None,
        "with_verify_cpu_ms": None,
        "max_velocity_ratio": max(default_v),
        "max_acceleration_ratio": max(default_a),
        "violations": int(np.sum(np.maximum(default_v, default_a) > 1 + 1e-6)),
        "duration_vs_bound": 1.0,
        "worst_duration_vs_bound": 1.0,
    }
    return row, bounds


def _ours_row(
    paths, bounds: list, limits: JointLimits, per: int, checks: int, repeats: int
) -> dict[str, Any]:
    """Our retiming with ``per`` grid points per segment and ``checks`` interval checks."""
    fast = ToppraOptions(points_per_segment=per, interval_checks=checks, verify_rate_hz=None)
    full = ToppraOptions(points_per_segment=per, interval_checks=checks)
    t_fast, t_full, ratios, vr, ar, bad, grid = [], [], [], [], [], 0, 0
    for path, bound in zip(paths, bounds, strict=True):
        t_fast.append(
            time_both(lambda p=path, o=fast: toppra_retime(p, limits, options=o), repeats)
        )
        t_full.append(
            time_both(
                lambda p=path, o=full: toppra_retime(p, limits, options=o),
                max(1, repeats // 2),
            )
        )
        result = toppra_retime(path, limits, options=full)
        grid = max(grid, result.info["grid_points"])
        report = result.report
        vr.append(report.max_velocity_ratio)
        ar.append(report.max_acceleration_ratio)
        bad += int(not result.ok)
        ratios.append(result.trajectory.duration / bound)
    return {
        "config": f"ours {per}/segment",
        "grid": grid,
        "checks": checks,
        "retime_ms": median([w for w, _ in t_fast]) * 1e3,
        "retime_cpu_ms": median([c for _, c in t_fast]) * 1e3,
        "with_verify_ms": median([w for w, _ in t_full]) * 1e3,
        "with_verify_cpu_ms": median([c for _, c in t_full]) * 1e3,
        "max_velocity_ratio": max(vr),
        "max_acceleration_ratio": max(ar),
        "violations": bad,
        "duration_vs_bound": median(ratios),
        "worst_duration_vs_bound": max(ratios),
    }


def bench_ruckig(options: BenchOptions, limits: JointLimits) -> dict[str, Any]:
    """Median time of one ``Ruckig.calculate`` [us] and of one verified motion [ms]."""
    import ruckig

    rng = np.random.default_rng(options.seed + 1)
    cases = []
    for i in range(options.ruckig_cases):
        q0, q1 = rng.uniform(-2.0, 2.0, (2, 6))
        moving = i % 2 == 1
        v0 = rng.uniform(-0.5, 0.5, 6) * limits.velocity if moving else np.zeros(6)
        a0 = rng.uniform(-0.3, 0.3, 6) * limits.acceleration if moving else np.zeros(6)
        cases.append(_input(limits, q0, v0, a0, q1, np.zeros(6), np.zeros(6)))
    otg = ruckig.Ruckig(6)
    out = ruckig.Trajectory(6)

    def calculate_all() -> None:
        for inp in cases:
            otg.calculate(inp, out)

    call_wall, call_cpu = time_both(calculate_all, options.repeats)
    per_call, per_call_cpu = call_wall / len(cases), call_cpu / len(cases)
    sample = cases[: min(20, len(cases))]

    def verified() -> None:
        for inp in sample:
            ruckig_point_to_point(
                inp.current_position,
                inp.target_position,
                limits,
                qd_start=inp.current_velocity,
                qdd_start=inp.current_acceleration,
            )

    per_motion = median(time_repeats(verified, max(1, options.repeats // 2))) / len(sample)
    step_otg = ruckig.Ruckig(6, 0.002)
    step_out = ruckig.OutputParameter(6)
    inp = cases[1]
    steps = []
    for _ in range(200):
        start = time.perf_counter()
        step_otg.update(inp, step_out)
        steps.append(time.perf_counter() - start)
    return {
        "calculate_us": per_call * 1e6,
        "calculate_cpu_us": per_call_cpu * 1e6,
        "verified_motion_ms": per_motion * 1e3,
        "online_update_us": median(steps) * 1e6,
        "cases": len(cases),
    }


def bench_durations(options: BenchOptions, limits: JointLimits) -> list[dict[str, Any]]:
    """Durations of each profile on straight rest-to-rest moves / the straight-line bound."""
    rng = np.random.default_rng(options.seed + 2)
    moves = [rng.uniform(-2.0, 2.0, (2, 6)) for _ in range(options.straight_moves)]
    makers = {
        "cubic": lambda a, b: cubic_point_to_point(a, b, limits=limits),
        "quintic": lambda a, b: quintic_point_to_point(a, b, limits=limits),
        "lspb": lambda a, b: lspb_point_to_point(a, b, limits),
        "toppra": lambda a, b: toppra_retime(np.array([a, b]), limits).trajectory,
        "ruckig": lambda a, b: ruckig_point_to_point(a, b, limits).trajectory,
    }
    rows = []
    for name, make in makers.items():
        ratios, ok = [], 0
        for a, b in moves:
            traj = make(a, b)
            ratios.append(traj.duration / straight_line_bound(a, b, limits))
            report = verify_trajectory(traj, limits, check_jerk=name == "ruckig")
            ok += int(report.ok)
        rows.append(
            {
                "profile": name,
                "median_vs_bound": median(ratios),
                "min_vs_bound": float(min(ratios)),
                "max_vs_bound": float(max(ratios)),
                "verified": f"{ok}/{len(moves)}",
            }
        )
    return rows


def run_benchmark(options: BenchOptions | None = None) -> dict[str, Any]:
    """All three measurements as one JSON-ready dict."""
    import toppra.solverwrapper as solverwrapper

    options = options or BenchOptions()
    limits = ur5e_limits()
    solvers = [name for name, ok in solverwrapper.available_solvers(output_msg=False) if ok]
    return {
        "limits": "UR5e: 180 deg/s, 400 deg/s^2, 4000 deg/s^3",
        "toppra_solvers_available": solvers,
        "toppra": bench_toppra(options, limits),
        "ruckig": bench_ruckig(options, limits),
        "durations": bench_durations(options, limits),
        "options": options.__dict__,
    }
