"""The whole plan on one clock: every planned fruit's motions and gripper actions in pick
order, so a slider time t [s] gives the arm's joints, the stage, and which fruit is held.

Segments run back to back in pick order, each followed by its gripper action (the plan's
``gripper.close_time_s`` / ``open_time_s``) with the arm at rest, as the executor runs them.
A fruit is on the tree until the first motion that holds it (``attached``), held while
motions hold it, and in the bin after the last one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arm.plan_document import GripperAction, PlanDocument
from arm.trajectory import Trajectory


@dataclass(frozen=True)
class Span:
    """One piece of the timeline.

    Attributes:
        fruit: id of the fruit being picked.
        stage: stage name shown (``approach``; ``grasp`` / ``release`` for gripper actions).
        t0, t1: global start and end [s].
        trajectory: the motion (local time from ``offset``), or None for a gripper action.
        offset: local time [s] of the trajectory at ``t0``.
        q_hold: joints [rad] held during a gripper action, shape (dof,).
        attached: ids of fruits held during the span.
    """

    fruit: str
    stage: str
    t0: float
    t1: float
    trajectory: Trajectory | None
    offset: float
    q_hold: np.ndarray
    attached: tuple[str, ...]


class Timeline:
    """Spans of a plan laid end to end from t = 0.

    Args:
        plan: the plan; only planned fruits with motions contribute.
        q_rest: joints [rad] (dof,) shown when the plan has no motion (default zeros).
    """

    def __init__(self, plan: PlanDocument, q_rest: np.ndarray | None = None):
        spans: list[Span] = []
        t = 0.0
        for fruit in plan.picked_order():
            for seg in fruit.segments:
                traj = seg.trajectory
                for span in seg.spans():  # within [0, duration]: the plan reader checks it
                    a, b = span.t0, span.t1
                    spans.append(
                        Span(fruit.id, span.name, t + a, t + b, traj, a, traj.q_end, seg.attached)
                    )
                t += traj.duration
                if seg.gripper is not None:
                    dwell = plan.gripper_times[seg.gripper]
                    stage = "grasp" if seg.gripper == GripperAction.CLOSE else "release"
                    spans.append(Span(fruit.id, stage, t, t + dwell, None, 0.0, traj.q_end, ()))
                    t += dwell
        self.spans = spans
        self.duration = t
        self._starts = np.array([s.t0 for s in spans])
        if spans:
            self._q_rest = spans[0].trajectory.q_start
        else:
            self._q_rest = np.zeros(6) if q_rest is None else np.asarray(q_rest, float)
        self._held: dict[str, tuple[float, float]] = {}
        for s in spans:
            for fid in s.attached:
                lo, hi = self._held.get(fid, (s.t0, s.t1))
                self._held[fid] = (min(lo, s.t0), max(hi, s.t1))

    def span_at(self, t: float) -> Span | None:
        """The span running at ``t`` [s] (the last one after the end), None without spans."""
        if not self.spans:
            return None
        k = int(np.searchsorted(self._starts, t, side="right")) - 1
        return self.spans[max(0, min(k, len(self.spans) - 1))]

    def q_at(self, t: float) -> np.ndarray:
        """Joint positions [rad] (dof,) at ``t`` [s], clamped to [0, duration]."""
        span = self.span_at(t)
        if span is None:
            return self._q_rest.copy()
        if span.trajectory is None:
            return span.q_hold.copy()
        local = span.offset + min(max(t, span.t0), span.t1) - span.t0
        return span.trajectory.sample(local).q

    def q_batch(self, times: np.ndarray) -> np.ndarray:
        """Joint positions [rad] (N, dof) at ``times`` [s] (N,)."""
        return np.array([self.q_at(float(t)) for t in np.asarray(times, float)])

    def held_span(self, fruit_id: str) -> tuple[float, float] | None:
        """(first, last) time [s] the fruit is held, None when it is never held."""
        return self._held.get(fruit_id)

    def fruit_state(self, fruit_id: str, t: float) -> str:
        """``tree``, ``held`` or ``bin`` at ``t`` [s]."""
        span = self._held.get(fruit_id)
        if span is None or t < span[0]:
            return "tree"
        return "held" if t <= span[1] else "bin"

    def fruit_start(self, fruit_id: str) -> float | None:
        """Time [s] the pick of ``fruit_id`` starts, None when it is not picked."""
        for s in self.spans:
            if s.fruit == fruit_id:
                return s.t0
        return None
