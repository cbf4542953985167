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
The pairs of the tried rates are timed first and checked in order of duration, so only the
fastest pair that passes is checked in full (checking every pair cost 30% more planning).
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
from planning.picking.line_timing import LinePath, line_trajectory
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
        reason, pairs = "", []
        for fraction in RATE_FRACTIONS:
            pair, why = self._timings(context, a, b, fraction)
            if pair is None:
                reason = reason or why
                continue
            new = pair[0].duration + pair[1].duration
            if new >= old:
                reason = reason or f"joined {new:.2f} s is not faster than {old:.2f} s"
            else:
                pairs.append((new, fraction, pair))
        # the checks in order of duration: the first pair that passes is the fastest valid one
        best = None
        for new, fraction, pair in sorted(pairs, key=lambda p: p[0]):
            why = self._check(context, a, b, pair)
            if not why:
                best = (new, pair, fraction)
                break
            reason = reason or why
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

    def _timings(self, context, a: StageResult, b: StageResult, fraction: float):
        """(first, second) trajectories meeting at ``fraction`` of the line's top rate, not
        yet checked, or (None, reason).

        A straight transit is timed by :func:`direct_profile` (faster than toppra's spline in
        303 of 306 joins of bench orchard seeds 0-4, by 0.01-0.1 s; the 3 others by under
        1 ms), toppra only where ruckig finds no profile; a transit with corners by toppra.
        """
        cart, transit = self._stages(a, b)
        line: LinePath = cart.info["line"]
        speed = cart.info["speed"]
        rate = fraction * line.max_rate(speed, context.limits)
        into_line = cart is b  # transit -> approach
        u = 0.0 if into_line else 1.0
        qd = rate * line.tangent(u)
        path = np.asarray(transit.info["path"], dtype=float)
        if into_line:
            cart_traj = line_trajectory(
                line, speed, context.limits, context.arm.limits, u_rate_start=rate
            )
        else:
            cart_traj = line_trajectory(
                line, speed, context.limits, context.arm.limits, u_rate_end=rate
            )
        if cart_traj is None:
            return None, f"no jerk-limited {cart.name} profile at {fraction:.0%} of its top rate"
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
        if into_line:
            return (transit_traj, cart_traj), ""
        return (cart_traj, transit_traj), ""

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
