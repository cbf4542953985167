"""``bench controller``: what held each late cycle up, measured beside the executor.

:class:`RunQueueProbe` records, at each cycle start, the loop thread's run-queue delay
(``/proc/thread-self/schedstat``, second field: time runnable but waiting for a CPU [ns]; a
3 us read, outside the executor's own CPU figure); :class:`ProbedArm` is the simulated arm
that records it, :func:`probe_backend` wraps any backend. A late cycle whose run-queue delay
grew by ``WAITED`` or more waited for another process on its core (what SCHED_FIFO, a shorter
slice or fewer processes would cure); one that did not was held up without waiting for the
CPU inside this guest: the hypervisor taking the virtual CPU, or the kernel, which no policy
inside the guest removes.
"""

from __future__ import annotations

import os

import numpy as np

from arm.controller import SimulatedArm

#: [s] a late cycle that waited this long on the run queue waited for another process
WAITED = 0.0005
SCHEDSTAT = "/proc/thread-self/schedstat"


class RunQueueProbe:
    """Records each cycle's start and the loop thread's run-queue delay so far.

    Args:
        capacity: cycles recorded (later ones are not).
    """

    def __init__(self, capacity: int):
        self._fd = os.open(SCHEDSTAT, os.O_RDONLY) if os.path.exists(SCHEDSTAT) else None
        self.probing = self._fd is not None
        self.starts = np.zeros(capacity)
        self.waits = np.zeros(capacity)
        self.n = 0

    def record(self, t: float) -> None:
        """A cycle started at ``t`` [s] (called on the loop's thread)."""
        if self.n < self.starts.size:
            self.starts[self.n] = t
            if self._fd is not None:
                self.waits[self.n] = int(os.pread(self._fd, 128, 0).split()[1]) * 1e-9
            self.n += 1

    def reset(self) -> None:
        """Forget the cycles recorded (a new run)."""
        self.n = 0

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def late_causes(
        self, period: float, late_factor: float = 1.5, cycles: int | None = None
    ) -> dict:
        """Late cycles (longer than ``late_factor`` periods) by cause: ``waited`` for another
        process on the core, or ``held`` without waiting (the machine); None when the
        run-queue delay is not available (not Linux). ``cycles``: only the first ones (the
        tracking cycles, not those that followed a stop)."""
        if not self.probing:
            return {"waited": None, "held": None}
        n = self.n if cycles is None else min(self.n, cycles)
        # the executor does not judge its first cycles (watchdog_grace: 2): neither here
        dt = np.diff(self.starts[:n])[1:]
        wait = np.diff(self.waits[:n])[1:]
        late = dt > late_factor * period
        waited = int(np.sum(late & (wait >= WAITED)))
        return {"waited": waited, "held": int(np.sum(late)) - waited}


def probe_backend(backend, capacity: int) -> RunQueueProbe:
    """Record every cycle start of ``backend`` (its ``init_period``) in a new probe."""
    probe = RunQueueProbe(capacity)
    inner = backend.init_period

    def init_period() -> float:
        t = inner()
        probe.record(t)
        return t

    backend.init_period = init_period
    return probe


class ProbedArm(SimulatedArm):
    """A :class:`SimulatedArm` that records each cycle's start and run-queue delay
    (:class:`RunQueueProbe`).

    Args:
        capacity: cycles recorded (later ones are not).
        *args, **kwargs: as :class:`SimulatedArm`.
    """

    def __init__(self, *args, capacity: int, **kwargs):
        super().__init__(*args, **kwargs)
        self.probe = RunQueueProbe(capacity)

    def init_period(self) -> float:
        t = super().init_period()
        self.probe.record(t)
        return t

    def close(self) -> None:
        super().close()
        self.probe.close()

    def late_causes(self, period: float, late_factor: float = 1.5) -> dict:
        """:meth:`RunQueueProbe.late_causes` of this arm's cycles."""
        return self.probe.late_causes(period, late_factor)
