"""hand_eye.locate: detections -> base-frame targets; chain, covariance, filters, bad input."""

import math

import numpy as np
import pytest

from arm.errors import InvalidInput, UnknownName
from hand_eye.locate import DEPTH_RANGES, LocateOptions, locate


def Rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def T(R, p):
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, p
    return X


CAMERA = {"fx": 615.3, "fy": 615.9, "cx": 322.1, "cy": 241.7, "width": 640, "height": 480}
R_TC, p_TC = Rz(math.pi / 2) @ Rx(-0.2), np.array([0.03, -0.06, 0.05])
R_BT, p_BT = Rz(0.7) @ Rx(math.pi), np.array([0.45, 0.12, 0.61])


def eye_in_hand_doc(detections, **mount):
    return {
        "camera": dict(CAMERA),
        "mount": {"type": "eye_in_hand", "X_TC": T(R_TC, p_TC).tolist(), "q": [0.1] * 6, **mount},
        "detections": detections,
    }


def fake_fk(q):
    """Stands in for an arm's fk: the tool pose at capture."""
    assert len(q) == 6
    return T(R_BT, p_BT)


def test_eye_in_hand_chain_against_explicit_composition():
    u, v, z = 400.0, 300.0, 0.85
    doc = eye_in_hand_doc(
        [
            {
                "id": "a1",
                "class": "apple",
                "confidence": 0.9,
                "bbox": [380, 280, 420, 320],
                "depth": z,
            }
        ]
    )
    result = locate(doc, tool_pose=fake_fk)
    (fruit,) = result.fruits
    p_C = np.array([z * (u - 322.1) / 615.3, z * (v - 241.7) / 615.9, z])  # paper's formula
    p_T = R_TC @ p_C + p_TC
    p_B = R_BT @ p_T + p_BT
    np.testing.assert_allclose(fruit["center"], p_B, atol=1e-12)
    assert fruit["source"] == "a1" and fruit["kind"] == "apple"
    # the same with X_BT given directly instead of q -> fk
    direct = locate(doc, X_BT=T(R_BT, p_BT))
    np.testing.assert_allclose(direct.fruits[0]["center"], p_B, atol=1e-12)


def test_eye_to_hand_and_per_detection_capture_pose():
    X_BC = T(Rz(-0.3) @ Rx(2.0), [1.0, 0.2, 0.9])
    doc = {
        "camera": CAMERA,
        "mount": {"type": "eye_to_hand", "X_BC": X_BC.tolist()},
        "detections": [
            {
                "id": 1,
                "class": "citrus",
                "confidence": 0.8,
                "bbox": [100, 100, 140, 150],
                "point": [120, 125],
                "depth": 1.2,
            }
        ],
    }
    (fruit,) = locate(doc).fruits
    p_C = np.array([1.2 * (120 - 322.1) / 615.3, 1.2 * (125 - 241.7) / 615.9, 1.2])
    np.testing.assert_allclose(fruit["center"], X_BC[:3, :3] @ p_C + X_BC[:3, 3], atol=1e-12)
    # eye-in-hand with two captures: each detection carries its own X_BT
    X_BT2 = T(Rz(-0.4), [0.3, -0.2, 0.5])
    doc = eye_in_hand_doc(
        [
            {
                "id": "x",
                "class": "apple",
                "confidence": 0.9,
                "bbox": [300, 200, 340, 240],
                "depth": 0.7,
                "X_BT": X_BT2.tolist(),
            },
        ]
    )
    (fruit,) = locate(doc, tool_pose=fake_fk).fruits
    p_C = np.array([0.7 * (320 - 322.1) / 615.3, 0.7 * (220 - 241.7) / 615.9, 0.7])
    expected = X_BT2[:3, :3] @ (R_TC @ p_C + p_TC) + X_BT2[:3, 3]
    np.testing.assert_allclose(fruit["center"], expected, atol=1e-12)


def test_covariance_matches_monte_carlo():
    u, v, z = 500.0, 120.0, 1.4
    options = LocateOptions(
        pixel_sigma=2.0,
        depth_sigma=0.004,
        depth_sigma_quadratic=0.0,
        calibration_rotation_sigma=math.radians(0.2),
        calibration_translation_sigma=0.002,
    )
    doc = eye_in_hand_doc(
        [{"id": "a", "class": "apple", "confidence": 1.0, "bbox": [490, 110, 510, 130], "depth": z}]
    )
    cov = np.array(locate(doc, tool_pose=fake_fk, options=options).fruits[0]["covariance"])
    rng = np.random.default_rng(1)
    n = 40000
    uu, vv = u + rng.normal(0, 2.0, n), v + rng.normal(0, 2.0, n)
    zz = z + rng.normal(0, 0.004, n)
    p_C = np.column_stack([zz * (uu - 322.1) / 615.3, zz * (vv - 241.7) / 615.9, zz])
    dtheta = rng.normal(0, math.radians(0.2), (n, 3))
    points = np.empty((n, 3))
    for k in range(n):  # X_TC perturbed: R_TC exp([dtheta]x), p_TC + dp (in T)
        w = dtheta[k]
        angle = np.linalg.norm(w)
        K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / angle
        R_d = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
        p_T = R_TC @ R_d @ p_C[k] + p_TC + rng.normal(0, 0.002, 3)
        points[k] = R_BT @ p_T + p_BT
    sample = np.cov(points.T)
    np.testing.assert_allclose(cov, sample, rtol=0.05, atol=0.03 * np.abs(sample).max())


def test_stereo_detection_and_stem_cut():
    doc = {
        "camera": {
            "fx": 529.88,
            "fy": 529.88,
            "cx": 645.25,
            "cy": 367.12,
            "width": 1280,
            "height": 720,
            "baseline": 0.12,
        },
        "mount": {"type": "eye_to_hand", "X_BC": np.eye(4).tolist()},
        "detections": [
            {
                "id": "g",
                "class": "grape",
                "confidence": 0.9,
                "left": [600, 300, 660, 380],
                "right": [533.2, 300, 593.2, 380],
                "stem": {"point": [630, 290]},
            }
        ],
    }
    (fruit,) = locate(doc).fruits
    Z = 529.88 * 0.12 / 66.8
    assert fruit["center"][2] == pytest.approx(Z, rel=1e-12)
    axis, cut = np.array(fruit["stem"]["axis"]), np.array(fruit["cut"]["direction"])
    np.testing.assert_allclose(axis, [0, -1, 0], atol=1e-12)  # up the image = -y in C
    assert abs(axis @ cut) < 1e-12 and cut[2] > 0.99  # blade crosses the stem, away from camera
    assert fruit["stem"]["point"][1] < fruit["center"][1]  # stem above the cluster
    sigma_z = math.sqrt(fruit["covariance"][2][2])
    assert sigma_z == pytest.approx(Z**2 / (529.88 * 0.12) * 0.5, rel=1e-9)


def _det(i, **kw):
    base = {
        "id": f"d{i}",
        "class": "apple",
        "confidence": 0.9,
        "bbox": [300, 200, 340, 240],
        "depth": 0.9,
    }
    base.update(kw)
    return base


BAD = [
    (_det(0, depth=math.nan), "depth is nan"),
    (_det(1, depth=0.0), "<= 0"),
    (_det(2, depth=-0.5), "<= 0"),
    (_det(3, depth=12.0), "outside range"),
    (_det(4, bbox=[600, 400, 700, 500]), "outside the 640x480 image"),
    (_det(5, bbox=[300, 200, 300, 240]), "empty"),
    (_det(6, bbox=[1, 2, 3]), "not 4 numbers"),
    (_det(7, **{"class": "banana"}), "unknown class 'banana'"),
    (_det(8, confidence=0.2), "confidence 0.200 < 0.500"),
    (_det(9, confidence=math.nan), "not finite"),
    (_det(10, **{"class": "unripe"}), "not selected"),
    (
        {"id": "d11", "class": "apple", "confidence": 0.9, "bbox": [300, 200, 340, 240]},
        "depth missing",
    ),
    (_det(12, left=[300, 200, 340, 240], right=[330, 200, 370, 240]), "disparity -30 px <= 0"),
    (_det(13, left=[300, 200, 340, 240], right=[300, 200, 340, 240]), "disparity 0 px <= 0"),
    (_det(14, left=[300, 200, 340, 240], right=[250, 200, 295, 240]), "areas differ"),
    (_det(15, q=[0.1, math.nan, 0, 0, 0, 0]), "finite joint vector"),
    ("not a detection", "not a mapping"),
    (_det(17, depth_patch=[[0, 0], [0, 0]]), "no depth from depth_patch"),
]


def test_every_bad_detection_is_dropped_with_its_reason():
    good = [_det(100), _det(101, bbox=[100, 100, 140, 140], confidence=0.95)]
    doc = eye_in_hand_doc(good + [d for d, _ in BAD])
    doc["classes"] = ["apple", "unripe"]
    doc["camera"]["baseline"] = 0.05
    options = LocateOptions(
        min_confidence=0.5, classes=("apple",), depth_range=DEPTH_RANGES["astra_pro"]
    )
    result = locate(doc, tool_pose=fake_fk, options=options)
    assert len(result.records) == len(good) + len(BAD)  # every detection appears once
    assert [r.status for r in result.records[:2]] == ["kept", "kept"]
    for record, (_, reason) in zip(result.records[2:], BAD, strict=True):
        assert record.status == "dropped", record
        assert reason in record.reason, (record.reason, reason)
    doc_out = result.targets_document()
    assert doc_out["summary"] == {"detections": 20, "kept": 2, "dropped": 18}
    assert len(doc_out["fruits"]) == 2 and doc_out["frame"] == "base"


def test_duplicates_within_radius_keep_the_most_confident():
    doc = eye_in_hand_doc(
        [_det(0, confidence=0.7), _det(1, confidence=0.9, depth=0.905), _det(2, depth=0.95)]
    )
    result = locate(doc, tool_pose=fake_fk, options=LocateOptions(dedup_radius=0.02))
    status = [(r.id, r.status) for r in result.records]
    assert status == [("d0", "dropped"), ("d1", "kept"), ("d2", "kept")]
    assert result.records[0].reason.startswith("duplicate of d1 (5.0 mm")


@pytest.mark.parametrize(
    "mount, field",
    [
        (
            {"type": "eye_in_hand", "X_TC": np.diag([1, 1, 1.01, 1]).tolist(), "q": [0] * 6},
            "mount.X_TC",
        ),
        ({"type": "eye_in_hand", "X_TC": [[1, 0], [0, 1]], "q": [0] * 6}, "mount.X_TC"),
        ({"type": "eye_to_hand", "X_BC": np.full((4, 4), np.nan).tolist()}, "mount.X_BC"),
        ({"type": "eye_in_hand", "q": [0] * 6}, "mount.X_TC"),
        ({"type": "on_the_moon"}, "mount.type"),
    ],
)
def test_bad_mount_rejects_the_file_naming_the_field(mount, field):
    doc = {"camera": CAMERA, "mount": mount, "detections": [_det(0)]}
    with pytest.raises(InvalidInput, match=rf"^{field}"):
        locate(doc, tool_pose=fake_fk)


def test_eye_in_hand_without_an_arm_is_rejected_naming_the_arm():
    with pytest.raises(InvalidInput, match=r"^arm: .*--arm"):
        locate(eye_in_hand_doc([_det(0)]))
    with pytest.raises(UnknownName):
        locate({"camera": CAMERA, "mount": {"type": "x"}, "detections": []})


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"min_confidence": 2.0}, "min_confidence: got 2.0, expected a confidence in [0, 1]"),
        ({"min_confidence": float("nan")}, "min_confidence: got nan, expected a confidence in"),
        ({"depth_range": (2.0, 1.0)}, "depth_range: got (2.0, 1.0), expected (lo, hi) [m] with"),
        ({"classes": ()}, "classes: got (), expected one or more class names, or None for all"),
        ({"dedup_radius": -0.01}, "dedup_radius: got -0.01, expected a finite number >= 0"),
        ({"pixel_sigma": float("inf")}, "pixel_sigma: got inf, expected a finite number >= 0"),
    ],
)
def test_locate_options_that_drop_everything_or_break_the_noise_model_are_refused(options, message):
    from arm.errors import InvalidInput
    from hand_eye.locate import LocateOptions

    # before: accepted; every detection was then dropped, or the covariances were NaN/negative
    with pytest.raises(InvalidInput) as caught:
        LocateOptions(**options)
    assert str(caught.value).startswith(message)
