"""The one backend interface every arm (simulated, UR over RTDE) implements.

A control cycle on any backend reads::

    t_start = backend.init_period()     # start of the cycle on the backend's clock [s]
    state = backend.read_state()        # q, qd, TCP pose, mode, arm-reported faults
    backend.servo(q, qd, qdd)           # one joint target for this cycle
    backend.wait_period(t_start)        # block until the next cycle starts

``init_period`` / ``wait_period`` mirror ur_rtde's calls of the same names. The period is
0.002 s on UR e-Series controllers (500 Hz) and 0.008 s on CB3 (125 Hz).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

E_SERIES_PERIOD = 0.002  # [s], 500 Hz
CB3_PERIOD = 0.008  # [s], 125 Hz

# Modes an ArmState reports.
MODE_IDLE = "idle"  # powered, holding still, no motion command active
MODE_SERVO = "servo"  # following servo targets
MODE_MOVING = "moving"  # executing a path motion (move_path)
MODE_STOPPING = "stopping"  # decelerating after stop()
MODE_PROTECTIVE_STOP = "protective_stop"
MODE_EMERGENCY_STOP = "emergency_stop"
MODE_DISCONNECTED = "disconnected"

# Faults an arm reports by itself (in ArmState.faults).
FAULT_PROTECTIVE_STOP = "protective_stop"
FAULT_EMERGENCY_STOP = "emergency_stop"


@dataclass(frozen=True)
class ArmState:
    """One sample of the arm's state.

    Attributes:
        time: backend clock at the sample [s] (simulated time, or the controller's timestamp).
        q: measured joint positions [rad], shape (dof,).
        qd: measured joint velocities [rad/s], shape (dof,).
        X_BT: TCP pose in the arm base frame as the arm reports it, shape (4, 4).
        mode: one of the ``MODE_*`` names.
        faults: faults the arm reports (``FAULT_*`` names); empty when healthy.
        connected: False when the link to the arm is down (the sample is then stale).
        gripper_closed: state of the gripper output.
    """

    time: float
    q: np.ndarray
    qd: np.ndarray
    X_BT: np.ndarray
    mode: str
    faults: tuple[str, ...] = ()
    connected: bool = True
    gripper_closed: bool = False

    @property
    def p_BT(self) -> np.ndarray:
        """TCP position in the base frame [m], shape (3,)."""
        return self.X_BT[:3, 3]


@dataclass(frozen=True)
class BackendInfo:
    """What a backend is: a name for reports and its control period [s]."""

    name: str
    period: float
    details: dict = field(default_factory=dict)


class ArmBackend(ABC):
    """A joint-position-controlled arm.

    Subclasses implement the abstract methods. All joint vectors are [rad], shape (dof,).
    """

    #: control period [s]
    period: float = E_SERIES_PERIOD
    #: how long after ``servo`` a target starts to act on the arm [s]; the executor sends its
    #: targets this much ahead of the reference so that the arm is on the reference in time.
    command_latency: float = 0.0

    @property
    def rate_hz(self) -> float:
        """Control rate [Hz]."""
        return 1.0 / self.period

    @abstractmethod
    def info(self) -> BackendInfo:
        """Name and control period."""

    @abstractmethod
    def connect(self) -> None:
        """Open the connection (idempotent)."""

    @abstractmethod
    def close(self) -> None:
        """Close the connection (idempotent); the arm is left holding still."""

    @abstractmethod
    def read_state(self) -> ArmState:
        """The latest state sample."""

    @abstractmethod
    def init_period(self) -> float:
        """Mark the start of a control cycle; returns its time on the backend clock [s]."""

    @abstractmethod
    def wait_period(self, t_start: float) -> None:
        """Block until one period after ``t_start`` (the next cycle)."""

    @abstractmethod
    def servo(
        self, q: np.ndarray, qd: np.ndarray | None = None, qdd: np.ndarray | None = None
    ) -> None:
        """Send one joint target for this cycle (qd [rad/s], qdd [rad/s^2] as feed-forward)."""

    @abstractmethod
    def stop(self, deceleration: float) -> None:
        """Decelerate every joint to rest, the leading joint at ``deceleration`` [rad/s^2].

        Returns at once; the arm reports ``MODE_STOPPING`` until it is at rest.
        """

    @abstractmethod
    def move_path(self, path: np.ndarray, *, speed: float, acceleration: float) -> None:
        """Move through joint waypoints, shape (K, dof), at ``speed`` [rad/s] and
        ``acceleration`` [rad/s^2] of the leading joint; blocks until the motion ends."""

    @abstractmethod
    def set_gripper(self, closed: bool, *, duration: float) -> None:
        """Open or close the gripper (a digital output) and wait ``duration`` [s] for it."""

    @abstractmethod
    def clear_faults(self) -> None:
        """Acknowledge arm faults (unlock a protective stop) so that motion may resume."""

    def finish(self) -> None:  # noqa: B027 - optional hook, a no-op by default
        """End a completed servo stream (the arm holds its last target). Default: nothing."""

    def is_stopped(self, state: ArmState, velocity_tolerance: float = 1e-3) -> bool:
        """True when every joint speed is below ``velocity_tolerance`` [rad/s]."""
        return bool(np.max(np.abs(state.qd)) < velocity_tolerance)

    def __enter__(self) -> ArmBackend:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
