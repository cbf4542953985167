"""How many late control cycles a streamed UR execution tolerates, and which one stops it.

What a late PC cycle does to a UR arm (ur_rtde's control script, UR_PROTOCOL.md): the script's
servo thread calls ``servoj(servo_target, t=period, ...)`` in a loop, once per controller
cycle, on whatever target the PC last wrote. A PC cycle that comes late therefore leaves the
previous target in place for the controller cycles it missed (the arm's target pauses on the
checked trajectory), and the next target is the row for the time it is sent (the executor
looks rows up by the wall clock): the target jumps ahead along the trajectory by the late
cycle's length. Nothing leaves the checked trajectory's samples; what a late cycle costs is
a pause and a jump of the target, which the tracking checks bound, and the arm's own RTDE
watchdog (10 Hz by default) stops the script when the PC stays silent for 100 ms.

So a late cycle is tolerated when the jump it makes is short: at most ``limit`` [s] of the
trajectory (10 ms by default, the spacing at which the pre-execution collision proof samples
the trajectory, so the arm's target moves between two rows no further apart than the proof's
own samples). A longer cycle stops the arm at once. And a PC that keeps missing its cycles is
not fit to stream: more than ``count`` late cycles within any ``window`` [s] stop the arm too
(5 in 1 s by default: 1% of the cycles at 500 Hz). ``count = 0`` is the strict watchdog: the
first late cycle stops.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["LateBudget"]


class LateBudget:
    """Judges each cycle's length (see the module docstring).

    Args:
        period: control period [s].
        late_factor: a cycle longer than ``late_factor`` periods is late.
        limit: the longest late cycle tolerated [s] (at least ``late_factor`` periods).
        count: late cycles tolerated within ``window``; one more stops.
        window: the sliding window [s].

    Attributes:
        late: late cycles so far.
    """

    def __init__(self, period: float, late_factor: float, limit: float, count: int, window: float):
        self.period = period
        self.late_after = late_factor * period
        self.limit = max(limit, self.late_after)
        self.count = count
        self.window = window
        self.late = 0
        # late cycles start more than late_after apart, so no more than this many fit in a
        # window: a larger count can never be reached (a relaxed budget, 10**9, allocated
        # 8 GB here and took a minute before the first cycle)
        fit = int(window / self.late_after) + 1
        self._counting = count < fit
        # the last count + 1 late cycles' times
        self._times = np.full(count + 1 if self._counting else 1, -math.inf)
        self._next = 0

    def judge(self, t: float, cycle_dt: float, work: float = math.nan) -> str | None:
        """Count the cycle that started at ``t`` [s] after ``cycle_dt`` [s]; the reason to
        stop, or None. ``work`` [s] is the loop's own CPU time in the cycle before (the reason
        says it: a late cycle whose work was short was held up from outside the loop)."""
        if not cycle_dt > self.late_after:
            return None
        self.late += 1
        times, i = self._times, self._next
        times[i] = t
        i = i + 1 if i + 1 < times.size else 0
        self._next = i
        ms, period_ms = cycle_dt * 1e3, self.period * 1e3
        own = "" if math.isnan(work) else f"; the loop's own work {work * 1e3:.2f} ms of it"
        if cycle_dt > self.limit or self.count == 0:
            return (
                f"control cycle took {ms:.2f} ms (period {period_ms:.2f} ms, longest tolerated "
                f"{self.limit * 1e3 if self.count else self.late_after * 1e3:.1f} ms{own}): "
                "watchdog stop"
            )
        if self._counting and t - times[i] < self.window:  # times[i]: the oldest of count + 1
            return (
                f"{self.count + 1} late cycles within {self.window:g} s (the last {ms:.2f} ms, "
                f"period {period_ms:.2f} ms{own}; {self.count} tolerated): watchdog stop"
            )
        return None
