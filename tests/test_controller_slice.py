"""The control loop's EEVDF time slice (``arm.controller.time_slice``): what the kernel reports
for the thread (``/proc/thread-self/sched``'s ``se.slice``, read independently of the
``sched_getattr`` call the module uses), restored after the loop, refused values named.

Skipped where the kernel has no per-task slice (before Linux 6.12, or not Linux).
"""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest

from arm.controller import Executor, ExecutorOptions, SimOptions, SimulatedArm
from arm.controller.demo_motion import quintic_duration, quintic_segment
from arm.controller.time_slice import DEFAULT_SLICE, custom_slice, set_slice, threads_slice
from arm.errors import InvalidInput
from arm.model import load_arm

HOME = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])


def _proc_slice(tid: int | None = None) -> float | None:
    """se.slice [s] of a thread of this process, from /proc (None: not shown)."""
    path = "/proc/thread-self/sched" if tid is None else f"/proc/self/task/{tid}/sched"
    try:
        with open(path) as f:
            for line in f:
                if line.startswith("se.slice"):
                    return int(line.split(":")[1]) * 1e-9
    except OSError:
        return None
    return None


def _supported() -> bool:
    default = _proc_slice()
    if default is None or set_slice(0.0005) is None:
        return False
    set_slice(0)
    return True


pytestmark = pytest.mark.skipif(not _supported(), reason="no per-task EEVDF slice here")


def test_the_kernel_reports_the_slice_asked_for_and_the_default_after():
    default = _proc_slice()
    assert set_slice(0.0003) == pytest.approx(0.0003)
    assert _proc_slice() == pytest.approx(0.0003)
    assert set_slice(0) == pytest.approx(default)
    assert _proc_slice() == pytest.approx(default)


def test_the_policy_and_nice_value_are_kept():
    nice = os.getpriority(os.PRIO_PROCESS, 0)
    set_slice(0.0002)
    try:
        assert os.sched_getscheduler(0) == os.SCHED_OTHER
        assert os.getpriority(os.PRIO_PROCESS, 0) == nice
    finally:
        set_slice(0)


def test_custom_slice_holds_for_the_block_only():
    default = _proc_slice()
    with custom_slice(0.0001) as effect:
        assert effect == "EEVDF slice 0.10 ms"
        assert _proc_slice() == pytest.approx(0.0001)
    assert _proc_slice() == pytest.approx(default)
    with custom_slice(0) as effect:
        assert effect == "default slice"
        assert _proc_slice() == pytest.approx(default)


def test_threads_slice_sets_other_threads_by_id():
    started, done = threading.Event(), threading.Event()
    tid = []

    def idle():
        tid.append(threading.get_native_id())
        started.set()
        done.wait(10)

    thread = threading.Thread(target=idle)
    thread.start()
    started.wait(10)
    try:
        assert threads_slice(tid, 0.0004) == 1
        assert _proc_slice(tid[0]) == pytest.approx(0.0004)
        assert _proc_slice() != pytest.approx(0.0004)  # the caller's own is untouched
    finally:
        done.set()
        thread.join()


@pytest.mark.parametrize("bad", [-0.001, 0.00005, 0.2, float("nan"), "0.1"])
def test_refused_slices_name_the_field(bad):
    with pytest.raises(InvalidInput, match="slice"):
        set_slice(bad)
    with pytest.raises(InvalidInput, match="executor.slice"):
        ExecutorOptions(slice=bad)


def test_the_loop_and_only_the_loop_runs_with_the_slice():
    arm = load_arm("ur5e")
    seen = []

    class Watched(SimulatedArm):
        def init_period(self):
            seen.append(_proc_slice())
            return super().init_period()

    default = _proc_slice()
    q_b = HOME + 0.2
    traj = quintic_segment(HOME, q_b, quintic_duration(q_b - HOME, arm.limits, 0.9))
    sim = Watched(arm, q0=HOME, options=SimOptions(mode="kinematic"))
    result = Executor(sim, arm).execute(traj)
    assert result.status == "completed", result.reason
    assert seen and all(s == pytest.approx(DEFAULT_SLICE) for s in seen)  # every cycle
    assert _proc_slice() == pytest.approx(default)  # the thread's own slice after
    seen.clear()
    sim.reset(q0=HOME)
    Executor(sim, arm, options=ExecutorOptions(slice=0)).execute(traj)
    assert seen and all(s == pytest.approx(default) for s in seen)
