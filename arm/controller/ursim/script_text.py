"""Reading the URScript programs a client sends to the script port (30003).

The simulator does not interpret URScript. It recognises whole programs (``def NAME():`` at
column 0 up to a line ``end`` at column 0), tells the ur_rtde control script apart from others,
and reads from it the two things that change its behaviour: the register offset (0, or 24 for
the upper register range) and the move path the client injected after ``# inject move path``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

CONTROL_SCRIPT_NAME = "rtde_control"
_DEF = re.compile(r"^def\s+(\w+)\s*\(\s*\)\s*:")
_INT_OFFSET = re.compile(r"reg_offset_int\s*=\s*#\s*int register offset\s*\n\s*(\d+)")
_PATH_MARK = "# inject move path\n"
_PROGRESS = re.compile(r"^\s*signal_async_progress\(\s*(-?\d+)\s*\)\s*$")
_MOVEJ = re.compile(
    r"^\s*movej\(\s*\[([^\]]*)\]\s*,\s*a\s*=\s*([^,]+),\s*v\s*=\s*([^,]+),\s*r\s*=\s*([^)]+)\)\s*$"
)
_OTHER_MOVE = re.compile(r"^\s*(move[lpc])\(")


@dataclass(frozen=True)
class PathWaypoint:
    """One ``movej`` of an injected path: joint target [rad], speed [rad/s], acceleration
    [rad/s^2], blend radius [m] (ignored by the simulator: it stops at every waypoint) and the
    progress index signalled before it."""

    q: np.ndarray
    speed: float
    acceleration: float
    blend: float
    progress: int


@dataclass
class Program:
    """A program received on the script port.

    Attributes:
        name: the name after ``def``.
        text: the whole program text.
        register_offset: 0 or 24 (control script only).
        path: the injected movej waypoints, in order.
        unsupported: path lines the simulator cannot execute (movel, movep, movec).
    """

    name: str
    text: str
    register_offset: int = 0
    path: list[PathWaypoint] = field(default_factory=list)
    unsupported: list[str] = field(default_factory=list)

    @property
    def is_control_script(self) -> bool:
        """True for the ur_rtde control script."""
        return self.name == CONTROL_SCRIPT_NAME


def parse_program(text: str) -> Program:
    """Parse one whole program (first line ``def NAME():``)."""
    match = _DEF.match(text)
    program = Program(name=match.group(1) if match else "", text=text)
    offset = _INT_OFFSET.search(text)
    if offset:
        program.register_offset = int(offset.group(1))
    start = text.find(_PATH_MARK)
    if start < 0:
        return program
    progress = -1
    for line in text[start + len(_PATH_MARK) :].splitlines():
        if line.strip() == "end":
            break
        if m := _PROGRESS.match(line):
            progress = int(m.group(1))
        elif m := _MOVEJ.match(line):
            q = np.array([float(x) for x in m.group(1).split(",")])
            program.path.append(
                PathWaypoint(q, float(m.group(3)), float(m.group(2)), float(m.group(4)), progress)
            )
        elif _OTHER_MOVE.match(line):
            program.unsupported.append(line.strip())
    return program


class ProgramSplitter:
    """Collects script-port bytes and yields each program once it is complete."""

    def __init__(self) -> None:
        self._pending = ""
        self._lines: list[str] | None = None

    def feed(self, data: bytes) -> list[Program | str]:
        """Add received bytes; returns completed programs and stray top-level lines (str)."""
        self._pending += data.decode("utf-8", errors="replace")
        out: list[Program | str] = []
        while "\n" in self._pending:
            line, self._pending = self._pending.split("\n", 1)
            line = line.rstrip("\r")
            if self._lines is None:
                if _DEF.match(line):
                    self._lines = [line]
                elif line.strip():
                    out.append(line)
                continue
            self._lines.append(line)
            if line == "end":
                out.append(parse_program("\n".join(self._lines) + "\n"))
                self._lines = None
        return out
