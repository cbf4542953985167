"""Workspace analysis: Monte Carlo sampling, reachability and dexterity maps, orchard coverage,
base placement and reports."""

from arm.workspace.analysis import Workspace, WorkspaceOptions, analyze_workspace, reach_bound
from arm.workspace.directions import DirectionSet, direction_set, fibonacci_sphere
from arm.workspace.grid import VoxelGrid
from arm.workspace.reachability import ReachabilityMap
from arm.workspace.sampling import sample_joints
from arm.workspace.shape import Ellipsoid, Extents

__all__ = [
    "DirectionSet",
    "Ellipsoid",
    "Extents",
    "ReachabilityMap",
    "VoxelGrid",
    "Workspace",
    "WorkspaceOptions",
    "analyze_workspace",
    "direction_set",
    "fibonacci_sphere",
    "reach_bound",
    "sample_joints",
]
