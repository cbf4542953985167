"""The plan contract (arm/plan_document.py): one reader for execute, the viewer and the
re-checks; its vocabularies are DESIGN.md's strings; every bad field is named."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from arm.controller.plan import plan_from_dict
from arm.errors import FileFormatError
from arm.plan_document import (
    FruitStatus,
    GripperAction,
    PlanSegment,
    StageSpan,
    read_plan_document,
    read_segment,
)
from arm.trajectory import Trajectory
from planning.picking.recheck import stage_spans
from planning.view.plan_data import plan_data_from_dict

#: The fruit statuses as DESIGN.md's plan JSON spells them (the contract, not the code).
DESIGN_STATUSES = ("planned", "unreachable", "in_collision", "rejected", "failed")


def _line(q0: float, q1: float, duration: float) -> Trajectory:
    """A straight joint motion from rest to rest, sampled densely (times [s], joints [rad])."""
    t = np.linspace(0.0, duration, 41)
    s = 0.5 - 0.5 * np.cos(np.pi * t / duration)  # rest to rest
    q = np.outer(q0 + (q1 - q0) * s, np.ones(6))
    qd = np.outer((q1 - q0) * 0.5 * np.pi / duration * np.sin(np.pi * t / duration), np.ones(6))
    qdd = np.outer(
        (q1 - q0) * 0.5 * (np.pi / duration) ** 2 * np.cos(np.pi * t / duration), np.ones(6)
    )
    return Trajectory.from_samples(t, q, qd, qdd)


def _document() -> dict:
    """A two-fruit plan: f1 picked second with a joined segment, f0 first, f2 refused."""
    joined = PlanSegment(
        "f1", "transit+approach", _line(0.0, 0.4, 1.0), GripperAction.CLOSE,
        allowed=("leaf1",), attached=(),
        stages=(StageSpan("transit", 0.0, 0.6), StageSpan("approach", 0.6, 1.0, ("leaf1",))),
    )  # fmt: skip
    retreat = PlanSegment("f1", "retreat", _line(0.4, 0.1, 0.5), attached=("f1",), held_radius=0.04)
    first = PlanSegment("f0", "approach", _line(0.0, 0.2, 0.5), GripperAction.OPEN)
    return {
        "arm": "ur5e",
        "scene": None,
        "fruits_from": "targets",
        "gripper": {"close_time_s": 0.25, "open_time_s": 0.1},
        "fruits": [
            {"id": "f1", "status": "planned", "order": 1,
             "segments": [joined.to_dict(), retreat.to_dict()]},
            {"id": "f2", "status": "unreachable", "reason": "too far", "order": None},
            {"id": "f0", "status": "planned", "order": 0, "segments": [first.to_dict()]},
        ],
    }  # fmt: skip


def test_vocabularies_are_design_strings_and_serialise_as_them():
    assert tuple(FruitStatus) == DESIGN_STATUSES
    assert json.loads(json.dumps({"s": FruitStatus.IN_COLLISION})) == {"s": "in_collision"}
    assert {str(a) for a in GripperAction} == {"close", "open"}


def test_the_one_reader_serves_execute_the_viewer_and_the_recheck_alike():
    doc = json.loads(json.dumps(_document()))  # through JSON, as from a file
    plan = plan_from_dict(doc)
    view = plan_data_from_dict(doc)
    # execute runs planned fruits in pick order: f0 (order 0), then f1's two segments
    assert [(s.fruit, s.name) for s in plan.segments] == [
        ("f0", "approach"), ("f1", "transit+approach"), ("f1", "retreat"),
    ]  # fmt: skip
    assert plan.gripper_times == {"close": 0.25, "open": 0.1}
    assert [f.id for f in view.fruits] == ["f1", "f2", "f0"]  # every fruit, file order
    assert view.fruits[1].status == FruitStatus.UNREACHABLE and view.fruits[1].reason == "too far"
    assert [s.to_dict() for s in view.segments_to_run()] == [s.to_dict() for s in plan.segments]
    joined = plan.segments[1]
    assert joined.gripper == "close" and [s.name for s in joined.spans()] == ["transit", "approach"]
    # the re-check's spans are the reader's, with their part of the motion
    spans = stage_spans(doc["fruits"][0]["segments"][0])
    assert [(span.t0, span.t1, span.allowed) for span, _ in spans] == [
        (0.0, 0.6, ()), (0.6, 1.0, ("leaf1",)),
    ]  # fmt: skip
    approach = spans[1][1]
    assert approach.duration == pytest.approx(0.4)
    # the window is the motion itself: q at the span's end is the segment's end (0.4 rad)
    assert np.allclose(approach.q_end, 0.4, atol=1e-9)
    # a segment of one stage is one span over its whole motion, with the segment's rules
    ((whole, traj),) = stage_spans(doc["fruits"][0]["segments"][1])
    assert (whole.t0, whole.t1, whole.attached, whole.held_radius) == (0.0, 0.5, ("f1",), 0.04)
    assert traj.duration == pytest.approx(0.5)


def test_written_segments_read_back_field_for_field():
    seg = PlanSegment(
        "f", "detach", _line(0.1, 0.3, 0.4), GripperAction.OPEN, ("b",), ("f",), 0.03, True
    )
    back = read_segment(json.loads(json.dumps(seg.to_dict())), fruit="f")
    assert back.name == "detach" and back.gripper == GripperAction.OPEN and back.soft
    assert (back.allowed, back.attached, back.held_radius) == (("b",), ("f",), 0.03)
    assert np.allclose(back.trajectory.sample([0.2]).q, seg.trajectory.sample([0.2]).q)


@pytest.mark.parametrize(
    ("edit", "field", "value"),
    [
        (lambda d: d["fruits"][0].update(status="done"), "fruits[0].status", "done"),
        (lambda d: d["fruits"][2].update(id="f1"), "fruits[2].id", "f1"),
        (lambda d: d["fruits"][0].update(order=1.5), "fruits[0].order", "1.5"),
        (lambda d: d["fruits"][0]["segments"][0].update(gripper="grip"),
         "fruits[0].segments[0].gripper", "grip"),
        (lambda d: d["fruits"][0]["segments"][1].update(held_radius=-0.01),
         "fruits[0].segments[1].held_radius", "-0.01"),
        (lambda d: d["fruits"][0]["segments"][0]["stages"][1].update(t=[0.6, 2.0]),
         "fruits[0].segments[0].stages[1].t", "2.0"),
        (lambda d: d["fruits"][0]["segments"][0]["q"][3].__setitem__(2, float("nan")),
         "fruits[0].segments[0]", "nan"),
        (lambda d: d.update(fruits_from="camera"), "fruits_from", "camera"),
        (lambda d: d.update(gripper={"close_time_s": -1}), "gripper.close_time_s", "-1"),
    ],
)  # fmt: skip
def test_a_bad_field_is_named_with_its_value(edit, field, value):
    doc = json.loads(json.dumps(_document()))
    edit(doc)
    with pytest.raises(FileFormatError) as caught:
        read_plan_document(copy.deepcopy(doc), where="plan.json")
    message = str(caught.value)
    assert f"plan.json:{field}" in message and value in message.lower()
    assert len(message.splitlines()) == 1
