"""An ``execute --log run.csv`` file as the viewer draws it: reference and measured TCP paths,
the measured joints, and where a fault stopped the arm.

The log has one row per control cycle (:meth:`arm.controller.result.ExecutionLog.write_csv`):
``t, phase, q_ref1.., ..., q1.., qd1.., x_ref, y_ref, z_ref, x, y, z, ...``; positions in the
arm base frame B [m]. ``phase`` is 0 while tracking and 1 once a fault has stopped tracking,
so the fault is where the first phase-1 row is.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arm.errors import FileFormatError

REQUIRED = ("t", "phase", "x_ref", "y_ref", "z_ref", "x", "y", "z")


@dataclass(frozen=True)
class ExecutionTrace:
    """A logged execution.

    Attributes:
        t: cycle times [s], shape (N,).
        p_ref: reference TCP positions p_BT [m], shape (N, 3).
        p: measured TCP positions p_BT [m], shape (N, 3).
        q: measured joints [rad], shape (N, dof).
        fault_index: first row after a fault stopped tracking, or None.
        path: the file read.
    """

    t: np.ndarray
    p_ref: np.ndarray
    p: np.ndarray
    q: np.ndarray
    fault_index: int | None
    path: Path

    @property
    def fault_time(self) -> float | None:
        """Time [s] of the fault, or None."""
        return None if self.fault_index is None else float(self.t[self.fault_index])


def load_execution(path: str | Path, dof: int = 6) -> ExecutionTrace:
    """Read an execution log CSV; FileFormatError naming the file and the column if malformed."""
    path = Path(path)
    try:
        with path.open(newline="") as handle:
            rows = list(csv.reader(handle))
    except OSError as error:
        raise FileFormatError(
            str(path), "unreadable", f"a readable log ({error.strerror})"
        ) from None
    except (csv.Error, UnicodeDecodeError) as error:
        raise FileFormatError(str(path), str(error), "an execution log CSV") from None
    if not rows:
        raise FileFormatError(str(path), "an empty file", "an execution log CSV (execute --log)")
    header = [h.strip() for h in rows[0]]
    columns = {name: k for k, name in enumerate(header)}
    needed = list(REQUIRED) + [f"q{j + 1}" for j in range(dof)]
    missing = [name for name in needed if name not in columns]
    if missing:
        raise FileFormatError(
            f"{path}: header", ",".join(missing[:4]), "the columns of execute --log (missing)"
        )
    body = rows[1:]
    if not body:
        raise FileFormatError(str(path), "a header only", "at least one logged cycle")
    table = np.empty((len(body), len(needed)))
    for i, row in enumerate(body):
        for k, name in enumerate(needed):
            cell = row[columns[name]] if columns[name] < len(row) else ""
            try:
                value = float(cell)
            except ValueError:
                raise FileFormatError(
                    f"{path}: row {i + 2} column {name}", cell, "a number"
                ) from None
            if not math.isfinite(value):
                raise FileFormatError(f"{path}: row {i + 2} column {name}", cell, "a finite number")
            table[i, k] = value
    t = table[:, 0]
    if np.any(np.diff(t) < 0):
        bad = int(np.argmax(np.diff(t) < 0)) + 3
        raise FileFormatError(f"{path}: row {bad} column t", float(t[bad - 2]), "increasing times")
    stopped = np.flatnonzero(table[:, 1] >= 1)
    return ExecutionTrace(
        t=t,
        p_ref=table[:, 2:5],
        p=table[:, 5:8],
        q=table[:, 8 : 8 + dof],
        fault_index=int(stopped[0]) if len(stopped) else None,
        path=path,
    )
