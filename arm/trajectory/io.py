"""Trajectory files: the trajectory JSON (``{t, q, qd, qdd}``) and CSV with one row per sample."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from arm.errors import FileFormatError, InvalidInput
from arm.io.read import load_json, read_text
from arm.io.write import atomic_open

if TYPE_CHECKING:
    from arm.trajectory.trajectory import Trajectory

SUFFIXES = (".json", ".csv")


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise InvalidInput("path", str(path), "a .json or .csv file name")
    return suffix


def csv_header(dof: int, steps: bool = False) -> list[str]:
    """Column names: ``t, q1..qN, qd1..qdN, qdd1..qddN`` (then ``qdd_before1..N`` when the
    acceleration steps at samples, see :meth:`Trajectory.to_dict`)."""
    names = (
        ["t"]
        + [f"q{j + 1}" for j in range(dof)]
        + [f"qd{j + 1}" for j in range(dof)]
        + [f"qdd{j + 1}" for j in range(dof)]
    )
    return names + ([f"qdd_before{j + 1}" for j in range(dof)] if steps else [])


def save_trajectory(traj: Trajectory, path: str | Path, rate_hz: float | None = None) -> Path:
    """Write ``traj`` to ``path`` (.json or .csv); samples at the breaks unless ``rate_hz``."""
    path = Path(path)
    suffix = _suffix(path)
    data = traj.to_dict(rate_hz=rate_hz)
    if suffix == ".json":
        with atomic_open(path) as handle:
            handle.write(json.dumps(data) + "\n")
        return path
    with atomic_open(path, newline="") as handle:
        writer = csv.writer(handle)
        steps = "qdd_before" in data
        writer.writerow(csv_header(traj.dof, steps))
        before = data["qdd_before"] if steps else [[] for _ in data["t"]]
        rows = zip(data["t"], data["q"], data["qd"], data["qdd"], before, strict=True)
        for t, q, qd, qdd, qb in rows:
            writer.writerow([repr(t)] + [repr(v) for v in (*q, *qd, *qdd, *qb)])
    return path


def load_trajectory(path: str | Path) -> Trajectory:
    """Read a .json or .csv trajectory file into a :class:`Trajectory`."""
    from arm.trajectory.trajectory import Trajectory

    path = Path(path)
    suffix = _suffix(path)
    if suffix == ".json":
        data = load_json(path, "trajectory", expected="a trajectory JSON")
        try:
            return Trajectory.from_dict(data)
        except InvalidInput as error:
            raise FileFormatError(f"{path}:{error.field}", error.value, error.expected) from None
    text = read_text(path, "trajectory", expected="a trajectory CSV")
    rows = list(csv.reader(text.splitlines()))
    if len(rows) < 3:
        raise FileFormatError(str(path), f"{len(rows)} rows", "a header and at least 2 samples")
    header = [h.strip() for h in rows[0]]
    steps = any(h.startswith("qdd_before") for h in header)
    dof = (len(header) - 1) // (4 if steps else 3)
    if dof < 1 or header != csv_header(dof, steps):
        raise FileFormatError(
            f"{path}:header", ",".join(header), "t,q1..qN,qd1..qdN,qdd1..qddN[,qdd_before1..N]"
        )
    try:
        table = np.array([[float(v) for v in row] for row in rows[1:] if row], dtype=float)
    except ValueError:
        raise FileFormatError(str(path), "a non-numeric cell", "numbers in every cell") from None
    if table.ndim != 2 or table.shape[1] != len(header):
        raise FileFormatError(str(path), "ragged rows", f"{len(header)} columns in every row")
    try:
        return Trajectory.from_samples(
            table[:, 0],
            table[:, 1 : 1 + dof],
            table[:, 1 + dof : 1 + 2 * dof],
            table[:, 1 + 2 * dof : 1 + 3 * dof],
            table[:, 1 + 3 * dof :] if steps else None,
        )
    except InvalidInput as error:
        raise FileFormatError(f"{path}:{error.field}", error.value, error.expected) from None
