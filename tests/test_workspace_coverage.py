"""Orchard coverage and base placement: zones inside / outside the reach, the picking cone,
frames, and the compiled placement scan against the direct coverage computation."""

import numpy as np
import pytest
import yaml

from arm.errors import InvalidInput
from arm.model import load_arm
from arm.workspace import WorkspaceOptions, analyze_workspace
from arm.workspace.coverage import (
    PlacementOptions,
    base_pose,
    search_base_placement,
    zone_coverage,
)
from arm.workspace.zone import box_zone, cylinder_shell_zone, points_zone


@pytest.fixture(scope="module")
def ur5e_ws():
    return analyze_workspace(load_arm("ur5e"), WorkspaceOptions(samples=400_000, seed=7))


def test_zone_fully_inside_reach_is_covered(ur5e_ws):
    # 0.3-0.6 m in front of the base: well inside the 0.96 m horizontal reach
    zone = box_zone([0.3, -0.2, 0.0], [0.6, 0.2, 0.4], spacing=0.05, approach=[1.0, 0.0, 0.0])
    cov = zone_coverage(ur5e_ws, zone, np.eye(4))
    assert cov.fraction == 1.0
    # a few voxels may lack a sample near +x after 400 k samples: the map under-estimates
    assert cov.cone_fraction >= 0.97


def test_zone_outside_reach_is_not_covered(ur5e_ws):
    zone = cylinder_shell_zone(r_in=1.5, r_out=2.5, z_lo=-0.5, z_hi=0.5, spacing=0.1)
    cov = zone_coverage(ur5e_ws, zone, np.eye(4))  # base on the trunk axis, reach 1.13 m
    assert cov.fraction == 0.0
    assert cov.cone_fraction == 0.0


def test_base_pose_moves_the_workspace(ur5e_ws):
    zone = box_zone([2.4, -0.1, 0.9], [2.6, 0.1, 1.1], spacing=0.05)
    assert zone_coverage(ur5e_ws, zone, base_pose(2.0, 0.0, 1.0, 0.3)).fraction == 1.0
    assert zone_coverage(ur5e_ws, zone, base_pose(0.0, 0.0, 0.0, 0.0)).fraction == 0.0
    # rotating the base about its axis does not change anything for a full-turn joint 1
    a = zone_coverage(ur5e_ws, zone, base_pose(2.0, 0.0, 1.0, 0.0))
    b = zone_coverage(ur5e_ws, zone, base_pose(2.0, 0.0, 1.0, 2.0))
    assert a.fraction == b.fraction == 1.0


def test_picking_cone_follows_the_approach_axis(tmp_path):
    """A planar arm's TCP z axis is always the base z axis: a zone in its plane is reachable,
    within the cone only for a picking direction along z."""
    joint = {"d": 0, "theta_offset": 0, "limits": [-180, 180], "max_velocity": 180,
             "max_acceleration": 400}  # fmt: skip
    joints = [{**joint, "a": 0.5, "alpha": 0}, {**joint, "a": 0.3, "alpha": 0}]
    joints += [{**joint, "a": 0, "alpha": 0} for _ in range(4)]
    spec = {"name": "planar", "convention": "standard", "units": {"length": "m", "angle": "deg"},
            "joints": joints}  # fmt: skip
    path = tmp_path / "planar.yaml"
    path.write_text(yaml.safe_dump(spec))
    ws = analyze_workspace(load_arm(path), WorkspaceOptions(samples=300_000, voxel=0.05))
    P = np.array([[0.5, 0.1, 0.0], [-0.3, 0.4, 0.0], [0.0, -0.6, 0.0]])
    up = zone_coverage(ws, points_zone(P, approach=[0, 0, 1.0]), np.eye(4), cone=0.3)
    side = zone_coverage(ws, points_zone(P, approach=[1.0, 0, 0]), np.eye(4), cone=0.3)
    down = zone_coverage(ws, points_zone(P, approach=[0, 0, -1.0]), np.eye(4), cone=np.pi / 2)
    assert up.fraction == side.fraction == 1.0
    assert up.cone_fraction == 1.0
    assert side.cone_fraction == 0.0
    assert down.cone_fraction == 0.0  # 90 deg from -z still excludes +z


def test_default_zone_is_the_apple_study_shell():
    zone = cylinder_shell_zone()
    r = np.hypot(zone.points_W[:, 0], zone.points_W[:, 1])
    assert r.min() >= 1.0 and r.max() <= 2.0
    assert zone.points_W[:, 2].min() > 1.0 and zone.points_W[:, 2].max() < 2.0
    # grid points fill the shell: count x spacing^3 ~ pi (2^2 - 1^2) x 1 m
    assert zone.count * 0.1**3 == pytest.approx(np.pi * 3.0, rel=0.03)
    # picking direction: horizontal, towards the trunk
    inward = -zone.points_W[:, :2] / r[:, None]
    np.testing.assert_allclose(zone.approach_W[:, :2], inward, atol=1e-12)
    assert np.all(zone.approach_W[:, 2] == 0)


def test_placement_scan_matches_direct_coverage(ur5e_ws):
    zone = cylinder_shell_zone(r_in=1.0, r_out=1.6, z_lo=1.0, z_hi=1.6, spacing=0.15)
    place = search_base_placement(
        ur5e_ws, zone, PlacementOptions(height=1.0, step=0.25, yaws=(0.0, 1.0))
    )
    rng = np.random.default_rng(0)
    for _ in range(6):
        a, b = rng.integers(place.xs.size), rng.integers(place.ys.size)
        if np.isnan(place.cone_map[a, b]):
            continue
        best = max(
            zone_coverage(
                ur5e_ws, zone, base_pose(place.xs[a], place.ys[b], 1.0, yaw)
            ).cone_fraction
            for yaw in place.yaws
        )
        # zone points exactly on a voxel face may round either way in the two computations
        assert place.cone_map[a, b] == pytest.approx(best, abs=3 / zone.count)
    # the best pose stands outside the canopy and beats the default pose
    b = place.X_WB[:3, 3]
    assert np.hypot(b[0], b[1]) >= 1.6
    assert place.coverage.cone_fraction >= np.nanmax(place.cone_map)  # refined around the best
    default = zone_coverage(ur5e_ws, zone, base_pose(2.1, 0.0, 1.0, np.pi))
    assert place.coverage.cone_fraction >= default.cone_fraction


def test_placement_finds_a_small_zone_and_covers_it(ur5e_ws):
    zone = box_zone([3.0, 3.0, 0.8], [3.2, 3.2, 1.0], spacing=0.05, approach=[0, 0, -1.0])
    place = search_base_placement(ur5e_ws, zone, PlacementOptions(height=0.5, step=0.1))
    assert place.coverage.fraction == 1.0
    assert place.coverage.cone_fraction == 1.0
    assert np.linalg.norm(place.X_WB[:3, 3] - [3.1, 3.1, 0.5]) < ur5e_ws.extents.r_max


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: cylinder_shell_zone(r_in=2.0, r_out=1.0), "zone radius"),
        (lambda: cylinder_shell_zone(r_in=-1.0, r_out=1.0), "zone radius"),
        (lambda: cylinder_shell_zone(z_lo=2.0, z_hi=1.0), "zone height"),
        (lambda: box_zone([0, 0, 1], [1, 1, 0]), "zone box z"),
        (lambda: cylinder_shell_zone(spacing=0.0), "zone spacing"),
        (lambda: points_zone(np.zeros((0, 3))), "zone points"),
        (lambda: cylinder_shell_zone(approach="sideways"), "approach"),
    ],
)
def test_bad_zones_name_the_field(make, match):
    with pytest.raises(InvalidInput, match=match):
        make()


def test_bad_cone_is_refused(ur5e_ws):
    with pytest.raises(InvalidInput, match="cone"):
        zone_coverage(ur5e_ws, cylinder_shell_zone(spacing=0.3), np.eye(4), cone=0.0)
