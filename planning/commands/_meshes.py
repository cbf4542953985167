"""The flags that say where a URDF arm's meshes are (``--package-path``, ``--collision``)."""

from __future__ import annotations

import argparse

from arm.mesh_paths import COLLISION_MODELS, PACKAGE_ENV, MeshOptions


def add_mesh_flags(parser: argparse.ArgumentParser) -> None:
    """Add ``--package-path DIR`` (repeatable) and ``--collision meshes|capsules``."""
    parser.add_argument(
        "--package-path",
        action="append",
        default=[],
        metavar="DIR",
        help="folder holding the ROS packages a URDF's package:// meshes name (repeatable; "
        f"then {PACKAGE_ENV}, ROS_PACKAGE_PATH and the folders above the URDF are searched)",
    )
    parser.add_argument(
        "--collision",
        choices=COLLISION_MODELS,
        default="meshes",
        help="meshes: the URDF's collision meshes, refusing when one is missing (default); "
        "capsules: capsules along the links stand in for missing meshes (said in the plan)",
    )


def mesh_options(args: argparse.Namespace) -> MeshOptions:
    """The :class:`MeshOptions` of the parsed flags."""
    return MeshOptions(package_path=tuple(args.package_path), collision=args.collision)


def plan_mesh_options(doc: dict) -> MeshOptions | None:
    """The mesh options a plan was made with (its ``collision`` header), or None."""
    header = doc.get("collision") if isinstance(doc, dict) else None
    if not isinstance(header, dict):
        return None
    paths = tuple(str(p) for p in header.get("package_path") or ())
    model = "capsules" if header.get("model") == "capsules" else "meshes"
    return MeshOptions(package_path=tuple(p for p in paths), collision=model)
