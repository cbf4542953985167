"""URScript programs for UR script mode: a checked trajectory as a table of ``servoj`` rows.

:func:`servoj_program` writes the rows of a :class:`arm.controller.targets.TargetTable` (one
per controller cycle) as a straight-line program: each row is preceded by its row number
written to an output integer register, so the PC that monitors the run knows which target the
arm is following, and ``servoj`` holds each row for exactly one controller period (its ``t``).
The controller, not the PC, keeps the rate. With a watchdog, ``rtde_set_watchdog`` stops the
program when the PC stops writing its input register (a PC that died or hung).

After the last row the program writes N and keeps commanding the end point for ``hold`` [s]
(rows of the last target): a UR stops the arm where it is when its program ends, and servoj
trails its targets, so a program that ended with its last row would leave the arm short of
the end. The monitor completes the run once the arm is at the end point and ends the hold
with a replacing program. Its first write is the program's ``serial`` into
``SERIAL_REGISTER``: the register of the row belongs to the program that wrote that serial,
so the row a previous program left behind is never read as this program's.

The table reproduces the checked trajectory exactly at the controller's own rate (the same
samples the streamed mode would send), so no path tolerance is needed; ``movej`` with blend
radii would need one and is not used. A program is about 140 bytes per row (365 kB for 5.1 s at
500 Hz, and 70 kB for a 1 s hold); that size is what the loopback simulator is tested with, not
a real controller.
"""

from __future__ import annotations

import numpy as np

#: output_int_register that carries the row being executed (-1 before the first, N after)
PROGRESS_REGISTER = 12
#: output_int_register that carries the serial number of the program writing the row register
SERIAL_REGISTER = 13
#: input_int_register the PC writes to keep the program's watchdog alive (ur_rtde's I/O client
#: may write 18..22)
WATCHDOG_REGISTER = 18


def _vector(q: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.9g}" for v in q) + "]"


def servoj_program(
    Q: np.ndarray,
    period: float,
    *,
    lookahead: float = 0.1,
    gain: float = 300.0,
    watchdog_hz: float | None = 10.0,
    hold: float = 0.0,
    serial: int = 0,
    name: str = "harvest_arm_trajectory",
) -> str:
    """The URScript program that plays ``Q`` (N, 6) [rad], one row every ``period`` [s].

    Args:
        Q: joint targets [rad], shape (N, 6), the first where the arm is.
        period: controller period [s] (each row's servoj ``t``).
        lookahead: servoj lookahead time [s], in [0.03, 0.2].
        gain: servoj gain, in [100, 2000].
        watchdog_hz: the PC must write input_int_register_18 at least this often [Hz], or
            None for no watchdog.
        hold: after the last row, the last target is commanded this long [s] (whole periods).
        serial: written to output_int_register_13 first (which program writes the rows).
        name: program name.
    """
    Q = np.asarray(Q, dtype=float)
    hold_rows = int(np.ceil(max(hold, 0.0) / period - 1e-9))
    lines = [
        f"def {name}():",
        f"  # harvest-arm servoj table: {len(Q)} rows every {period:g} s, then {hold_rows} "
        "holding the end",
    ]
    if watchdog_hz is not None:
        lines.append(
            f'  rtde_set_watchdog("input_int_register_{WATCHDOG_REGISTER}", {watchdog_hz:g}, '
            '"stop")'
        )
    lines.append(f"  write_output_integer_register({SERIAL_REGISTER}, {int(serial)})")
    lines.append(f"  write_output_integer_register({PROGRESS_REGISTER}, -1)")
    tail = f", 0, 0, {period:g}, {lookahead:g}, {gain:g})"
    for k, q in enumerate(Q):
        lines.append(f"  write_output_integer_register({PROGRESS_REGISTER}, {k})")
        lines.append(f"  servoj({_vector(q)}{tail}")
    lines.append(f"  write_output_integer_register({PROGRESS_REGISTER}, {len(Q)})")
    if hold_rows:
        lines.extend([f"  servoj({_vector(Q[-1])}{tail}"] * hold_rows)
    lines.append("end")
    return "\n".join(lines) + "\n"


def stop_program(deceleration: float, name: str = "harvest_arm_stop") -> str:
    """A program that replaces the running one and brakes every joint at ``deceleration``
    [rad/s^2] (the leading joint)."""
    return f"def {name}():\n  stopj({deceleration:g})\nend\n"


def movej_program(
    path: np.ndarray, speed: float, acceleration: float, name: str = "harvest_arm_move"
) -> str:
    """A program of ``movej`` through joint waypoints (K, 6) [rad], stopping at each."""
    body = [f"  movej({_vector(q)}, a={acceleration:g}, v={speed:g})" for q in path]
    return "\n".join([f"def {name}():", *body, "end"]) + "\n"
