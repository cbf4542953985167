"""One entry point for every profile: waypoints + limits + profile name -> verified trajectory.

Used by the ``trajectory`` command and by anything that lets its user pick a profile.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from arm.errors import InvalidInput, NoSolution, UnknownName
from arm.limits import JointLimits
from arm.trajectory import _checks
from arm.trajectory.lspb import lspb_point_to_point, lspb_via
from arm.trajectory.polynomial import cubic_point_to_point, quintic_point_to_point
from arm.trajectory.result import TimingResult
from arm.trajectory.ruckig_motion import ruckig_through
from arm.trajectory.toppra_retime import ToppraOptions, toppra_retime
from arm.trajectory.trajectory import Trajectory
from arm.trajectory.verify import verify_trajectory
from arm.trajectory.via import cubic_spline, default_knot_times, quintic_via

PROFILES = ("cubic", "quintic", "lspb", "toppra", "ruckig")
JERK_LIMITED = ("ruckig",)


def _stretch(traj: Trajectory, duration: float | None, profile: str) -> Trajectory:
    """Slow a rest-to-rest trajectory down to ``duration`` [s] (never speed it up)."""
    if duration is None:
        return traj
    if duration < traj.duration * (1 - 1e-9):
        raise InvalidInput(
            "duration", duration, f">= {traj.duration:.6g} s (the fastest {profile} motion)"
        )
    return traj.time_scaled(duration / traj.duration)


def _knots_for(path: np.ndarray, limits: JointLimits, duration: float) -> np.ndarray:
    knots = default_knot_times(path, limits)
    return knots * (duration / knots[-1])


def plan_profile(
    profile: str,
    waypoints: Any,
    limits: JointLimits,
    *,
    duration: float | None = None,
    verify_rate_hz: float = 1000.0,
    toppra_options: ToppraOptions | None = None,
) -> TimingResult:
    """Build a rest-to-rest trajectory through ``waypoints`` with ``profile`` and verify it.

    Args:
        profile: one of ``cubic``, ``quintic``, ``lspb``, ``toppra``, ``ruckig``.
        waypoints: [rad], shape (M, dof), M >= 2 (start, vias..., goal).
        limits: joint limits (jerk checked for ruckig only: the others do not limit jerk).
        duration: total duration [s]; None for the fastest the profile allows under the limits.
            Given, cubic and quintic use it as is (the verifier then says if it is too short);
            toppra, ruckig and LSPB refuse one shorter than their fastest motion.
        verify_rate_hz: sampling rate of the verification [Hz].
        toppra_options: settings of the toppra retimer.

    Returns:
        a :class:`TimingResult`; ``ok`` when the trajectory passed :func:`verify_trajectory`.
    """
    if profile not in PROFILES:
        raise UnknownName("profile", profile, PROFILES)
    path = _checks.waypoint_array("waypoints", waypoints, limits)
    if duration is not None:
        duration = _checks.duration(duration)
    two = path.shape[0] == 2
    info: dict[str, Any] = {"profile": profile, "waypoints": int(path.shape[0])}
    if profile in ("cubic", "quintic"):
        if two:
            make = cubic_point_to_point if profile == "cubic" else quintic_point_to_point
            traj = make(path[0], path[1], duration=duration, limits=limits)
        else:
            make = cubic_spline if profile == "cubic" else quintic_via
            path = _checks.drop_repeats(path)
            if path.shape[0] == 1:
                traj = Trajectory.hold(path[0], duration or 1e-3)
            elif duration is None:
                traj = make(path, limits=limits)
            else:
                traj = make(path, times=_knots_for(path, limits, duration), limits=limits)
    elif profile == "lspb":
        if two:
            traj = lspb_point_to_point(path[0], path[1], limits, duration=duration)
        else:
            traj = lspb_via(path, limits, duration=duration)
    elif profile == "toppra":
        result = toppra_retime(path, limits, options=toppra_options)
        if result.trajectory is None or not result.ok:
            return result
        info.update(result.info)
        traj = _stretch(result.trajectory, duration, profile)
    else:
        result = ruckig_through(path, limits, verify_rate_hz=verify_rate_hz)
        if result.trajectory is None:
            return result
        traj = _stretch(result.trajectory, duration, profile)
    report = verify_trajectory(
        traj, limits, rate_hz=verify_rate_hz, check_jerk=profile in JERK_LIMITED
    )
    reason = "" if report.ok else "; ".join(report.reasons)
    return TimingResult(report.ok, traj, reason, report, info)


def require_ok(result: TimingResult) -> Trajectory:
    """The trajectory of a result that passed verification, else :class:`NoSolution`."""
    if not result.ok or result.trajectory is None:
        raise NoSolution(f"trajectory rejected: {result.reason}")
    return result.trajectory
