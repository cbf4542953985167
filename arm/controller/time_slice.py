"""A short EEVDF time slice for a thread at normal priority (Linux >= 6.12, no privilege).

The kernel's fair scheduler (EEVDF, Linux 6.6 on) gives every runnable task a virtual
deadline: its eligible time plus its slice (weighted). Since 6.12 a SCHED_OTHER thread may
ask for its own slice through ``sched_setattr``'s ``sched_runtime`` (clamped to 0.1-100 ms;
``Documentation/scheduler/sched-eevdf.rst``, kernel commit 857b158 "Use sched_attr::
sched_runtime to set request/slice suggestion"). A thread with a short slice gets an earlier
deadline, and a waking task whose slice is shorter than the running one's preempts it (commit
"Allow shorter slices to wakeup-preempt"): a control loop that sleeps to each period's end
then runs at once on waking instead of waiting out a busy process's slice on its core. The
kernel's advice: ask for the thread's CPU time per activation at a high percentile; a
shorter slice costs extra preemptions, a longer one latency.

Python has no ``sched_setattr``; it is called through ``ctypes``. Where the kernel refuses
(older kernels take the call and ignore ``sched_runtime`` for SCHED_OTHER; other systems have
no such call) nothing changes and the caller is told by the returned value, not by a
warning: the loop then runs as before.
"""

from __future__ import annotations

import ctypes
import logging
import math
import os
import platform
from collections.abc import Iterator
from contextlib import contextmanager

from arm.errors import InvalidInput

log = logging.getLogger(__name__)

__all__ = ["DEFAULT_SLICE", "custom_slice", "get_slice", "set_slice", "threads_slice"]

#: [s] the slice the control loops ask for (0.1 ms: the kernel's floor; ``bench controller``)
DEFAULT_SLICE = 0.0001
_LIMITS = (0.0001, 0.1)  # [s] the kernel's clamp
_SYSCALLS = {"x86_64": (314, 315), "aarch64": (274, 275)}  # (sched_setattr, sched_getattr)
_SCHED_OTHER, _SCHED_BATCH = 0, 3


class _SchedAttr(ctypes.Structure):
    """``struct sched_attr`` (SCHED_ATTR_SIZE_VER0, 48 bytes; times in [ns])."""

    _fields_ = [
        ("size", ctypes.c_uint32),
        ("sched_policy", ctypes.c_uint32),
        ("sched_flags", ctypes.c_uint64),
        ("sched_nice", ctypes.c_int32),
        ("sched_priority", ctypes.c_uint32),
        ("sched_runtime", ctypes.c_uint64),
        ("sched_deadline", ctypes.c_uint64),
        ("sched_period", ctypes.c_uint64),
    ]


def _libc():
    numbers = _SYSCALLS.get(platform.machine())
    if numbers is None or not hasattr(os, "sched_setaffinity"):
        return None, None
    try:
        return ctypes.CDLL(None, use_errno=True), numbers
    except OSError:
        return None, None


_LIBC, _NUMBERS = _libc()


def _get_attr(tid: int) -> _SchedAttr | None:
    if _LIBC is None:
        return None
    attr = _SchedAttr()
    if _LIBC.syscall(_NUMBERS[1], tid, ctypes.byref(attr), ctypes.sizeof(attr), 0) != 0:
        return None
    return attr


def get_slice(tid: int = 0) -> float | None:
    """The thread's slice [s] (its own or the kernel's default: the kernel does not say
    which), or None where it cannot be read or the thread is not under a fair policy
    (SCHED_OTHER / SCHED_BATCH).

    Args:
        tid: native thread id (0: the calling thread).
    """
    attr = _get_attr(tid)
    if attr is None or attr.sched_policy not in (_SCHED_OTHER, _SCHED_BATCH):
        return None
    return attr.sched_runtime * 1e-9


def set_slice(seconds: float, tid: int = 0) -> float | None:
    """Ask the kernel for a ``seconds`` slice for thread ``tid`` (0: the caller), keeping
    its policy and nice value; 0 restores the kernel's default.

    Returns:
        the slice now in effect [s] as the kernel reads it back, or None when the thread is
        not under a fair policy or the kernel refused or ignored it.
    """
    if not (isinstance(seconds, int | float) and math.isfinite(seconds)) or not (
        seconds == 0 or _LIMITS[0] <= seconds <= _LIMITS[1]
    ):
        raise InvalidInput("slice", seconds, "0 (the kernel's default) or 0.0001..0.1 [s]")
    attr = _get_attr(tid)
    if attr is None or attr.sched_policy not in (_SCHED_OTHER, _SCHED_BATCH):
        return None
    want = int(round(seconds * 1e9))
    attr.size = ctypes.sizeof(attr)
    attr.sched_flags = 0
    attr.sched_runtime = want
    if _LIBC.syscall(_NUMBERS[0], tid, ctypes.byref(attr), 0) != 0:
        log.debug("sched_setattr refused: %s", os.strerror(ctypes.get_errno()))
        return None
    now = get_slice(tid)
    if now is None or (want and abs(now * 1e9 - want) > 1000):
        return None  # a kernel before 6.12 takes the call and keeps its own slice
    return now


@contextmanager
def custom_slice(seconds: float) -> Iterator[str]:
    """:func:`set_slice` for the calling thread inside the block, the kernel's default after
    (a loop thread has no slice of its own before).

    Yields:
        what is in effect, for reports: ``"EEVDF slice 0.10 ms"``, ``"default slice"``
        (``seconds`` 0, or a real-time policy) or ``"default slice (custom slice refused)"``.
    """
    before = get_slice()
    applied = set_slice(seconds) if seconds and before is not None else None
    if applied:
        effect = f"EEVDF slice {applied * 1e3:.2f} ms"
    elif seconds and before is not None:
        effect = "default slice (custom slice refused)"
    else:
        effect = "default slice"
    try:
        yield effect
    finally:
        if applied:
            set_slice(0)


def threads_slice(tids, seconds: float) -> int:
    """Give each thread of ``tids`` (native ids of this process) a ``seconds`` slice; returns
    how many took it (threads under a real-time policy keep theirs)."""
    if not seconds:
        return 0
    return sum(bool(set_slice(seconds, tid)) for tid in tids)
