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
_MOVEL = re.compile(
    r"^\s*movel\(\s*(p?)\[([^\]]*)\]\s*,\s*a\s*=\s*([^,]+),\s*v\s*=\s*([^,]+),"
    r"\s*r\s*=\s*([^)]+)\)\s*$"
)
_OTHER_MOVE = re.compile(r"^\s*(move[pc])\(")


@dataclass(frozen=True)
class PathWaypoint:
    """One ``movej`` or ``movel`` of an injected path: joint target [rad] (or, for a
    ``movel`` to a pose, the pose [m, rad]), speed [rad/s or m/s], acceleration [rad/s^2 or
    m/s^2], blend radius [m] (ignored by the simulator: it stops at every waypoint) and the
    progress index signalled before it."""

    q: np.ndarray
    speed: float
    acceleration: float
    blend: float
    progress: int
    kind: str = "movej"  # movej | movel (to joints) | movel_pose


@dataclass
class Program:
    """A program received on the script port.

    Attributes:
        name: the name after ``def``.
        text: the whole program text.
        register_offset: 0 or 24 (control script only).
        path: the injected movej waypoints, in order.
        unsupported: path lines the simulator cannot execute (movep, movec).
    """

    name: str
    text: str
    register_offset: int = 0
    path: list[PathWaypoint] = field(default_factory=list)
    unsupported: list[str] = field(default_factory=list)
    ops: list | None = None  # statements of a straight-line program (program_runner)
    error: str = ""  # why such a program cannot run

    @property
    def is_control_script(self) -> bool:
        """True for the ur_rtde control script."""
        return self.name == CONTROL_SCRIPT_NAME


def _numbers(text: str) -> np.ndarray:
    values = np.array([float(x) for x in text.split(",")])
    if values.shape != (6,):
        raise ValueError("not six numbers")
    return values


def _waypoint(line: str, progress: int) -> PathWaypoint | int | None:
    """A path line: a waypoint, a progress index (int), or None; ValueError when malformed."""
    if m := _PROGRESS.match(line):
        return int(m.group(1))
    if m := _MOVEJ.match(line):
        q = _numbers(m.group(1))
        return PathWaypoint(q, float(m.group(3)), float(m.group(2)), float(m.group(4)), progress)
    if m := _MOVEL.match(line):
        kind = "movel_pose" if m.group(1) else "movel"
        values = _numbers(m.group(2))
        a, v, r = float(m.group(3)), float(m.group(4)), float(m.group(5))
        return PathWaypoint(values, v, a, r, progress, kind)
    return None


def parse_program(text: str) -> Program:
    """Parse one whole program (first line ``def NAME():``)."""
    match = _DEF.match(text)
    program = Program(name=match.group(1) if match else "", text=text)
    offset = _INT_OFFSET.search(text)
    if offset:
        program.register_offset = int(offset.group(1))
    if program.name != CONTROL_SCRIPT_NAME:
        from arm.controller.ursim.program_runner import ProgramError, parse_body

        try:
            program.ops = parse_body(text)
        except ProgramError as error:
            program.error = str(error)
        return program
    start = text.find(_PATH_MARK)
    if start < 0:
        return program
    progress = -1
    for line in text[start + len(_PATH_MARK) :].splitlines():
        if line.strip() == "end":
            break
        try:
            waypoint = _waypoint(line, progress)
        except ValueError:
            program.unsupported.append(line.strip())
            continue
        if isinstance(waypoint, int):
            progress = waypoint
        elif waypoint is not None:
            program.path.append(waypoint)
        elif _OTHER_MOVE.match(line):
            program.unsupported.append(line.strip())
    return program


MAX_LINE_BYTES = 1 << 16  # [bytes] a longer line is dropped
MAX_PROGRAM_BYTES = 1 << 25  # [bytes] a larger program is dropped


class ProgramSplitter:
    """Collects script-port bytes and yields each program once it is complete.

    Memory and time are bounded: each byte is scanned once, a line longer than
    ``MAX_LINE_BYTES`` is dropped (reported as a stray line) and a program larger than
    ``MAX_PROGRAM_BYTES`` is dropped whole.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._scanned = 0
        self._skipping = False  # inside an over-long line: drop up to its newline
        self._lines: list[str] | None = None
        self._size = 0

    def feed(self, data: bytes) -> list[Program | str]:
        """Add received bytes; returns completed programs and stray top-level lines (str)."""
        self._buf += data
        out: list[Program | str] = []
        while True:
            end = self._buf.find(b"\n", self._scanned)
            if end < 0:
                self._scanned = len(self._buf)
                if self._scanned > MAX_LINE_BYTES:
                    if not self._skipping:
                        out.append(f"<line longer than {MAX_LINE_BYTES} bytes dropped>")
                    self._skipping = True
                    self._buf.clear()
                    self._scanned = 0
                return out
            raw = bytes(self._buf[:end])
            del self._buf[: end + 1]
            self._scanned = 0
            if self._skipping or len(raw) > MAX_LINE_BYTES:
                if not self._skipping:
                    out.append(f"<line longer than {MAX_LINE_BYTES} bytes dropped>")
                self._skipping = False
                continue
            self._line(raw.decode("utf-8", errors="replace").rstrip("\r"), out)

    def _line(self, line: str, out: list) -> None:
        if self._lines is None:
            if _DEF.match(line):
                self._lines, self._size = [line], len(line)
            elif line.strip():
                out.append(line)
            return
        self._lines.append(line)
        self._size += len(line) + 1
        if self._size > MAX_PROGRAM_BYTES:
            out.append(f"<program larger than {MAX_PROGRAM_BYTES} bytes dropped>")
            self._lines = None
        elif line == "end":
            out.append(parse_program("\n".join(self._lines) + "\n"))
            self._lines = None
