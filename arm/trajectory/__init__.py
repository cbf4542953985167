"""Joint trajectories: one :class:`Trajectory` type, profiles that make them, and the verifier.

Every profile returns a :class:`Trajectory` (a piecewise polynomial in time); every consumer
checks it with :func:`verify_trajectory` before it reaches an arm.
"""

from arm.trajectory.trajectory import Trajectory, TrajectorySample, concatenate
from arm.trajectory.verify import TrajectoryReport, verify_trajectory

__all__ = [
    "Trajectory",
    "TrajectoryReport",
    "TrajectorySample",
    "concatenate",
    "verify_trajectory",
]
