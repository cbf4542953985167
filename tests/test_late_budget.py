"""The late-cycle budget (``arm.controller.late_budget``): the (count + 1)-th late cycle within
the window stops, older ones do not count, and a budget relaxed to a count no window can hold
(the benchmark's 10**9) costs no memory."""

from __future__ import annotations

import tracemalloc

from arm.controller.late_budget import LateBudget

PERIOD = 0.002


def test_the_sixth_late_cycle_within_a_second_stops():
    budget = LateBudget(PERIOD, 1.5, 0.010, 5, 1.0)
    reasons = [budget.judge(0.1 * i, 0.004) for i in range(6)]
    assert reasons[:5] == [None] * 5
    assert "6 late cycles within 1 s" in reasons[5]
    assert budget.late == 6


def test_late_cycles_further_apart_than_the_window_never_stop():
    budget = LateBudget(PERIOD, 1.5, 0.010, 5, 1.0)
    assert all(budget.judge(0.21 * i, 0.004) is None for i in range(50))
    assert budget.judge(20.0, 0.011).startswith("control cycle took 11.00 ms")  # too long


def test_a_count_no_window_can_hold_never_stops_and_allocates_nothing():
    tracemalloc.start()
    try:
        budget = LateBudget(PERIOD, 1.5, 1e9, 10**9, 1.0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 100_000  # [bytes]; a ring of 10**9 + 1 times was 8 GB
    # a late cycle every 3.01 ms, the most a second can hold: none stops
    assert all(budget.judge(0.00301 * i, 0.00301) is None for i in range(2000))
    assert budget.late == 2000
