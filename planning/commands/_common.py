"""Helpers shared by the CLI topic modules: JSON output, joint-vector arguments, output paths."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from arm.errors import InvalidInput
from arm.io.write import check_output, check_outputs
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


def check_output_path(
    field: str,
    path: str,
    *,
    folder: bool = False,
    inputs: Iterable[tuple[str, str | None]] = (),
) -> Path:
    """Check before any work that ``path`` can be written; InvalidInput naming ``field`` if not.

    See :func:`arm.io.write.check_output`: missing parent folders are fine (created when
    written); a folder where a file is wanted (or a file where a folder is wanted), a device, a
    symbolic link, a folder that refuses a new file and any of ``inputs`` are refused.

    Args:
        field: the flag (``--out``).
        path: the output path.
        folder: the output is a folder (``workspace --out DIR``).
        inputs: ``(flag, path)`` of the command's input files (None skipped).
    """
    return check_output(field, path, folder=folder, inputs=_with_shipped(inputs))


def check_output_paths(
    outputs: Iterable[tuple[str, str | None]], *, inputs: Iterable[tuple[str, str | None]] = ()
) -> list[Path]:
    """:func:`check_output_path` for each ``(flag, path)`` (None skipped), all different."""
    return check_outputs(outputs, inputs=_with_shipped(inputs))


def _with_shipped(inputs: Iterable[tuple[str, str | None]]) -> list[tuple[str, str | None]]:
    """``inputs`` plus the spec file behind each shipped arm name (``ur5e``): never an output."""
    from arm.model import URDF_DIR

    out = list(inputs)
    for flag, value in list(out):
        if value and "/" not in str(value) and (URDF_DIR / f"{value}.yaml").is_file():
            out.append((flag, str(URDF_DIR / f"{value}.yaml")))
    return out
