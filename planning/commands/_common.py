"""Helpers shared by the CLI topic modules: JSON output and joint-vector arguments."""

from __future__ import annotations

import argparse
import json
import math
import sys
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
