"""Busy processes that load one CPU core, for measuring the control loop on a loaded computer.

Each process spins in a pure-Python loop at normal priority, pinned to the given core, until it
is stopped: what a vision stack or any other CPU-bound job next to the executor does to it.

Each runs in a session of its own, as another program does. With the kernel's autogroups
(``CONFIG_SCHED_AUTOGROUP``, on in most distributions' kernels) the fair scheduler first shares
a core between sessions, then among a session's tasks; a busy child left in the executor's own
session competes inside the executor's group, where the loop's wake-ups did not preempt it
(measured here, Linux 6.18: 58-69% late cycles beside one such child whatever the loop's
slice, 5-8% beside one in its own session with a 0.1 ms slice).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from contextlib import contextmanager

from arm.errors import InvalidInput


def _spin(core: int | None) -> None:
    if hasattr(os, "setsid"):
        os.setsid()  # another program's session (module docstring)
    if core is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {core})
    x = 0
    while True:
        x = (x + 1) & 0xFFFF


@contextmanager
def busy_processes(count: int, core: int | None):
    """Run ``count`` busy processes pinned to ``core`` (None: not pinned) inside the block.

    Yields:
        the process ids.
    """
    if isinstance(count, bool) or not isinstance(count, int) or not 0 <= count <= 16:
        raise InvalidInput("load", count, "a number of busy processes in 0..16")
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_spin, args=(core,), daemon=True) for _ in range(count)]
    for p in procs:
        p.start()
    try:
        yield [p.pid for p in procs]
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.join(timeout=5.0)
