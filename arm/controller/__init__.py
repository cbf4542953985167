"""The controller: stream verified trajectories to a simulated arm or a UR arm, safely.

- :class:`ArmBackend`: the one backend interface (:mod:`arm.controller.backend`).
- :class:`SimulatedArm`: Pinocchio dynamics or kinematics, in simulated time, fault injection.
- :class:`URBackend`: a UR arm (or the loopback simulator) through ur_rtde (imported lazily).
- :class:`Executor`: preflight, streaming, safety checks every cycle, controlled stops.
- :func:`load_plan` / :func:`run_plan`: a plan file's segments in order, gripper in between.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from arm.controller.backend import CB3_PERIOD, E_SERIES_PERIOD, ArmBackend, ArmState, BackendInfo
from arm.controller.errors import BackendUnavailable, ControllerError, NotConnected
from arm.controller.executor import Executor, ExecutorOptions
from arm.controller.faults import Fault, FaultInjection
from arm.controller.plan import Plan, PlanRun, PlanSegment, load_plan, plan_from_dict, run_plan
from arm.controller.plots import plot_execution
from arm.controller.result import ExecutionLog, ExecutionResult, StopInfo, TrackingStats
from arm.controller.safety import CommandGuard, PreflightReport, Workspace, preflight
from arm.controller.simulated import SimOptions, SimulatedArm

if TYPE_CHECKING:
    from arm.controller.ur import URBackend, UROptions

__all__ = [
    "CB3_PERIOD",
    "E_SERIES_PERIOD",
    "ArmBackend",
    "ArmState",
    "BackendInfo",
    "BackendUnavailable",
    "CommandGuard",
    "ControllerError",
    "ExecutionLog",
    "ExecutionResult",
    "Executor",
    "ExecutorOptions",
    "Fault",
    "FaultInjection",
    "NotConnected",
    "Plan",
    "PlanRun",
    "PlanSegment",
    "PreflightReport",
    "SimOptions",
    "SimulatedArm",
    "StopInfo",
    "TrackingStats",
    "URBackend",
    "UROptions",
    "Workspace",
    "load_plan",
    "plan_from_dict",
    "plot_execution",
    "preflight",
    "run_plan",
]


def __getattr__(name: str) -> Any:
    if name in ("URBackend", "UROptions"):
        from arm.controller import ur

        return getattr(ur, name)
    raise AttributeError(f"module 'arm.controller' has no attribute {name!r}")
