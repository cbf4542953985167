"""A controller that freezes while ``execute`` waits inside a ur_rtde call that has no
timeout: the call watchdog ends the run as a fault, with the log and the fault report
written, exit 1 and one line, not a hang.

The loopback simulator freezes itself (SIGSTOP, ``SimOptions(freeze_on_output=True)``) the
moment a client sets the gripper's digital output, before it answers: ``execute`` is then
inside the I/O client's call, which waits for that answer without a timeout. The seeded
kill/freeze trials at random moments are ``tests/fault_trials.py`` (run by hand: minutes).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess

from cli_command import HARVEST_ARM
from fault_trials import write_plan

from arm.controller.ursim import SimOptions as URSimOptions
from arm.controller.ursim import URSimulator

HOST = "127.0.0.71"


def test_a_freeze_inside_a_client_call_is_a_fault_with_log_and_report(tmp_path):
    plan, log = tmp_path / "plan.json", tmp_path / "run.csv"
    q0 = write_plan(plan)
    options = URSimOptions(q0=tuple(q0), freeze_on_output=True)
    with URSimulator(host=HOST, options=options) as sim:
        proc = subprocess.Popen(
            [*HARVEST_ARM, "execute", str(plan), "--backend", "ur", "--host", HOST,
             "--log", str(log), "--max-late-cycles", "1000000", "--late-limit-ms", "60000",
             "--stale-cycles", "1000000",
             "--tracking-limit-mm", "2000", "--tracking-limit-rad", "10",
             "--rtde-watchdog", "0"],  # a stall of this loaded machine must not end it first
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            out, err = proc.communicate(timeout=90)
        finally:
            if proc.poll() is None:
                proc.kill()
            os.kill(sim.pid, signal.SIGCONT)  # frozen or not: let it stop
    assert proc.returncode == 1, out + err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("fault: "), err
    assert "Traceback" not in out + err
    report = json.loads((tmp_path / "run.fault.json").read_text())
    stuck = [f for f in report["faults"] if f["kind"] == "backend_error"]
    assert stuck and "did not return" in stuck[0]["message"], report["faults"]
    rows = log.read_text().splitlines()
    assert len(rows) > 100  # the two segments before the gripper, cycle by cycle
