"""hand_eye.calibration: known X recovered, noise bound, OpenCV agreement, degeneracy, outliers."""

import math

import numpy as np
import pytest

from arm.errors import InvalidInput
from hand_eye.calibration import (
    CalibrationOptions,
    NoiseModel,
    calibrate,
    calibrate_document,
    cramer_rao_bound,
    perturb_pose,
)
from hand_eye.frames import make_transform, rotation_angle, rotation_from_rotvec
from hand_eye.handeye_closed_form import dual_quaternion, motion_pairs, park_martin
from hand_eye.synthetic import degenerate_eye_in_hand, random_eye_in_hand, random_eye_to_hand


def errors(X, X_true):
    return (
        math.degrees(rotation_angle(X[:3, :3].T @ X_true[:3, :3])),
        1000 * np.linalg.norm(X[:3, 3] - X_true[:3, 3]),
    )


@pytest.mark.parametrize("method", ["joint", "park_martin", "tsai_lenz", "dual_quaternion"])
@pytest.mark.parametrize("mount", ["eye_in_hand", "eye_to_hand"])
def test_noiseless_samples_recover_the_known_transform(mount, method):
    scene = (random_eye_in_hand if mount == "eye_in_hand" else random_eye_to_hand)(12, None, 5)
    result = calibrate(scene.X_BT, scene.X_CM, mount, CalibrationOptions(method=method))
    assert result.ok
    np.testing.assert_allclose(result.X, scene.X, atol=1e-9)
    np.testing.assert_allclose(result.Z, scene.Z, atol=1e-9)
    assert max(r.translation_mm for r in result.residuals) < 1e-6


def test_noisy_samples_within_bound_and_within_reported_uncertainty():
    rot, trans, normalized = [], [], []
    for seed in range(8):
        scene = random_eye_in_hand(15, NoiseModel(), seed)
        result = calibrate(scene.X_BT, scene.X_CM)
        assert result.ok and result.verdict in ("good", "fair")
        r, t = errors(result.X, scene.X)
        rot.append(r)
        trans.append(t)
        delta = result.X[:3, 3] - scene.X[:3, 3]
        normalized.append(delta @ np.linalg.solve(result.covariance[3:, 3:], delta))
    # stated bound for 15 poses at 0.1 deg / 1 mm board and 0.02 deg / 0.1 mm robot noise
    assert max(rot) < 0.25 and max(trans) < 2.5
    assert np.median(trans) < 1.2
    # the reported covariance is honest: mean Mahalanobis^2 of 3 dof is about 3
    assert 0.8 < np.mean(normalized) < 6.0


@pytest.mark.parametrize(
    "ours, theirs",
    [(park_martin, "CALIB_HAND_EYE_PARK"), (dual_quaternion, "CALIB_HAND_EYE_DANIILIDIS")],
)
def test_closed_forms_match_opencv(ours, theirs):
    cv2 = pytest.importorskip("cv2")
    scene = random_eye_in_hand(15, NoiseModel(), 2)
    X = ours(*motion_pairs(scene.X_BT, scene.X_CM))
    R, t = cv2.calibrateHandEye(
        list(scene.X_BT[:, :3, :3]),
        list(scene.X_BT[:, :3, 3]),
        list(scene.X_CM[:, :3, :3]),
        list(scene.X_CM[:, :3, 3]),
        method=getattr(cv2, theirs),
    )
    np.testing.assert_allclose(X[:3, :3], R, atol=1e-9)
    np.testing.assert_allclose(X[:3, 3], np.ravel(t), atol=1e-9)


def test_joint_refinement_is_near_the_cramer_rao_bound():
    """Same geometry, 30 noise draws: RMS error within 25% of the bound (and the bound is real:
    the closed form does not beat it)."""
    truth = random_eye_in_hand(15, None, 7)
    bound = cramer_rao_bound(truth.X_BT, truth.X_CM, truth.X, truth.Z)
    rms_bound = math.sqrt(np.trace(bound[3:6, 3:6]))
    ours, closed = [], []
    rng = np.random.default_rng(11)
    noise = NoiseModel()
    for _ in range(30):
        X_BT = np.array(
            [
                perturb_pose(
                    T,
                    np.r_[
                        rng.normal(0, noise.robot_rotation, 3),
                        rng.normal(0, noise.robot_translation, 3),
                    ],
                )
                for T in truth.X_BT
            ]
        )
        X_CM = np.array(
            [
                perturb_pose(
                    T,
                    np.r_[
                        rng.normal(0, noise.board_rotation, 3),
                        rng.normal(0, noise.board_translation, 3),
                    ],
                )
                for T in truth.X_CM
            ]
        )
        result = calibrate(X_BT, X_CM, options=CalibrationOptions(reject_outliers=False))
        ours.append(np.sum((result.X[:3, 3] - truth.X[:3, 3]) ** 2))
        X = park_martin(*motion_pairs(X_BT, X_CM))
        closed.append(np.sum((X[:3, 3] - truth.X[:3, 3]) ** 2))
    assert math.sqrt(np.mean(ours)) < 1.25 * rms_bound
    assert math.sqrt(np.mean(closed)) > 0.75 * rms_bound


def _about_axis(scene, axis):
    """Re-make the samples so that every tool motion rotates about one axis (in T)."""
    X_BT0 = scene.X_BT_true[0]
    X_BM = scene.Z
    X_TC = scene.X
    X_BT, X_CM = [], []
    for k in range(8):
        step = make_transform(rotation_from_rotvec(np.asarray(axis) * 0.15 * k), [0.01 * k, 0, 0])
        T = X_BT0 @ step
        X_BT.append(T)
        X_CM.append(np.linalg.inv(T @ X_TC) @ X_BM)
    return np.array(X_BT), np.array(X_CM)


def test_degenerate_motions_are_reported_not_solved():
    scene = random_eye_in_hand(8, None, 1)
    X_BT = scene.X_BT.copy()
    X_BT[:, :3, :3] = X_BT[0, :3, :3]  # pure translations
    X_CM = np.array([np.linalg.inv(T @ scene.X) @ scene.Z for T in X_BT])
    result = calibrate(X_BT, X_CM)
    assert not result.ok and result.verdict == "degenerate" and result.X is None
    assert "pure translations" in result.warnings[0]
    X_BT, X_CM = _about_axis(scene, [0.0, 0.0, 1.0])
    result = calibrate(X_BT, X_CM)
    assert not result.ok and "nearly parallel" in result.warnings[0]


@pytest.mark.parametrize("kind", ["pure_translation", "single_axis"])
def test_noisy_degenerate_motions_are_refused(kind):
    scene = degenerate_eye_in_hand(kind, 10, NoiseModel(), seed=2)
    for method in ("joint", "park_martin", "tsai_lenz", "dual_quaternion"):
        result = calibrate(scene.X_BT, scene.X_CM, options=CalibrationOptions(method=method))
        assert result.verdict == "degenerate" and result.X is None and result.warnings


def test_bad_input_names_the_field():
    scene = random_eye_in_hand(6, None, 1)
    with pytest.raises(InvalidInput, match="^samples: got 2"):
        calibrate(scene.X_BT[:2], scene.X_CM[:2])
    X_CM = scene.X_CM.copy()
    X_CM[3, :3, :3] *= 1.01
    with pytest.raises(InvalidInput, match=r"^samples\[3\]\.X_CM: .*orthonormal"):
        calibrate(scene.X_BT, X_CM)
    X_CM[3] = np.nan
    with pytest.raises(InvalidInput, match=r"^samples\[3\]\.X_CM: .*finite"):
        calibrate(scene.X_BT, X_CM)
    doc = {"mount": "eye_in_hand", "samples": [{"q": [0] * 6, "X_CM": np.eye(4).tolist()}] * 3}
    with pytest.raises(InvalidInput, match=r"^samples\[0\]\.q: .*--arm"):
        calibrate_document(doc)
    with pytest.raises(InvalidInput, match="^mount"):
        calibrate_document({"mount": "eye_on_a_stick", "samples": []})


def test_outlier_is_rejected_and_the_rest_still_calibrate():
    scene = random_eye_in_hand(15, NoiseModel(), 4)
    X_CM = scene.X_CM.copy()
    X_CM[6] = make_transform(
        rotation_from_rotvec([0.0, 0.08, 0.0]) @ X_CM[6, :3, :3], X_CM[6, :3, 3] + [0.01, 0, 0]
    )
    result = calibrate(scene.X_BT, X_CM)
    assert [r.index for r in result.residuals if not r.inlier] == [6]
    assert any("outlier" in w for w in result.warnings)
    rot, trans = errors(result.X, scene.X)
    assert rot < 0.25 and trans < 2.5
    naive = calibrate(scene.X_BT, X_CM, options=CalibrationOptions(reject_outliers=False))
    assert errors(naive.X, scene.X)[1] > trans


def test_noise_above_the_model_is_flagged():
    scene = random_eye_in_hand(
        15, NoiseModel(board_rotation=math.radians(0.5), board_translation=0.005), 3
    )
    result = calibrate(scene.X_BT, scene.X_CM)  # default model says 0.1 deg / 1 mm
    assert any("x the stated noise" in w for w in result.warnings)
    assert result.verdict in ("fair", "poor")


def test_document_with_joint_vectors_uses_the_given_fk():
    scene = random_eye_in_hand(10, None, 9)
    poses = {i: scene.X_BT[i] for i in range(10)}
    doc = {
        "mount": "eye_in_hand",
        "samples": [{"q": [float(i)] * 6, "X_CM": scene.X_CM[i].tolist()} for i in range(10)],
    }
    result = calibrate_document(doc, tool_pose=lambda q: poses[int(q[0])])
    np.testing.assert_allclose(result.X, scene.X, atol=1e-9)
    assert result.to_dict()["X_TC"] is not None


def test_eye_to_hand_noisy_within_bound():
    trans = []
    for seed in range(5):
        scene = random_eye_to_hand(15, NoiseModel(), seed)
        result = calibrate(scene.X_BT, scene.X_CM, "eye_to_hand")
        assert result.ok and result.names == ("X_BC", "X_TM")
        rot, t = errors(result.X, scene.X)
        assert rot < 0.3 and t < 4.0
        trans.append(t)
    assert np.median(trans) < 2.0


@pytest.mark.parametrize("board_translation", [0.001, (0.0006, 0.0006, 0.0018)])
def test_whitened_residuals_follow_the_noise_model(board_translation):
    """At the fit, sum of squared whitened residuals ~ chi-square with 6N - 12 dof."""
    noise = NoiseModel(board_translation=board_translation)
    total, dof = 0.0, 0
    for seed in range(12):
        scene = random_eye_in_hand(15, noise, seed)
        options = CalibrationOptions(noise=noise, reject_outliers=False)
        result = calibrate(scene.X_BT, scene.X_CM, options=options)
        total += sum(r.normalized**2 for r in result.residuals)
        dof += 6 * 15 - 12
    assert 0.85 < total / dof < 1.15


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"method": "magic"}, "method: got 'magic', expected one of joint, park_martin, "),
        ({"min_samples": 2}, "min_samples: got 2, expected an integer >= 3"),
        ({"max_outlier_fraction": 1.0}, "max_outlier_fraction: got 1.0, expected a fraction"),
        ({"min_rotation": 0.0}, "min_rotation: got 0.0, expected a positive angle [rad]"),
    ],
)
def test_calibration_options_are_checked_when_made(options, message):
    from arm.errors import InvalidInput

    # before: accepted until calibrate() ran (method) or never checked (the others)
    with pytest.raises(InvalidInput) as caught:
        CalibrationOptions(**options)
    assert str(caught.value).startswith(message)
