"""The value a retimer returns: a verified trajectory, or the reason there is none."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from arm.trajectory.trajectory import Trajectory
from arm.trajectory.verify import TrajectoryReport


@dataclass(frozen=True)
class TimingResult:
    """Outcome of a time parameterization (toppra, ruckig).

    Attributes:
        ok: a trajectory was found and passed the verifier.
        trajectory: the trajectory (None when no trajectory was found; present but not ok when
            it was found but fails the verifier).
        reason: empty when ok, else one line saying why not.
        report: the verifier's report of ``trajectory`` (None without a trajectory).
        info: figures of the computation (grid size, passes, rescale factor, ...).
    """

    ok: bool
    trajectory: Trajectory | None
    reason: str = ""
    report: TrajectoryReport | None = None
    info: dict[str, Any] = field(default_factory=dict)
