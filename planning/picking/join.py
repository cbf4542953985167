"""Stage: run two consecutive motions of a pick without stopping between them.

The arm must be at rest while the gripper acts (grasp, release), not at the pre-grasp nor where
the detach hands over to the transit to the bin. :class:`JoinAtSpeed` re-times a transit and
the Cartesian stage next to it so that they meet at a common joint velocity along the line:

- ``transit -> approach``: the transit (a straight one by ruckig's synchronised profile,
  :func:`direct_profile`, one with corners by toppra, :func:`arm.trajectory.toppra_retime`)
  ends at the pre-grasp moving along the approach line at a fraction of its top rate; the
  approach (jerk-limited, :mod:`planning.picking.line_timing`) starts at that rate and stops
  at the grasp.
- ``detach -> place``: the detach starts at rest at the grasp and ends at its top rate; the
  transit to the bin starts with that velocity and stops at the bin.

The transit's spline leaves its certified straight segments near the junction (it turns into
the line's direction), so each re-timed motion is certified as its own path by
:func:`certify_sampled`: sampled every ``SAMPLE_DT`` s, the straight joint segments between
samples certified, with a clearance margin, by the checker the stage was planned with.
Both motions pass the trajectory verifier (the Cartesian one with its jerk limit). When any
check fails, or the joined pair is not faster, the two rest-to-rest motions stay as they were.
The tried rates are ranked by the duration their pair can at best reach (the transit timed,
the line's profile without its verification); lines are timed and pairs checked in that order
until no later rate can beat the fastest pair that passed.
"""

from __future__ import annotations

import logging
import time
from contextlib import contextmanager
from dataclasses import replace

import numpy as np

from arm.trajectory import (
    Trajectory,
    ruckig_point_to_point,
    toppra_retime,
    verify_trajectory,
)
from planning.picking.checking import SampledCertificate, certify_trajectory
from planning.picking.context import PickContext
from planning.picking.line_timing import LinePath, line_bounds, line_trajectory
from planning.picking.stage import PickState, StageResult
from planning.picking.status import PLANNED

log = logging.getLogger(__name__)

#: Sampling interval of the certification of a re-timed motion [s].
SAMPLE_DT = 0.01
#: Fractions of the line's top rate tried at the junction (the fastest valid pair is kept; a
#: lead-in waypoint along the line before the junction was tried too and saved nothing; 0.75
#: saved nothing with toppra's timing alone, and 0.02 s per fruit on bench orchard seeds 0-4
#: once straight transits are also timed by ruckig).
RATE_FRACTIONS = (1.0, 0.75, 0.5)


def certify_sampled(checker, traj: Trajectory, dt: float = SAMPLE_DT) -> SampledCertificate:
    """:func:`planning.picking.checking.certify_trajectory` at the join's sampling interval."""
    return certify_trajectory(checker, traj, dt)


class JoinAtSpeed:
    """Stage: re-time the motions ``first`` and ``second`` to meet without stopping.

    Args:
        first, second: names of consecutive stages; one is a transit (``transit``, ``place``),
            the other a Cartesian stage (``approach``, ``detach``, ``retreat``).
        cartesian: name of the Cartesian one (``second`` for transit -> approach, ``first``
            for detach -> place).
        unless: a stage whose motion, when present, runs between the two (the retreat between
            detach and place): then they are not consecutive and stay as they are.
    """

    def __init__(self, first: str, second: str, *, cartesian: str, unless: str | None = None):
        self.first = first
        self.second = second
        self.cartesian = cartesian
        self.unless = unless
        self.name = f"join_{first}_{second}"

    def run(self, context: PickContext, state: PickState) -> StageResult:
        start = time.perf_counter()
        a, b = state.done.get(self.first), state.done.get(self.second)
        result = StageResult(self.name, PLANNED, "not joined: a motion is missing")
        if a is None or b is None or a.trajectory is None or b.trajectory is None:
            return _timed(result, start)
        between = state.done.get(self.unless) if self.unless else None
        if between is not None and between.ok and between.trajectory is not None:
            result.reason = f"not joined: {self.unless} runs between them"
            return _timed(result, start)
        if "line" not in (a if self.cartesian == self.first else b).info:
            return _timed(result, start)
        if "path" not in (b if self.cartesian == self.first else a).info:
            return _timed(result, start)
        old = a.trajectory.duration + b.trajectory.duration
        reason, ranked = "", []
        for fraction in RATE_FRACTIONS:
            timed, why = self._transit_timing(context, a, b, fraction)
            if timed is None:
                reason = reason or why
                continue
            ranked.append((timed[0].duration + timed[1], fraction, timed[0]))
        # in order of the duration the pair can at best reach (the transit's plus the line
        # profile's, :func:`line_bounds`): the line is timed and verified, then the pair
        # checked, until no later rate can beat the fastest pair that passed
        best = None
        for floor, fraction, transit_traj in sorted(ranked, key=lambda r: r[0]):
            if best is not None and best[0] <= floor:
                break
            if floor >= old:
                reason = reason or f"joined {floor:.2f} s is not faster than {old:.2f} s"
                break
            cart_traj = self._line_timing(context, a, b, fraction)
            if cart_traj is None:
                reason = reason or (
                    f"no jerk-limited {self.cartesian} profile at {fraction:.0%} of its top rate"
                )
                continue
            new = transit_traj.duration + cart_traj.duration
            if new >= old:
                reason = reason or f"joined {new:.2f} s is not faster than {old:.2f} s"
                continue
            if best is not None and new >= best[0]:
                continue
            into_line = self.cartesian == self.second
            pair = (transit_traj, cart_traj) if into_line else (cart_traj, transit_traj)
            why = self._check(context, a, b, pair)
            if why:
                reason = reason or why
                continue
            best = (new, pair, fraction)
        if best is None:
            result.reason = f"not joined: {reason}"
            return _timed(result, start)
        new, pair, fraction = best
        a.trajectory, b.trajectory = pair
        a.joined = True
        result.reason = f"joined at speed: {old:.2f} -> {new:.2f} s"
        result.info = {"saved_s": old - new, "rate_fraction": fraction}
        return _timed(result, start)

    def _stages(self, a: StageResult, b: StageResult) -> tuple[StageResult, StageResult]:
        """(the Cartesian stage, the transit) of the pair."""
        cart = a if self.cartesian == self.first else b
        return cart, (b if cart is a else a)

    def _rate(self, context, cart: StageResult, fraction: float) -> float:
        """du/dt [1/s] at the junction: ``fraction`` of the line's top rate."""
        return fraction * cart.info["line"].max_rate(cart.info["speed"], context.limits)

    def _transit_timing(self, context, a: StageResult, b: StageResult, fraction: float):
        """((the transit's trajectory meeting the line at ``fraction`` of its top rate, the
        duration [s] below which the line's timing cannot go), '') or (None, reason).

        A straight transit is timed by :func:`direct_profile` (faster than toppra's spline in
        303 of 306 joins of bench orchard seeds 0-4), toppra only where ruckig finds no
        profile; a transit with corners by toppra.
        """
        cart, transit = self._stages(a, b)
        line: LinePath = cart.info["line"]
        rate = self._rate(context, cart, fraction)
        into_line = cart is b  # transit -> approach
        start, end = (rate, 0.0) if into_line else (0.0, rate)
        bounds = line_bounds(line, cart.info["speed"], context.limits, start, end)
        if bounds is None:
            return None, f"no jerk-limited {cart.name} profile at {fraction:.0%} of its top rate"
        qd = rate * line.tangent(0.0 if into_line else 1.0)
        path = np.asarray(transit.info["path"], dtype=float)
        transit_traj = direct_profile(
            path,
            context.limits,
            qd_start=None if into_line else qd,
            qd_goal=qd if into_line else None,
        )
        if transit_traj is None:
            with quiet_toppra():
                if into_line:
                    timed = toppra_retime(path, context.limits, qd_goal=qd)
                else:
                    timed = toppra_retime(path, context.limits, qd_start=qd)
            if not timed.ok or timed.trajectory is None:
                return None, f"toppra: {timed.reason}"
            transit_traj = timed.trajectory
        return (transit_traj, bounds[1]), ""

    def _line_timing(self, context, a: StageResult, b: StageResult, fraction: float):
        """The Cartesian stage's jerk-limited trajectory from or to ``fraction`` of its top
        rate, verified (:func:`planning.picking.line_timing.line_trajectory`), or None."""
        cart, _ = self._stages(a, b)
        rate = self._rate(context, cart, fraction)
        start, end = (rate, 0.0) if cart is b else (0.0, rate)
        return line_trajectory(
            cart.info["line"],
            cart.info["speed"],
            context.limits,
            context.arm.limits,
            u_rate_start=start,
            u_rate_end=end,
        )

    def _check(self, context, a: StageResult, b: StageResult, pair) -> str:
        """Why the re-timed ``pair`` cannot be used ('' when it passes every check): the
        transit's verifier (the Cartesian one was verified with its jerk limit when timed),
        each motion's sampled collision certificate, the velocity match at the junction."""
        cart, transit = self._stages(a, b)
        into_line = cart is b
        transit_traj, cart_traj = (pair[0], pair[1]) if into_line else (pair[1], pair[0])
        report = verify_trajectory(transit_traj, context.arm.limits, check_jerk=False)
        if not report.ok:
            return "trajectory verifier: " + "; ".join(report.reasons[:1])
        for traj, stage in ((transit_traj, transit), (cart_traj, cart)):
            cert = certify_sampled(stage.info["checker"], traj)
            if not cert.ok:
                return f"{stage.name} collision check: {cert.reason}"
        first, second = pair
        qd = second.sample(0.0).qd
        jump = float(np.max(np.abs(first.sample(first.t_end).qd - qd)))
        if jump > 1e-6 * max(1.0, float(np.max(np.abs(qd)))):
            return f"velocity mismatch {jump:.2g} rad/s at the junction"
        return ""


#: Jerk bound of :func:`direct_profile`, as a multiple of the acceleration bound [1/s]: a
#: transit is timed without a jerk limit (toppra), so this only keeps ruckig's profile finite
#: (the acceleration limit is reached in 1/JERK_RATE s).
JERK_RATE = 100.0


def direct_profile(path: np.ndarray, limits, *, qd_start=None, qd_goal=None) -> Trajectory | None:
    """Time-optimal synchronised profile of a straight transit ``path`` (2, dof) with moving
    ends (ruckig, every joint reaching its boundary velocity at once), or None.

    toppra must keep to a spline through the two waypoints that turns into the boundary
    velocity's direction; ruckig moves each joint on its own profile (the joints arrive
    together), which leaves the straight segment too and is often faster. Like the toppra
    timing it is checked by the caller (the verifier without jerk, the sampled collision
    certificate).
    """
    if path.shape[0] != 2:
        return None
    bounded = replace(limits, jerk=JERK_RATE * np.asarray(limits.acceleration))
    result = ruckig_point_to_point(path[0], path[1], bounded, qd_start=qd_start, qd_goal=qd_goal)
    return result.trajectory if result.ok else None


@contextmanager
def quiet_toppra():
    """toppra's warnings off while it runs: a junction velocity it cannot reach is an expected
    outcome here (the stages then stay rest to rest), not something users should read."""
    logger = logging.getLogger("toppra")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _timed(result: StageResult, start: float) -> StageResult:
    result.planning_time_s = time.perf_counter() - start
    return result
