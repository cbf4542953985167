"""The plan JSON of DESIGN.md built from a pick plan: written by ``harvest-arm plan``.

The document's records, vocabularies and reader are :mod:`arm.plan_document` (the one
contract, read by ``execute``, the viewer and the re-checks); this module fills them in.

``{arm, scene, fruits: [{id, status, reason, order, target, segments: [{name, t, q, qd, qdd}]}],
summary: {planned, not_planned, planning_time_s, motion_time_s}}``; times in s from each
segment's start, joints in rad. Extra fields: per fruit ``kind``, ``category`` (the scene
fruit's, or null), ``planning_time_s``,
``motion_time_s``, ``time_capped`` (a planner query for it, or one choosing the bin
configurations before the picks, ran past its wall-clock safety cap: the outcome may depend
on the machine's load; the summary's ``time_capped`` counts such queries), ``grasp`` (TCP
pose, approach axis); per segment ``gripper`` (close / open, acted on after the motion),
``allowed`` (scene names the motion may touch),
``attached`` (fruit ids held) and ``held_radius`` (the radius of the held-fruit sphere the
motion was checked with, when not the default ``gripper.held``) and ``soft`` (true: the
gripper and held fruit were allowed to push into soft bodies, :mod:`planning.contact`); per
fruit ``soft_contacts`` (:mod:`planning.picking.soft_contacts`: body, stage, by, depth_m,
max_depth_m, tcp_speed_m_s, t_s); at the top
``start`` (q at the start), ``drop`` (bin configurations) and ``gripper``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from arm.io.write import write_text
from arm.plan_document import GripperAction, PlanSegment, StageSpan
from planning.picking.session import PickPlan


def fruit_target(fruit) -> dict[str, Any]:
    """The fruit as a targets-JSON entry."""
    entry: dict[str, Any] = {
        "id": fruit.id,
        "kind": fruit.kind,
        "center": np.asarray(fruit.center).tolist(),
        "radius": float(fruit.radius),
    }
    for key in ("maturity", "confidence", "source", "category"):
        if getattr(fruit, key, None) is not None:
            entry[key] = getattr(fruit, key)
    if fruit.stem is not None:
        entry["stem"] = {
            "point": np.asarray(fruit.stem.point).tolist(),
            "axis": np.asarray(fruit.stem.axis).tolist(),
        }
    if getattr(fruit, "covariance", None) is not None:
        entry["covariance"] = np.asarray(fruit.covariance).tolist()
    return entry


def segment_dict(segment) -> dict[str, Any]:
    """One stage result with motion as a plan segment (:class:`arm.plan_document.PlanSegment`)."""
    record = PlanSegment(
        fruit="",
        name=segment.name,
        trajectory=segment.trajectory,
        gripper=None if segment.gripper is None else GripperAction(segment.gripper),
        allowed=tuple(segment.allowed),
        attached=tuple(segment.attached),
        held_radius=segment.held_radius,
        soft=segment.soft,
    )
    return record.to_dict()


def joined_segment(group: list) -> dict[str, Any]:
    """Stage results run without stopping between them (``joined``) as one plan segment.

    Executors run a segment from rest to rest, so motions that meet at speed are one segment:
    named ``transit+approach`` (say), its trajectory the stages' one after the other,
    ``allowed`` and ``attached`` the union of theirs, and ``stages`` listing each stage's
    :class:`arm.plan_document.StageSpan` (its time span in the segment and its own rules), so
    that a re-check can hold each span to its own stage's rules.
    """
    from arm.trajectory import concatenate

    if len(group) == 1:
        return segment_dict(group[0])
    stages, t0 = [], 0.0
    for s in group:
        t1 = t0 + s.trajectory.duration
        stages.append(
            StageSpan(
                s.name,
                t0,
                t1,
                tuple(s.allowed),
                tuple(s.attached),
                s.held_radius,
                s.soft,
            )  # fmt: skip
        )
        t0 = t1
    record = PlanSegment(
        fruit="",
        name="+".join(s.name for s in group),
        trajectory=concatenate([s.trajectory for s in group]),
        allowed=tuple(sorted({n for s in group for n in s.allowed})),
        attached=tuple(sorted({n for s in group for n in s.attached})),
        stages=tuple(stages),
    )
    return record.to_dict()


def plan_segments(segments: list) -> list[dict[str, Any]]:
    """Plan segments of a pick: the motions, each gripper stage folded into the motion before.

    The arm holds still while the gripper acts, so a gripper stage (``grasp``, ``release``)
    is written as ``gripper: close | open`` on the motion that precedes it (executors act on
    the gripper after that motion, for the plan's ``gripper.close_time_s`` / ``open_time_s``);
    its time still counts in ``motion_time_s``. Motions joined at speed become one segment
    (:func:`joined_segment`).
    """
    groups: list[list] = []
    grippers: dict[int, str] = {}
    for segment in segments:
        if segment.gripper is not None and groups:
            grippers[len(groups) - 1] = segment.gripper
            continue
        if groups and groups[-1][-1].joined and len(groups) - 1 not in grippers:
            groups[-1].append(segment)
        else:
            groups.append([segment])
    out: list[dict[str, Any]] = []
    for k, group in enumerate(groups):
        entry = joined_segment(group)
        if k in grippers:
            entry["gripper"] = grippers[k]
        out.append(entry)
    return out


def plan_document(
    plan: PickPlan,
    *,
    arm: str,
    scene: str | None,
    gripper=None,
    fruits_from: str = "scene",
    held_radius: float = 0.05,
) -> dict[str, Any]:
    """The plan JSON mapping of ``plan``.

    Args:
        plan: the planning result.
        arm: the arm argument (name or path) the plan was made for.
        scene: the scene file path (the controller re-verifies collisions against it).
        gripper: the gripper used (its geometry is recorded), or None.
        fruits_from: ``scene``, ``targets`` or ``detections``: where the fruits came from.
        held_radius: radius of the held-fruit sphere attached in front of the gripper [m].
    """
    fruits = []
    for f in plan.fruits:
        entry: dict[str, Any] = {
            "id": f.fruit.id,
            "kind": f.fruit.kind,
            "category": getattr(f.fruit, "category", None),
            "status": f.status,
            "reason": f.reason,
            "order": f.order,
            "target": fruit_target(f.fruit),
            "planning_time_s": f.planning_time_s,
            "motion_time_s": f.motion_time_s,
            "time_capped": f.time_capped,
            "segments": plan_segments(f.segments),
            "soft_contacts": list(f.pick.soft_contacts)
            if (f.pick is not None and f.status == "planned")
            else [],
        }
        if f.segments and f.pick is not None:
            chosen = _chosen(f.pick)
            if chosen is not None:
                entry["grasp"] = {
                    "X_BT": chosen.candidate.X_BT.tolist(),
                    "approach_axis": chosen.candidate.direction.tolist(),
                    "q_pre": chosen.q_pre.tolist(),
                    "q_grasp": chosen.q_grasp.tolist(),
                }
        fruits.append(entry)
    doc: dict[str, Any] = {
        "arm": arm,
        "scene": scene,
        "fruits_from": fruits_from,
        "start": None if plan.q_start is None else np.asarray(plan.q_start).tolist(),
        "drop": None if plan.drop_goal is None else np.asarray(plan.drop_goal).tolist(),
        "fruits": fruits,
        "summary": plan.summary(),
    }
    if gripper is not None:
        doc["gripper"] = {
            "name": gripper.name,
            "kind": gripper.kind,
            "in_tool": gripper.in_tool,
            "X_TG": gripper.X_TG.tolist(),
            "body": gripper.body(),
            "held": gripper.held_fruit(held_radius) if gripper.holds_sphere else None,
            "close_time_s": gripper.close_time,
            "open_time_s": gripper.open_time,
        }
    return doc


def _chosen(pick):
    approach = pick.stage("approach")
    return approach.info.get("option") if approach is not None else None


def write_plan(path: str | Path, document: dict[str, Any]) -> Path:
    """Write the plan JSON (creating parent folders) and return the path."""
    from planning.commands._common import to_jsonable

    return write_text(path, json.dumps(to_jsonable(document)) + "\n")
