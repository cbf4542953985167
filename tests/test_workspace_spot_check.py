"""The IK spot check: its fallback solver against FK ground truth, and its verdicts."""

import numpy as np
import pytest

from arm.model import load_arm
from arm.workspace import WorkspaceOptions, analyze_workspace
from arm.workspace.spot_check import frames_with_z, reach_dls, spot_check


@pytest.fixture(scope="module")
def ur5e():
    return load_arm("ur5e")


def test_frames_with_z_are_rotations_about_the_axis():
    z = np.random.default_rng(0).normal(size=(20, 3))
    R = frames_with_z(z, 5)
    eye = np.broadcast_to(np.eye(3), R.shape)
    np.testing.assert_allclose(np.swapaxes(R, -1, -2) @ R, eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    unit = z / np.linalg.norm(z, axis=1)[:, None]
    np.testing.assert_allclose(R[..., 2], np.broadcast_to(unit[:, None], (20, 5, 3)), atol=1e-12)


def test_dls_fallback_reaches_poses_that_fk_produced(ur5e):
    rng = np.random.default_rng(2)
    Q = ur5e.limits.lower + (ur5e.limits.upper - ur5e.limits.lower) * rng.random((30, 6))
    X = np.array([ur5e.fk(q) for q in Q])
    ok = reach_dls(ur5e, X[:, :3, 3], X[:, :3, 2])
    assert ok.mean() >= 0.9


def test_dls_fallback_never_reaches_beyond_the_reach(ur5e):
    p = np.array([[1.3, 0.0, 0.2], [0.0, -1.0, 1.0], [0.0, 0.0, 1.5]])
    assert not reach_dls(ur5e, p, np.tile([1.0, 0.0, 0.0], (3, 1))).any()


def test_spot_check_confirms_most_reached_verdicts(ur5e):
    ws = analyze_workspace(ur5e, WorkspaceOptions(samples=300_000, seed=3))
    result = spot_check(ur5e, ws, voxels=20, seed=1)
    assert result.solver in ("analytic", "numeric", "dls-5d")
    assert result.hits > 10
    assert result.hits_confirmed <= result.hits and result.misses_reachable <= result.misses
    # a verdict "reached" comes from a real FK sample in the voxel: at the voxel centre
    # most are confirmed (the rest lie near the workspace boundary)
    assert result.precision > 0.5
