"""Monte Carlo workspaces against closed forms: a planar 2-link annulus, a spherical shell,
the UR5e's maximum reach from its DH lengths, and the reachability index."""

import numpy as np
import pytest
import yaml

from arm.errors import InvalidInput
from arm.model import load_arm
from arm.workspace import WorkspaceOptions, analyze_workspace, sample_joints

L1, L2 = 0.5, 0.3


def _joint(a=0.0, alpha=0.0, d=0.0, limits=(-180, 180)):
    return {
        "d": d,
        "a": a,
        "alpha": alpha,
        "theta_offset": 0,
        "limits": list(limits),
        "max_velocity": 180,
        "max_acceleration": 400,
    }


def _spec(tmp_path, name, joints):
    path = tmp_path / f"{name}.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "name": name,
                "convention": "standard",
                "units": {"length": "m", "angle": "deg"},
                "joints": joints,
                "tool": {"xyz": [0, 0, 0], "rpy": [0, 0, 0]},
            }
        )
    )
    return load_arm(path)


@pytest.fixture(scope="module")
def planar(tmp_path_factory):
    """Two links in the base XY plane (lengths L1, L2); joints 3-6 have zero lengths."""
    tmp = tmp_path_factory.mktemp("planar")
    return _spec(tmp, "planar2", [_joint(a=L1), _joint(a=L2)] + [_joint() for _ in range(4)])


@pytest.fixture(scope="module")
def shell(tmp_path_factory):
    """Joint 1 turns the plane of a 2-link arm about z: the reach is a solid spherical shell."""
    tmp = tmp_path_factory.mktemp("shell")
    joints = [_joint(alpha=90), _joint(a=L1), _joint(a=L2)] + [_joint() for _ in range(3)]
    return _spec(tmp, "shell3", joints)


@pytest.fixture(scope="module")
def planar_ws(planar):
    return analyze_workspace(planar, WorkspaceOptions(samples=1_000_000, voxel=0.02, seed=1))


def test_planar_annulus_extents_are_the_closed_form(planar_ws):
    e = planar_ws.extents
    R, r = L1 + L2, abs(L1 - L2)
    assert R - 1e-3 < e.r_max <= R + 1e-12
    assert r - 1e-12 <= e.r_min < r + 1e-3
    np.testing.assert_allclose(e.lo[:2], -R, atol=2e-3)
    np.testing.assert_allclose(e.hi[:2], R, atol=2e-3)
    assert abs(e.lo[2]) < 1e-12 and abs(e.hi[2]) < 1e-12  # never leaves the plane


def test_planar_annulus_area_is_the_closed_form(planar_ws):
    area = np.pi * ((L1 + L2) ** 2 - (L1 - L2) ** 2)
    assert planar_ws.footprint_area == pytest.approx(area, rel=0.02)
    assert np.degrees(planar_ws.azimuth_span) == pytest.approx(360.0)


def test_planar_arm_with_limited_base_joint_has_that_angular_range(tmp_path):
    joints = [_joint(a=L1, limits=(-60, 60)), _joint(a=L2, limits=(-30, 30))]
    arm = _spec(tmp_path, "fan", joints + [_joint() for _ in range(4)])
    ws = analyze_workspace(arm, WorkspaceOptions(samples=200_000, voxel=0.02))
    # the elbow adds up to atan(L2 sin 30 / (L1 + L2 cos 30)) on either side of +-60 deg
    extra = np.degrees(np.arctan2(L2 * np.sin(np.radians(30)), L1 + L2 * np.cos(np.radians(30))))
    assert np.degrees(ws.azimuth_span) == pytest.approx(120 + 2 * extra, abs=2.5)


def test_spherical_shell_volumes_bracket_the_closed_form(shell):
    h = 0.04
    ws = analyze_workspace(shell, WorkspaceOptions(samples=1_000_000, voxel=h, seed=2))
    R, r = L1 + L2, abs(L1 - L2)
    volume = 4 / 3 * np.pi * (R**3 - r**3)
    surface = 4 * np.pi * (R**2 + r**2)
    # every counted voxel touches the shell: at most a voxel diagonal of extra depth
    assert 0.98 * volume <= ws.voxel_volume <= volume + surface * h * np.sqrt(3)
    # the hull of a shell is the full ball
    assert ws.hull_volume == pytest.approx(4 / 3 * np.pi * R**3, rel=0.02)
    np.testing.assert_allclose(ws.ellipsoid.center, 0.0, atol=0.01)
    np.testing.assert_allclose(ws.ellipsoid.semi_axes, ws.ellipsoid.semi_axes[0], rtol=0.02)


def ur5e_max_reach():
    """Closed form from the UR5e DH table: the TCP distance from the base origin is largest
    with the arm stretched straight up, the in-plane wrist offset sqrt(d5^2 + (d6 cos phi)^2)
    aligned with a2 + a3 and the axial offset d4 + d6 sin phi; maximised over phi."""
    d1, a, d4, d5, d6 = 0.1625, 0.425 + 0.3922, 0.1333, 0.0997, 0.0996
    phi = np.linspace(-np.pi, np.pi, 100_001)
    r = np.hypot(d1 + a + np.sqrt(d5**2 + (d6 * np.cos(phi)) ** 2), d4 + d6 * np.sin(phi))
    return r.max()


def test_ur5e_max_reach_from_dh_lengths():
    ws = analyze_workspace(load_arm("ur5e"), WorkspaceOptions(samples=500_000))
    reach = ur5e_max_reach()
    assert 1.12 < reach < 1.14  # 0.1625 + 0.425 + 0.3922 + wrist offsets
    assert reach - 0.01 < ws.extents.r_max <= reach + 1e-9


def test_reachability_index_small_at_full_stretch_large_mid_workspace():
    arm = load_arm("ur5e")
    ws = analyze_workspace(arm, WorkspaceOptions(samples=1_000_000, seed=4))
    rm = ws.reach_map
    # along the +x ray level with the shoulder (d1 = 0.1625 m above the base origin)
    x = np.arange(0.0, 1.3, 0.01)
    ray = np.column_stack([x, np.zeros_like(x), np.full_like(x, 0.1625)])
    ri = rm.index_at(ray)
    outermost = x[ri > 0].max()
    # the arm reaches out horizontally to about a2 + a3 + wrist offsets (0.96 m)...
    assert 0.9 < ws.extents.hi[0] < 1.0
    assert ws.extents.hi[0] < outermost < ws.extents.hi[0] + rm.grid.h
    # ... where it is stretched and almost no approach direction is left
    assert ri[x == outermost][0] < 0.2
    # half way out the TCP takes most directions
    assert rm.index_at(np.array([[0.45, 0.0, 0.1625]]))[0] > 0.7
    # nothing beyond the maximum reach
    assert rm.index_at(np.array([[0.0, 0.0, ur5e_max_reach() + 0.15]]))[0] == 0.0


def test_sampling_is_seeded_and_within_limits():
    arm = load_arm("ur5e")
    a = np.concatenate(list(sample_joints(arm.limits, 300_000, seed=5)))
    b = np.concatenate(list(sample_joints(arm.limits, 300_000, seed=5)))
    c = np.concatenate(list(sample_joints(arm.limits, 300_000, seed=6)))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.shape == (300_000, 6)
    assert arm.limits.within(a).all()
    # uniform: each joint's mean is the middle of its range
    mid = (arm.limits.lower + arm.limits.upper) / 2
    np.testing.assert_allclose(a.mean(axis=0), mid, atol=0.02 * (arm.limits.upper - mid).max())


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"samples": 0}, "samples: got 0"),
        ({"samples": -3}, "samples: got -3"),
        ({"voxel": 0.0}, "voxel: got 0.0"),
        ({"ri_voxel": -0.1}, "ri_voxel"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_options_name_the_field(kwargs, match):
    with pytest.raises(InvalidInput, match=match):
        WorkspaceOptions(**kwargs)


def test_too_fine_voxels_are_refused():
    with pytest.raises(InvalidInput, match="voxel: got 0.001"):
        analyze_workspace(load_arm("ur5e"), WorkspaceOptions(samples=10, voxel=0.001))


def test_flange_workspace_is_the_tcp_workspace_of_a_tool_less_arm(tmp_path):
    """With a 0.2 m tool along the flange z axis, the flange cloud equals the TCP cloud of the
    same arm without a tool, and the TCP reaches 0.2 m further."""
    spec = yaml.safe_load(open(load_arm("ur5e").spec.source))
    spec["name"] = "ur5e_tool"
    spec["tool"] = {"xyz": [0, 0, 0.2], "rpy": [0, 0, 0]}
    path = tmp_path / "ur5e_tool.yaml"
    path.write_text(yaml.safe_dump(spec))
    tooled = load_arm(path)
    opts = {"samples": 100_000, "seed": 3, "manipulability": False}
    flange = analyze_workspace(tooled, WorkspaceOptions(frame="flange", **opts))
    bare = analyze_workspace(load_arm("ur5e"), WorkspaceOptions(**opts))
    tcp = analyze_workspace(tooled, WorkspaceOptions(**opts))
    np.testing.assert_allclose(flange.extents.lo, bare.extents.lo, atol=1e-9)
    np.testing.assert_allclose(flange.extents.hi, bare.extents.hi, atol=1e-9)
    assert tcp.extents.r_max > bare.extents.r_max + 0.15
    with pytest.raises(InvalidInput, match="frame: got 'elbow'"):
        WorkspaceOptions(frame="elbow")


def test_convergence_milestones_grow_to_the_final_figures():
    ws = analyze_workspace(load_arm("ur5e"), WorkspaceOptions(samples=3_000_000, seed=8))
    assert ws.copies == 8 and ws.fk_samples == 375_000
    samples = [m["samples"] for m in ws.convergence]
    assert samples == [8 * 131_072, 8 * 262_144, 3_000_000]
    volumes = [m["voxel_volume_m3"] for m in ws.convergence]
    assert volumes == sorted(volumes)  # occupancy only grows as samples are added
    assert volumes[-1] == pytest.approx(ws.voxel_volume)
    assert ws.convergence[-1]["index_mean"] == pytest.approx(
        ws.reach_map.index()[ws.reach_map.occupied].mean()
    )


def test_rotated_copies_agree_with_independent_samples():
    """Binning each FK sample at 8 rotations about joint 1 gives the figures that as many
    independent samples give (the workspace is symmetric about that axis)."""
    arm = load_arm("ur5e")
    copies = analyze_workspace(arm, WorkspaceOptions(samples=800_000, seed=1))
    plain = analyze_workspace(arm, WorkspaceOptions(samples=800_000, seed=2, symmetry=False))
    assert copies.copies == 8 and plain.copies == 1
    assert copies.voxel_volume == pytest.approx(plain.voxel_volume, rel=0.01)
    ri_a = copies.reach_map.index()[copies.reach_map.occupied].mean()
    ri_b = plain.reach_map.index()[plain.reach_map.occupied].mean()
    assert ri_a == pytest.approx(ri_b, abs=0.02)
    best_a = copies.reach_map.best_manipulability.max()
    assert best_a == pytest.approx(plain.reach_map.best_manipulability.max(), rel=0.02)


def test_no_rotated_copies_for_a_limited_base_joint(tmp_path):
    joints = [_joint(a=L1, limits=(-60, 60)), _joint(a=L2)] + [_joint() for _ in range(4)]
    arm = _spec(tmp_path, "fan2", joints)
    ws = analyze_workspace(arm, WorkspaceOptions(samples=10_000))
    assert ws.copies == 1 and ws.fk_samples == 10_000
