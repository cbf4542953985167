"""``bench controller --goals``: every configuration issue 21's goals name, in one run.

Configurations (each ``--repeats`` runs of the picking motion, the executor pinned to one
core at normal priority unless ``--rt-priority``):

1. the simulated arm, no other load: CPU per cycle (p50, p99) against 0.2 ms at 500 Hz, and
   late cycles (> 1.5 periods) against none;
2. the simulated arm, one busy process on the executor's core: late cycles against 0.5%;
3. the loopback UR simulator (another core), streamed servoJ, the executor's default stops:
   runs completed;
4. the loopback UR simulator, script mode, two busy processes on the executor's core, default
   stops: runs completed, TCP tracking against 1.5 mm; then one run with a joint shifted past
   the tracking limit and one with the state stream held (a lost link): the fault reported,
   how long after the injection the stop was commanded, and the arm at rest by the stop's
   bound.

The printout ends with one line per goal: the figure, the target, met or not, and the load
average before and after (a shared machine's figures are noisy: quote it).
"""

from __future__ import annotations

import argparse
import os

from arm.benchmark import format_table

#: (name, backend, ur mode, busy processes)
CONFIGURATIONS = (
    ("sim, quiet", "sim", "stream", 0),
    ("sim, 1 busy", "sim", "stream", 1),
    ("ur stream, quiet", "ur", "stream", 0),
    ("ur script, 2 busy", "ur", "script", 2),
)
CPU_BUDGET_MS = 0.2
LATE_FRACTION = 0.005
TRACKING_MM = 1.5


def run_goals(args: argparse.Namespace, measure) -> tuple[dict, str]:
    """Run the configurations with ``measure(args) -> (payload, text)``; (payload, text)."""
    load_before = os.getloadavg()
    results, texts = {}, []
    for name, backend, mode, load in CONFIGURATIONS:
        config = argparse.Namespace(**{**vars(args), "backend": backend, "ur_mode": mode,
                                       "load": load, "inject": mode == "script"})  # fmt: skip
        payload, text = measure(config)
        results[name] = payload
        texts.append(f"== {name}\n{text}")
    load_after = os.getloadavg()
    rows = [_row(*goal) for goal in _goals(results, args.repeats)]
    table = format_table(["goal", "measured", "target", "met"], rows)
    text = "\n".join(texts) + (
        f"\ngoals (load average {load_before[0]:.2f} / {load_before[1]:.2f} / "
        f"{load_before[2]:.2f} before, {load_after[0]:.2f} after):\n{table}\n"
    )
    payload = {
        "benchmark": "controller goals",
        "configurations": results,
        "goals": [dict(zip(("goal", "measured", "target", "met"), r, strict=True)) for r in rows],
        "load_average": {"before": list(load_before), "after": list(load_after)},
    }
    return payload, text


def _goals(results: dict, repeats: int):
    quiet, busy = results["sim, quiet"], results["sim, 1 busy"]
    stream, script = results["ur stream, quiet"], results["ur script, 2 busy"]
    cpu = max(quiet["median"]["cpu_p50_ms"], 0.0)
    late = sum(run["late"] for run in quiet["runs"])
    cycles = sum(run["cycles"] for run in busy["runs"])
    busy_late = sum(run["late"] for run in busy["runs"]) / max(1, cycles)
    tracking = max(run["tracking_max_mm"] for run in script["runs"])
    done = sum(run["status"] == "completed" for run in script["runs"])
    streamed = sum(run["status"] == "completed" for run in stream["runs"])
    yield (f"streamed CPU per cycle p50 (p99 {quiet['median']['cpu_p99_ms']:.3f} ms)",
           f"{cpu:.3f} ms", f"<= {CPU_BUDGET_MS} ms", cpu <= CPU_BUDGET_MS)  # fmt: skip
    waited = sum(run.get("late_waited") or 0 for run in quiet["runs"])
    held = sum(run.get("late_held") or 0 for run in quiet["runs"])
    yield (f"late cycles, {repeats} runs, quiet core ({waited} waited for the CPU, {held} "
           "held up by the machine)", str(late), "0", late == 0)  # fmt: skip
    yield ("late cycles, one busy process", f"{busy_late:.2%}", f"<= {LATE_FRACTION:.1%}",
           busy_late <= LATE_FRACTION)  # fmt: skip
    yield ("UR stream, default stops: completed", f"{streamed}/{repeats}", f"{repeats}/{repeats}",
           streamed == repeats)  # fmt: skip
    yield ("UR script, 2 busy: completed", f"{done}/{repeats}", f"{repeats}/{repeats}",
           done == repeats)  # fmt: skip
    yield ("UR script, 2 busy: TCP tracking max", f"{tracking:.3f} mm", f"<= {TRACKING_MM} mm",
           tracking <= TRACKING_MM)  # fmt: skip
    for trial in script.get("injected", []):
        kind, after = trial["fault"], trial["stop_commanded_after_ms"]
        took, bound = trial["at_rest_after_stop_ms"], trial["stop_bound_ms"]
        measured = (
            f"{kind}; stop {_ms(after)} ms after it; at rest {_ms(took)} ms after the stop "
            f"(bound {_ms(bound)} ms)"
        )
        met = kind == trial["injected"] and trial["stopped_within_bound"]
        yield (f"UR script, 2 busy: injected {trial['injected']}", measured,
               "that fault; at rest within the bound", met)  # fmt: skip


def _ms(value) -> str:
    return "?" if value is None else f"{value:.0f}"


def _row(goal, measured, target, met):
    return [goal, measured, target, "yes" if met else "no"]
