"""Re-checking a plan file's segments, stage by stage (bench and tests).

A plan segment is one stage's motion, or several stages joined at speed (its ``stages``
field, :func:`planning.picking.plan_io.joined_segment`; the records of
:mod:`arm.plan_document`). Each stage's span is held to its own
rules: transits (toppra: velocity and acceleration limits) are verified without the jerk
limit, Cartesian stages with it; the collision re-check of a span ignores only that stage's
``allowed`` names and attaches the held fruit only where that stage holds one, and lets the
gripper and held fruit push into soft bodies only where :func:`soft_allowed` says so.
"""

from __future__ import annotations

from arm.limits import JointLimits
from arm.plan_document import PlanSegment, StageSpan, read_segment
from arm.trajectory import Trajectory, verify_trajectory

#: Stages timed by toppra (no jerk limit).
TOPPRA_STAGES = ("transit", "place")
#: Relative tolerance of the TCP speed cap in :func:`soft_allowed` (rounding of the timing).
SPEED_TOLERANCE = 1e-3


def soft_allowed(arm, name: str, traj: Trajectory, t0: float, t1: float) -> bool:
    """Whether the span [t0, t1] [s] of ``traj`` named ``name`` may push into soft bodies: a
    soft-contact stage (:data:`planning.contact.SOFT_STAGES`) whose TCP speed stays at or
    below :data:`planning.contact.SOFT_SPEED_CAP` (sampled at 500 Hz); else it is held to
    clearance from everything (the rule of the planner, of ``execute`` and of the bench)."""
    import numpy as np

    from planning.contact import SOFT_SPEED_CAP, SOFT_STAGES
    from planning.picking.soft_contacts import tcp_speeds

    if name not in SOFT_STAGES:
        return False
    times = np.linspace(t0, t1, max(2, int(np.ceil((t1 - t0) * 500.0)) + 1))
    sample = traj.sample(times)
    speed = tcp_speeds(arm, sample.q, sample.qd)
    return bool(np.max(speed) <= SOFT_SPEED_CAP * (1.0 + SPEED_TOLERANCE))


def stage_spans(segment: dict | PlanSegment) -> list[tuple[StageSpan, Trajectory]]:
    """Each stage span of a plan segment (one span for a segment of one stage) with its part
    of the motion (times from 0 [s])."""
    if not isinstance(segment, PlanSegment):
        segment = read_segment(segment)
    return [(span, segment.span_trajectory(span)) for span in segment.spans()]


def verify_segment(
    segment: dict | PlanSegment, limits: JointLimits, *, rate_hz: float = 1000.0
) -> list[str]:
    """Verifier failures of a plan segment (empty when it passes).

    The whole segment is verified (without jerk when a toppra stage is in it), and each
    Cartesian stage's span again with its jerk limit.
    """
    if not isinstance(segment, PlanSegment):
        segment = read_segment(segment)
    spans = stage_spans(segment)
    toppra = any(span.name in TOPPRA_STAGES for span, _ in spans)
    reasons = []
    report = verify_trajectory(
        segment.trajectory, limits, rate_hz=rate_hz, check_jerk=not toppra
    )
    if not report.ok:
        reasons += [f"{segment.name}: {r}" for r in report.reasons]
    if len(spans) > 1:
        for span, traj in spans:
            if span.name in TOPPRA_STAGES:
                continue
            report = verify_trajectory(traj, limits, rate_hz=rate_hz, check_jerk=True)
            if not report.ok:
                reasons += [f"{span.name}: {r}" for r in report.reasons]
    return reasons
