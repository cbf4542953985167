"""Numeric IK (LM with restarts): success rate on random reachable poses, accuracy checked with
Pinocchio FK, joint limits, determinism with a seed, non-UR arms."""

from __future__ import annotations

import numpy as np
import pytest

from arm.ik import NumericIkOptions, ik
from arm.model import load_arm
from arm.spec import spec_from_dict


def skewed_arm_spec() -> dict:
    """A 6R arm that is not UR-type (twisted links), so only numeric IK applies."""
    rows = [(0.2, 0.05, 80), (0.03, 0.45, 10), (0.0, 0.38, -15), (0.12, 0.02, 95),
            (0.1, 0.0, -85), (0.09, 0.0, 0)]  # fmt: skip
    joints = [
        {"d": d, "a": a, "alpha": al, "limits": [-170, 170], "max_velocity": 180,
         "max_acceleration": 400}
        for d, a, al in rows
    ]  # fmt: skip
    return {"name": "skewed", "convention": "standard", "units": {"length": "m", "angle": "deg"},
            "joints": joints}  # fmt: skip


@pytest.mark.parametrize("name", ["ur5e", "aubo_i5", "skewed"])
def test_solves_random_reachable_poses(name):
    arm = load_arm(spec_from_dict(skewed_arm_spec()) if name == "skewed" else name)
    rng = np.random.default_rng(7)
    Q = rng.uniform(arm.limits.lower, arm.limits.upper, (200, 6))
    solved = 0
    for k, q in enumerate(Q):
        X = arm.fk(q)
        result = ik(arm, X, solver="numeric", seed=k)
        assert result.solver == "numeric"
        if not result.ok:
            continue
        solved += 1
        sol = result.solutions[0]
        assert np.all(arm.limits.within(sol))
        X_sol = arm.fk(sol)
        assert np.linalg.norm(X_sol[:3, 3] - X[:3, 3]) <= 1e-9
        assert np.abs(X_sol[:3, :3] - X[:3, :3]).max() <= 2e-9
    assert solved >= 199  # >= 99.5 %


def test_deterministic_with_seed_and_seed_matters():
    arm = load_arm("ur5e")
    X = arm.fk(np.array([2.5, -2.8, 2.0, 1.0, -2.0, 3.0]))
    opts = NumericIkOptions(solutions=3, max_restarts=60)
    a = ik(arm, X, solver="numeric", seed=3, options=opts)
    b = ik(arm, X, solver="numeric", seed=3, options=opts)
    c = ik(arm, X, solver="numeric", seed=4, options=opts)
    assert np.array_equal(a.solutions, b.solutions)
    assert a.ok and c.ok
    assert not np.array_equal(a.solutions, c.solutions)


def test_respects_tight_joint_limits():
    spec = skewed_arm_spec()
    for row in spec["joints"]:
        row["limits"] = [-40, 40]
    arm = load_arm(spec_from_dict(spec))
    q = np.radians([30, -35, 25, 38, -20, 10])
    result = ik(arm, arm.fk(q), solver="numeric")
    assert result.ok
    assert np.all(arm.limits.within(result.solutions))


def test_unreachable_pose_is_a_value_with_the_closest_distance():
    arm = load_arm(spec_from_dict(skewed_arm_spec()))
    X = np.eye(4)
    X[:3, 3] = (4.0, 0.0, 0.0)
    result = ik(arm, X, options=NumericIkOptions(max_restarts=5))
    assert result.solver == "numeric" and not result.ok
    assert result.solutions.shape == (0, 6)
    assert "no solution found from 6 starts" in result.reason


def test_starts_from_the_reference():
    arm = load_arm("ur5e")
    q = np.array([0.4, -1.1, 1.3, -1.7, 1.2, 0.3])
    result = ik(arm, arm.fk(q), q + 0.05, solver="numeric")
    assert np.abs(result.solutions[0] - q).max() < 1e-8  # the nearby branch, not another one


def test_bad_options_name_the_field():
    from arm.errors import InvalidInput

    with pytest.raises(InvalidInput, match="max_restarts"):
        NumericIkOptions(max_restarts=-1)
    with pytest.raises(InvalidInput, match="tol_position"):
        NumericIkOptions(tol_position=float("nan"))


def test_flange_frame_with_a_tool():
    """With a tool, frame='flange' solves for the flange, frame='tcp' for the TCP."""
    spec = skewed_arm_spec()
    spec["tool"] = {"xyz": [0, 0, 0.2], "rpy": [0, 0.3, 0]}
    arm = load_arm(spec_from_dict(spec))
    q = np.array([0.3, -0.4, 0.5, 0.6, -0.7, 0.8])
    for frame in ("tcp", "flange"):
        result = ik(arm, arm.fk(q, frame), q + 0.02, frame=frame)
        assert result.ok
        assert np.abs(arm.fk(result.solutions[0], frame) - arm.fk(q, frame)).max() < 1e-9
