"""Grasp, pre-grasp and bin configurations keep MIN_CLEARANCE; the bin's roll is free.

Clearances are measured by a checker built here from the gripper's primitives (exact FCL
distances), not by the stage's own checkers; gaps are set from closed forms (a box face below
a sphere) or by bisection on an obstacle's position.
"""

from __future__ import annotations

import numpy as np
import pytest

from arm.errors import NoSolution
from arm.model import load_arm
from planning.collision import Attached, CollisionChecker
from planning.picking import stages
from planning.picking.checking import MIN_CLEARANCE
from planning.picking.context import PickContext, fruit_name
from planning.picking.drop import drop_configurations, roll_variants
from planning.picking.gripper import Gripper
from planning.picking.options import PickOptions
from planning.picking.stage import PickState
from planning.scene import DropPose, Fruit, Scene, box, capsule, sphere

ARM = load_arm("ur5e")
GRIPPER = Gripper()
HELD = 0.04  # held-fruit radius [m] (the only fruit's)
Q0 = np.array([0.0, -1.6, 1.4, -1.4, -1.57, 0.0])


def _checker(scene: Scene, *, held: float, allowed=()) -> CollisionChecker:
    """A checker of our own: the gripper capsule and a held-fruit sphere of ``held``."""
    g = GRIPPER.body()
    h = GRIPPER.held_fruit(held)
    attached = (
        Attached("gripper", "tcp", capsule("gripper", g["from"], g["to"], g["radius"])),
        Attached("held_fruit", "tcp", sphere("held_fruit", h["center"], h["radius"])),
    )
    return CollisionChecker(ARM, scene, attached=attached, allowed=tuple(allowed))


# ---- bin configurations ------------------------------------------------------------------


def _bin_pose() -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = np.diag([1.0, -1.0, -1.0])  # tool z down
    X[:3, 3] = [-0.45, 0.1, 0.25]
    return X


def _scene_with_floor(gap: float) -> Scene:
    """A slab whose top face is ``gap`` [m] below the held fruit at the bin pose."""
    X_BD = _bin_pose()
    p_centre = (X_BD @ np.array([*GRIPPER.held_fruit(HELD)["center"], 1.0]))[:3]
    top = p_centre[2] - HELD - gap
    X = np.eye(4)
    X[:3, 3] = [p_centre[0], p_centre[1], top - 0.05]
    slab = box("slab", [0.3, 0.3, 0.1], X)
    fruit = Fruit("a", "apple", np.array([0.6, 0.3, 0.6]), HELD)
    return Scene([slab], [fruit], None, DropPose(X_BD=X_BD), "bin-gap")


@pytest.mark.parametrize("gap", [0.0005, 0.003])
def test_bin_configurations_keep_the_minimum_clearance(gap):
    scene = _scene_with_floor(gap)
    context = PickContext(ARM, scene, GRIPPER)
    if gap < MIN_CLEARANCE:
        # every IK solution holds the fruit 0.5 mm above the slab: none is kept
        with pytest.raises(NoSolution, match="within 1 mm"):
            drop_configurations(context, scene.fruits, q_ref=Q0, rolls=1)
        return
    Q = drop_configurations(context, scene.fruits, q_ref=Q0, keep=16, rolls=1)
    ours = _checker(scene, held=HELD)
    assert len(Q) >= 1
    for q in Q:
        assert np.allclose(ARM.fk(q), scene.bin.X_BD, atol=1e-6)
        # the slab is gap below the fruit: the clearance is at most that, at least the minimum
        assert MIN_CLEARANCE <= ours.clearance(q) <= gap + 1e-6


def test_rolled_bin_configurations_release_at_the_same_point():
    scene = _scene_with_floor(0.003)
    context = PickContext(ARM, scene, GRIPPER)
    Q = drop_configurations(context, scene.fruits, q_ref=Q0, keep=2, rolls=1)
    R = roll_variants(context, Q, rolls=8)
    assert len(R) > len(Q) and np.allclose(R[: len(Q)], Q)
    ours = _checker(scene, held=HELD)
    X_BD = scene.bin.X_BD
    p_fruit = np.array([*GRIPPER.held_fruit(HELD)["center"], 1.0])
    rolls = set()
    for q in R:
        X = ARM.fk(q)
        # same TCP point and tool axis (so the same release point of the fruit centre)
        assert np.allclose(X[:3, 3], X_BD[:3, 3], atol=1e-6)
        assert np.allclose(X[:3, 2], X_BD[:3, 2], atol=1e-6)
        assert np.allclose(X @ p_fruit, X_BD @ p_fruit, atol=1e-6)
        assert ours.clearance(q) >= MIN_CLEARANCE
        angle = np.arctan2(X_BD[:3, 0] @ X[:3, 1], X_BD[:3, 0] @ X[:3, 0])
        rolls.add(round(float(np.degrees(angle)) % 360.0))
    assert len(rolls) >= 4  # several distinct rolls about the tool axis
    # on the UR5e a roll about the tool axis is the last joint alone
    for q in R[len(Q) :]:
        nearest = Q[np.argmin(np.max(np.abs(Q[:, :5] - q[:5]), axis=1))]
        assert np.allclose(q[:5], nearest[:5], atol=1e-6)


# ---- grasp and pre-grasp -----------------------------------------------------------------

TARGET = Fruit("t", "apple", np.array([0.55, 0.15, 0.45]), HELD)


def _options(neighbour: Fruit | None, *, approach: bool = False):
    """Scene and pick state after the candidate and IK stages (and the approach)."""
    fruits = [TARGET] + ([neighbour] if neighbour is not None else [])
    scene = Scene([], fruits, None, None, "grasp-gap")
    # 13 directions: the scenario below (a neighbour beside the first choice's grasp, which
    # stays the first choice without the minimum clearance) was built on that candidate set
    context = PickContext(ARM, scene, GRIPPER, PickOptions(n_directions=13))
    state = PickState(q_start=Q0, fruit_id=TARGET.id)
    assert stages.GraspCandidates(TARGET).run(context, state).ok
    assert stages.PreGraspIK(TARGET).run(context, state).ok
    if approach:
        assert stages.Approach(TARGET).run(context, state).ok
    return scene, state


def _neighbour_at(gap: float, option) -> Fruit:
    """A fruit beside the gripper at ``option``'s grasp, ``gap`` [m] from the arm there
    (bisection on its distance along the TCP's x axis; measured by our own checker). It is
    hard: a soft neighbour (the default) may be pushed into, so no clearance applies to it."""
    X = ARM.fk(option.q_grasp)
    p_tcp = X[:3, 3] + 0.05 * X[:3, 2]  # beside the gripper body
    lo, hi = 0.0, 0.3
    for _ in range(40):
        s = 0.5 * (lo + hi)
        f = Fruit("n", "apple", p_tcp + s * X[:3, 0], 0.03)
        scene = Scene([], [TARGET, f], None, None, "probe")
        d = _checker(scene, held=HELD, allowed=(fruit_name(TARGET.id),)).clearance(option.q_grasp)
        lo, hi = (s, hi) if d < gap else (lo, s)
    return Fruit("n", "apple", p_tcp + hi * X[:3, 0], 0.03, contact="hard", max_depth=0.0)


def test_the_chosen_grasp_keeps_the_minimum_clearance(monkeypatch):
    _, state = _options(None, approach=True)
    first = state.chosen
    neighbour = _neighbour_at(0.5 * MIN_CLEARANCE, first)
    # without the minimum the 0.5 mm grasp is still chosen (so the rule is what removes it)
    monkeypatch.setattr(stages, "MIN_CLEARANCE", 0.0)
    _, loose = _options(neighbour, approach=True)
    assert np.allclose(loose.chosen.q_grasp, first.q_grasp, atol=1e-9)
    monkeypatch.undo()
    scene, state = _options(neighbour, approach=True)
    assert not np.allclose(state.chosen.q_grasp, first.q_grasp, atol=1e-6)
    target = fruit_name(TARGET.id)
    grasp = _checker(scene, held=HELD, allowed=(target,))
    assert grasp.clearance(first.q_grasp) < MIN_CLEARANCE  # the premise, measured by ours
    assert grasp.clearance(state.chosen.q_grasp) >= MIN_CLEARANCE
    pre = _checker(scene, held=HELD)
    for o in state.options:  # every ranked option's pre-grasp
        assert pre.clearance(o.q_pre) >= MIN_CLEARANCE
