"""``bench controller --backend ur``: the executor against the loopback UR simulator.

The simulator (the arm's controller: another computer in the field) runs in a child process
on another core than the executor; the executor runs on its own core, beside ``--load`` busy
processes, with its default stops (late cycle, stale state, tracking), in streamed or script
mode. Each run reports whether the picking motion completed and its tracking error.
"""

from __future__ import annotations

import os

HOST = "127.0.0.90"
#: faults injected with ``args.inject``: a joint shifted past the tracking limit, the state
#: stream held (a lost link)
INJECTED = ("tracking_error", "communication_lost")
#: [rad] the shift (the default tracking limit is 0.05 rad); [s] the stream's hold
NUDGE, HOLD = 0.08, 0.5


def run_ur(args, arm, motion, core, make_row, figures) -> tuple[list, list, dict]:
    """Run ``args.repeats`` executions; returns (table rows, runs, details)."""
    import numpy as np

    from arm.controller import Executor, ExecutorOptions
    from arm.controller.busy import busy_processes
    from arm.controller.result import PHASE_TRACK
    from arm.controller.ur import URBackend, UROptions
    from arm.controller.ur_script import URScriptBackend
    from arm.controller.ursim import SimOptions as URSimOptions
    from arm.controller.ursim import URSimulator
    from planning.commands.bench_probe import probe_backend

    rows, runs = [], []
    priority = args.rt_priority
    options = UROptions(
        lookahead=0.03, gain=1000, rt_priority=min(priority + 1, 99) if priority else 0
    )
    with URSimulator(host=HOST, options=URSimOptions(q0=tuple(motion.q_start))) as sim:
        # this process is pinned to ``core`` already: the simulator gets another core
        others = [c for c in range(os.cpu_count() or 1) if c != core]
        sim_core = None
        if others and sim.pid is not None:
            # the child was started before this process was pinned: give it the other core,
            # every thread of it (an affinity is per thread on Linux)
            sim_core = others[0]
            for task in os.listdir(f"/proc/{sim.pid}/task"):
                try:
                    os.sched_setaffinity(int(task), {sim_core})
                except OSError:
                    pass
        kind = URScriptBackend if args.ur_mode == "script" else URBackend
        backend = kind(HOST, options=options)
        backend.connect()
        period = getattr(backend, "monitor_period", backend.period)
        probe = probe_backend(backend, int((motion.duration + 2.0) / period) + 64)
        try:
            with busy_processes(args.load, core):
                if args.load:
                    import time

                    time.sleep(0.5)
                for r in range(args.repeats):
                    sim.set_q(motion.q_start)
                    # the default stops
                    loop = ExecutorOptions(rt_priority=priority, slice=args.slice_ms * 1e-3)
                    probe.reset()
                    result = Executor(backend, arm, options=loop).execute(motion)
                    run = figures(result, period)
                    tracking = int(np.sum(result.log.phase == PHASE_TRACK))
                    causes = probe.late_causes(period, cycles=tracking)
                    run["late_waited"], run["late_held"] = causes["waited"], causes["held"]
                    run["tracking_max_mm"] = result.tracking.max_tcp * 1e3
                    runs.append(run)
                    rows.append(make_row(f"run {r + 1}", run))
                injected = []
                if getattr(args, "inject", False):
                    for what in INJECTED:
                        loop = ExecutorOptions(rt_priority=priority, slice=args.slice_ms * 1e-3)
                        injected.append(_injected(what, sim, backend, arm, motion, loop))
            simulator = _simulator_timing(sim)
        finally:
            backend.close()
            probe.close()
    details = {
        **simulator,
        "injected": injected,
        "backend": f"ur {args.ur_mode}",
        "simulator_core": sim_core,
        "cycle_period_ms": period * 1e3,
        "lookahead_s": options.lookahead,
        "gain": options.gain,
    }
    return rows, runs, details


def _simulator_timing(sim) -> dict:
    """The simulator's own timing over the runs: controller cycles more than a period late,
    RTDE packages sent more than 1.5 of their stream's periods after the one before, and how
    many of its threads run under SCHED_FIFO, so that its lateness is not the executor's."""
    streams = sim.stream_lateness()
    fifo = threads = 0
    for task in os.listdir(f"/proc/{sim.pid}/task") if sim.pid else []:
        try:
            policy = os.sched_getscheduler(int(task))
        except OSError:
            continue
        threads += 1
        fifo += policy == os.SCHED_FIFO
    return {
        "simulator_late_ticks": int(sim.late_ticks),
        "simulator_late_packages": sum(late for _, late, _ in streams),
        "simulator_max_gap_ms": max((gap for _, _, gap in streams), default=0.0) * 1e3,
        "simulator_threads": threads,
        "simulator_fifo_threads": fifo,
    }


def _injected(what: str, sim, backend, arm, motion, options) -> dict:
    """One execution with fault ``what`` injected 0.3 s after the arm set off: the fault
    the executor reported, how long after the injection it commanded the stop, and how long
    after the command the arm was at rest (the simulator's own joint speeds, below 1e-3 rad/s)
    against the stop's bound (``result.stop``: latency + two cycles + speed / deceleration)."""
    import threading
    import time

    import numpy as np

    from arm.controller import Executor

    sim.set_q(motion.q_start)
    q0 = np.asarray(motion.q_start)
    injected_at, stopped = [], []
    command = backend.stop

    def stop(deceleration):
        stopped.append(time.monotonic())
        return command(deceleration)

    rest = []

    def inject():
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            if np.max(np.abs(np.asarray(sim.actual_q) - q0)) > 0.05:  # under way: soon after
                time.sleep(0.3)
                injected_at.append(time.monotonic())
                if what == "tracking_error":
                    sim.nudge(0, NUDGE)
                else:
                    sim.hold_stream(HOLD)
                break
            time.sleep(0.002)
        # the arm's own state (the simulator's, not the PC's view: a lost link hides it)
        while time.monotonic() < deadline:
            if stopped and np.max(np.abs(np.asarray(sim.actual_qd))) < 1e-3:
                rest.append(time.monotonic())
                return
            time.sleep(0.002)

    backend.stop = stop
    thread = threading.Thread(target=inject, daemon=True)
    thread.start()
    try:
        result = Executor(backend, arm, options=options).execute(motion)
    finally:
        thread.join()
        del backend.stop
    if what == "communication_lost":
        time.sleep(HOLD)  # the stream resumes before the next run
    first = result.faults[0].kind if result.faults else None
    delay = stopped[0] - injected_at[0] if stopped and injected_at else None
    stop = result.stop
    # the stop's bound after its command: latency + two cycles + speed / deceleration
    allowed = None if stop is None else stop.bound - stop.detected_at
    took = rest[0] - stopped[0] if rest and stopped else None
    within = bool(allowed is not None and took is not None and took <= allowed)
    return {
        "injected": what,
        "fault": first,
        "stop_commanded_after_ms": None if delay is None else delay * 1e3,
        "at_rest_after_stop_ms": None if took is None else took * 1e3,
        "stop_bound_ms": None if allowed is None else allowed * 1e3,
        "stopped_within_bound": within,
    }
