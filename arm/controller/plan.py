"""Running a plan file: every planned fruit's segments in order, the gripper between them.

The plan document and its reader are :mod:`arm.plan_document` (the contract with the
planner); this module runs one. Fruits run in ``order``; only ``planned`` fruits have motion.
A segment with ``gripper: close | open`` is followed by that gripper action (the plan's
``gripper.close_time_s`` / ``open_time_s``, default 0.3 s). Execution stops at the first
segment that does not complete.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from arm.controller.executor import Executor
from arm.controller.result import (
    CycleStats,
    ExecutionLog,
    ExecutionResult,
    ExecutionStatus,
    TrackingStats,
)
from arm.controller.safety import CollisionCheck
from arm.errors import FileFormatError
from arm.io.read import load_json
from arm.plan_document import (
    GripperAction,
    PlanSegment,
    StageSpan,
    gripper_times,
    read_plan_document,
)

__all__ = [
    "Plan",
    "PlanProgress",
    "PlanRun",
    "PlanSegment",
    "StageSpan",
    "gripper_times",
    "load_plan",
    "merge_results",
    "plan_from_dict",
    "run_plan",
]


@dataclass(frozen=True)
class Plan:
    """A plan as the executor runs it.

    Attributes:
        arm: the arm the plan was made for (name or path), or None.
        scene: the scene file the plan refers to, or None.
        segments: the motions in execution order.
        gripper_times: seconds for ``close`` and ``open``.
        document: the parsed JSON.
        path: the file read.
    """

    arm: str | None
    scene: str | None
    segments: tuple[PlanSegment, ...]
    gripper_times: dict[str, float] = field(default_factory=dict)
    document: dict = field(default_factory=dict, repr=False)
    path: Path | None = None

    @property
    def q_start(self) -> np.ndarray:
        """Where the first segment starts [rad]."""
        return self.segments[0].trajectory.q_start

    @property
    def duration(self) -> float:
        """Total motion time [s] (gripper actions excluded)."""
        return float(sum(s.trajectory.duration for s in self.segments))


def plan_from_dict(doc: Any, *, path: Path | None = None) -> Plan:
    """Build a :class:`Plan` from a plan mapping or a bare trajectory mapping
    (:func:`arm.plan_document.read_plan_document`); FileFormatError when nothing is to run."""
    where = str(path) if path else "plan"
    document = read_plan_document(doc, where=where, path=path)
    segments = document.segments_to_run()
    if not segments:
        raise FileFormatError(where, "no planned fruit with segments", "at least one motion")
    return Plan(document.arm, document.scene, segments, document.gripper_times, doc, path)


def load_plan(path: str | Path) -> Plan:
    """Read a plan JSON or a bare trajectory JSON file."""
    path = Path(path)
    doc = load_json(path, "plan", expected="a plan or trajectory JSON")
    return plan_from_dict(doc, path=path)


@dataclass(frozen=True)
class PlanRun:
    """The outcome of running a plan.

    Attributes:
        result: everything merged (log on one time axis, stats over all segments).
        segments: one result per segment run, in order.
        names: ``fruit/segment`` per result.
    """

    result: ExecutionResult
    segments: tuple[ExecutionResult, ...]
    names: tuple[str, ...]


@dataclass
class PlanProgress:
    """How far a :func:`run_plan` got: for a handler that reports while the run is stuck in
    a backend call (:mod:`arm.controller.call_watchdog`).

    Attributes:
        results: the executions finished so far, in order.
        names: ``fruit/segment`` per result.
        current: the segment (or ``segment:gripper`` action) under way, or "".
        run: the whole run once :func:`run_plan` returns, else None.
    """

    results: list[ExecutionResult] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    current: str = ""
    run: PlanRun | None = None

    def abandoned(self, executor: Executor, kind: str, message: str) -> PlanRun:
        """The run ended now by a fault ``kind`` / ``message``: the finished executions and
        the one under way (its log so far) merged, the fault last."""
        if self.run is not None and not self.current:
            results, names = list(self.run.segments), list(self.run.names)
        else:
            results, names = list(self.results), list(self.names)
        results.append(executor.snapshot(kind, message))
        names.append(self.current or "after the run")
        return PlanRun(merge_results(results, names), tuple(results), tuple(names))


def run_plan(
    executor: Executor,
    plan: Plan,
    *,
    collision_for: Callable[[PlanSegment], CollisionCheck | None] | None = None,
    progress: PlanProgress | None = None,
) -> PlanRun:
    """Execute every segment of ``plan`` (see the module docstring).

    Args:
        executor: the executor (with its backend).
        plan: the plan.
        collision_for: the collision check for a segment, or None for no check.
        progress: filled as the run goes (see :class:`PlanProgress`).
    """
    progress = PlanProgress() if progress is None else progress
    results, names = progress.results, progress.names
    for segment in plan.segments:
        check = collision_for(segment) if collision_for is not None else None
        progress.current = f"{segment.fruit}/{segment.name}" if segment.fruit else segment.name
        result = executor.execute(segment.trajectory, collision_check=check)
        results.append(result)
        names.append(progress.current)
        progress.current = ""
        if not result.ok:
            break
        if segment.gripper is not None:
            progress.current = f"{names[-1]}:gripper"
            try:
                executor.backend.set_gripper(
                    segment.gripper == GripperAction.CLOSE,
                    duration=plan.gripper_times[segment.gripper],
                )
            except Exception as error:  # noqa: BLE001 - a backend failure is a fault
                detail = " ".join(str(error).split()) or type(error).__name__
                results.append(executor.fail(f"gripper {segment.gripper} failed: {detail}"))
                names.append(f"{names[-1]}:gripper")
                break
            finally:
                progress.current = ""
    progress.run = PlanRun(merge_results(results, names), tuple(results), tuple(names))
    return progress.run


def merge_results(results: list[ExecutionResult], names: list[str]) -> ExecutionResult:
    """One result for consecutive executions: logs joined on one time axis."""
    last = results[-1]
    logs = [r.log for r in results if r.log is not None and len(r.log)]
    if not logs:
        return last
    offset, parts = 0.0, []
    for log in logs:
        parts.append(replace(log, t=log.t - log.t[0] + offset))
        offset = parts[-1].t[-1] + (log.t[1] - log.t[0] if len(log) > 1 else 0.0)
    merged = ExecutionLog(
        **{
            name: np.concatenate([getattr(p, name) for p in parts])
            for name in ExecutionLog.__dataclass_fields__
        }
    )
    cycles = CycleStats.from_log(merged, last.cycles.period, sum(r.cycles.late for r in results))
    faults = tuple(f for r in results for f in r.faults)
    status = last.status
    reason = (
        f"{len(results)} segment{'s' if len(results) != 1 else ''} ran to the end"
        if status == ExecutionStatus.COMPLETED
        else f"segment {names[-1]}: {last.reason}"
    )
    return ExecutionResult(
        status=status,
        reason=reason,
        backend=last.backend,
        duration=float(sum(r.duration for r in results)),
        tracking=TrackingStats.from_log(merged),
        faults=faults,
        cycles=cycles,
        stop=last.stop,
        preflight=last.preflight,
        log=merged,
    )
