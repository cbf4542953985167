"""The block description: rows of trees (generated) or a folder of scene files, one per row.

A block YAML holds only the keys of :class:`BlockSpec`; anything else is refused with the list
of valid keys. Lengths in [m], speeds in [m/s]. A folder instead of a YAML file is a block of
scene files (``*.yaml``, sorted by name), one row each, in the row frame W: the row runs along
y, the trees ahead of the platform path along +x (as :func:`planning.generate_orchard` lays
them out); every other setting keeps its default.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from arm.errors import FileFormatError, InvalidInput, UnknownName


@dataclass(frozen=True)
class BlockSpec:
    """An orchard block and the machine that harvests it.

    Attributes:
        rows: number of tree rows (the platform drives along each, serpentine).
        trees_per_row: trees in each row.
        tree_spacing: distance between neighbouring trunks in a row [m].
        row_spacing: distance between rows [m] (the platform's turn from one row to the next).
        canopy: canopy kind given to the generator (``apple``, ``grape``, and the kinds the
            generator adds).
        canopy_options: further generator options, passed through as keyword arguments.
        fruits_per_tree: fruits per tree (the generator shares ``fruits`` out over a row).
        arm: a shipped arm name, a spec or a URDF path.
        base_height: height of the arm base above the ground [m].
        gripper: :class:`planning.picking.gripper.Gripper` fields (default: the planner's).
        drop: the bin, TCP pointing down, at ``[x, y, z]`` in the arm base frame B [m]
            (default: the planner's drop poses, as ``demo``).
        platform_speed: the platform's driving speed between stops [m/s].
        seed: block seed; row r is generated from (seed, r), stop k's camera noise from
            (seed, row, k).
        scenes: scene files (one per row) instead of generated rows.
    """

    rows: int = 2
    trees_per_row: int = 10
    tree_spacing: float = 1.5
    row_spacing: float = 3.5
    canopy: str = "apple"
    canopy_options: dict[str, Any] = field(default_factory=dict)
    fruits_per_tree: int = 6
    arm: str = "ur5e"
    base_height: float = 1.1
    gripper: dict[str, Any] = field(default_factory=dict)
    drop: tuple[float, float, float] | None = None
    platform_speed: float = 0.5
    seed: int = 0
    scenes: tuple[str, ...] = ()

    def digest(self) -> str:
        """A short hash of every setting (a resumed block must match the journal's)."""
        text = json.dumps(asdict(self), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


KEYS = tuple(f.name for f in fields(BlockSpec) if f.name != "scenes")


def _int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise InvalidInput(name, value, f"an integer >= {low}")
    return value


def _positive(name: str, value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise InvalidInput(name, value, f"{what} > 0")
    if value == float("inf"):
        raise InvalidInput(name, value, f"a finite {what} > 0")
    return float(value)


def check_spec(spec: BlockSpec) -> BlockSpec:
    """``spec`` when every field is valid; InvalidInput naming the first bad one otherwise."""
    _int("rows", spec.rows, 1)
    _int("trees_per_row", spec.trees_per_row, 1)
    _int("fruits_per_tree", spec.fruits_per_tree, 1)
    _int("seed", spec.seed, 0)
    _positive("tree_spacing", spec.tree_spacing, "a distance [m]")
    _positive("row_spacing", spec.row_spacing, "a distance [m]")
    _positive("platform_speed", spec.platform_speed, "a speed [m/s]")
    h = spec.base_height
    if isinstance(h, bool) or not isinstance(h, (int, float)) or not 0.0 <= h <= 3.0:
        raise InvalidInput("base_height", h, "a height in [0, 3] m")
    if not isinstance(spec.canopy, str) or not spec.canopy:
        raise InvalidInput("canopy", spec.canopy, "a canopy kind name (apple, grape, ...)")
    for name in ("canopy_options", "gripper"):
        if not isinstance(getattr(spec, name), dict):
            raise InvalidInput(name, getattr(spec, name), "a mapping of option names to values")
    if spec.drop is not None:
        d = spec.drop
        ok = isinstance(d, (list, tuple)) and len(d) == 3
        if not ok or not all(isinstance(v, (int, float)) and abs(v) <= 2.0 for v in d):
            raise InvalidInput("drop", d, "[x, y, z] in the arm base frame, within 2 m [m]")
    if spec.gripper:
        from planning.picking.gripper import Gripper

        known = [f.name for f in fields(Gripper)]
        for key in spec.gripper:
            if key not in known:
                raise UnknownName("gripper", key, known)
    return spec


def load_block(path: str | Path) -> BlockSpec:
    """The block of a YAML file or of a folder of scene files (one per row).

    Raises:
        InvalidInput: a missing path, an unknown key (naming the valid ones), a bad value.
        FileFormatError: YAML that does not parse.
    """
    import yaml

    p = Path(path)
    if p.is_dir():
        scenes = tuple(str(s) for s in sorted(p.glob("*.yaml")) + sorted(p.glob("*.yml")))
        if not scenes:
            raise InvalidInput("block", str(path), "a folder holding scene files (*.yaml)")
        return check_spec(BlockSpec(rows=len(scenes), scenes=scenes))
    if not p.is_file():
        raise InvalidInput("block", str(path), "a block YAML file or a folder of scene files")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise FileFormatError(
            "block", str(path), f"valid YAML ({where}{getattr(error, 'problem', error)})"
        ) from None
    if data is None:
        raise FileFormatError("block", str(path), "a block description (the file is empty)")
    if not isinstance(data, dict):
        raise InvalidInput("block", str(path), "a mapping of block settings")
    return block_from_dict(data)


def block_from_dict(data: dict[str, Any]) -> BlockSpec:
    """A checked :class:`BlockSpec` from the settings of a block file."""
    for key in data:
        if key not in KEYS:
            raise UnknownName("block key", key, KEYS)
    values = dict(data)
    if values.get("drop") is not None and isinstance(values["drop"], list):
        values["drop"] = tuple(values["drop"])
    for name in ("canopy_options", "gripper"):
        if values.get(name) is None and name in values:
            values[name] = {}
    return check_spec(BlockSpec(**values))
