"""Faults: what the executor reports, and what a simulated arm can be told to suffer.

A :class:`Fault` is an outcome (a value in the execution result). A :class:`FaultInjection`
is a test input: the simulated arm applies it at a given time on its clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from arm.errors import UnknownName

# Fault kinds the executor reports.
TRACKING_ERROR = "tracking_error"
LATE_CYCLE = "late_cycle"
COMMUNICATION_LOST = "communication_lost"
PROTECTIVE_STOP = "protective_stop"
EMERGENCY_STOP = "emergency_stop"
JOINT_LIMIT = "joint_limit"
VELOCITY_LIMIT = "velocity_limit"
WORKSPACE_LIMIT = "workspace_limit"
BACKEND_ERROR = "backend_error"
ACCELERATION_LIMIT = "acceleration_limit"
JERK_LIMIT = "jerk_limit"
COLLISION = "collision"
STOP_OVERRUN = "stop_overrun"
#: the arm was not at the trajectory's end point (position and speed) within the settle time
NOT_SETTLED = "not_settled"

# Fault kinds a simulated arm can be injected with.
INJECTABLE = (
    "protective_stop",
    "emergency_stop",
    "communication_loss",
    "stuck_joint",
    "disturbance",
    "late_cycle",
)


@dataclass(frozen=True)
class Fault:
    """A fault seen during execution.

    Attributes:
        kind: one of the fault kinds above (``tracking_error``, ``protective_stop``, ...).
        message: one line for the user: what happened and what to do.
        time: time since the start of the execution [s].
    """

    kind: str
    message: str
    time: float

    def to_dict(self) -> dict:
        """Plain dict for JSON."""
        return {"kind": self.kind, "message": self.message, "time": self.time}


@dataclass(frozen=True)
class FaultInjection:
    """A fault the simulated arm suffers from time ``at`` on its clock.

    Attributes:
        kind: ``protective_stop`` | ``emergency_stop`` (the arm stops itself and reports it),
            ``communication_loss`` (commands are dropped and the state freezes),
            ``stuck_joint`` (``joint`` is braked where it is), ``disturbance`` (an external
            torque ``magnitude`` [N m] on ``joint`` in dynamic mode, a position offset
            ``magnitude`` [rad] in kinematic mode), ``late_cycle`` (the control loop is held up
            ``magnitude`` [s] once).
        at: start time on the backend clock [s].
        joint: joint index (0-based) for ``stuck_joint`` and ``disturbance``.
        magnitude: see ``kind``.
        duration: how long the fault lasts [s] (communication loss, stuck joint, disturbance).
    """

    kind: str
    at: float
    joint: int = 0
    magnitude: float = 0.0
    duration: float = math.inf

    def __post_init__(self) -> None:
        if self.kind not in INJECTABLE:
            raise UnknownName("fault.kind", self.kind, INJECTABLE)

    def active(self, t: float) -> bool:
        """True while the fault acts at time ``t`` [s]."""
        return self.at <= t < self.at + self.duration
