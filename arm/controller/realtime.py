"""Real-time scheduling of a control loop: SCHED_FIFO for the calling thread, where permitted.

A streamed loop at normal priority shares its core with whatever else runs there (the vision
stack on an onboard computer): the kernel's fair scheduler may let another process finish its
slice before the loop's wake-up runs, a late cycle. Under SCHED_FIFO the loop preempts every
normal process the moment its sleep ends. It needs a privilege (root, ``CAP_SYS_NICE`` or an
``rtprio`` limit in ``/etc/security/limits.conf``); without it the loop runs at normal
priority and the caller is told once.

The executor enters it for its loop only (``ExecutorOptions.rt_priority``): checking a
trajectory before motion is CPU-bound, and a SCHED_FIFO thread that computes starves every
thread of its priority or below on its core, the ur_rtde client's receive threads among
them (they get their own, higher, priority: ``UROptions.rt_priority``).
"""

from __future__ import annotations

import logging
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from arm.errors import InvalidInput

log = logging.getLogger(__name__)

__all__ = ["realtime_scheduling", "set_realtime", "thread_ids", "threads_realtime"]

_told = threading.Event()  # the first refusal is a warning, later ones are logged at debug


def set_realtime(priority: int) -> str:
    """Put the calling thread under SCHED_FIFO at ``priority`` (1..99; 0 leaves it alone).

    Returns:
        what is in effect, for reports: ``"SCHED_FIFO priority N"``, ``"normal scheduling"``
        or ``"normal scheduling (SCHED_FIFO refused)"`` (the process's first refusal is
        logged as a warning).
    """
    if isinstance(priority, bool) or not isinstance(priority, int) or not 0 <= priority <= 99:
        raise InvalidInput("rt_priority", priority, "1..99, or 0 for normal scheduling")
    if priority == 0:
        return "normal scheduling"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, PermissionError, OSError) as error:
        level = logging.DEBUG if _told.is_set() else logging.WARNING
        _told.set()
        log.log(level, "SCHED_FIFO %d refused (%s): normal scheduling", priority, error)
        return "normal scheduling (SCHED_FIFO refused)"
    return f"SCHED_FIFO priority {priority}"


@contextmanager
def realtime_scheduling(priority: int) -> Iterator[str]:
    """:func:`set_realtime` for the block; the thread's previous policy afterwards.

    Yields:
        what is in effect (see :func:`set_realtime`).
    """
    policy = param = None
    if hasattr(os, "sched_getscheduler"):
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    effect = set_realtime(priority)
    try:
        yield effect
    finally:
        if effect.startswith("SCHED_FIFO") and policy is not None:
            os.sched_setscheduler(0, policy, param)


def thread_ids() -> set[int]:
    """The ids of this process's threads now (empty where /proc is not available)."""
    try:
        return {int(task) for task in os.listdir("/proc/self/task")}
    except OSError:
        return set()


def threads_realtime(before: set[int], priority: int) -> int:
    """Put the threads started since ``before`` (:func:`thread_ids`) under SCHED_FIFO at
    ``priority`` (0: nothing); returns how many took it.

    For a client library's own threads (ur_rtde 1.6.5's receive threads stay at normal
    scheduling whatever its ``rt_priority`` argument says, as /proc shows here).
    """
    if not priority:
        return 0
    done = 0
    for tid in thread_ids() - before:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except (AttributeError, PermissionError, OSError) as error:
            level = logging.DEBUG if _told.is_set() else logging.WARNING
            _told.set()
            log.log(level, "SCHED_FIFO %d refused (%s): normal scheduling", priority, error)
            break
        done += 1
    return done
