"""Checks every motion passes before it enters a plan, and collision-checker construction.

:func:`check_motion` runs the trajectory verifier (joint limits at ``verify_rate_hz``, exact
per-piece peaks, continuity) and then certifies the trajectory collision-free: it is sampled
every ``certify_dt`` seconds and the straight joint-space segments between consecutive
samples are certified by the checker's ``certify_path`` against the exact geometry with a
clearance margin that bounds how far the trajectory strays from them
(:func:`certify_trajectory`), so the timed curve itself is proven free. A
trajectory that misses a limit only by its time scaling is slowed down (exactly, by time
scaling) until it passes; one that fails certification is re-timed through its corners
blended (:mod:`planning.picking.blend`), through densified paths (points every 0.05 or 0.15
rad, so the spline hugs the certified straight segments) and as rest-to-rest quintics
(without a jerk limit also trapezoids) along the planner's own straight segments: the
fastest that passes is kept (taking the first that passed left some transits 40% slower than
needed), checked in order of duration. A trajectory that runs exactly along the straight
segments of its path (a two-waypoint path, or the quintic or trapezoid chain) is certified by
certifying those segments.
"""

from __future__ import annotations

import logging
import re
from collections import Counter
from dataclasses import dataclass

import numpy as np

from arm.trajectory import Trajectory, peak_abs, verify_trajectory
from planning.picking import timing
from planning.picking.blend import BLEND_FRACTIONS, blended_path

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


def make_checker(arm, scene, *, attached: list[dict], allowed: tuple[str, ...], hard=None):
    """A :class:`planning.CollisionChecker` with gripper primitives (dicts in the TCP frame).

    With ``hard`` (such a checker, built with the same arguments): a
    :class:`planning.collision.soft.SoftContactChecker` on top of it, where the attached
    primitives may push into the scene's soft bodies by their budgets.
    """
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
    if hard is not None:
        from planning.collision.soft import SoftContactChecker

        return SoftContactChecker(
            hard, scene, tuple(bodies), tuple(n for n in allowed if n in known)
        )
    return CollisionChecker(
        arm,
        scene,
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
    alternatives: tuple[Trajectory, ...] = (),
) -> MotionCheck:
    """Verify ``traj`` against the arm's full limits and certify it collision-free.

    When the fastest of ``traj`` and ``alternatives`` fails, the others and the fallbacks
    (for a path with corners: toppra through the corners blended, :mod:`.blend`, and through
    the path densified, and the rest-to-rest quintics on its straight segments) are checked in
    order of duration, and the first that passes is kept: the fastest that passes, checking
    only those faster than it (slowing a trajectory down to its limits only makes it slower).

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
        alternatives: other timings of ``path`` (e.g. another spline end condition).
    """
    path = np.asarray(path)
    pool = [(t, check_jerk, path.shape[0] == 2) for t in (traj, *alternatives)]
    pool.sort(key=lambda c: c[0].duration)
    first = _check_one(context, checker, path, *pool[0], min_sampled_clearance)
    if first.ok:
        return first
    reason = first.reason
    if path.shape[0] > 2:
        pool += [(t, check_jerk, False) for t in fallback_timings(context, path, check_jerk)]
        pool.append((timing.chain_of_quintics(path, context.limits), True, True))
        if not check_jerk:
            # without a jerk limit the trapezoids along the segments stop at each waypoint
            # faster than the quintics (bench orchard: places near a held-fruit contact that
            # only the on-segment proof certifies took 6.7 s as quintics)
            pool.append((timing.chain_of_trapezoids(path, context.limits), False, True))
    best = None
    for candidate in sorted(pool[1:], key=lambda c: c[0].duration):
        if best is not None and candidate[0].duration >= best.trajectory.duration:
            break
        check = _check_one(context, checker, path, *candidate, min_sampled_clearance)
        if check.ok and (best is None or check.trajectory.duration < best.trajectory.duration):
            best = check
        elif not check.ok:
            reason = check.reason
    return best if best is not None else MotionCheck(False, reason)


def fallback_timings(context, path: np.ndarray, check_jerk: bool) -> list[Trajectory]:
    """Toppra timings of ``path`` (K > 2, 6) that stay nearer its straight segments than a
    spline through its waypoints: corners blended (:data:`BLEND_FRACTIONS`, only for motions
    without a jerk limit) and the path densified every :data:`DENSE_STEPS` rad, each along
    the spline with :data:`FALLBACK_ENDS` end conditions (bench orchard --scenes 20: with
    clamped ends only and no 0.5 blend (:mod:`.blend`) or step, 17 transits whose splines
    failed took ~4 s more in all than the fastest of these that passes)."""
    paths = [] if check_jerk else [blended_path(path, f) for f in BLEND_FRACTIONS]
    paths += [densify(path, step) for step in DENSE_STEPS]
    return [
        timing.transit_trajectory(p, context.limits, bc_type=bc)
        for p in paths
        for bc in FALLBACK_ENDS
    ]


def _check_one(
    context, checker, path, traj, check_jerk, on_path, min_sampled_clearance
) -> MotionCheck:
    """Verify one timing (slowed down to the limits when only its time scaling misses them)
    and certify it: along ``path``'s segments when it runs on them, else as a timed curve."""
    o = context.options
    traj, report = _fit_to_limits(traj, context.arm.limits, o.verify_rate_hz, check_jerk)
    if not report.ok:
        return MotionCheck(False, "trajectory verifier: " + "; ".join(report.reasons[:2]))
    if on_path:
        # The motion runs exactly along the straight segments of ``path``: certifying them
        # certifies every configuration the trajectory passes through. A re-check through
        # samples every RECHECK_DT s cannot see that zero deviation and proves the chords
        # with the margin of the accelerations (e): the segments are certified with 2 e, so
        # that every such chord (within e of the curve) keeps e.
        margin = 2.0 * chord_margin(checker, traj, RECHECK_DT)
        cert = checker.certify_path(path, margin=margin)
    else:
        cert = certify_trajectory(checker, traj, o.certify_dt)
    if not cert.ok:
        log.info("certification failed (%s); trying the next profile", cert.reason)
        return MotionCheck(False, f"collision check: {cert.reason}")
    if not on_path and cert.min_clearance < min_sampled_clearance:
        why = f"collision check: clearance {1000 * cert.min_clearance:.2f} mm when sampled"
        return MotionCheck(False, why)
    return MotionCheck(True, "", traj, float(cert.min_clearance))


#: Densification steps [rad] of the toppra fallbacks of :func:`check_motion`.
DENSE_STEPS = (0.05, 0.15, 0.5)
#: End conditions of the splines of the toppra fallbacks.
FALLBACK_ENDS = ("clamped", "not-a-knot")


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


def describe_blockers(blockers: Counter, target: str, classes: dict | None = None) -> str:
    """``branch b7`` or ``trunk (and fruit a3, wire w2)`` from counts of blocking names;
    with ``classes`` (scene name -> ``hard`` / ``soft``) each is labelled:
    ``branch3 (hard) (and fruit a3 (soft))``."""
    names = [n for n, _ in blockers.most_common() if n != target]
    if not names:
        return "the arm's own links or joint-branch changes (no single obstacle)"

    def label(name: str) -> str:
        cls = (classes or {}).get(name)
        return pretty_name(name) + (f" ({cls})" if cls else "")

    head = label(names[0])
    rest = [label(n) for n in names[1:3]]
    return head + (f" (and {', '.join(rest)})" if rest else "")


def contact_classes(scene) -> dict[str, str]:
    """Scene name -> contact class (``hard`` / ``soft``) of every obstacle and fruit."""
    return {p.name: p.contact for p in scene.primitives()} if scene is not None else {}


#: A scene name in a reason: ``fruit:a3`` or ``fruit a3`` (fruits), ``branch3``, ``cloud[4]``.
_NAME = re.compile(r"(?<![\w:\[])(?:fruit[ :])?[A-Za-z_][\w\-.]*?(?:\[\d+\])?(?![\w\[\-])")


def label_reason(reason: str, classes: dict[str, str]) -> str:
    """``reason`` with every scene name it mentions followed by its contact class:
    ``approach line blocked: gripper and branch3 (hard)``; names already labelled are kept."""
    if not classes or not reason:
        return reason

    def sub(m: re.Match) -> str:
        word = m.group(0)
        cls = classes.get(word.replace("fruit ", "fruit:", 1))
        if cls is None or reason[m.end() : m.end() + 7] in (" (hard)", " (soft)"):
            return word
        return f"{word} ({cls})"

    return _NAME.sub(sub, reason)
