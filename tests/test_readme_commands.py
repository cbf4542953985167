"""Every README command block runs as written, on the files in examples/.

A block is a fenced block whose first line starts with ``harvest-arm``; its commands (``\\``
continues a line, ``#`` starts a comment) run in order in one temporary folder holding a copy
of examples/, as ``python -m planning.cli`` (tests/cli_command.py). A command ending in ``&``
(the loopback UR simulator) runs in the background until its block ends; its loopback
address is swapped for a free one (other test runs on this machine may hold the README's).
The README's execute on it runs its loop under SCHED_FIFO (``--rt-priority``); a run that the
late-cycle budget stops although the loop's own work in that cycle fitted its period (held up
from outside the loop by a loaded machine), or that stops on stale state while the loop read
on time, runs again, at most twice, and skips with the reason only when every try was. A
command whose comment says ``needs hardware`` is not run (today: none); the test prints which
it left out.
"""

from __future__ import annotations

import re
import shlex
import shutil
import socket
import subprocess
import time
from pathlib import Path

import pytest
from cli_command import HARVEST_ARM

REPO = Path(__file__).resolve().parents[1]
HARDWARE = "needs hardware"


def readme_blocks(text: str) -> list[list[str]]:
    """The README's harvest-arm blocks, each a list of command lines (continuations joined)."""
    blocks = []
    for body in re.findall(r"^```[^\n]*\n(.*?)^```", text, flags=re.M | re.S):
        lines = [line for line in body.splitlines() if line.strip()]
        if not lines or not lines[0].startswith("harvest-arm"):
            continue
        joined = re.sub(r"\\\n\s*", " ", "\n".join(lines)).splitlines()
        blocks.append(joined)
    return blocks


BLOCKS = readme_blocks((REPO / "README.md").read_text())


def test_readme_has_the_blocks_this_test_runs():
    commands = [c.split()[1] for block in BLOCKS for c in block]
    for name in ("arms", "fk", "ik", "trajectory", "calibrate", "locate", "plan", "sim-ur"):
        assert name in commands, name


def _free_loopback() -> str:
    """A 127.0.x.y address with nothing on the simulator's RTDE port."""
    for k in range(60, 250):
        host = f"127.0.{k % 7 + 1}.{k}"
        with socket.socket() as s:
            s.settimeout(0.2)
            if s.connect_ex((host, 30004)) != 0:
                return host
    raise AssertionError("no free loopback address for the UR simulator")


def _wait_for_port(host: str, port: int, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        with socket.socket() as s:
            s.settimeout(0.5)
            if s.connect_ex((host, port)) == 0:
                return
        time.sleep(0.2)
    raise AssertionError(f"nothing listening on {host}:{port} after {seconds} s")


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("readme")
    shutil.copytree(REPO / "examples", work / "examples")
    return work


def _outside_the_loop(said: str) -> bool:
    """True when an execute's ``fault:`` line is one a loaded machine caused, not the code:
    a late cycle whose own work fitted its period, or stale state while the loop's cycles
    stayed within 1.5 periods."""
    work = re.search(r"late_cycle: .*period ([0-9.]+) ms.*loop's own work ([0-9.]+)", said)
    if work:
        return float(work[2]) < float(work[1])
    stale = re.search(
        r"communication_lost: .*\(the longest ([0-9.]+) ms, period ([0-9.]+) ms", said
    )
    return bool(stale and float(stale[1]) <= 1.5 * float(stale[2]))


@pytest.mark.parametrize("index", range(len(BLOCKS)), ids=lambda i: BLOCKS[i][0].split()[1])
def test_readme_block_runs_as_written(folder, index, capsys):
    background = []
    left_out = []
    hosts: dict[str, str] = {}
    try:
        for line in BLOCKS[index]:
            if HARDWARE in line:
                left_out.append(line)
                continue
            words = shlex.split(line, comments=True)
            if "--host" in words:
                at = words.index("--host") + 1
                words[at] = hosts.setdefault(words[at], _free_loopback())
            assert words[0] == "harvest-arm", line
            if words[-1] == "&":
                server = subprocess.Popen(
                    [*HARVEST_ARM, *words[1:-1]], cwd=folder,
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                )  # fmt: skip
                background.append(server)
                host = words[words.index("--host") + 1] if "--host" in words else "127.0.0.1"
                _wait_for_port(host, 30004, 60)  # the RTDE port the client connects to
                continue
            for _ in range(3):  # against the simulator: again while held up from outside
                done = subprocess.run(
                    [*HARVEST_ARM, *words[1:]], cwd=folder, capture_output=True, text=True,
                    timeout=300,
                )  # fmt: skip
                said = done.stdout + done.stderr
                if not (background and done.returncode == 1 and _outside_the_loop(said)):
                    break
            else:
                pytest.skip(f"{line}: stopped from outside the loop (a loaded machine), 3 tries")
            assert done.returncode == 0, f"{line}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
            assert "Traceback" not in done.stderr, line
    finally:
        for server in background:
            server.terminate()
            server.wait(timeout=30)
    if left_out:
        with capsys.disabled():
            print(f"\nREADME commands not run ({HARDWARE}): {left_out}")
