"""Workspace analysis: Monte Carlo sampling, reachability and dexterity maps, orchard coverage,
base placement and reports.

>>> from arm.model import load_arm
>>> from arm.workspace import WorkspaceOptions, analyze_workspace
>>> ws = analyze_workspace(load_arm("ur5e"), WorkspaceOptions(samples=100_000))
>>> 1.08 < ws.extents.r_max < 1.13
True

Frames: workspace figures are in the arm base frame B; fruit zones and base poses in the
world (orchard) frame W, z up, ground at z = 0 (``X_WB`` places the base).
"""

from arm.workspace.analysis import (
    Workspace,
    WorkspaceOptions,
    analyze_workspace,
    reach_bound,
    tool_transform,
)
from arm.workspace.coverage import (
    Coverage,
    Placement,
    PlacementOptions,
    base_pose,
    search_base_placement,
    zone_coverage,
)
from arm.workspace.directions import DirectionSet, direction_set, fibonacci_sphere
from arm.workspace.grid import VoxelGrid
from arm.workspace.reachability import ReachabilityMap
from arm.workspace.report import DEFAULT_X_WB, ReportOptions, ReportResult, write_report
from arm.workspace.sampling import sample_joints
from arm.workspace.shape import Ellipsoid, Extents
from arm.workspace.spot_check import SpotCheck, spot_check
from arm.workspace.zone import FruitZone, box_zone, cylinder_shell_zone, points_zone

__all__ = [
    "DEFAULT_X_WB",
    "Coverage",
    "DirectionSet",
    "Ellipsoid",
    "Extents",
    "FruitZone",
    "Placement",
    "PlacementOptions",
    "ReachabilityMap",
    "ReportOptions",
    "ReportResult",
    "SpotCheck",
    "VoxelGrid",
    "Workspace",
    "WorkspaceOptions",
    "analyze_workspace",
    "base_pose",
    "box_zone",
    "cylinder_shell_zone",
    "direction_set",
    "fibonacci_sphere",
    "points_zone",
    "reach_bound",
    "sample_joints",
    "search_base_placement",
    "spot_check",
    "tool_transform",
    "write_report",
    "zone_coverage",
]
