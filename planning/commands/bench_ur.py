"""``bench controller --backend ur``: the executor against the loopback UR simulator.

The simulator (the arm's controller: another computer in the field) runs in a child process
on another core than the executor; the executor runs on its own core, beside ``--load`` busy
processes, with its default stops (late cycle, stale state, tracking), in streamed or script
mode. Each run reports whether the picking motion completed and its tracking error.
"""

from __future__ import annotations

import os

HOST = "127.0.0.90"


def run_ur(args, arm, motion, core, make_row, figures) -> tuple[list, list, dict]:
    """Run ``args.repeats`` executions; returns (table rows, runs, details)."""
    from arm.controller import Executor, ExecutorOptions
    from arm.controller.busy import busy_processes
    from arm.controller.ur import URBackend, UROptions
    from arm.controller.ur_script import URScriptBackend
    from arm.controller.ursim import SimOptions as URSimOptions
    from arm.controller.ursim import URSimulator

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
        try:
            with busy_processes(args.load, core):
                if args.load:
                    import time

                    time.sleep(0.5)
                for r in range(args.repeats):
                    sim.set_q(motion.q_start)
                    loop = ExecutorOptions(rt_priority=priority)  # the default stops
                    result = Executor(backend, arm, options=loop).execute(motion)
                    run = figures(result, period)
                    run["tracking_max_mm"] = result.tracking.max_tcp * 1e3
                    runs.append(run)
                    rows.append(make_row(f"run {r + 1}", run))
            simulator = _simulator_timing(sim)
        finally:
            backend.close()
    details = {
        **simulator,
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
