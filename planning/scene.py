"""Scenes: named obstacle primitives, fruits, a home configuration and a drop pose.

Everything is expressed in the arm base frame B [m]. A scene file (YAML, DESIGN.md's contract)
may instead say ``frame: world`` and give ``robot_base`` (X_WB as ``{xyz, rpy}``); it is then
converted to B on load. Obstacle primitives:

- ``box``: ``size`` (3,) full edge lengths, pose ``X_BO`` (centre and axes);
- ``sphere``: radius, centre = translation of ``X_BO``;
- ``cylinder``: radius, ``length`` along the local z axis, centred at ``X_BO``;
- ``capsule``: radius and segment of ``length`` along local z centred at ``X_BO`` (branches and
  trellis wires are capsules);
- ``plane``: the solid half-space below the plane, local z = outward normal, ``X_BO`` on it.

A point cloud (``{type: points, file | points, voxel}``) becomes one axis-aligned box per
occupied voxel, all sharing the obstacle's ``group`` name.

Every obstacle and fruit has a contact class, ``hard`` or ``soft``, and a ``max_depth`` [m]
(:mod:`planning.contact`: defaults from name, group and type; a scene entry may set
``contact`` and ``max_depth``, and a top-level ``groups: {<group or name>: {contact,
max_depth}}`` sets them for a group; the group ``fruits`` applies to every fruit). A fruit may
carry a ``category`` (``isolated``, ``cluster``, ``against_branch``, ``interior``).
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from arm.errors import FileFormatError, InvalidInput, UnknownName
from arm.io.read import load_yaml, read_bytes, read_text
from arm.io.sizes import MAX_FRUITS, MAX_MAGNITUDE, MAX_OBSTACLES, MAX_POINTS, check_count
from arm.transforms import frame_along, invert, transform_from_xyz_rpy
from planning.contact import (
    FRUIT_DEPTH,
    SOFT,
    check_category,
    check_contact,
    default_contact,
    parse_contact,
)

PRIMITIVE_TYPES = ("box", "sphere", "cylinder", "capsule", "plane")
FILE_TYPES = ("box", "sphere", "cylinder", "capsule", "wire", "plane", "points")


@dataclass(frozen=True)
class Primitive:
    """One obstacle primitive in the base frame (see the module docstring for the types).

    Attributes:
        name: unique name (used in colliding-pair reports and ``allowed``).
        type: ``box``, ``sphere``, ``cylinder``, ``capsule`` or ``plane``.
        X_BO: pose of the primitive's frame in B, shape (4, 4).
        size: box edge lengths [m], shape (3,) (zeros for other types).
        radius: sphere/cylinder/capsule radius [m].
        length: cylinder length or capsule segment length along local z [m].
        group: group name (a point cloud's voxels share one); defaults to ``name``.
        contact: ``hard`` or ``soft`` (default from name, group and type:
            :func:`planning.contact.default_contact`).
        max_depth: how far [m] the gripper and held fruit may push into it (0 when hard).
    """

    name: str
    type: str
    X_BO: np.ndarray
    size: np.ndarray = field(default_factory=lambda: np.zeros(3))
    radius: float = 0.0
    length: float = 0.0
    group: str = ""
    contact: str = ""
    max_depth: float | None = None

    def __post_init__(self) -> None:
        if self.type not in PRIMITIVE_TYPES:
            raise UnknownName("type", self.type, PRIMITIVE_TYPES)
        if not self.group:
            object.__setattr__(self, "group", self.name)
        contact, depth = self.contact, self.max_depth
        if not contact:
            default = default_contact(self.name, self.group, self.type, self.radius)
            contact, depth = default if depth is None else (SOFT if depth else default[0], depth)
        contact, depth = check_contact(self.name, contact, 0.0 if depth is None else depth)
        object.__setattr__(self, "contact", contact)
        object.__setattr__(self, "max_depth", depth)

    @property
    def soft(self) -> bool:
        """True for a soft body (the gripper may push into it by :attr:`max_depth`)."""
        return self.contact == SOFT and self.max_depth > 0

    @property
    def center(self) -> np.ndarray:
        """Centre p_BO [m], shape (3,)."""
        return self.X_BO[:3, 3].copy()

    def bounding_radius(self) -> float:
        """Radius of a sphere about :attr:`center` containing the primitive [m] (inf: plane)."""
        if self.type == "box":
            return float(np.linalg.norm(self.size) / 2)
        if self.type == "sphere":
            return self.radius
        if self.type in ("cylinder", "capsule"):
            half = self.length / 2
            return (
                float(math.hypot(self.radius, half))
                if self.type == "cylinder"
                else half + self.radius
            )
        return math.inf

    def moved(self, X_AB: np.ndarray) -> Primitive:
        """The same primitive expressed in frame A, given X_AB."""
        return Primitive(**{**self.__dict__, "X_BO": X_AB @ self.X_BO})


def box(
    name: str, size: Any, X_BO: np.ndarray | None = None, group: str = "", **contact: Any
) -> Primitive:
    """A box of edge lengths ``size`` [m] at pose ``X_BO`` (default identity); ``contact``:
    optional ``contact`` and ``max_depth`` (as :class:`Primitive`)."""
    return Primitive(
        name,
        "box",
        np.eye(4) if X_BO is None else np.asarray(X_BO, float),
        np.asarray(size, float),
        group=group,
        **contact,
    )


def sphere(name: str, center: Any, radius: float, **contact: Any) -> Primitive:
    """A sphere of ``radius`` [m] at ``center`` (3,) [m]."""
    X = np.eye(4)
    X[:3, 3] = center
    return Primitive(name, "sphere", X, radius=float(radius), **contact)


def cylinder(name: str, radius: float, length: float, X_BO: np.ndarray) -> Primitive:
    """A cylinder along the local z of ``X_BO``, centred at its origin."""
    return Primitive(
        name, "cylinder", np.asarray(X_BO, float), radius=float(radius), length=float(length)
    )


def capsule(
    name: str, p_from: Any, p_to: Any, radius: float, group: str = "", **contact: Any
) -> Primitive:
    """A capsule (swept sphere) of ``radius`` [m] around the segment p_from -> p_to [m]."""
    length = float(np.linalg.norm(np.asarray(p_to, float) - np.asarray(p_from, float)))
    return Primitive(
        name,
        "capsule",
        frame_along(p_from, p_to),
        radius=float(radius),
        length=length,
        group=group,
        **contact,
    )


def plane(name: str, normal: Any, offset: float) -> Primitive:
    """The solid half-space ``{p : n . p <= offset}`` (``normal`` is normalised)."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    X = frame_along(np.zeros(3), n)
    X[:3, 3] = n * offset
    return Primitive(name, "plane", X)


def voxel_boxes(name: str, points: np.ndarray, voxel: float) -> list[Primitive]:
    """One axis-aligned box of edge ``voxel`` [m] per voxel holding at least one point."""
    cells = np.unique(np.floor(np.asarray(points, float) / voxel).astype(np.int64), axis=0)
    out = []
    for k, cell in enumerate(cells):
        X = np.eye(4)
        X[:3, 3] = (cell + 0.5) * voxel
        out.append(box(f"{name}[{k}]", [voxel] * 3, X, group=name))
    return out


@dataclass(frozen=True)
class Stem:
    """A fruit's stem: a cut point p_BS [m] (3,) and a unit axis (3,) pointing up the stem."""

    point: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class Fruit:
    """A fruit to pick, in the base frame.

    Attributes:
        id: identifier (unique within a scene or targets file).
        kind: ``apple``, ``citrus``, ``grape``, ...
        center: p_B(fruit centre) [m], shape (3,).
        radius: [m].
        maturity: 0..1 (1 = ripe), or None when unknown.
        confidence: detection confidence 0..1, or None.
        stem: the stem (grapes are picked at it), or None.
        covariance: uncertainty of ``center`` [m^2], shape (3, 3), or None.
        source: the detection id it came from, or None.
        category: ``isolated``, ``cluster``, ``against_branch`` or ``interior``, or None.
        contact: ``soft`` (default) or ``hard``: how the fruit counts when it is not the one
            being picked.
        max_depth: how far [m] the gripper and held fruit may push into it then.
    """

    id: str
    kind: str
    center: np.ndarray
    radius: float
    maturity: float | None = None
    confidence: float | None = None
    stem: Stem | None = None
    covariance: np.ndarray | None = None
    source: str | None = None
    category: str | None = None
    contact: str = SOFT
    max_depth: float = FRUIT_DEPTH

    def primitive(self) -> Primitive:
        """The fruit as a sphere obstacle named ``fruit:<id>`` (with its contact class)."""
        return sphere(
            f"fruit:{self.id}",
            self.center,
            self.radius,
            contact=self.contact,
            max_depth=self.max_depth,
        )


@dataclass(frozen=True)
class DropPose:
    """Where picked fruit goes: a TCP pose X_BD (4, 4) and/or a joint vector q (6,) [rad]."""

    X_BD: np.ndarray | None = None
    q: np.ndarray | None = None


@dataclass
class Scene:
    """Obstacles and fruits in the arm base frame.

    Attributes:
        obstacles: named primitives.
        fruits: the fruits (also obstacles for every fruit not being picked).
        home: home joint vector [rad] (6,), or None.
        bin: drop pose, or None.
        name: a label (file stem or generator name).
    """

    obstacles: list[Primitive] = field(default_factory=list)
    fruits: list[Fruit] = field(default_factory=list)
    home: np.ndarray | None = None
    bin: DropPose | None = None
    name: str = "scene"

    def names(self) -> list[str]:
        """Names of every obstacle and fruit primitive."""
        return [o.name for o in self.obstacles] + [f"fruit:{f.id}" for f in self.fruits]

    def primitives(self, *, fruits: bool = True) -> list[Primitive]:
        """Obstacles plus (by default) the fruits as spheres."""
        return list(self.obstacles) + ([f.primitive() for f in self.fruits] if fruits else [])

    def fruit(self, fruit_id: str) -> Fruit:
        """The fruit with ``fruit_id``; raises UnknownName listing the ids."""
        for f in self.fruits:
            if f.id == fruit_id:
                return f
        raise UnknownName("fruit", fruit_id, [f.id for f in self.fruits])

    def transformed(self, X_AB: np.ndarray) -> Scene:
        """The scene expressed in frame A, given X_AB."""
        fruits = []
        for f in self.fruits:
            stem = None
            if f.stem is not None:
                stem = Stem(X_AB[:3, :3] @ f.stem.point + X_AB[:3, 3], X_AB[:3, :3] @ f.stem.axis)
            cov = None if f.covariance is None else X_AB[:3, :3] @ f.covariance @ X_AB[:3, :3].T
            fruits.append(
                Fruit(
                    **{
                        **f.__dict__,
                        "center": X_AB[:3, :3] @ f.center + X_AB[:3, 3],
                        "stem": stem,
                        "covariance": cov,
                    }
                )
            )
        drop = self.bin
        if drop is not None and drop.X_BD is not None:
            drop = DropPose(X_AB @ drop.X_BD, drop.q)
        return Scene([o.moved(X_AB) for o in self.obstacles], fruits, self.home, drop, self.name)


# ----------------------------------------------------------------------------- parsing


def _num(field_name: str, value: Any, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InvalidInput(field_name, value, "a finite number")
    if abs(value) > MAX_MAGNITUDE:  # 1e300 would overflow (NaN poses) far downstream
        raise InvalidInput(field_name, value, f"a number of magnitude at most {MAX_MAGNITUDE:g}")
    if positive and value <= 0:
        raise InvalidInput(field_name, value, "a positive number")
    return float(value)


def _vec(field_name: str, value: Any, size: int) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != size:
        raise InvalidInput(field_name, value, f"a list of {size} numbers")
    return np.array([_num(f"{field_name}[{k}]", v) for k, v in enumerate(value)])


def _pose(field_name: str, entry: dict) -> np.ndarray:
    xyz = _vec(f"{field_name}.xyz", entry.get("xyz", [0, 0, 0]), 3)
    rpy = _vec(f"{field_name}.rpy", entry.get("rpy", [0, 0, 0]), 3)
    big = np.flatnonzero(np.abs(rpy) > 2 * math.pi + 1e-9)
    if big.size:
        j = int(big[0])
        raise InvalidInput(
            f"{field_name}.rpy[{j}]", entry["rpy"][j], "an angle [rad], |a| <= 2 pi (degrees?)"
        )
    return transform_from_xyz_rpy(xyz, rpy)


def _read_points(field_name: str, entry: dict, base_dir: Path | None) -> np.ndarray:
    if "points" in entry:
        try:
            pts = np.asarray(entry["points"], dtype=float)
        except (TypeError, ValueError):
            raise InvalidInput(f"{field_name}.points", entry["points"], "(N, 3) numbers") from None
    elif "file" in entry:
        path = Path(entry["file"])
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        try:
            if path.suffix == ".npy":
                pts = np.load(io.BytesIO(read_bytes(path, "point cloud")), allow_pickle=False)
            else:
                text = read_text(path, "point cloud")
                pts = np.loadtxt(io.StringIO(text), delimiter=None, ndmin=2)
        except FileFormatError:
            raise
        except (OSError, ValueError, EOFError) as error:
            raise FileFormatError(
                f"{field_name}.file", str(path), f"a readable .npy/.xyz file ({error})"
            ) from None
    else:
        raise InvalidInput(field_name, entry, "a points entry with 'file' or 'points'")
    if pts.ndim == 2:
        check_count(f"{field_name}.points", len(pts), MAX_POINTS, "points")
    if pts.ndim != 2 or pts.shape[1] < 3 or not np.all(np.isfinite(pts[:, :3])):
        raise InvalidInput(f"{field_name}.points", f"shape {pts.shape}", "(N, 3) finite points [m]")
    return pts[:, :3]


#: The keys each obstacle type reads (besides ``type`` and ``name``); any other key is refused,
#: so a box given ``center`` instead of ``xyz`` is not silently placed at the origin.
OBSTACLE_KEYS = {
    "box": ("size", "xyz", "rpy"),
    "sphere": ("center", "radius"),
    "cylinder": ("radius", "length", "xyz", "rpy"),
    "capsule": ("from", "to", "radius"),
    "wire": ("from", "to", "radius"),
    "plane": ("normal", "offset"),
    "points": ("file", "points", "voxel"),
}

#: A fruit radius [m] above this is a unit slip (millimetres), not a fruit.
MAX_FRUIT_RADIUS = 0.5


def _joint_angles(field_name: str, value: Any) -> np.ndarray:
    """A joint vector [rad] from a scene (``home``, ``bin.q``); |q| > 2 pi reads as degrees."""
    size = len(value) if isinstance(value, list) and value else 6
    q = _vec(field_name, value, size)
    big = np.flatnonzero(np.abs(q) > 2 * math.pi + 1e-9)
    if big.size:
        j = int(big[0])
        raise InvalidInput(
            f"{field_name}[{j}]", value[j], "joint angles [rad], |q| <= 2 pi (degrees? convert)"
        )
    return q


#: Keys every obstacle entry may carry besides its type's (contact class, group).
COMMON_KEYS = ("type", "name", "group", "contact", "max_depth")


def groups_from_dict(entries: Any) -> dict[str, dict]:
    """Parse a scene's ``groups:`` mapping ``{group or name: {contact, max_depth}}``."""
    if entries is None:
        return {}
    if not isinstance(entries, dict):
        raise InvalidInput("groups", entries, "a mapping {group: {contact, max_depth}}")
    out = {}
    for name, g in entries.items():
        f = f"groups.{name}"
        if not isinstance(g, dict):
            raise InvalidInput(f, g, "a mapping with contact and/or max_depth")
        unknown = sorted(str(key) for key in g if key not in ("contact", "max_depth"))
        if unknown:
            raise UnknownName(f"{f}.{unknown[0]}", unknown[0], ("contact", "max_depth"))
        parse_contact(f, g, ("soft", FRUIT_DEPTH))  # validated here, applied per entry
        out[str(name)] = g
    return out


def _with_contact(p: Primitive, f: str, entry: dict, groups: dict[str, dict]) -> Primitive:
    """``p`` with the contact class of its scene entry, its group's or its default."""
    group = groups.get(p.group, groups.get(p.name)) if groups else None
    if "contact" not in entry and "max_depth" not in entry and group is None:
        return p
    contact, depth = parse_contact(f, entry, (p.contact, p.max_depth), group)
    return Primitive(**{**p.__dict__, "contact": contact, "max_depth": depth})


def obstacles_from_list(
    entries: Any, base_dir: Path | None = None, groups: dict[str, dict] | None = None
) -> list[Primitive]:
    """Parse a scene's ``obstacles:`` list (DESIGN.md) into primitives; ``groups``: the
    scene's parsed ``groups:`` contact classes (:func:`groups_from_dict`)."""
    if entries is None:
        return []
    if not isinstance(entries, list):
        raise InvalidInput("obstacles", entries, "a list of obstacles")
    groups = groups or {}
    check_count("obstacles", len(entries), MAX_OBSTACLES, "obstacles")
    out: list[Primitive] = []
    for k, e in enumerate(entries):
        f = f"obstacles[{k}]"
        if not isinstance(e, dict):
            raise InvalidInput(f, e, "a mapping with a type")
        kind = e.get("type")
        if kind not in FILE_TYPES:
            raise UnknownName(f"{f}.type", kind, FILE_TYPES)
        known = (*COMMON_KEYS, *OBSTACLE_KEYS[kind])
        unknown = sorted(str(key) for key in e if key not in known)
        if unknown:
            raise UnknownName(f"{f}.{unknown[0]}", unknown[0], known)
        parse_contact(f, e, ("hard", 0.0))  # bad classes and depths fail before the geometry
        first = len(out)
        name = str(e.get("name", f"{kind}{k}"))
        group = e.get("group")
        if group is not None and (not isinstance(group, str) or not group):
            raise InvalidInput(f"{f}.group", group, "a group name")
        if kind == "box":
            size = _vec(f"{f}.size", e.get("size"), 3)
            if np.any(size <= 0):
                raise InvalidInput(f"{f}.size", e.get("size"), "positive edge lengths [m]")
            out.append(box(name, size, _pose(f, e)))
        elif kind == "sphere":
            out.append(
                sphere(
                    name,
                    _vec(f"{f}.center", e.get("center"), 3),
                    _num(f"{f}.radius", e.get("radius"), True),
                )
            )
        elif kind == "cylinder":
            out.append(
                cylinder(
                    name,
                    _num(f"{f}.radius", e.get("radius"), True),
                    _num(f"{f}.length", e.get("length"), True),
                    _pose(f, e),
                )
            )
        elif kind in ("capsule", "wire"):
            default_r = 0.002 if kind == "wire" else None
            radius = e.get("radius", default_r)
            out.append(
                capsule(
                    name,
                    _vec(f"{f}.from", e.get("from"), 3),
                    _vec(f"{f}.to", e.get("to"), 3),
                    _num(f"{f}.radius", radius, True),
                )
            )
        elif kind == "plane":
            normal = _vec(f"{f}.normal", e.get("normal", [0, 0, 1]), 3)
            if np.linalg.norm(normal) < 1e-9:
                raise InvalidInput(f"{f}.normal", e.get("normal"), "a non-zero normal")
            out.append(plane(name, normal, _num(f"{f}.offset", e.get("offset", 0.0))))
        else:
            voxel = _num(f"{f}.voxel", e.get("voxel", 0.05), True)
            out.extend(voxel_boxes(name, _read_points(f, e, base_dir), voxel))
        for i in range(first, len(out)):
            p = out[i]
            if group is not None and kind != "points":
                p = Primitive(**{**p.__dict__, "group": group, "contact": "", "max_depth": None})
            out[i] = _with_contact(p, f, e, groups)
    names = [o.name for o in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InvalidInput("obstacles.name", dup[0], "unique obstacle names")
    return out


def fruits_from_dict(
    entries: Any, field_name: str = "fruits", group: dict | None = None
) -> list[Fruit]:
    """Parse a list of fruit entries (scene ``fruits:`` or a targets JSON ``fruits``);
    ``group``: the scene's ``groups.fruits`` contact class, applied to fruits without one."""
    if entries is None:
        return []
    if not isinstance(entries, list):
        raise InvalidInput(field_name, entries, "a list of fruits")
    check_count(field_name, len(entries), MAX_FRUITS, "fruits")
    fruits = []
    for k, e in enumerate(entries):
        f = f"{field_name}[{k}]"
        if not isinstance(e, dict):
            raise InvalidInput(f, e, "a mapping with id, kind, center, radius")
        stem = None
        if e.get("stem") is not None:
            s = e["stem"]
            if not isinstance(s, dict):
                raise InvalidInput(f"{f}.stem", s, "a mapping with point and axis")
            axis = _vec(f"{f}.stem.axis", s.get("axis", [0, 0, 1]), 3)
            if np.linalg.norm(axis) < 1e-9:
                raise InvalidInput(f"{f}.stem.axis", s.get("axis"), "a non-zero axis")
            stem = Stem(_vec(f"{f}.stem.point", s.get("point"), 3), axis / np.linalg.norm(axis))
        cov = None
        if e.get("covariance") is not None:
            cov = np.asarray(e["covariance"], dtype=float)
            if cov.shape != (3, 3) or not np.all(np.isfinite(cov)):
                raise InvalidInput(f"{f}.covariance", e["covariance"], "a 3x3 matrix [m^2]")
        kind = e.get("kind", "apple")
        if not isinstance(kind, str) or not kind:
            raise InvalidInput(f"{f}.kind", kind, "a fruit kind name (apple, citrus, grape, ...)")
        radius = _num(f"{f}.radius", e.get("radius", 0.04), True)
        if radius > MAX_FRUIT_RADIUS:
            raise InvalidInput(
                f"{f}.radius", e.get("radius"), f"metres, <= {MAX_FRUIT_RADIUS} (millimetres?)"
            )
        opt = {}
        for key in ("maturity", "confidence"):
            if e.get(key) is not None:
                opt[key] = _num(f"{f}.{key}", e[key])
        opt["category"] = check_category(f"{f}.category", e.get("category"))
        opt["contact"], opt["max_depth"] = parse_contact(f, e, (SOFT, FRUIT_DEPTH), group)
        fruits.append(
            Fruit(
                id=str(e.get("id", k)),
                kind=kind,
                center=_vec(f"{f}.center", e.get("center"), 3),
                radius=radius,
                stem=stem,
                covariance=cov,
                source=None if e.get("source") is None else str(e["source"]),
                **opt,
            )
        )
    ids = [f.id for f in fruits]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise InvalidInput(f"{field_name}.id", dup[0], "unique fruit ids")
    return fruits


def scene_from_dict(d: Any, *, base_dir: Path | None = None, name: str = "scene") -> Scene:
    """Build a scene from a parsed YAML mapping (ours, or a MoveIt planning scene)."""
    if not isinstance(d, dict):
        raise FileFormatError("scene", type(d).__name__, "a mapping")
    if "world" in d and "obstacles" not in d:
        from planning.moveit_import import scene_from_moveit

        return scene_from_moveit(d, name=name)
    known = {"obstacles", "fruits", "home", "bin", "frame", "robot_base", "name", "groups"}
    unknown = sorted(set(d) - known)
    if unknown:
        raise UnknownName(f"scene.{unknown[0]}", unknown[0], sorted(known))
    home = None
    if d.get("home") is not None:
        home = _joint_angles("home", d["home"])
    drop = None
    if d.get("bin") is not None:
        b = d["bin"]
        if not isinstance(b, dict):
            raise InvalidInput("bin", b, "a mapping with xyz/rpy and/or q")
        q = None if b.get("q") is None else _joint_angles("bin.q", b["q"])
        X = _pose("bin", b) if ("xyz" in b or "rpy" in b) else None
        drop = DropPose(X, q)
    groups = groups_from_dict(d.get("groups"))
    scene = Scene(
        obstacles_from_list(d.get("obstacles"), base_dir, groups),
        fruits_from_dict(d.get("fruits"), group=groups.get("fruits")),
        home,
        drop,
        str(d.get("name", name)),
    )
    frame = d.get("frame", "base")
    if frame not in ("base", "world"):
        raise UnknownName("frame", frame, ["base", "world"])
    if frame == "world":
        if not isinstance(d.get("robot_base"), dict):
            raise InvalidInput("robot_base", d.get("robot_base"), "{xyz, rpy} of the arm base in W")
        scene = scene.transformed(invert(_pose("robot_base", d["robot_base"])))
    return scene


def load_scene(path: str | Path) -> Scene:
    """Read a scene YAML file (DESIGN.md's format or a MoveIt planning scene)."""
    path = Path(path)
    data = load_yaml(path, "scene", expected="a YAML scene mapping")
    if data is None:
        raise FileFormatError(str(path), "an empty file", "a YAML scene mapping")
    return scene_from_dict(data, base_dir=path.parent, name=path.stem)


def scene_to_dict(scene: Scene) -> dict:
    """A YAML-ready mapping of ``scene`` (base frame; point clouds are written as boxes)."""
    from arm.transforms import rpy_from_rotation

    def pose(X: np.ndarray) -> dict:
        return {"xyz": X[:3, 3].tolist(), "rpy": rpy_from_rotation(X[:3, :3]).tolist()}

    obstacles = []
    for o in scene.obstacles:
        if o.type == "box":
            obstacles.append(
                {"name": o.name, "type": "box", "size": o.size.tolist(), **pose(o.X_BO)}
            )
        elif o.type == "sphere":
            obstacles.append(
                {"name": o.name, "type": "sphere", "center": o.center.tolist(), "radius": o.radius}
            )
        elif o.type == "cylinder":
            obstacles.append(
                {
                    "name": o.name,
                    "type": "cylinder",
                    "radius": o.radius,
                    "length": o.length,
                    **pose(o.X_BO),
                }
            )
        elif o.type == "capsule":
            z = o.X_BO[:3, 2] * o.length / 2
            obstacles.append(
                {
                    "name": o.name,
                    "type": "capsule",
                    "from": (o.center - z).tolist(),
                    "to": (o.center + z).tolist(),
                    "radius": o.radius,
                }
            )
        else:
            n = o.X_BO[:3, 2]
            obstacles.append(
                {
                    "name": o.name,
                    "type": "plane",
                    "normal": n.tolist(),
                    "offset": float(n @ o.center),
                }
            )
        if o.group != o.name:
            obstacles[-1]["group"] = o.group
        obstacles[-1].update(contact=o.contact, max_depth=o.max_depth)
    fruits = []
    for f in scene.fruits:
        entry: dict[str, Any] = {
            "id": f.id,
            "kind": f.kind,
            "center": f.center.tolist(),
            "radius": f.radius,
        }
        for key in ("maturity", "confidence", "source", "category"):
            if getattr(f, key) is not None:
                entry[key] = getattr(f, key)
        if f.stem is not None:
            entry["stem"] = {"point": f.stem.point.tolist(), "axis": f.stem.axis.tolist()}
        if f.covariance is not None:
            entry["covariance"] = f.covariance.tolist()
        entry.update(contact=f.contact, max_depth=f.max_depth)
        fruits.append(entry)
    out: dict[str, Any] = {"name": scene.name, "obstacles": obstacles, "fruits": fruits}
    if scene.home is not None:
        out["home"] = np.asarray(scene.home).tolist()
    if scene.bin is not None:
        b: dict[str, Any] = {}
        if scene.bin.X_BD is not None:
            b.update(pose(scene.bin.X_BD))
        if scene.bin.q is not None:
            b["q"] = np.asarray(scene.bin.q).tolist()
        out["bin"] = b
    return out
