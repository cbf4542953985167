"""Helpers shared by the CLI topic modules: JSON output, joint-vector arguments, output paths."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from arm.errors import InvalidInput


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    """Add the ``--json`` flag every printing command takes."""
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")


def to_jsonable(value: Any) -> Any:
    """Convert numpy values (recursively) to plain Python for ``json.dumps``."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def print_json(value: Any) -> None:
    """Print ``value`` as indented JSON on stdout."""
    sys.stdout.write(json.dumps(to_jsonable(value), indent=2) + "\n")


def parse_joint_vector(field: str, text: str | list[str], dof: int, degrees: bool) -> np.ndarray:
    """Parse ``"q1,q2,..."`` (or a list of numbers) into a joint vector [rad].

    Args:
        field: flag name for the error message (``--from``).
        text: comma- or space-separated numbers, or a list of number strings.
        dof: expected number of joints.
        degrees: the numbers are in degrees.
    """
    parts = text if isinstance(text, list) else text.replace(",", " ").split()
    try:
        values = np.array([float(p) for p in parts])
    except ValueError:
        raise InvalidInput(field, text, f"{dof} numbers") from None
    if values.shape != (dof,) or not np.all(np.isfinite(values)):
        raise InvalidInput(field, text, f"{dof} finite numbers")
    return np.radians(values) if degrees else values


def check_joint_limits(
    field: str,
    q: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    degrees: bool,
    fix: str = "add --deg",
) -> np.ndarray:
    """Return ``q`` [rad] when it lies within [lower, upper], else InvalidInput naming the joint.

    The message shows the value as the user typed it (degrees with ``--deg``) and, when the
    numbers would fit the limits read as degrees, says so: ``fk ur5e 0 -90 90 ...`` without
    ``--deg`` is the usual slip.

    Args:
        field: flag or file field for the message (``--ref``, ``mount.q``).
        q: joint positions [rad], shape (dof,).
        lower, upper: joint position limits [rad], shape (dof,).
        degrees: the user gave degrees (only changes how the value is shown).
        fix: what the message tells the user to do about degrees (a file field: "convert to
            rad").
    """
    outside = np.flatnonzero((q < lower) | (q > upper))
    if outside.size == 0:
        return q
    j = int(outside[0])
    shown = float(np.degrees(q[j])) if degrees else float(q[j])
    expected = f"within joint {j + 1}'s limits [{lower[j]:.6g}, {upper[j]:.6g}] rad"
    as_degrees = np.radians(q)
    if not degrees and np.all((as_degrees >= lower) & (as_degrees <= upper)):
        expected += f" (these look like degrees: {fix})"
    raise InvalidInput(f"{field}[{j + 1}]", round(shown, 6), expected)


def check_output_path(field: str, path: str, *, folder: bool = False) -> Path:
    """Check before any work that ``path`` can be written; InvalidInput naming ``field`` if not.

    Missing parent folders are fine (they are created); a parent that is a file, an existing
    folder where a file is wanted (or a file where a folder is wanted), and a folder without
    write permission are refused.

    Args:
        field: the flag (``--out``).
        path: the output path.
        folder: the output is a folder (``workspace --out DIR``).
    """
    target = Path(path)
    if str(path).strip() == "":
        raise InvalidInput(field, path, "a file path")
    if folder and target.exists() and not target.is_dir():
        raise InvalidInput(field, path, "a folder (not an existing file)")
    if not folder and target.is_dir():
        raise InvalidInput(field, path, "a file path (this is a folder)")
    parent = target.resolve().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InvalidInput(field, path, f"a path whose parent {str(parent)!r} is a folder")
    if not os.access(target if target.exists() else parent, os.W_OK):
        raise InvalidInput(field, path, "a writable path (permission denied)")
    return target
