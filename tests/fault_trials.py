"""Seeded trials: the loopback UR simulator killed (SIGKILL) or frozen (SIGSTOP) while
``harvest-arm execute --backend ur`` runs a plan; every trial must end in a fault with the log
and the fault report written, exit 1, one ``fault:`` line on stderr, no traceback, and a fault
in the report that names the lost controller (:func:`_lost`).

A client call that never returns (ur_rtde waits for some answers without a timeout) is
bounded by the UR backend's call watchdog (:mod:`arm.controller.call_watchdog`). Run by hand
(about 8 s a trial; not in the suite, which would take 7 minutes for it)::

    python tests/fault_trials.py --trials 50 --seed 0 --host 127.0.0.70
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arm.controller.demo_motion import PICK_WAYPOINTS, quintic_duration, quintic_segment
from arm.controller.ursim import SimOptions as URSimOptions
from arm.controller.ursim import URSimulator
from arm.model import load_arm

EXE = shutil.which("harvest-arm")
#: a trial whose execute ended before the arm moved, so before the simulator was hit (a
#: connect that timed out, or stale state, on a loaded machine): not a trial of a lost
#: controller; run again (``--retries``)
NOT_STARTED = "ended before the hit"


@dataclass(frozen=True)
class Trial:
    """One trial's outcome."""

    seed: int
    action: str
    delay: float
    ok: bool
    detail: str
    seconds: float


def write_plan(path: Path) -> np.ndarray:
    """A three-segment plan (transit, approach, grasp with the gripper); returns its start."""
    arm = load_arm("ur5e")
    segs = []
    for k, name in enumerate(("transit", "approach", "grasp")):
        q_a, q_b = PICK_WAYPOINTS[k], PICK_WAYPOINTS[k + 1]
        traj = quintic_segment(q_a, q_b, quintic_duration(q_b - q_a, arm.limits, 0.5))
        seg = {"name": name, **traj.to_dict(rate_hz=100)}
        if name == "grasp":
            seg["gripper"] = "close"
        segs.append(seg)
    plan = {
        "arm": "ur5e",
        "fruits": [{"id": "a1", "status": "planned", "order": 0, "segments": segs}],
    }
    path.write_text(json.dumps(plan))
    return np.asarray(PICK_WAYPOINTS[0], dtype=float)


def run_trial(seed: int, host: str, folder: Path, timeout: float = 60.0) -> Trial:
    """Start a simulator at the plan's start, run execute, hit the simulator once it moves."""
    rng = np.random.default_rng(seed)
    action = "kill" if rng.random() < 0.5 else "stop"
    delay = float(rng.uniform(0.0, 2.5))
    plan = folder / f"plan{seed}.json"
    q0 = write_plan(plan)
    log, report = folder / f"run{seed}.csv", folder / f"run{seed}.fault.json"
    start = time.monotonic()
    sim = URSimulator(host=host, options=URSimOptions(q0=tuple(q0))).start()
    pid = sim.pid
    proc = subprocess.Popen(
        # late cycles of this shared machine must not end the trial before the fault does,
        # nor a tracking error after a stall (seed 9 under load ~8: the loop's second cycle
        # came 563 ms after its first, 103 mm behind the reference, before the SIGSTOP)
        [
            EXE,
            "execute",
            str(plan),
            "--backend",
            "ur",
            "--host",
            host,
            "--log",
            str(log),
            "--max-late-cycles",
            "1000000",
            "--late-limit-ms",
            "60000",
            "--tracking-limit-mm",
            "2000",
            "--tracking-limit-rad",
            "10",
        ],  # fmt: skip
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 20.0
        while np.max(np.abs(sim.actual_qd)) < 1e-3 and proc.poll() is None:
            if time.monotonic() > deadline:
                break
            time.sleep(0.01)
        if proc.poll() is not None and np.max(np.abs(sim.actual_qd)) < 1e-3:
            out, err = proc.communicate()
            first = (err.strip().splitlines() or ["no output"])[0]
            return Trial(seed, action, delay, False, f"{NOT_STARTED}: {first}", 0.0)
        time.sleep(delay)
        os.kill(pid, signal.SIGKILL if action == "kill" else signal.SIGSTOP)
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            spy = shutil.which("py-spy")
            if spy and os.environ.get("FAULT_TRIALS_DUMP"):
                subprocess.run([spy, "dump", "--native", "--pid", str(proc.pid)], check=False)
            proc.kill()
            out, err = proc.communicate()
            return Trial(seed, action, delay, False, "execute hung", time.monotonic() - start)
    finally:
        if action == "stop":
            os.kill(pid, signal.SIGCONT)
        sim.stop()
    problems = []
    if proc.returncode != 1:
        problems.append(f"exit {proc.returncode}")
    lines = [line for line in err.splitlines() if line.strip()]
    if len(lines) != 1 or not lines[0].startswith("fault: "):
        problems.append(f"stderr {err!r}")
    if "Traceback" in out + err:
        problems.append("traceback")
    if not log.exists() or len(log.read_text().splitlines()) < 2:
        problems.append("no log")
    faults = json.loads(report.read_text())["faults"] if report.exists() else []
    if not faults:
        problems.append("no fault report")
    elif not any(_lost(f) for f in faults):
        problems.append(f"no lost-controller fault in the report: {lines[0] if lines else ''}")
    detail = "; ".join(problems) or lines[0]
    if any("did not return" in f["message"] for f in faults):
        detail += " [a stuck client call, ended by the call watchdog]"
    return Trial(seed, action, delay, not problems, detail, time.monotonic() - start)


def _lost(fault: dict) -> bool:
    """A fault that names the lost controller: stale state, a failed or stuck client call, or
    a stop that could not be commanded (the first fault may be a tracking error: a loaded PC
    that wakes after the kill finds the arm's last state far behind the reference)."""
    if fault["kind"] in ("communication_lost", "backend_error"):
        return True
    return fault["kind"] == "stop_overrun" and "could not be commanded" in fault["message"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--host", default="127.0.0.70")
    parser.add_argument("--keep", default=None, help="write the plans, logs and reports here")
    parser.add_argument(
        "--retries", type=int, default=2, help="runs of a trial whose execute never started"
    )
    args = parser.parse_args()
    passed = watched = restarted = 0
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.keep or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for k in range(args.trials):
            for _ in range(1 + args.retries):
                trial = run_trial(args.seed + k, args.host, folder)
                if not trial.detail.startswith(NOT_STARTED):
                    break
                restarted += 1
                print(f"seed {trial.seed}: {trial.detail}; again", flush=True)
            passed += trial.ok
            watched += "call watchdog" in trial.detail
            print(
                f"seed {trial.seed}: {trial.action} after {trial.delay:.2f} s: "
                f"{'ok' if trial.ok else 'FAIL'} ({trial.seconds:.1f} s) {trial.detail}",
                flush=True,
            )
    print(f"{passed}/{args.trials} trials ended in a fault with log and report, exit 1")
    print(f"{watched} of them ended by the call watchdog (a client call that did not return)")
    print(f"{restarted} trial(s) run again: execute ended before the arm moved (before the hit)")
    return 0 if passed == args.trials else 1


if __name__ == "__main__":
    sys.exit(main())
