"""A ``workspace --out ws`` result as the viewer draws it (``workspace.json`` and the
``view_data.json`` beside it): per arm the reachability voxels
(base frame B) placed at the base pose X_WB, the fruit zone points (world frame W), and the
base placements (the analysed pose, and the best one when ``--place`` searched for it)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from arm.errors import FileFormatError, UnknownName
from arm.io.read import load_json


@dataclass(frozen=True)
class WorkspaceArm:
    """One arm of the report.

    Attributes:
        name: the report's name of the arm.
        arm: the arm's own name.
        voxel: voxel edge [m].
        centers_B: voxel centres in B [m], shape (V, 3).
        index: reachability index per voxel in [0, 1], shape (V,).
        X_WB: the base pose the coverage was computed at, (4, 4).
        X_WB_best: the best base pose of the placement search, or None.
    """

    name: str
    arm: str
    voxel: float
    centers_B: np.ndarray
    index: np.ndarray
    X_WB: np.ndarray
    X_WB_best: np.ndarray | None


@dataclass(frozen=True)
class WorkspaceData:
    """Arms and fruit zone of a workspace report (``zone_W`` [m] (M, 3), empty if absent)."""

    arms: tuple[WorkspaceArm, ...]
    zone_W: np.ndarray
    zone_kind: str

    def pick(self, name: str | None) -> WorkspaceArm:
        """The arm called ``name`` (report name or arm name), the first one when None."""
        if name is None:
            return self.arms[0]
        for a in self.arms:
            if name in (a.name, a.arm):
                return a
        raise UnknownName("--arm", name, [a.name for a in self.arms])


def load_workspace(path: str | Path) -> WorkspaceData:
    """Read ``workspace.json``; FileFormatError naming the field when it cannot be drawn."""
    path = Path(path)
    doc = load_json(path, "workspace report", expected="a workspace.json")
    if not isinstance(doc, dict) or not isinstance(doc.get("arms"), list) or not doc["arms"]:
        raise FileFormatError(f"{path}:arms", None, "the workspace.json of harvest-arm workspace")
    view = _view_data(path, doc.get("view_data"))
    arms = []
    for i, entry in enumerate(doc["arms"]):
        at = f"{path}:arms[{i}]"
        name = entry.get("name") if isinstance(entry, dict) else None
        voxels = view["arms"].get(name) if isinstance(view.get("arms"), dict) else None
        if not isinstance(voxels, dict):
            raise FileFormatError(
                f"{path.parent / doc['view_data']}:arms.{name}", None, "the arm's voxels"
            )
        at = f"{path.parent / doc['view_data']}:arms.{name}"
        centers = _array(f"{at}.centers_m", voxels.get("centers_m"), (-1, 3))
        index = _array(f"{at}.index", voxels.get("index"), (-1,))
        if len(index) != len(centers):
            raise FileFormatError(f"{at}.index", len(index), f"{len(centers)} values")
        voxel = voxels.get("voxel_m")
        if not isinstance(voxel, (int, float)) or not voxel > 0:
            raise FileFormatError(f"{at}.voxel_m", voxel, "a voxel edge > 0 [m]")
        at = f"{path}:arms[{i}]"
        coverage = entry.get("coverage") or {}
        X_WB = _pose(f"{at}.coverage.base.X_WB", (coverage.get("base") or {}).get("X_WB"))
        best = ((entry.get("placement") or {}).get("best") or {}).get("base")
        X_best = None if best is None else _pose(f"{at}.placement.best.base.X_WB", best.get("X_WB"))
        arms.append(
            WorkspaceArm(
                str(entry.get("name", i)),
                str(entry.get("arm", entry.get("name", i))),
                float(voxel),
                centers,
                np.clip(index, 0.0, 1.0),
                X_WB,
                X_best,
            )
        )
    zone = doc.get("zone") or {}
    points = view.get("zone_points_m")
    zone_W = (
        np.zeros((0, 3)) if points is None else _array(f"{path}:zone.points_m", points, (-1, 3))
    )
    return WorkspaceData(tuple(arms), zone_W, str(zone.get("kind", "")))


def _view_data(path: Path, name: Any) -> dict:
    """The viewer's data file named by workspace.json (voxels and zone points)."""
    if not isinstance(name, str):
        raise FileFormatError(
            f"{path}:view_data", name, "the voxel file name (re-run harvest-arm workspace)"
        )
    file = path.parent / name
    view = load_json(file, "workspace voxels", expected="the voxel file of harvest-arm workspace")
    if not isinstance(view, dict):
        raise FileFormatError(str(file), type(view).__name__, "a JSON object {arms, ...}")
    return view


def _array(at: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise FileFormatError(at, str(value)[:40], "a list of numbers") from None
    if array.size == 0:
        return array.reshape(*(0 if s == -1 else s for s in shape))
    if array.ndim != len(shape) or any(
        s not in (-1, n) for s, n in zip(shape, array.shape, strict=True)
    ):
        raise FileFormatError(at, f"shape {array.shape}", f"shape {shape} (-1: any)")
    if not np.all(np.isfinite(array)):
        raise FileFormatError(at, "non-finite values", "finite numbers")
    return array


def _pose(at: str, value: Any) -> np.ndarray:
    if value is None:
        return np.eye(4)
    X = _array(at, value, (4, 4))
    if not np.allclose(X[:3, :3] @ X[:3, :3].T, np.eye(3), atol=1e-3):
        raise FileFormatError(at, "not a rigid transform", "a 4x4 pose")
    return X
