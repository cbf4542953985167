"""A transit from a pick's start that only an already-picked fruit blocks is planned.

The shared checker keeps the fruits picked since it was built (a new checker per pick costs
more than it saves); a transit that fails with such fruits in it is planned again with them
gone (bench orchard --canopy sparse seed 19 apple1 was refused that way). The reference is a
checker built afresh from the scene, with and without the picked fruit.
"""

from __future__ import annotations

import numpy as np

from arm.model import load_arm
from planning.picking.checking import make_checker
from planning.picking.context import PickContext
from planning.picking.gripper import Gripper
from planning.picking.stage import PickState
from planning.picking.stages import Transit
from planning.scene import scene_from_dict

ARM = load_arm("ur5e")
Q_START = np.array([0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
Q_GOAL = np.array([0.6, -1.5, 1.5, -1.57, -1.57, 0.0])


def test_transit_plans_once_the_picked_fruit_that_blocks_it_is_gone():
    """The goal's gripper sits inside fruit ``p``, picked before this pick: with ``p`` still
    in the shared checker the goal is in collision; the transit is planned with ``p`` gone,
    records ``p`` among the names it ignores, and a fresh checker without ``p`` certifies it
    (with ``p`` it would not)."""
    gripper = Gripper()
    X = ARM.fk(Q_GOAL)
    p_BP = X[:3, 3] + 0.08 * X[:3, 2]  # on the gripper body, in front of the TCP
    doc = {
        "obstacles": [{"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": -0.5}],
        "fruits": [
            {"id": "p", "kind": "apple", "center": p_BP.tolist(), "radius": 0.05},
            {"id": "t", "kind": "apple", "center": [0.2, -0.6, 0.9], "radius": 0.04},
        ],
    }
    scene = scene_from_dict(doc)
    context = PickContext(ARM, scene, gripper)
    empty = context.attached_geometry(0.0)
    with_p = make_checker(ARM, scene, attached=empty, allowed=())
    without_p = make_checker(ARM, scene, attached=empty, allowed=("fruit:p",))
    assert with_p.in_collision(Q_GOAL) and not without_p.in_collision(Q_GOAL)
    assert not with_p.in_collision(Q_START)

    context.free_checker(holding=False)  # the shared checker, built before p was picked
    context.removed.add("fruit:p")
    state = PickState(q_start=Q_START, fruit_id="t")
    result = Transit("transit", lambda s: Q_GOAL, from_start=True).run(context, state)
    assert result.ok, result.reason
    assert "fruit:p" in result.allowed
    traj = result.trajectory
    assert np.allclose(traj.q_end, Q_GOAL) and np.allclose(traj.sample([0.0]).q[0], Q_START)
    Q = traj.sample(traj.sample_times(100.0)).q
    assert without_p.certify_path(Q).ok
    assert not with_p.certify_path(Q).ok
