"""hand_eye.stereo: the grape paper's calibration and depths, the matching rule, uncertainty."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm.errors import InvalidInput
from hand_eye.stereo import (
    BoxMatchOptions,
    box_match_reason,
    depth_sigma_from_disparity,
    match_boxes,
    triangulate,
)

# Grape paper: fx 529.88 px, u0 645.25, v0 367.12, baseline 120 mm; measured grape distances [m].
FX, U0, V0, B = 529.88, 645.25, 367.12, 0.120
DEPTHS = [0.952, 0.839, 0.703, 0.613, 0.529]


def synthesise_boxes(p_C, half=(30.0, 40.0)):
    """Left and right boxes of a point seen by the rectified pair (right camera at +b in x)."""
    X, Y, Z = p_C
    uL, v = FX * X / Z + U0, FX * Y / Z + V0
    uR = FX * (X - B) / Z + U0
    w, h = half
    return [uL - w, v - h, uL + w, v + h], [uR - w, v - h, uR + w, v + h]


@pytest.mark.parametrize("Z", DEPTHS)
def test_grape_paper_depths_from_boxes(Z):
    p_C = np.array([0.05, -0.03, Z])
    left, right = synthesise_boxes(p_C)
    assert box_match_reason(np.array(left), np.array(right), None, "grape", "grape") == ""
    uvL = [(left[0] + left[2]) / 2, (left[1] + left[3]) / 2]
    uR = (right[0] + right[2]) / 2
    # the paper's formula written out: Z = fx b / (uL - uR)
    assert FX * B / (uvL[0] - uR) == pytest.approx(Z, rel=1e-12)
    np.testing.assert_allclose(triangulate(uvL, uR, FX, FX, U0, V0, B), p_C, rtol=1e-12)


def test_depth_sigma_is_derivative_of_z_of_disparity():
    Z, sigma_d = 0.703, 0.5
    d = FX * B / Z
    numeric = abs(FX * B / (d + 1e-6) - FX * B / (d - 1e-6)) / 2e-6 * sigma_d
    assert depth_sigma_from_disparity(Z, FX, B, sigma_d) == pytest.approx(numeric, rel=1e-6)
    # at the paper's farthest grape, a half-pixel disparity error is about 7 mm of depth
    assert depth_sigma_from_disparity(0.952, FX, B, 0.5) == pytest.approx(0.952**2 / (FX * B) / 2)


@pytest.mark.parametrize("uR", [645.25, 700.0])
def test_zero_or_negative_disparity_is_rejected(uR):
    with pytest.raises(InvalidInput, match="disparity"):
        triangulate([645.25, 367.12], uR, FX, FX, U0, V0, B)


def test_matching_rule_thresholds():
    left = np.array([100.0, 200.0, 160.0, 280.0])  # area 4800, centre row 240
    assert box_match_reason(left, left - [50, 0, 50, 0], None, "a", "a") == ""
    wide = np.array([50.0, 200.0, 111.3, 280.0])  # area +2.2%
    assert "areas differ by 2.1" in box_match_reason(left, wide, None, "a", "a")
    low = left + [-50, 3, -50, 3]  # row 243: 1.23% off
    assert "rows differ" in box_match_reason(left, low, None, "a", "a")
    assert box_match_reason(left, low, BoxMatchOptions(max_row_difference=0.02), "a", "a") == ""
    assert "classes differ" in box_match_reason(left, left, None, "ripe", "unripe")


def test_match_boxes_pairs_by_rule_and_positive_disparity():
    points = [np.array([0.05, -0.03, 0.952]), np.array([-0.2, 0.1, 0.613])]
    lefts, rights = zip(
        *(synthesise_boxes(p, half) for p, half in zip(points, [(30, 40), (45, 50)], strict=True)),
        strict=True,
    )
    lefts, rights = [np.array(b) for b in lefts], [np.array(b) for b in rights][::-1]
    pairs = match_boxes(lefts, rights, ["grape"] * 2, ["grape"] * 2)
    assert pairs == [(0, 1), (1, 0)]


@settings(max_examples=100, deadline=None)
@given(st.floats(-1.0, 1.0), st.floats(-0.6, 0.6), st.floats(0.2, 10.0))
def test_triangulation_round_trip(x, y, z):
    p_C = np.array([x * z, y * z, z])
    uL, v = FX * p_C[0] / z + U0, FX * p_C[1] / z + V0
    uR = FX * (p_C[0] - B) / z + U0
    back = triangulate([uL, v], uR, FX, FX, U0, V0, B)
    assert np.linalg.norm(back - p_C) <= 1e-9 * np.linalg.norm(p_C)
