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
from arm.limits import check_joint_limits  # noqa: F401  (re-exported for the commands)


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
