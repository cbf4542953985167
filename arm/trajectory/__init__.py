"""Joint trajectories: one :class:`Trajectory` type, profiles that make them, and the verifier.

Every profile returns a :class:`Trajectory` (a piecewise polynomial in time); every consumer
checks it with :func:`verify_trajectory` before it reaches an arm.

- point to point: :func:`cubic_point_to_point`, :func:`quintic_point_to_point`,
  :func:`lspb_point_to_point`, :func:`ruckig_point_to_point` (jerk-limited);
- through via points: :func:`cubic_spline`, :func:`quintic_via`, :func:`lspb_via`,
  :func:`toppra_retime` (time-optimal), :func:`ruckig_through`;
- online: :class:`JerkLimitedFollower` (re-targets while moving);
- any of them by name: :func:`plan_profile` (``cubic|quintic|lspb|toppra|ruckig``);
- checks and output: :func:`verify_trajectory`, :func:`peak_abs`, :func:`plot_trajectory`.
"""

from arm.trajectory.lspb import lspb_point_to_point, lspb_via
from arm.trajectory.peaks import peak_abs
from arm.trajectory.plot import plot_trajectory
from arm.trajectory.polynomial import cubic_point_to_point, quintic_point_to_point
from arm.trajectory.profiles import PROFILES, plan_profile, require_ok
from arm.trajectory.result import TimingResult
from arm.trajectory.ruckig_motion import (
    FollowerState,
    JerkLimitedFollower,
    ruckig_point_to_point,
    ruckig_through,
)
from arm.trajectory.toppra_retime import ToppraOptions, toppra_retime
from arm.trajectory.trajectory import Trajectory, TrajectorySample, concatenate
from arm.trajectory.verify import TrajectoryReport, verify_trajectory
from arm.trajectory.via import cubic_spline, quintic_via

__all__ = [
    "PROFILES",
    "FollowerState",
    "JerkLimitedFollower",
    "TimingResult",
    "ToppraOptions",
    "Trajectory",
    "TrajectoryReport",
    "TrajectorySample",
    "concatenate",
    "cubic_point_to_point",
    "cubic_spline",
    "lspb_point_to_point",
    "lspb_via",
    "peak_abs",
    "plan_profile",
    "plot_trajectory",
    "quintic_point_to_point",
    "quintic_via",
    "require_ok",
    "ruckig_point_to_point",
    "ruckig_through",
    "toppra_retime",
    "verify_trajectory",
]
