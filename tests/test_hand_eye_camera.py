"""hand_eye.camera and hand_eye.depth: papers' intrinsics, round trips, OpenCV as a reference."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from arm.errors import InvalidInput
from hand_eye.camera import Intrinsics, distort, distortion_jacobian, undistort
from hand_eye.depth import DepthPatchOptions, depth_from_patch

# Citrus paper (Astra Pro, 1920 x 1080): fx, fy, u0, v0 [px].
CITRUS = Intrinsics(fx=784.1254, fy=784.5524, cx=947.5268, cy=486.2145, width=1920, height=1080)

# Ten fruit positions in front of the camera [m] (synthesised; within the 0.6-8 m range).
FRUITS_C = np.array(
    [
        [-0.412, -0.183, 0.952],
        [-0.205, 0.091, 1.104],
        [0.000, 0.000, 0.800],
        [0.133, -0.254, 1.251],
        [0.318, 0.176, 0.903],
        [0.502, -0.061, 1.487],
        [-0.611, 0.302, 1.702],
        [0.087, 0.401, 1.033],
        [0.755, 0.208, 2.050],
        [-0.290, -0.377, 0.688],
    ]
)


def test_citrus_intrinsics_round_trip_of_ten_fruits():
    uv = CITRUS.project(FRUITS_C)
    assert np.all(CITRUS.contains(uv))
    # the paper's own formula, written out: x = z (u - u0) / fx, y = z (v - v0) / fy
    z = FRUITS_C[:, 2]
    by_hand = np.column_stack(
        [z * (uv[:, 0] - 947.5268) / 784.1254, z * (uv[:, 1] - 486.2145) / 784.5524, z]
    )
    np.testing.assert_allclose(by_hand, FRUITS_C, rtol=0, atol=1e-12)
    np.testing.assert_allclose(CITRUS.deproject(uv, z), FRUITS_C, rtol=0, atol=1e-12)


distortions = st.tuples(
    st.floats(-0.3, 0.3),
    st.floats(-0.1, 0.1),
    st.floats(-0.01, 0.01),
    st.floats(-0.01, 0.01),
    st.floats(-0.05, 0.05),
)


def _invertible_along_ray(xy, d):
    """The distortion map is monotonic from the centre out to xy (where inversion is defined)."""
    for s in np.linspace(0.0, 1.0, 50):
        J = distortion_jacobian(s * np.asarray(xy), d)
        if np.linalg.det(J) <= 0.05 or J[0, 0] <= 0 or J[1, 1] <= 0:
            return False
    return True


@settings(max_examples=150, deadline=None)
@given(distortions, st.floats(-0.7, 0.7), st.floats(-0.5, 0.5))
def test_distort_undistort_round_trip(d, x, y):
    d = np.array(d)
    assume(_invertible_along_ray([x, y], d))
    xy_d = distort(np.array([x, y]), d)
    xy, ok = undistort(xy_d, d)
    assert ok
    assert np.linalg.norm(xy - [x, y]) <= 1e-9 * max(1.0, np.linalg.norm([x, y]))


@settings(max_examples=100, deadline=None)
@given(distortions, st.floats(-0.6, 0.6), st.floats(-0.4, 0.4), st.floats(0.2, 10.0))
def test_project_deproject_round_trip(d, x, y, z):
    d = np.array(d)
    assume(_invertible_along_ray([x, y], d))
    camera = Intrinsics(fx=615.3, fy=615.9, cx=322.1, cy=241.7, distortion=d)
    p = np.array([x * z, y * z, z])
    back = camera.deproject(camera.project(p), z)
    assert np.linalg.norm(back - p) <= 1e-9 * np.linalg.norm(p)


def test_distortion_matches_opencv():
    cv2 = pytest.importorskip("cv2")
    d = np.array([-0.12, 0.05, 0.001, -0.002, -0.01])
    camera = Intrinsics(fx=615.3, fy=615.9, cx=322.1, cy=241.7, distortion=d)
    rng = np.random.default_rng(3)
    p = np.column_stack([rng.uniform(-0.4, 0.4, 20), rng.uniform(-0.3, 0.3, 20), np.ones(20)])
    p *= rng.uniform(0.5, 3.0, (20, 1))
    ref, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), camera.K, d)
    np.testing.assert_allclose(camera.project(p), ref.reshape(-1, 2), atol=1e-9)


def test_deproject_jacobian_matches_finite_differences():
    camera = Intrinsics(
        fx=615.3,
        fy=615.9,
        cx=322.1,
        cy=241.7,
        distortion=np.array([-0.12, 0.05, 0.001, -0.002, -0.01]),
    )
    uv, z, h = np.array([501.0, 100.0]), 1.3, 1e-4
    J = camera.deproject_jacobian(uv, z)
    numeric = np.column_stack(
        [
            (camera.deproject(uv + [h, 0], z) - camera.deproject(uv - [h, 0], z)) / (2 * h),
            (camera.deproject(uv + [0, h], z) - camera.deproject(uv - [0, h], z)) / (2 * h),
            (camera.deproject(uv, z + h) - camera.deproject(uv, z - h)) / (2 * h),
        ]
    )
    np.testing.assert_allclose(J, numeric, rtol=1e-6, atol=1e-12)


def test_undistort_beyond_the_lens_model_is_flagged_not_garbage():
    d = np.array([-0.5, 0.0, 0.0, 0.0, 0.0])  # r (1 - 0.5 r^2) folds back beyond r = 0.816
    xy, ok = undistort(np.array([0.7, 0.0]), d)  # max of the map is 0.544: no preimage
    assert not ok and np.all(np.isnan(xy))


@pytest.mark.parametrize(
    "doc, field",
    [
        ({"fx": 0, "fy": 1, "cx": 0, "cy": 0}, "camera.fx"),
        ({"fx": 1, "fy": 1, "cx": math.nan, "cy": 0}, "camera.cx"),
        ({"fx": 1, "fy": 1, "cx": 0}, "camera.cy"),
        ({"fx": 1, "fy": 1, "cx": 0, "cy": 0, "distortion": [1, 2, 3, 4, 5, 6]}, "distortion"),
    ],
)
def test_bad_intrinsics_name_the_field(doc, field):
    with pytest.raises(InvalidInput, match=field):
        Intrinsics.from_dict(doc)


def test_depth_patch_is_robust_to_holes_and_background():
    rng = np.random.default_rng(0)
    patch = 0.731 + rng.normal(0, 0.002, (40, 40))
    patch[:, :6] = 2.5  # background at the box border
    patch[rng.random((40, 40)) < 0.2] = 0.0  # holes
    patch[5, 5] = np.nan
    estimate = depth_from_patch(patch)
    assert abs(estimate.depth - 0.731) < 0.001
    assert estimate.spread < 0.005
    empty = depth_from_patch(np.zeros((10, 10)))
    assert empty.depth is None and "valid" in empty.reason
    low = depth_from_patch(patch, DepthPatchOptions(statistic="percentile", percentile=10))
    assert low.depth < estimate.depth


@pytest.mark.parametrize("depth", [0.0, -0.8, float("nan"), float("inf")])
def test_deproject_refuses_depths_no_pixel_can_see(depth):
    # before: -0.8 gave a point behind the camera, 0 the optical centre, NaN a NaN point
    camera = Intrinsics(fx=600.0, fy=600.0, cx=320.0, cy=240.0)
    with pytest.raises(InvalidInput) as caught:
        camera.deproject(np.array([330.0, 250.0]), depth)
    assert str(caught.value) == f"depth: got {depth!r}, expected z > 0 [m] in front of the camera"
    with pytest.raises(
        InvalidInput, match=r"^depth: got \[ ?0\.8, +(-?0\.8?|nan|inf) ?\], expected z > 0"
    ):
        camera.deproject(np.array([[330.0, 250.0], [300.0, 200.0]]), np.array([0.8, depth]))
    # a valid depth: the pinhole closed form
    p = camera.deproject(np.array([330.0, 250.0]), 0.8)
    np.testing.assert_allclose(p, [0.8 * 10 / 600, 0.8 * 10 / 600, 0.8], atol=1e-15)


def test_depth_sigma_from_disparity_refuses_a_zero_baseline():
    from hand_eye.stereo import depth_sigma_from_disparity

    # before: inf with a divide-by-zero RuntimeWarning
    with pytest.raises(InvalidInput, match=r"^baseline: got 0\.0, expected a positive baseline"):
        depth_sigma_from_disparity(1.0, 600.0, 0.0, 0.5)
    # sigma_Z = Z^2 / (fx b) sigma_d: 1 m at fx 600 px, b 0.06 m, 0.5 px -> 13.9 mm
    assert depth_sigma_from_disparity(1.0, 600.0, 0.06, 0.5) == pytest.approx(1 / 72)
