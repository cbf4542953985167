"""Gripper files (``--gripper gripper.yaml``): the gripper's geometry and timing as config.

Format (lengths in [m] unless ``units: mm``, times in [s])::

    name: soft-finger gripper   # optional label
    kind: fingers               # fingers | vacuum_tube | cutter
    length: 0.16                # grasp point G along the tool z axis from where it is mounted
    radius: 0.035               # the body: a capsule of this radius along the tool z axis
    clearance: 0.045            # optional: the body ends this far before G (default per kind)
    surface_offset: -0.01       # optional: G relative to the fruit surface (default per kind)
    close_time: 0.25            # optional: default per kind
    open_time: 0.2              # optional: default per kind
    in_tool: auto               # optional: true | false | auto (default auto)
    units: m                    # optional: m | mm (lengths)

``in_tool`` says whether the arm spec's ``tool:`` already is this gripper (its TCP is the grasp
point G), so the gripper is not added a second time beyond it: ``true`` (it is), ``false``
(the gripper starts at the spec's TCP, as on the shipped arms, whose ``tool:`` is the flange)
or ``auto``: true exactly when the spec's ``tool:`` is a pure offset along the flange's z axis
within :data:`IN_TOOL_TOLERANCE` of ``length``. The default gripper (no file) follows the
``auto`` rule too.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from arm.errors import FileFormatError, InvalidInput, UnknownName
from planning.picking.gripper import GRAPE_CUTTER, KINDS, Gripper

#: |tool offset - length| [m] within which ``in_tool: auto`` reads the spec's tool as the gripper.
IN_TOOL_TOLERANCE = 0.005

#: Longest gripper [m]: a longer value in metres is millimetres under the wrong unit.
MAX_LENGTH = 1.5

KEYS = (
    "name", "kind", "length", "radius", "clearance", "surface_offset", "close_time",
    "open_time", "in_tool", "units",
)  # fmt: skip

#: Per-kind defaults of the optional fields (clearance and surface offset in [m], times [s]).
DEFAULTS = {
    "fingers": dict(clearance=0.045, surface_offset=-0.01, close_time=0.25, open_time=0.2),
    "vacuum_tube": dict(clearance=0.0, surface_offset=0.0, close_time=0.15, open_time=0.1),
    "cutter": dict(
        clearance=GRAPE_CUTTER.finger_clearance,
        surface_offset=0.0,
        close_time=GRAPE_CUTTER.close_time,
        open_time=GRAPE_CUTTER.open_time,
    ),
}


def tool_is_gripper(X_FT: np.ndarray | None, length: float) -> bool:
    """The ``auto`` rule: the spec's tool ``X_FT`` (4x4) is a pure offset along the flange z
    axis within :data:`IN_TOOL_TOLERANCE` of ``length`` [m]."""
    if X_FT is None:
        return False
    X = np.asarray(X_FT, dtype=float)
    straight = np.allclose(X[:3, :3], np.eye(3), atol=1e-6) and np.allclose(X[:2, 3], 0, atol=1e-6)
    return bool(straight and abs(X[2, 3] - length) <= IN_TOOL_TOLERANCE)


def resolve_in_tool(gripper: Gripper, X_FT: np.ndarray | None) -> Gripper:
    """``gripper`` with ``in_tool`` set by the ``auto`` rule for an arm whose tool is ``X_FT``
    (``gripper`` itself when that changes nothing)."""
    import dataclasses

    in_tool = tool_is_gripper(X_FT, gripper.length)
    return gripper if in_tool == gripper.in_tool else dataclasses.replace(gripper, in_tool=in_tool)


def _number(where: str, key: str, value: Any, scale: float, positive: bool) -> float:
    field = f"{where}.{key}"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InvalidInput(field, value, "a finite number")
    if positive and value <= 0:
        raise InvalidInput(field, value, "a positive number")
    return float(value) * scale


def gripper_from_dict(d: Any, *, where: str = "gripper", X_FT: np.ndarray | None = None) -> Gripper:
    """A :class:`Gripper` from a parsed gripper file (see the module docstring).

    Args:
        d: the parsed YAML mapping.
        where: prefix of field names in error messages.
        X_FT: the arm's flange -> TCP transform 4x4, for ``in_tool: auto`` (None: not in tool).

    Raises:
        InvalidInput: a missing or non-positive size or time, a non-finite value, a length in
            millimetres under ``units: m``. UnknownName: an unknown key, kind or unit.
    """
    if not isinstance(d, dict):
        raise InvalidInput(where, d, "a mapping with kind, length and radius")
    unknown = sorted(str(k) for k in d if k not in KEYS)
    if unknown:
        raise UnknownName(f"{where}.{unknown[0]}", unknown[0], KEYS)
    for key in ("kind", "length", "radius"):
        if d.get(key) is None:
            raise InvalidInput(f"{where}.{key}", None, "a value (missing)")
    kind = d["kind"]
    if kind not in KINDS:
        raise UnknownName(f"{where}.kind", kind, KINDS)
    units = d.get("units", "m")
    if units not in ("m", "mm"):
        raise UnknownName(f"{where}.units", units, ("m", "mm"))
    scale = 0.001 if units == "mm" else 1.0
    length = _number(where, "length", d["length"], scale, True)
    if length > MAX_LENGTH:
        raise InvalidInput(
            f"{where}.length", d["length"], f"<= {MAX_LENGTH} m (millimetres? set units: mm)"
        )
    radius = _number(where, "radius", d["radius"], scale, True)
    defaults = DEFAULTS[kind]
    values = {}
    for key, positive, unit in (
        ("clearance", False, scale),
        ("surface_offset", False, scale),
        ("close_time", True, 1.0),
        ("open_time", True, 1.0),
    ):
        values[key] = (
            defaults[key] if d.get(key) is None else _number(where, key, d[key], unit, positive)
        )
    if not 0 <= values["clearance"] < length:
        raise InvalidInput(f"{where}.clearance", d.get("clearance"), f"in [0, {length}) m")
    name = d.get("name", f"{kind.replace('_', ' ')} gripper")
    if not isinstance(name, str) or not name:
        raise InvalidInput(f"{where}.name", name, "a label")
    in_tool = d.get("in_tool", "auto")
    if in_tool not in (True, False, "auto"):
        raise InvalidInput(f"{where}.in_tool", in_tool, "true, false or auto")
    if in_tool == "auto":
        in_tool = tool_is_gripper(X_FT, length)
    return Gripper(
        name=name,
        length=length,
        radius=radius,
        finger_clearance=values["clearance"],
        surface_offset=values["surface_offset"],
        close_time=values["close_time"],
        open_time=values["open_time"],
        holds_sphere=kind != "cutter",
        kind=kind,
        in_tool=bool(in_tool),
    )


def load_gripper(path: str | Path, *, X_FT: np.ndarray | None = None) -> Gripper:
    """Read a gripper file; errors name ``<path>: <field>``."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise FileFormatError(str(path), error.strerror, "a readable gripper file") from None
    try:
        d = yaml.safe_load(text)
    except yaml.YAMLError as error:
        line = getattr(getattr(error, "problem_mark", None), "line", None)
        where = f"{path}:{line + 1}" if line is not None else str(path)
        raise FileFormatError(where, "invalid YAML", "a gripper YAML file") from None
    return gripper_from_dict(d, where=f"{path}: gripper", X_FT=X_FT)
