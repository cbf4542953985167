"""The arm as drawn: the URDF's visual elements (meshes or primitives) grouped by link, and
the link poses X_BL at joint positions q.

URDF arms bring their meshes (loaded by Pinocchio through its URDF parser, with the
collision elements as a fallback when the visual ones do not load); DH spec arms are drawn
from the URDF generated from the spec, whose visual elements are the capsules the collision
checker uses (cylinders with spheres at both ends).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from arm.errors import FileFormatError
from arm.model import ArmModel

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Visual:
    """One drawn piece of a link.

    Attributes:
        link: link (Pinocchio frame) it moves with.
        kind: ``mesh``, ``box``, ``sphere``, ``cylinder`` or ``capsule``.
        X_LG: pose of the geometry frame G in the link frame L, (4, 4).
        size: box edge lengths [m] (3,), or None.
        radius, length: sphere / cylinder / capsule radius and length along G's z [m].
        vertices: mesh vertices in G [m] (V, 3), or None.
        faces: mesh triangles (F, 3) vertex indices, or None.
    """

    link: str
    kind: str
    X_LG: np.ndarray
    size: np.ndarray | None = None
    radius: float = 0.0
    length: float = 0.0
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None


class ArmVisuals:
    """Visual geometry of ``arm`` and its link poses.

    Attributes:
        arm: the arm model.
        links: names of the links that have geometry, base to tip.
        visuals: every drawn piece.
    """

    def __init__(self, arm: ArmModel):
        self.arm = arm
        geom = _geometry_model(arm)
        data = arm.model.createData()
        q0 = pin.neutral(arm.model)
        pin.framesForwardKinematics(arm.model, data, q0)
        visuals: list[Visual] = []
        for obj in geom.geometryObjects:
            frame = arm.model.frames[obj.parentFrame]
            X_BL = data.oMf[obj.parentFrame].homogeneous
            X_BG = data.oMi[obj.parentJoint].homogeneous @ obj.placement.homogeneous
            visual = _visual(frame.name, np.linalg.inv(X_BL) @ X_BG, obj.geometry)
            if visual is not None:
                visuals.append(visual)
        if not visuals:
            raise FileFormatError(arm.name, "no visual or collision geometry", "an arm to draw")
        self.visuals = visuals
        seen: dict[str, int] = {}
        for v in visuals:
            seen.setdefault(v.link, arm.model.getFrameId(v.link))
        self.links = sorted(seen, key=seen.get)
        self._ids = [seen[name] for name in self.links]
        self._data = data

    def link_poses(self, q: np.ndarray) -> np.ndarray:
        """X_BL of every link in :attr:`links` at ``q`` [rad] (dof,), shape (L, 4, 4)."""
        pin.framesForwardKinematics(self.arm.model, self._data, np.asarray(q, float))
        return np.array([self._data.oMf[i].homogeneous for i in self._ids])


def _geometry_model(arm: ArmModel) -> pin.GeometryModel:
    if arm.spec is not None:
        from arm.urdf import urdf_from_spec

        xml = urdf_from_spec(arm.spec)
        return pin.buildGeomFromUrdfString(arm.model, xml, pin.GeometryType.VISUAL)
    path = Path(arm.urdf_path)
    errors = []
    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        try:
            geom = pin.buildGeomFromUrdf(
                arm.model, str(path), kind, package_dirs=[str(path.parent)]
            )
        except (RuntimeError, ValueError, OSError) as error:
            errors.append(str(error).splitlines()[0] if str(error) else type(error).__name__)
            continue
        if geom.ngeoms:
            return geom
    reason = errors[0] if errors else "no geometry elements"
    raise FileFormatError(str(path), reason, "a URDF with loadable visual or collision geometry")


def _visual(link: str, X_LG: np.ndarray, geometry) -> Visual | None:
    kind = type(geometry).__name__
    if kind.startswith("BVHModel"):
        V = np.array(geometry.vertices(), dtype=float)
        n = geometry.num_tris
        tris = (geometry.tri_indices(i) for i in range(n))
        F = np.array([(t[0], t[1], t[2]) for t in tris], dtype=np.int64)
        if not len(F):
            return None
        return Visual(link, "mesh", X_LG, vertices=V, faces=F.reshape(-1, 3))
    if kind == "Box":
        return Visual(link, "box", X_LG, size=2 * np.array(geometry.halfSide, dtype=float))
    if kind == "Sphere":
        return Visual(link, "sphere", X_LG, radius=float(geometry.radius))
    if kind in ("Cylinder", "Capsule"):
        return Visual(
            link,
            kind.lower(),
            X_LG,
            radius=float(geometry.radius),
            length=2 * float(geometry.halfLength),
        )
    log.warning("visual geometry of %s (%s) not drawn", link, kind)
    return None
