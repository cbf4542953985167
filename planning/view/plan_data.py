"""A plan JSON as the viewer shows it: every fruit with its status, and the motions checked
against the arm and the scene they are drawn with.

Unlike :func:`arm.controller.plan.load_plan` (which runs plans, so refuses one with nothing to
run), any plan ``harvest-arm plan`` writes can be viewed, even one where no fruit was planned.
A plan that does not fit the arm (joint count, joint limits) or the scene (fruit ids, fruit
positions) is refused with one line naming the field: drawing it would show a wrong picture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from arm.controller.plan import gripper_times
from arm.errors import FileFormatError, InvalidInput
from arm.io.read import load_json
from arm.model import ArmModel
from arm.trajectory import Trajectory
from planning.picking.status import STATUSES
from planning.scene import Scene

#: A plan fruit whose target lies farther than this from the scene fruit of the same id was
#: planned for another scene [m] (generated scenes reuse ids such as ``apple3``).
POSITION_TOLERANCE = 0.01
#: Joint values this far outside the limits mean a plan for another arm [rad].
LIMIT_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Segment:
    """One timed motion of a fruit's pick.

    Attributes:
        name: segment name (``transit+approach``, ``retreat``, ...).
        trajectory: the motion (times from 0 [s], joints [rad]).
        gripper: ``close`` / ``open`` acted on after the motion, or None.
        attached: ids of the fruits held during the motion.
        stages: (name, t0, t1) spans [s] of the planning stages joined in the segment.
    """

    name: str
    trajectory: Trajectory
    gripper: str | None
    attached: tuple[str, ...]
    stages: tuple[tuple[str, float, float], ...]


@dataclass(frozen=True)
class PlanFruit:
    """A fruit of the plan.

    Attributes:
        id: fruit id.
        status: one of :data:`planning.picking.status.STATUSES`.
        reason: why (a sentence), "" when none was given.
        order: pick order, or None for fruits not picked.
        center: p_B(fruit) [m], shape (3,), or None when the plan gives no target.
        radius: [m] (0 when unknown).
        kind: ``apple``, ... ("" when unknown).
        segments: the motions, in order (empty unless planned).
    """

    id: str
    status: str
    reason: str
    order: int | None
    center: np.ndarray | None
    radius: float
    kind: str
    segments: tuple[Segment, ...]


@dataclass(frozen=True)
class PlanData:
    """A plan ready to draw.

    Attributes:
        fruits: every fruit, in file order.
        arm: the plan's ``arm`` entry (name or path), or None.
        fruits_from: ``scene``, ``targets`` or ``detections``.
        gripper_times: seconds the gripper takes to ``close`` and ``open``.
        path: the file read, or None.
        gripper_body: the gripper's body in T (``{type: capsule, from, to, radius}``), or None.
    """

    fruits: tuple[PlanFruit, ...]
    arm: str | None
    fruits_from: str
    gripper_times: dict[str, float]
    path: Path | None = None
    gripper_body: dict | None = None

    def picked_order(self) -> list[PlanFruit]:
        """Planned fruits with motions, in pick order."""
        planned = [f for f in self.fruits if f.status == "planned" and f.segments]
        return sorted(planned, key=lambda f: math.inf if f.order is None else f.order)


def load_plan_data(path: str | Path) -> PlanData:
    """Read a plan JSON (or a bare trajectory JSON) for viewing."""
    path = Path(path)
    doc = load_json(path, "plan", expected="a plan JSON")
    return plan_data_from_dict(doc, where=str(path), path=path)


def plan_data_from_dict(doc: Any, *, where: str = "plan", path: Path | None = None) -> PlanData:
    """Build :class:`PlanData` from a plan mapping or a bare trajectory ``{t, q, ...}``."""
    if not isinstance(doc, dict):
        raise FileFormatError(where, type(doc).__name__, "a plan or trajectory JSON object")
    if "fruits" not in doc:
        if "t" in doc and "q" in doc:
            segment = Segment("trajectory", _trajectory(where, doc), None, (), ())
            fruit = PlanFruit("trajectory", "planned", "", 0, None, 0.0, "", (segment,))
            return PlanData((fruit,), None, "trajectory", gripper_times(where, {}), path)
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
    arm = doc.get("arm")
    if arm is not None and not isinstance(arm, str):
        raise FileFormatError(f"{where}:arm", arm, "the arm name or path (a string)")
    source = doc.get("fruits_from", "scene")
    if source not in ("scene", "targets", "detections"):
        raise FileFormatError(f"{where}:fruits_from", source, "scene, targets or detections")
    times = gripper_times(where, doc.get("gripper"))
    return PlanData(tuple(fruits), arm, source, times, path, _gripper_body(where, doc))


def _fruit(at: str, entry: Any) -> PlanFruit:
    if not isinstance(entry, dict):
        raise FileFormatError(at, type(entry).__name__, "a fruit object {id, status, ...}")
    if not isinstance(entry.get("id"), (str, int)) or isinstance(entry.get("id"), bool):
        raise FileFormatError(f"{at}.id", entry.get("id"), "a fruit id")
    status = entry.get("status")
    if status not in STATUSES:
        raise FileFormatError(f"{at}.status", status, "one of " + ", ".join(STATUSES))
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
    if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not radius >= 0:
        raise FileFormatError(f"{at}.target.radius", radius, "a radius >= 0 [m]")
    raw = entry.get("segments") or []
    if not isinstance(raw, list):
        raise FileFormatError(f"{at}.segments", type(raw).__name__, "a list of segments")
    segments = tuple(_segment(f"{at}.segments[{k}]", s) for k, s in enumerate(raw))
    kind = str(entry.get("kind") or target.get("kind") or "")
    return PlanFruit(str(entry["id"]), status, reason, order, center, float(radius), kind, segments)


def _segment(at: str, seg: Any) -> Segment:
    if not isinstance(seg, dict):
        raise FileFormatError(at, type(seg).__name__, "a trajectory object {name, t, q, ...}")
    gripper = seg.get("gripper")
    if gripper not in (None, "close", "open"):
        raise FileFormatError(f"{at}.gripper", gripper, "close, open or absent")
    trajectory = _trajectory(at, seg)
    attached = seg.get("attached") or []
    if not isinstance(attached, list) or not all(isinstance(a, (str, int)) for a in attached):
        raise FileFormatError(f"{at}.attached", attached, "a list of fruit ids or absent")
    stages = []
    for k, stage in enumerate(seg.get("stages") or []):
        span = stage.get("t") if isinstance(stage, dict) else None
        if not (isinstance(span, list) and len(span) == 2):
            raise FileFormatError(f"{at}.stages[{k}].t", span, "[t0, t1] [s]")
        t0, t1 = _numbers(f"{at}.stages[{k}].t", span, 2)
        stages.append((str(stage.get("name", f"stage {k}")), t0, t1))
    name = str(seg.get("name", "segment"))
    return Segment(name, trajectory, gripper, tuple(str(a) for a in attached), tuple(stages))


def _trajectory(at: str, data: dict) -> Trajectory:
    try:
        return Trajectory.from_dict(data)
    except InvalidInput as error:
        raise FileFormatError(f"{at}.{error.field}", error.value, error.expected) from None
    except (TypeError, ValueError, KeyError) as error:
        raise FileFormatError(at, str(error) or type(error).__name__, "{t, q, qd, qdd}") from None


def _numbers(at: str, value: Any, size: int) -> list[float]:
    ok = isinstance(value, list) and len(value) == size
    ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not ok or not all(math.isfinite(v) for v in value):
        raise FileFormatError(at, value, f"{size} finite numbers")
    return [float(v) for v in value]


def _gripper_body(where: str, doc: dict) -> dict | None:
    body = (doc.get("gripper") or {}).get("body")
    if body is None:
        return None
    at = f"{where}:gripper.body"
    if not isinstance(body, dict) or body.get("type") != "capsule":
        return None  # other bodies are not drawn
    radius = body.get("radius")
    if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not radius > 0:
        raise FileFormatError(f"{at}.radius", radius, "a radius > 0 [m]")
    return {
        "type": "capsule",
        "from": _numbers(f"{at}.from", body.get("from"), 3),
        "to": _numbers(f"{at}.to", body.get("to"), 3),
        "radius": float(radius),
    }


def check_plan_fits(plan: PlanData, arm: ArmModel, scene: Scene | None, where: str) -> None:
    """Refuse a plan made for another arm or another scene (InvalidInput naming the field).

    Args:
        plan: the plan.
        arm: the arm it is drawn with: every segment must have its joint count and stay
            inside its limits.
        scene: the scene it is drawn in, or None; when the plan's fruits came from the scene,
            each must be a scene fruit (same id, centre within :data:`POSITION_TOLERANCE`).
        where: the plan's file name for messages.
    """
    lo, hi = arm.limits.lower, arm.limits.upper
    for i, fruit in enumerate(plan.fruits):
        for k, seg in enumerate(fruit.segments):
            at = f"{where}:fruits[{i}].segments[{k}].q"
            q = seg.trajectory.sample(seg.trajectory.breaks).q
            if q.shape[1] != arm.dof:
                raise InvalidInput(
                    at, q.shape[1], f"{arm.dof} joints, one per joint of {arm.name} (give --arm)"
                )
            bad = np.argwhere((q < lo - LIMIT_TOLERANCE) | (q > hi + LIMIT_TOLERANCE))
            if len(bad):
                j = int(bad[0][1])
                raise InvalidInput(
                    f"{at}[{int(bad[0][0])}][{j}]",
                    round(float(q[bad[0][0], j]), 4),
                    f"joint {j + 1} of {arm.name} within [{lo[j]:.4g}, {hi[j]:.4g}] rad "
                    "(a plan for another arm? give --arm)",
                )
    if scene is None or plan.fruits_from != "scene":
        return
    centres = {f.id: f.center for f in scene.fruits}
    for i, fruit in enumerate(plan.fruits):
        if fruit.id not in centres:
            known = ", ".join(sorted(centres)[:8]) + (", ..." if len(centres) > 8 else "")
            raise InvalidInput(
                f"{where}:fruits[{i}].id",
                fruit.id,
                f"a fruit of scene {scene.name} ({known or 'it has none'}); another scene?",
            )
        if fruit.center is not None:
            off = float(np.linalg.norm(fruit.center - centres[fruit.id]))
            if off > POSITION_TOLERANCE:
                raise InvalidInput(
                    f"{where}:fruits[{i}].target.center",
                    np.round(fruit.center, 3).tolist(),
                    f"fruit {fruit.id} of scene {scene.name} (it is {off:.3f} m away); "
                    "a plan for another scene?",
                )
