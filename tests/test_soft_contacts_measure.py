"""The soft contacts a plan records, measured against closed-form sphere and capsule depths.

A timed joint motion carries the gripper (a capsule on the TCP's z axis) and the held-fruit
sphere past soft neighbouring fruits; at every 5 ms sample the reference depth of each
neighbour is computed here in closed form (sphere-sphere: the radii less the centre
distance; capsule-sphere: the radii less the centre's distance to the capsule's axis
segment), and the deepest over the samples must be what :func:`stage_contacts` records.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from arm.model import load_arm
from planning.picking.context import PickContext
from planning.picking.gripper import Gripper
from planning.picking.soft_contacts import SAMPLE_DT, stage_contacts
from planning.picking.timing import straight_quintic
from planning.scene import scene_from_dict

ARM = load_arm("ur5e")


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    s = float(np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + s * ab)))


def test_recorded_depths_match_closed_form_over_the_samples():
    q0 = np.array([0.3, -1.6, 1.5, -1.5, -1.57, 0.0])
    q1 = np.array([0.1, -1.4, 1.3, -1.4, -1.57, 0.2])
    traj = straight_quintic(q0, q1, ARM.limits)
    gripper, r_held = Gripper(), 0.04
    held = gripper.held_fruit(r_held)
    body = gripper.body()
    t_mid = traj.duration / 2
    X_mid = ARM.fk(traj.sample(np.array([t_mid])).q[0])
    c_mid = X_mid[:3, :3] @ np.array(held["center"]) + X_mid[:3, 3]
    side = X_mid[:3, 0]  # across the tool axis
    back = X_mid[:3, :3] @ np.array(body["from"]) + X_mid[:3, 3]
    fruits = [
        # pushed into by the held fruit (about 12 mm at mid-motion)
        {"id": "n1", "center": (c_mid + (r_held + 0.035 - 0.012) * side).tolist()},
        # beside the gripper body, about 5 mm into it
        {"id": "n2", "center": (back - (body["radius"] + 0.03 - 0.005) * side).tolist()},
        {"id": "far", "center": (c_mid + 0.4 * side).tolist()},
        {"id": "target", "center": [0.0, 0.9, 0.2]},
    ]
    radii = {"n1": 0.035, "n2": 0.03, "far": 0.035, "target": 0.04}
    doc = {
        "obstacles": [],
        "fruits": [
            {"id": f["id"], "kind": "apple", "center": f["center"], "radius": radii[f["id"]]}
            for f in fruits
        ],
    }
    context = PickContext(ARM, scene_from_dict(doc), gripper)
    stage = SimpleNamespace(
        name="approach", trajectory=traj, allowed=("fruit:target",), held_radius=r_held
    )
    got = {c["body"]: c for c in stage_contacts(context, stage)}

    times = traj.sample_times(1.0 / SAMPLE_DT)
    expected: dict[str, float] = {}
    for q in traj.sample(times).q:
        X = ARM.fk(q)
        c = X[:3, :3] @ np.array(held["center"]) + X[:3, 3]
        a = X[:3, :3] @ np.array(body["from"]) + X[:3, 3]
        b = X[:3, :3] @ np.array(body["to"]) + X[:3, 3]
        for f in fruits[:3]:
            p, r = np.array(f["center"]), radii[f["id"]]
            depth = max(
                r_held + r - float(np.linalg.norm(c - p)),
                body["radius"] + r - _point_segment(p, a, b),
            )
            name = f"fruit:{f['id']}"
            expected[name] = max(expected.get(name, 0.0), depth)
    touched = {n for n, d in expected.items() if d > 1e-6}
    assert touched == {"fruit:n1", "fruit:n2"}  # the scene is what the test means
    assert set(got) == touched
    for name in touched:
        assert abs(got[name]["depth_m"] - expected[name]) < 1e-5, (name, got[name])
        assert got[name]["max_depth_m"] == 0.02  # a neighbouring fruit's default budget
