"""Straight-line URScript programs in the simulated controller (harvest-arm's script mode).

A program that is not the ur_rtde control script is run when every statement of its body is
one of: ``servoj(q, a, v, t, lookahead_time, gain)``, ``movej(q, a=, v=)``, ``movel(p[...] or
q, a=, v=)``, ``stopj(a)``, ``sleep(t)``, ``sync()``, ``textmsg(...)``,
``write_output_integer_register(n, v)``, ``rtde_set_watchdog("input_int_register_n", hz,
"stop")`` and comments. This is the form :mod:`arm.controller.urscript` writes: the checked
trajectory as a table of ``servoj`` rows, one per controller cycle, each preceded by its row
number in an output register. Anything else makes the program fail at upload (as a URScript
syntax error would: runtime_state stays stopped).

Per controller cycle the runner executes statements up to the next one that takes time:
``servoj`` holds its target for ``t`` (rounded to whole cycles), ``movej`` / ``movel`` /
``stopj`` until the arm is still, ``sleep`` for its time. A target that is not finite or
outside the joint limits raises a protective stop.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from arm.controller.ursim.controller import SimController

log = logging.getLogger(__name__)

_NUM = r"[-+0-9.eEinfaN]+"
_LIST = r"\[([^\]]*)\]"
_SERVOJ = re.compile(
    rf"^servoj\(\s*{_LIST}\s*,\s*({_NUM})\s*,\s*({_NUM})\s*,\s*({_NUM})\s*,\s*({_NUM})\s*,"
    rf"\s*({_NUM})\s*\)$"
)
_MOVEJ = re.compile(rf"^movej\(\s*{_LIST}\s*,\s*a\s*=\s*({_NUM})\s*,\s*v\s*=\s*({_NUM})\s*\)$")
_MOVEL = re.compile(rf"^movel\(\s*(p?){_LIST}\s*,\s*a\s*=\s*({_NUM})\s*,\s*v\s*=\s*({_NUM})\s*\)$")
_STOPJ = re.compile(rf"^stopj\(\s*({_NUM})\s*\)$")
_SLEEP = re.compile(rf"^sleep\(\s*({_NUM})\s*\)$")
_WRITE = re.compile(r"^write_output_integer_register\(\s*(\d+)\s*,\s*(-?\d+)\s*\)$")
_WATCHDOG = re.compile(
    rf'^rtde_set_watchdog\(\s*"input_int_register_(\d+)"\s*,\s*({_NUM})\s*,\s*"stop"\s*\)$'
)
_IGNORED = re.compile(r"^(sync\(\)|textmsg\(.*\)|#.*|)$")


class ProgramError(Exception):
    """A statement the runner does not know (the program is refused, as a syntax error)."""


@dataclass(frozen=True)
class _Op:
    kind: str
    values: tuple = ()


def _six(text: str) -> np.ndarray:
    values = np.array([float(x) for x in text.split(",")])
    if values.shape != (6,):
        raise ProgramError(f"not six numbers: [{text}]")
    return values


def parse_body(text: str) -> list[_Op]:
    """The program's statements (between ``def NAME():`` and the final ``end``) as ops."""
    lines = text.splitlines()
    ops: list[_Op] = []
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if raw == "end":
            break
        try:
            ops.append(_parse(line))
        except (ProgramError, ValueError) as error:
            raise ProgramError(f"line {number}: {line[:60]!r}: {error}") from None
    return [op for op in ops if op.kind != "nop"]


def _parse(line: str) -> _Op:
    if _IGNORED.match(line):
        return _Op("nop")
    if m := _SERVOJ.match(line):
        return _Op("servoj", (_six(m.group(1)), *(float(m.group(i)) for i in range(4, 7))))
    if m := _WRITE.match(line):
        return _Op("write", (int(m.group(1)), int(m.group(2))))
    if m := _MOVEJ.match(line):
        return _Op("movej", (_six(m.group(1)), float(m.group(2)), float(m.group(3))))
    if m := _MOVEL.match(line):
        return _Op(
            "movel", (_six(m.group(2)), m.group(1) == "p", float(m.group(3)), float(m.group(4)))
        )
    if m := _STOPJ.match(line):
        return _Op("stopj", (float(m.group(1)),))
    if m := _SLEEP.match(line):
        return _Op("sleep", (float(m.group(1)),))
    if m := _WATCHDOG.match(line):
        return _Op("watchdog", (int(m.group(1)), float(m.group(2))))
    raise ProgramError("statement not simulated")


class ProgramRunner:
    """Runs parsed ops one controller cycle at a time (see the module docstring)."""

    def __init__(self, ctrl: SimController, ops: list[_Op]):
        self.ctrl = ctrl
        self.ops = ops
        self.pc = 0
        self.keep_running = True
        self._wait_ticks = 0
        self._wait_still = False

    def halt(self) -> None:
        """The program stops."""
        self.keep_running = False

    def step(self) -> None:
        """One controller cycle."""
        ctrl, arm = self.ctrl, self.ctrl.arm
        if self._wait_ticks > 0:
            self._wait_ticks -= 1
            if self._wait_ticks > 0:
                return
        if self._wait_still:
            if arm.busy:
                return
            self._wait_still = False
        while self.pc < len(self.ops):
            op = self.ops[self.pc]
            self.pc += 1
            if op.kind == "write":
                index, value = op.values
                if 0 <= index < len(ctrl.out_int):
                    ctrl.out_int[index] = value
                continue
            if op.kind == "watchdog":
                register, hz = op.values
                ctrl.set_watchdog(hz, register)
                continue
            if op.kind == "servoj":
                q, t, lookahead, gain = op.values
                if not self._target_ok(q, "servoj") or not math.isfinite(t + lookahead + gain):
                    return
                arm.servo_j(q, t, lookahead, gain)
                self._wait_ticks = max(1, round(t / ctrl.period))
                return
            if op.kind == "movej":
                q, a, v = op.values
                if not self._target_ok(q, "movej") or not math.isfinite(a + v):
                    return
                arm.move_j(q, v, a)
                self._wait_still = True
                return
            if op.kind == "movel":
                target, is_pose, a, v = op.values
                if not np.all(np.isfinite(target)) or not math.isfinite(a + v):
                    self._protective("movel target is not finite")
                    return
                if ctrl.line_to(target, is_pose, v, a):
                    self._wait_still = True
                return
            if op.kind == "stopj":
                arm.stop(op.values[0] if math.isfinite(op.values[0]) else 10.0)
                self._wait_still = True
                return
            if op.kind == "sleep":
                self._wait_ticks = max(1, round(op.values[0] / ctrl.period))
                return
        self.keep_running = False

    def _target_ok(self, q: np.ndarray, what: str) -> bool:
        lim = self.ctrl.arm.limits
        if not np.all(np.isfinite(q)):
            self._protective(f"{what} target is not finite")
            return False
        if np.any(q < lim.lower) or np.any(q > lim.upper):
            self._protective(f"{what} target {np.round(q, 4).tolist()} outside the joint limits")
            return False
        return True

    def _protective(self, reason: str) -> None:
        log.warning("ursim: protective stop: %s", reason)
        self.ctrl.trigger_protective_stop()
