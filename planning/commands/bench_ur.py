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
    from arm.controller import Executor
    from arm.controller.busy import busy_processes
    from arm.controller.ur import URBackend, UROptions
    from arm.controller.ur_script import URScriptBackend
    from arm.controller.ursim import SimOptions as URSimOptions
    from arm.controller.ursim import URSimulator

    rows, runs = [], []
    options = UROptions(lookahead=0.03, gain=1000)
    with URSimulator(host=HOST, options=URSimOptions(q0=tuple(motion.q_start))) as sim:
        # this process is pinned to ``core`` already: the simulator gets another core
        others = [c for c in range(os.cpu_count() or 1) if c != core]
        sim_core = None
        if others and sim.pid is not None:
            # the child was started before this process was pinned: give it the other core
            sim_core = others[0]
            os.sched_setaffinity(sim.pid, {sim_core})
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
                    result = Executor(backend, arm).execute(motion)
                    run = figures(result, period)
                    run["tracking_max_mm"] = result.tracking.max_tcp * 1e3
                    runs.append(run)
                    rows.append(make_row(f"run {r + 1}", run))
        finally:
            backend.close()
    details = {
        "backend": f"ur {args.ur_mode}",
        "simulator_core": sim_core,
        "cycle_period_ms": period * 1e3,
        "lookahead_s": options.lookahead,
        "gain": options.gain,
    }
    return rows, runs, details
