"""``bench controller``: what held each late cycle up, measured beside the executor.

:class:`ProbedArm` is the simulated arm whose cycle start (``init_period``) also records the
loop thread's run-queue delay (``/proc/thread-self/schedstat``, second field: time runnable
but waiting for a CPU [ns]; a 3 us read, outside the executor's own CPU figure). A late cycle
whose run-queue delay grew by ``WAITED`` or more waited for another process on its core (what
SCHED_FIFO or fewer processes would cure); one that did not was held up without waiting for
the CPU inside this guest: the hypervisor taking the virtual CPU, or the kernel, which no
policy inside the guest removes.
"""

from __future__ import annotations

import os

import numpy as np

from arm.controller import SimulatedArm

#: [s] a late cycle that waited this long on the run queue waited for another process
WAITED = 0.0005
SCHEDSTAT = "/proc/thread-self/schedstat"


class ProbedArm(SimulatedArm):
    """A :class:`SimulatedArm` that records each cycle's start and run-queue delay.

    Args:
        capacity: cycles recorded (later ones are not).
        *args, **kwargs: as :class:`SimulatedArm`.
    """

    def __init__(self, *args, capacity: int, **kwargs):
        super().__init__(*args, **kwargs)
        self._fd = os.open(SCHEDSTAT, os.O_RDONLY) if os.path.exists(SCHEDSTAT) else None
        self.probing = self._fd is not None
        self.starts = np.zeros(capacity)
        self.waits = np.zeros(capacity)
        self.n = 0

    def init_period(self) -> float:
        t = super().init_period()
        if self.n < self.starts.size:
            self.starts[self.n] = t
            if self._fd is not None:
                self.waits[self.n] = int(os.pread(self._fd, 128, 0).split()[1]) * 1e-9
            self.n += 1
        return t

    def close(self) -> None:
        super().close()
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def late_causes(self, period: float, late_factor: float = 1.5) -> dict:
        """Late cycles (longer than ``late_factor`` periods) by cause: ``waited`` for another
        process on the core, or ``held`` without waiting (the machine); None when the
        run-queue delay is not available (not Linux)."""
        # the executor does not judge its first cycles (watchdog_grace: 2): neither here
        dt = np.diff(self.starts[: self.n])[1:]
        wait = np.diff(self.waits[: self.n])[1:]
        late = dt > late_factor * period
        if not self.probing:
            return {"waited": None, "held": None}
        waited = int(np.sum(late & (wait >= WAITED)))
        return {"waited": waited, "held": int(np.sum(late)) - waited}
