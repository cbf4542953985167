"""The picking stages' access to the planners of :mod:`planning`: joint-space transits
(:func:`planning.motion.plan_motion`) and certified TCP lines
(:func:`planning.cartesian.cartesian_path`), as :class:`Motion` results."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

log = logging.getLogger(__name__)


@dataclass
class Motion:
    """A geometric path or why not: status ``ok`` or another planner status, reason, path;
    ``time_capped``: the planner ran past its wall-clock safety cap (the result may depend on
    the machine's load)."""

    status: str
    reason: str = ""
    path: np.ndarray | None = None
    time_capped: bool = False


def transit_path(
    checker,
    q_from: np.ndarray,
    goal: np.ndarray,
    *,
    iterations: int,
    time_cap: float,
    planner: str | None = None,
) -> Motion:
    """A collision-free joint path from ``q_from`` to ``goal`` (6,) or a goal set (M, 6).

    ``iterations``: the planner's work budget (search iterations; the same query gives the
    same path whatever the load); ``time_cap``: its wall-clock safety cap [s].
    ``planner``: a :class:`planning.motion.PlannerOptions` planner name (None: its default).
    """
    from planning.motion import PlannerOptions, plan_motion

    options = PlannerOptions(timeout=time_cap, max_iterations=iterations)
    if planner is not None:
        options = PlannerOptions(timeout=time_cap, max_iterations=iterations, planner=planner)
    plan = plan_motion(checker, q_from, goal, options=options)
    path = None if plan.path is None else np.asarray(plan.path)
    return Motion(plan.status, plan.reason, path, plan.time_capped)


def line_path(checker, q_from: np.ndarray, X_BT_goal: np.ndarray, *, step: float) -> Motion:
    """Joint waypoints moving the TCP on the straight line to ``X_BT_goal`` (4x4)."""
    from planning.cartesian import cartesian_path

    plan = cartesian_path(checker, q_from, X_BT_goal, step=step)
    if plan.status == "no_solution" and "joint jump" in plan.reason:
        # near a wrist singularity a TCP step needs a large joint step: finer steps keep the
        # IK on its branch (the joint-step bound of the line follower holds per waypoint)
        plan = cartesian_path(checker, q_from, X_BT_goal, step=step / 4)
    return Motion(plan.status, plan.reason, None if plan.path is None else np.asarray(plan.path))
