"""harvest-arm planning: scenes, collision checking, motion planning, picking and the CLI.

The public names below are imported lazily so that ``import planning`` (and the CLI) start
fast; ``from planning import CollisionChecker`` loads the collision modules on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Scene": "planning.scene",
    "Primitive": "planning.scene",
    "Fruit": "planning.scene",
    "Stem": "planning.scene",
    "DropPose": "planning.scene",
    "load_scene": "planning.scene",
    "scene_from_dict": "planning.scene",
    "scene_to_dict": "planning.scene",
    "fruits_from_dict": "planning.scene",
    "generate_orchard": "planning.orchard",
    "OrchardOptions": "planning.orchard",
    "load_moveit_scene": "planning.moveit_import",
    "CollisionChecker": "planning.collision.checker",
    "PathCertificate": "planning.collision.checker",
    "Attached": "planning.collision.robot",
    "plan_motion": "planning.motion",
    "PlannerOptions": "planning.motion",
    "MotionPlan": "planning.motion",
    "cartesian_path": "planning.cartesian",
    "CartesianOptions": "planning.cartesian",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'planning' has no attribute {name!r}")
