"""Work-based planning budgets: the same query gives the same result whatever the load.

A machine slowed many times over is stood in for by a clock that runs fast:
``time.perf_counter`` patched to advance ``SLOW`` times faster than real time, so every
wall-clock limit is reached after 1/SLOW of the work it allows on this machine. With work
budgets (search iterations, shortcut rounds, ...) that changes nothing; each check that the
result is unchanged comes with a control showing that a wall-clock budget under the same clock
does change it (so the comparison can fail).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from planning_cases import Q_GOAL, Q_START, wall_checker

from arm.errors import InvalidInput
from planning.motion import PlannerOptions, plan_motion

SLOW = 40.0  # the patched clock runs this many times faster than real time


@pytest.fixture
def slow_clock(monkeypatch):
    """Patch ``time.perf_counter`` (every planner deadline reads it) to run SLOW times fast."""
    real = time.perf_counter
    t0 = real()
    monkeypatch.setattr(time, "perf_counter", lambda: t0 + SLOW * (real() - t0))


@pytest.fixture(scope="module")
def wall():
    return wall_checker()


@pytest.mark.parametrize("planner", ["spheres", "rrtconnect"])
def test_work_budget_same_path_on_a_slow_clock(wall, planner, request):
    # short extension steps: a search of hundreds of iterations (tens of ms)
    opt = PlannerOptions(planner=planner, seed=3, max_iterations=20000, timeout=1000.0, range=0.05)
    plan_motion(wall, Q_START, Q_GOAL, opt)  # first-call costs out of the timing below
    a = plan_motion(wall, Q_START, Q_GOAL, opt)
    assert a.ok, a.reason
    searched = a.stats["iterations"] if planner == "spheres" else a.stats["ompl"]["iterations"]
    assert searched > 100
    request.getfixturevalue("slow_clock")
    b = plan_motion(wall, Q_START, Q_GOAL, opt)
    assert b.ok and np.array_equal(a.path, b.path)
    assert not a.time_capped and not b.time_capped
    # control: a wall-clock budget of 3 times the real planning time, on the same slow
    # clock, is spent before the search ends (the result then depends on the load)
    timed = plan_motion(wall, Q_START, Q_GOAL, PlannerOptions(planner=planner, seed=3,
                        range=0.05, timeout=3 * a.planning_time_s))  # fmt: skip
    assert timed.time_capped
    assert timed.status == "timeout" or not np.array_equal(timed.path, a.path)


def test_exhausted_search_is_a_value_and_not_time_capped(wall):
    plan = plan_motion(wall, Q_START, Q_GOAL, PlannerOptions(max_iterations=1, timeout=1000.0))
    assert plan.status == "exhausted" and plan.path is None
    assert plan.reason == "no path within 1 search iterations"
    assert not plan.time_capped


def test_safety_cap_is_marked(wall, slow_clock):
    # a cap of 1 ms on the fast clock (25 us of real time): the search cannot finish in it
    plan = plan_motion(wall, Q_START, Q_GOAL, PlannerOptions(max_iterations=20000, timeout=1e-3))
    assert plan.time_capped and plan.status == "timeout"


@pytest.mark.parametrize("value", [0, -5, 2.5, True])
def test_bad_iteration_budgets_are_refused(wall, value):
    with pytest.raises(InvalidInput, match="max_iterations"):
        plan_motion(wall, Q_START, Q_GOAL, PlannerOptions(max_iterations=value))


def _wall_pick_scene():
    """One apple beyond the wall of planning_cases, the home Q_START: joining a bin
    configuration to the ready posture facing the apple needs the planner."""
    from planning.scene import Fruit, Scene

    wall = wall_checker()
    X_BT = wall.arm.fk(Q_GOAL)
    centre = X_BT[:3, 3] + 0.12 * X_BT[:3, 2]
    obstacles = list(wall.scene.obstacles)
    return Scene(obstacles, [Fruit("a", "apple", centre, 0.04)], Q_START, None, "wall-pick")


def _plan(scene, options=None):
    """The plan document of ``scene`` without its timing figures, and the planner queries."""
    import planning.motion as motion
    from arm.model import load_arm
    from planning.picking.plan_io import plan_document
    from planning.picking.planner import plan_fruits

    queries = []
    real = motion.plan_motion

    def counted(*args, **kwargs):
        plan = real(*args, **kwargs)
        queries.append(plan)
        return plan

    motion.plan_motion = counted
    try:
        plan, _ = plan_fruits(load_arm("ur5e"), scene, options=options)
    finally:
        motion.plan_motion = real
    doc = plan_document(plan, arm="ur5e", scene=None)
    for fruit in doc["fruits"]:
        del fruit["planning_time_s"]
    del doc["summary"]["planning_time_s"], doc["summary"]["planning_time_per_fruit_s"]
    return doc, queries


def test_picking_plan_is_the_same_on_a_slow_clock(request):
    import json

    from planning.picking.options import PickOptions

    scene = _wall_pick_scene()
    _plan(scene)  # first-call costs (checkers, kernels) out of the runs compared
    normal, queries = _plan(scene)
    assert normal["fruits"][0]["status"] == "planned"
    assert queries and all(q.stats.get("iterations") for q in queries)  # the planner searched
    request.getfixturevalue("slow_clock")
    slow, _ = _plan(scene)
    assert json.dumps(slow, sort_keys=True) == json.dumps(normal, sort_keys=True)
    assert not normal["fruits"][0]["time_capped"] and normal["summary"]["time_capped"] == 0
    # control: a wall-clock limit the query overruns on the same clock (2 ms: 50 us of real
    # time; 50 ms was 1.25 ms, which the faster planner of session 7 sometimes met) makes that
    # plan's result depend on the load, and the plan says so
    capped, _ = _plan(scene, PickOptions(transit_time_cap=0.002))
    assert capped["fruits"][0]["time_capped"] and capped["summary"]["time_capped"] >= 1
