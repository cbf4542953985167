"""The plan document: the one contract between the picking planner and the arm.

A plan (DESIGN.md's plan JSON) is written by ``harvest-arm plan``
(:func:`planning.picking.plan_io.plan_document` builds it from a pick plan, with the records
and :meth:`PlanSegment.to_dict` of this module) and read by this module alone, for
``execute`` (:mod:`arm.controller.plan`), the pre-execution proof
(:mod:`planning.picking.plan_proof`), the plan re-checks (:mod:`planning.picking.recheck`) and
the viewer (:mod:`planning.view.plan_data`).

``{arm, scene, fruits_from, start, drop, gripper, summary, fruits: [{id, kind, category,
status, reason, order, target, planning_time_s, motion_time_s, time_capped, soft_contacts,
grasp, segments: [{name, t, q, qd, qdd, gripper?, allowed, attached, held_radius?, soft?,
stages?: [{name, t: [t0, t1], allowed, attached, held_radius?, soft?}]}]}]}``. Times [s] from
each segment's start, joints [rad], lengths [m]. A segment made of several planning stages
run without stopping (joined at speed) lists each stage's time span and its own collision
rules in ``stages``. A bare trajectory ``{t, q, qd?, qdd?}`` reads as a plan of one segment
that belongs to no fruit (fruit id ``""``).

Vocabularies are enums whose members are their JSON strings (:class:`enum.StrEnum`: they
compare equal to, and serialise as, those strings): :class:`FruitStatus`,
:class:`GripperAction`, :class:`FruitsFrom`. Every reader error is a
:class:`arm.errors.FileFormatError` naming the field (``plan.json:fruits[2].segments[0].q``)
and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np

from arm.errors import FileFormatError, InvalidInput
from arm.io.read import load_json
from arm.trajectory import Trajectory

__all__ = [
    "DEFAULT_GRIPPER_TIME",
    "FruitStatus",
    "FruitsFrom",
    "GripperAction",
    "PlanDocument",
    "PlanFruit",
    "PlanSegment",
    "StageSpan",
    "gripper_times",
    "load_plan_document",
    "read_plan_document",
    "read_segment",
]

#: Seconds a gripper action takes when the plan does not say [s].
DEFAULT_GRIPPER_TIME = 0.3


class FruitStatus(StrEnum):
    """A fruit's outcome in a plan (and a picking stage's)."""

    PLANNED = "planned"
    UNREACHABLE = "unreachable"
    IN_COLLISION = "in_collision"
    REJECTED = "rejected"
    FAILED = "failed"


class GripperAction(StrEnum):
    """The gripper action a segment ends with (the arm holds still while it acts)."""

    CLOSE = "close"
    OPEN = "open"


class FruitsFrom(StrEnum):
    """Where a plan's fruits came from (a scene's fruits are checked against the scene)."""

    SCENE = "scene"
    TARGETS = "targets"
    DETECTIONS = "detections"
    TRAJECTORY = "trajectory"  # a bare trajectory file: no fruits


@dataclass(frozen=True)
class StageSpan:
    """The time span of one planning stage inside a segment, with its collision rules.

    Attributes:
        name: the stage (``transit``, ``approach``, ...).
        t0, t1: the span [s] from the segment's start.
        allowed: scene names the stage's motion may touch.
        attached: fruit ids held during it.
        held_radius: radius of the held-fruit sphere it was checked with [m], or None (the
            plan's ``gripper.held`` sphere).
        soft: the planner let the gripper and held fruit push into soft bodies in it.
    """

    name: str
    t0: float
    t1: float
    allowed: tuple[str, ...] = ()
    attached: tuple[str, ...] = ()
    held_radius: float | None = None
    soft: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The span as a plan segment's ``stages`` entry."""
        out: dict[str, Any] = {
            "name": self.name,
            "t": [self.t0, self.t1],
            "allowed": list(self.allowed),
            "attached": list(self.attached),
        }
        if self.held_radius is not None:
            out["held_radius"] = self.held_radius
        if self.soft:
            out["soft"] = True
        return out


@dataclass(frozen=True)
class PlanSegment:
    """One timed motion of a plan, run from rest to rest.

    Attributes:
        fruit: the fruit id ("" for a bare trajectory).
        name: segment name (``transit+approach``, ``retreat``, ...).
        trajectory: the motion (times from 0 [s], joints [rad]).
        gripper: the action after the motion, or None.
        allowed: scene names the motion may touch.
        attached: fruit ids held during the motion.
        held_radius: radius of the held-fruit sphere the motion was checked with [m], or
            None (the plan's ``gripper.held`` sphere applies).
        soft: soft contact was allowed (a segment of one stage).
        stages: the planning stages joined in this segment, each with its own rules (empty:
            the segment's rules apply throughout).
    """

    fruit: str
    name: str
    trajectory: Trajectory
    gripper: GripperAction | None = None
    allowed: tuple[str, ...] = ()
    attached: tuple[str, ...] = ()
    held_radius: float | None = None
    soft: bool = False
    stages: tuple[StageSpan, ...] = ()

    def spans(self) -> tuple[StageSpan, ...]:
        """The stage spans, or one span over the whole motion with the segment's rules."""
        if self.stages:
            return self.stages
        whole = StageSpan(
            self.name, 0.0, self.trajectory.duration, self.allowed, self.attached,
            self.held_radius, self.soft,
        )  # fmt: skip
        return (whole,)

    def span_trajectory(self, span: StageSpan) -> Trajectory:
        """The part of the motion in ``span`` (times from 0 [s])."""
        if span.t0 <= 0.0 and span.t1 >= self.trajectory.duration:
            return self.trajectory
        return self.trajectory.window(span.t0, span.t1)

    def to_dict(self) -> dict[str, Any]:
        """The segment as a plan JSON entry."""
        out: dict[str, Any] = {"name": self.name, **self.trajectory.to_dict()}
        if self.gripper is not None:
            out["gripper"] = str(self.gripper)
        out["allowed"] = list(self.allowed)
        out["attached"] = list(self.attached)
        if self.held_radius is not None:
            out["held_radius"] = self.held_radius
        if self.soft:
            out["soft"] = True
        if self.stages:
            out["stages"] = [s.to_dict() for s in self.stages]
        return out


@dataclass(frozen=True)
class PlanFruit:
    """A fruit of the plan.

    Attributes:
        id: fruit id.
        status: its outcome.
        reason: why (a sentence), "" when none was given.
        order: pick order, or None for fruits not picked.
        center: p_B(fruit) [m], shape (3,), or None when the plan gives no target.
        radius: [m] (0 when unknown).
        kind: ``apple``, ... ("" when unknown).
        segments: the motions, in order (empty unless planned).
    """

    id: str
    status: FruitStatus
    reason: str
    order: int | None
    center: np.ndarray | None
    radius: float
    kind: str
    segments: tuple[PlanSegment, ...]


@dataclass(frozen=True)
class PlanDocument:
    """A plan file, read and checked.

    Attributes:
        fruits: every fruit, in file order.
        arm: the arm the plan was made for (name or path), or None.
        scene: the scene file it refers to, or None.
        fruits_from: where the fruits came from.
        gripper_times: seconds the gripper takes to ``close`` and ``open``.
        gripper_body: the gripper's capsule in T (``{type, from, to, radius}``), or None.
        document: the parsed JSON.
        path: the file read, or None.
    """

    fruits: tuple[PlanFruit, ...]
    arm: str | None
    scene: str | None
    fruits_from: FruitsFrom
    gripper_times: dict[str, float]
    gripper_body: dict | None = None
    document: dict = field(default_factory=dict, repr=False)
    path: Path | None = None

    def picked_order(self) -> list[PlanFruit]:
        """Planned fruits with motions, in pick order (file order among equal orders)."""
        planned = [f for f in self.fruits if f.status == FruitStatus.PLANNED and f.segments]
        return sorted(planned, key=lambda f: math.inf if f.order is None else f.order)

    def segments_to_run(self) -> tuple[PlanSegment, ...]:
        """Every planned fruit's segments, in pick order."""
        return tuple(s for f in self.picked_order() for s in f.segments)


def load_plan_document(path: str | Path) -> PlanDocument:
    """Read a plan JSON (or a bare trajectory JSON) file."""
    path = Path(path)
    doc = load_json(path, "plan", expected="a plan or trajectory JSON")
    return read_plan_document(doc, where=str(path), path=path)


def read_plan_document(doc: Any, *, where: str = "plan", path: Path | None = None) -> PlanDocument:
    """Check a parsed plan (or bare trajectory) mapping and build its records."""
    if not isinstance(doc, dict):
        raise FileFormatError(where, type(doc).__name__, "a plan or trajectory JSON object")
    if "fruits" not in doc:
        if "t" in doc and "q" in doc:
            segment = PlanSegment("", "trajectory", _trajectory(where, doc))
            fruit = PlanFruit("", FruitStatus.PLANNED, "", 0, None, 0.0, "", (segment,))
            times = gripper_times(where, {})
            return PlanDocument((fruit,), None, None, FruitsFrom.TRAJECTORY, times, None, doc, path)
        raise FileFormatError(where, sorted(doc)[:6], "a plan (fruits) or a trajectory (t, q)")
    entries = doc["fruits"]
    if not isinstance(entries, list):
        raise FileFormatError(f"{where}:fruits", type(entries).__name__, "a list")
    fruits, seen = [], set()
    for i, entry in enumerate(entries):
        fruit = _fruit(f"{where}:fruits[{i}]", entry)
        if fruit.id in seen:
            raise FileFormatError(f"{where}:fruits[{i}].id", fruit.id, "ids unique in the plan")
        seen.add(fruit.id)
        fruits.append(fruit)
    arm, scene = doc.get("arm"), doc.get("scene")
    if arm is not None and not isinstance(arm, str):
        raise FileFormatError(f"{where}:arm", arm, "the arm name or path (a string)")
    if scene is not None and not isinstance(scene, str):
        raise FileFormatError(f"{where}:scene", scene, "the scene file path (a string) or absent")
    source = _member(f"{where}:fruits_from", doc.get("fruits_from", "scene"), FruitsFrom)
    times = gripper_times(where, doc.get("gripper"))
    body = _gripper_body(where, doc)
    return PlanDocument(tuple(fruits), arm, scene, source, times, body, doc, path)


def read_segment(seg: Any, *, where: str = "segment", fruit: str = "") -> PlanSegment:
    """Check one plan segment mapping (a fruit's ``segments`` entry) and build its record."""
    return _segment(where, fruit, 0, seg)


def gripper_times(where: str, grip: Any) -> dict[str, float]:
    """``{"close": s, "open": s}`` [s] from a plan's ``gripper`` entry (absent: the defaults)."""
    grip = grip or {}
    if not isinstance(grip, dict):
        raise FileFormatError(
            f"{where}:gripper", grip, "a mapping (close_time_s, open_time_s, ...)"
        )
    times = {}
    for action in GripperAction:
        value = grip.get(f"{action}_time_s", DEFAULT_GRIPPER_TIME)
        if not (_is_number(value) and math.isfinite(value) and value >= 0):
            raise FileFormatError(f"{where}:gripper.{action}_time_s", value, "a time >= 0 [s]")
        times[str(action)] = float(value)
    return times


def _fruit(at: str, entry: Any) -> PlanFruit:
    if not isinstance(entry, dict):
        raise FileFormatError(at, type(entry).__name__, "a fruit object {id, status, ...}")
    fruit_id = entry.get("id")
    if not isinstance(fruit_id, (str, int)) or isinstance(fruit_id, bool):
        raise FileFormatError(f"{at}.id", fruit_id, "a fruit id")
    status = _member(f"{at}.status", entry.get("status"), FruitStatus)
    reason = entry.get("reason") or ""
    if not isinstance(reason, str):
        raise FileFormatError(f"{at}.reason", reason, "a sentence or absent")
    order = entry.get("order")
    if order is not None and (isinstance(order, bool) or not isinstance(order, int)):
        raise FileFormatError(f"{at}.order", order, "an integer or null")
    target = entry.get("target") or {}
    if not isinstance(target, dict):
        raise FileFormatError(f"{at}.target", target, "a fruit target {center, radius}")
    center = None
    if "center" in target:
        center = np.asarray(_numbers(f"{at}.target.center", target["center"], 3))
    radius = target.get("radius", 0.0)
    if not (_is_number(radius) and radius >= 0):
        raise FileFormatError(f"{at}.target.radius", radius, "a radius >= 0 [m]")
    raw = entry.get("segments") or []
    if not isinstance(raw, list):
        raise FileFormatError(f"{at}.segments", type(raw).__name__, "a list of segments")
    segments = tuple(
        _segment(f"{at}.segments[{k}]", str(fruit_id), k, s) for k, s in enumerate(raw)
    )
    kind = str(entry.get("kind") or target.get("kind") or "")
    return PlanFruit(str(fruit_id), status, reason, order, center, float(radius), kind, segments)


def _segment(at: str, fruit: str, k: int, seg: Any) -> PlanSegment:
    if not isinstance(seg, dict):
        raise FileFormatError(at, type(seg).__name__, "a trajectory object {name, t, q, ...}")
    gripper = seg.get("gripper")
    if gripper is not None:
        gripper = _member(f"{at}.gripper", gripper, GripperAction)
    trajectory = _trajectory(at, seg)
    return PlanSegment(
        fruit=fruit,
        name=str(seg.get("name", f"segment {k}")),
        trajectory=trajectory,
        gripper=gripper,
        allowed=_names(f"{at}.allowed", seg.get("allowed")),
        attached=_names(f"{at}.attached", seg.get("attached")),
        held_radius=_held_radius(f"{at}.held_radius", seg.get("held_radius")),
        soft=seg.get("soft") is True,
        stages=_stages(f"{at}.stages", seg.get("stages"), trajectory.duration),
    )


def _stages(where: str, value: Any, duration: float) -> tuple[StageSpan, ...]:
    if value is None:
        return ()
    if not isinstance(value, list):
        raise FileFormatError(where, type(value).__name__, "a list of stage spans")
    out = []
    for k, entry in enumerate(value):
        at = f"{where}[{k}]"
        if not isinstance(entry, dict):
            raise FileFormatError(at, type(entry).__name__, "{name, t: [t0, t1], allowed, ...}")
        span = entry.get("t")
        ok = isinstance(span, list) and len(span) == 2 and all(_is_number(v) for v in span)
        if not ok or not (-1e-9 <= span[0] <= span[1] <= duration + 1e-6):
            raise FileFormatError(f"{at}.t", span, f"[t0, t1] with 0 <= t0 <= t1 <= {duration:g}")
        out.append(
            StageSpan(
                name=str(entry.get("name", f"stage {k}")),
                t0=min(max(0.0, float(span[0])), duration),
                t1=min(duration, float(span[1])),
                allowed=_names(f"{at}.allowed", entry.get("allowed")),
                attached=_names(f"{at}.attached", entry.get("attached")),
                held_radius=_held_radius(f"{at}.held_radius", entry.get("held_radius")),
                soft=entry.get("soft") is True,
            )
        )
    return tuple(out)


def _trajectory(at: str, data: dict) -> Trajectory:
    try:
        return Trajectory.from_dict(data)
    except InvalidInput as error:
        raise FileFormatError(f"{at}.{error.field}", error.value, error.expected) from None
    except (TypeError, ValueError, KeyError) as error:
        raise FileFormatError(at, str(error) or type(error).__name__, "{t, q, qd, qdd}") from None


def _member(at: str, value: Any, vocabulary: type[StrEnum]):
    try:
        return vocabulary(value)
    except ValueError:
        raise FileFormatError(at, value, "one of " + ", ".join(vocabulary)) from None


def _names(where: str, value: Any) -> tuple[str, ...]:
    """A list of scene or fruit names (``allowed``, ``attached``); absent is empty."""
    if value is None:
        return ()
    if not isinstance(value, list) or not all(isinstance(v, (str, int)) for v in value):
        raise FileFormatError(where, value, "a list of names or absent")
    return tuple(str(v) for v in value)


def _held_radius(where: str, value: Any) -> float | None:
    if value is None:
        return None
    if not (_is_number(value) and math.isfinite(value) and value > 0):
        raise FileFormatError(where, value, "a radius [m] > 0 or absent")
    return float(value)


def _gripper_body(where: str, doc: dict) -> dict | None:
    grip = doc.get("gripper") or {}
    body = grip.get("body") if isinstance(grip, dict) else None
    if not isinstance(body, dict) or body.get("type") != "capsule":
        return None  # other bodies are not drawn
    at = f"{where}:gripper.body"
    radius = body.get("radius")
    if not (_is_number(radius) and radius > 0):
        raise FileFormatError(f"{at}.radius", radius, "a radius > 0 [m]")
    return {
        "type": "capsule",
        "from": _numbers(f"{at}.from", body.get("from"), 3),
        "to": _numbers(f"{at}.to", body.get("to"), 3),
        "radius": float(radius),
    }


def _numbers(at: str, value: Any, size: int) -> list[float]:
    ok = isinstance(value, list) and len(value) == size and all(_is_number(v) for v in value)
    if not ok or not all(math.isfinite(v) for v in value):
        raise FileFormatError(at, value, f"{size} finite numbers")
    return [float(v) for v in value]


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)
