"""A lost controller during ``execute --backend ur``: the simulator killed (SIGKILL) or frozen
(SIGSTOP) mid-plan must end in a latched fault with the log and the fault report written,
exit 1 and one ``fault:`` line (tests/fault_trials.py; a few seeded trials here, the issue's
50 by hand). Simulators on 127.0.0.68."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from fault_trials import run_trial  # noqa: E402

pytestmark = pytest.mark.skipif(
    shutil.which("harvest-arm") is None, reason="harvest-arm console script not installed"
)


@pytest.mark.parametrize("seed", [3, 4, 6])  # seeds 3: kill; 4, 6: stop (SIGSTOP)
def test_a_killed_or_frozen_controller_is_a_fault_with_log_and_report(tmp_path, seed):
    trial = run_trial(seed, "127.0.0.68", tmp_path)
    assert trial.action == ("kill" if seed == 3 else "stop")
    assert trial.ok, trial.detail
