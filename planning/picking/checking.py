"""Checks every motion passes before it enters a plan, and collision-checker construction.

:func:`check_motion` runs the trajectory verifier (joint limits at ``verify_rate_hz``, exact
per-piece peaks, continuity) and then certifies the trajectory collision-free: it is sampled
every ``certify_dt`` seconds and the straight joint-space segments between consecutive
samples are certified by the checker's ``certify_path`` against the exact geometry with a
clearance margin that bounds how far the trajectory strays from them
(:func:`certify_trajectory`), so the timed curve itself is proven free. A
trajectory that misses a limit only by its time scaling is slowed down (exactly, by time
scaling) until it passes; one that fails certification is re-timed through densified paths
(points every 0.05 or 0.15 rad, so the spline hugs the certified straight segments) and as
rest-to-rest quintics along the planner's own straight segments: the fastest that passes is
kept (taking the first that passed left some transits 40% slower than needed). A
trajectory that runs exactly along the straight segments of its path (a two-waypoint path,
or the quintic chain) is certified by certifying those segments.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass

import numpy as np

from arm.trajectory import Trajectory, peak_abs, verify_trajectory
from planning.picking import timing

log = logging.getLogger(__name__)


@dataclass
class MotionCheck:
    """Outcome of :func:`check_motion`.

    Attributes:
        ok: the trajectory passed both checks.
        reason: why not (empty when ok).
        trajectory: the (possibly slowed or replaced) trajectory that passed.
        min_clearance: smallest certified clearance along it [m] (nan when unknown).
    """

    ok: bool
    reason: str = ""
    trajectory: Trajectory | None = None
    min_clearance: float = float("nan")


#: Least clearance [m] of the configurations a pick's motions start or stop at (pre-grasp,
#: grasp, bin): fruit positions come from vision with localisation noise of about a millimetre,
#: so a pose closer than this to a neighbouring fruit, a branch or the arm itself is not
#: trusted; and a motion that comes to rest closer than its certification margin
#: (:func:`certify_trajectory`) cannot be proven free (bench orchard seeds 8 and 15: a grasp
#: 0.1-0.2 mm from a neighbouring fruit, a drop with the held fruit < 1 mm from link 3).
MIN_CLEARANCE = 1e-3

#: Half-spaces are handed to the checker as boxes this large [m] (see :func:`fcl_safe_scene`).
PLANE_BOX_SIZE = 40.0


def fcl_safe_scene(scene):
    """``scene`` with every plane (half-space) obstacle replaced by a large box below it.

    Work-around: python-fcl's distance query between a capsule and a half-space crashes the
    process (segmentation fault) with the installed FCL, and the checker asks for such
    distances for clearances and certified edges near the ground. A box of
    ``PLANE_BOX_SIZE`` m whose top face is the plane is the same solid within 20 m of the
    base, and box distances are supported.
    """
    import dataclasses

    from planning.scene import box

    if not any(o.type == "plane" for o in scene.obstacles):
        return scene
    obstacles = []
    for o in scene.obstacles:
        if o.type != "plane":
            obstacles.append(o)
            continue
        X = o.X_BO.copy()  # local z = outward normal, origin on the plane
        X[:3, 3] = X[:3, 3] - X[:3, 2] * (PLANE_BOX_SIZE / 2)
        obstacles.append(box(o.name, [PLANE_BOX_SIZE] * 3, X, group=o.group))
    return dataclasses.replace(scene, obstacles=obstacles)


def make_checker(arm, scene, *, attached: list[dict], allowed: tuple[str, ...]):
    """A :class:`planning.CollisionChecker` with gripper primitives (dicts in the TCP frame)."""
    from planning.collision import Attached, CollisionChecker
    from planning.scene import capsule, sphere

    bodies = []
    for a in attached:
        if a["type"] == "capsule":
            primitive = capsule(a["name"], a["from"], a["to"], a["radius"])
        else:
            primitive = sphere(a["name"], a["center"], a["radius"])
        bodies.append(Attached(a["name"], a.get("frame", "tcp"), primitive))
    known = set(scene.names())
    return CollisionChecker(
        arm,
        fcl_safe_scene(scene),
        attached=tuple(bodies),
        allowed=tuple(n for n in allowed if n in known),
    )


@dataclass(frozen=True)
class SampledCertificate:
    """Outcome of :func:`certify_trajectory`: ok, reason, clearance left beyond the margin [m]
    (as :attr:`PathCertificate.min_clearance`), chord bound = the margin certified [m]."""

    ok: bool
    reason: str
    min_clearance: float
    chord_bound: float


def certify_trajectory(checker, traj: Trajectory, dt: float) -> SampledCertificate:
    """Prove ``traj`` collision-free: its samples every ``dt`` [s] joined by chords, certified
    with a clearance margin that covers how far the trajectory strays from the chords.

    Guarantee (for the checker's geometry and its checked pairs; mount contacts excepted):
    between two samples at most ``dt`` apart, joint j is within ``e_j = dt^2 / 8 * peak |qdd_j|``
    of the chord (the interpolation error of a C1 curve with bounded second derivative; the
    peaks are :func:`arm.trajectory.peak_abs`'s exact per-piece maxima). The configuration on
    the trajectory differs from the one on the chord at the same time by a joint vector of
    components within e_j, and along that straight joint segment no point of body b moves
    farther than ``sum_j R[b, j] e_j`` (R = ``checker.rates``, :func:`motion_rates`). The
    margin is the largest of these over the bodies, and ``checker.certify_path(Q, margin=m)``
    proves every chord point at least m from every checked obstacle and 2 m between checked
    self pairs; each point of the trajectory is within m of a chord point of the same body, so
    the trajectory touches nothing.
    """
    Q = traj.sample(traj.sample_times(1.0 / dt)).q
    bound = chord_margin(checker, traj, dt)
    cert = checker.certify_path(Q, margin=bound)
    if not cert.ok:
        reason = f"{cert.reason} (chord bound {bound * 1e3:.2f} mm)"
        return SampledCertificate(False, reason, 0.0, bound)
    return SampledCertificate(True, "", float(cert.min_clearance), bound)


def chord_margin(checker, traj: Trajectory, dt: float) -> float:
    """The margin [m] of :func:`certify_trajectory` at sampling interval ``dt`` [s]: how far
    [m] a point of the arm on ``traj`` can be from the same point on the chord between two
    samples (``max_b sum_j R[b, j] dt^2 / 8 peak |qdd_j|``)."""
    deviation = dt * dt / 8.0 * peak_abs(traj, 2)[0]
    rates = np.asarray(checker.rates, dtype=float)
    return float(np.max(rates @ deviation)) if rates.size else 0.0


#: Sampling interval [s] of the independent re-check of a plan (bench orchard: 100 Hz).
RECHECK_DT = 0.01


def _fit_to_limits(traj: Trajectory, limits, rate_hz: float, check_jerk: bool):
    """Verify; when only the rate ratios fail (by < 50%), slow down exactly and re-verify."""
    report = verify_trajectory(traj, limits, rate_hz=rate_hz, check_jerk=check_jerk)
    for _ in range(3):
        if report.ok:
            return traj, report
        if report.position_violation > 1e-6:
            return traj, report
        factor = max(
            1.0,
            report.max_velocity_ratio,
            np.sqrt(report.max_acceleration_ratio),
            np.cbrt(report.max_jerk_ratio) if (check_jerk and report.max_jerk_ratio) else 1.0,
        )
        if factor > 1.5 or factor <= 1.0:
            return traj, report
        traj = traj.time_scaled(factor * 1.002)
        report = verify_trajectory(traj, limits, rate_hz=rate_hz, check_jerk=check_jerk)
    return traj, report


def check_motion(
    context,
    traj: Trajectory,
    checker,
    path: np.ndarray,
    *,
    check_jerk: bool = True,
    min_sampled_clearance: float = 0.0,
) -> MotionCheck:
    """Verify ``traj`` against the arm's full limits and certify it collision-free.

    Args:
        context: the pick context (arm, options).
        traj: the timed motion.
        checker: the collision checker the motion's path was planned with.
        path: the planner's waypoints (K, 6), whose straight segments are certified; used
            for the fallback.
        check_jerk: fail on jerk (False for toppra transits, which do not limit jerk).
        min_sampled_clearance: least clearance [m] of the motion. A trajectory certified
            through its samples must keep it beyond the certified margin: between samples it
            leaves the certified chords, and one that grazes an obstacle at one sampling rate
            can fail at another (the plan's re-check samples at 100 Hz).
    """
    o = context.options
    limits = context.arm.limits
    tries: list = [traj]
    if np.asarray(path).shape[0] > 2:
        # toppra through the path densified (points every DENSE_STEPS rad: the spline hugs the
        # straight segments more the finer), and rest-to-rest quintics on the straight
        # segments; the fastest of these fallbacks that passes is kept
        tries += [("dense", step) for step in DENSE_STEPS]
        tries.append(("chain", 0.0))
    reason = ""
    path = np.asarray(path)
    passed: list[MotionCheck] = []
    for k, candidate in enumerate(tries):
        on_path = path.shape[0] == 2
        if isinstance(candidate, tuple) and candidate[0] == "dense":
            candidate = timing.transit_trajectory(densify(path, candidate[1]), context.limits)
        elif isinstance(candidate, tuple):
            candidate = timing.chain_of_quintics(path, context.limits)
            check_jerk, on_path = True, True
        candidate, report = _fit_to_limits(candidate, limits, o.verify_rate_hz, check_jerk)
        if not report.ok:
            reason = "trajectory verifier: " + "; ".join(report.reasons[:2])
            continue
        if on_path:
            # The motion runs exactly along the straight segments of ``path``: certifying
            # them certifies every configuration the trajectory passes through. A re-check
            # through samples every RECHECK_DT s cannot see that zero deviation and proves
            # the chords with the margin of the accelerations (e): the segments are certified
            # with 2 e, so that every such chord (within e of the curve) keeps e.
            margin = 2.0 * chord_margin(checker, candidate, RECHECK_DT)
            cert = checker.certify_path(path, margin=margin)
        else:
            cert = certify_trajectory(checker, candidate, o.certify_dt)
        if not cert.ok:
            reason = f"collision check: {cert.reason}"
            log.info("certification failed (%s); trying the next profile", cert.reason)
            continue
        if not on_path and cert.min_clearance < min_sampled_clearance:
            reason = f"collision check: clearance {1000 * cert.min_clearance:.2f} mm when sampled"
            continue
        check = MotionCheck(True, "", candidate, float(cert.min_clearance))
        if k == 0:
            return check
        passed.append(check)
    if passed:
        return min(passed, key=lambda c: c.trajectory.duration)
    return MotionCheck(False, reason)


#: Densification steps [rad] of the toppra fallbacks of :func:`check_motion`.
DENSE_STEPS = (0.05, 0.15)


def densify(path: np.ndarray, step: float) -> np.ndarray:
    """``path`` (K, dof) with points inserted so no segment is longer than ``step`` [rad]
    (max-norm): a spline through it hugs the straight segments."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        out.extend(a + (b - a) * (k / n) for k in range(1, n + 1))
    return np.array(out)


def pretty_name(name: str) -> str:
    """A scene name for people: ``fruit:a3`` -> ``fruit a3``."""
    return name.replace("fruit:", "fruit ", 1) if name.startswith("fruit:") else name


def describe_blockers(blockers: Counter, target: str) -> str:
    """``branch b7`` or ``trunk (and fruit a3, wire w2)`` from counts of blocking names."""
    names = [n for n, _ in blockers.most_common() if n != target]
    if not names:
        return "the arm's own links or joint-branch changes (no single obstacle)"
    head = pretty_name(names[0])
    rest = [pretty_name(n) for n in names[1:3]]
    return head + (f" (and {', '.join(rest)})" if rest else "")
