"""The arm's collision bodies: exact geometry, sphere covers and motion-bound constants.

A body is one rigid collision geometry attached to the chain after joint ``joint`` (0: the
fixed base). Its pose at q is ``P_joint(q) @ X_PG`` where ``P_j = C0 Rz(q1) C1 ... Rz(qj)`` is
the chain prefix of :class:`arm.model.ChainConstants` (joint j's frame with z along its axis).

Geometry comes from the URDF's collision elements (meshes and primitives, through Pinocchio's
URDF parser) or, for DH spec arms, from ``arm.spec.collision`` in the ``link<i>`` frames.
Self-collision pairs: every pair on different joints, minus the SRDF's ``disable_collisions``
pairs when an SRDF is given, otherwise minus pairs on adjacent joints.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from arm.errors import FileFormatError, UnknownName
from arm.mesh_paths import missing_mesh_error, resolve_urdf_meshes
from arm.model import ArmModel
from planning.collision.chain_capsules import capsule_warning, chain_capsule_bodies
from planning.collision.spheres import (
    MESH_TOLERANCE,
    cover_box,
    cover_cylinder,
    cover_mesh,
    cover_segment,
    transform_spheres,
)
from planning.scene import Primitive, frame_along

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Attached:
    """A primitive rigidly fixed to an arm frame (a gripper, a held fruit).

    Attributes:
        name: body name used in colliding-pair reports.
        frame: arm frame it is fixed to (``tcp``, ``flange`` or any frame name).
        primitive: geometry in that frame (its ``X_BO`` is the pose in the frame).
        touches: names of robot links it may touch (pairs not checked); by default the links
            on the same and the preceding joint.
    """

    name: str
    frame: str
    primitive: Primitive
    touches: tuple[str, ...] = ()


@dataclass
class RobotBody:
    """One collision body of the arm.

    Attributes:
        name: body name (link name, or the attached object's name).
        link: link it belongs to (for SRDF pairs).
        joint: index 0..dof of the joint it moves with.
        X_PG: pose of the geometry frame G in the chain prefix frame P_joint, (4, 4).
        kind: ``mesh``, ``box``, ``sphere``, ``cylinder`` or ``capsule``.
        vertices, triangles: mesh data in G (meshes only).
        size, radius, length: primitive parameters in G (box edges; capsule/cylinder along z).
        spheres: cover in the P_joint frame, (S, 4) [m].
    """

    name: str
    link: str
    joint: int
    X_PG: np.ndarray
    kind: str
    spheres: np.ndarray
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None
    size: np.ndarray | None = None
    radius: float = 0.0
    length: float = 0.0


_CACHE: dict[tuple, tuple[ArmModel, tuple[RobotBody, ...]]] = {}

DEFAULT_CELL = 0.015  # [m] the default cover size of :func:`arm_bodies`


def mesh_tolerance(cell: float) -> float:
    """Outward excess [m] of the mesh covers built for cover size ``cell`` [m]: proportional,
    ``MESH_TOLERANCE`` (2 mm) at the default 15 mm."""
    return MESH_TOLERANCE * cell / DEFAULT_CELL


def arm_bodies(arm: ArmModel, cell: float = DEFAULT_CELL) -> tuple[RobotBody, ...]:
    """The arm's collision bodies (URDF collision elements, or the spec's primitives), cached
    per arm object and cover size.

    ``cell`` [m] is the grid size of box covers; mesh covers are the interior-centred covers of
    :func:`planning.collision.spheres.cover_mesh` with tolerance ``mesh_tolerance(cell)``
    (each sphere pokes out of its mesh by at most that), kept on disk between runs.
    """
    key = (id(arm), cell)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is arm:
        return hit[1]
    if arm.spec is None and arm.urdf_path is not None:
        bodies = bodies_from_urdf(arm, cell)
    elif arm.spec is not None:
        bodies = bodies_from_spec(arm, cell)
    else:
        bodies = []
    _CACHE[key] = (arm, tuple(bodies))
    return _CACHE[key][1]


def _prefix_frames(arm: ArmModel) -> list[np.ndarray]:
    """Inverse of oMi[j] @ A_j at q = 0, i.e. (P_j(0))^-1 @ oMi[j](0) = A_j^T, per joint j."""
    q0 = np.zeros(arm.dof)
    pin.forwardKinematics(arm.model, arm.data, q0)
    C = arm.chain.C
    M = C[0].copy()
    out = [np.eye(4)]
    for j in range(1, arm.dof + 1):
        P = M  # Rz(0) = I
        out.append(np.linalg.inv(P) @ arm.data.oMi[j].homogeneous)
        M = M @ C[j]
    return out  # out[j] = X_{P_j J_j}: joint j's pinocchio frame in the prefix frame


def _primitive_cover(kind: str, size, radius: float, length: float, cell: float) -> np.ndarray:
    if kind == "box":
        return cover_box(size, cell)
    if kind == "sphere":
        return np.array([[0.0, 0.0, 0.0, radius]])
    if kind == "cylinder":
        return cover_cylinder(radius, length)
    half = np.array([0.0, 0.0, length / 2])
    return cover_segment(-half, half, radius)


def _tri(t) -> tuple[int, int, int]:
    return int(t[0]), int(t[1]), int(t[2])


def _body_from_coal(name, link, joint, X_PG, geometry, cell: float) -> RobotBody | None:
    kind = type(geometry).__name__
    if kind.startswith("BVHModel"):
        V = np.array(geometry.vertices(), dtype=float)
        T = np.array([_tri(geometry.tri_indices(i)) for i in range(geometry.num_tris)], np.int64)
        if not len(T):
            return None
        cover = cover_mesh(V, T, mesh_tolerance(cell), cache=True)
        return RobotBody(name, link, joint, X_PG, "mesh", transform_spheres(X_PG, cover), V, T)
    if kind == "Box":
        size = 2 * np.array(geometry.halfSide)
        return RobotBody(
            name,
            link,
            joint,
            X_PG,
            "box",
            transform_spheres(X_PG, cover_box(size, cell)),
            size=size,
        )
    if kind == "Sphere":
        r = float(geometry.radius)
        return RobotBody(
            name,
            link,
            joint,
            X_PG,
            "sphere",
            transform_spheres(X_PG, _primitive_cover("sphere", None, r, 0, cell)),
            radius=r,
        )
    if kind in ("Cylinder", "Capsule"):
        r, L = float(geometry.radius), 2 * float(geometry.halfLength)
        k = kind.lower()
        return RobotBody(
            name,
            link,
            joint,
            X_PG,
            k,
            transform_spheres(X_PG, _primitive_cover(k, None, r, L, cell)),
            radius=r,
            length=L,
        )
    log.warning("collision geometry %s of %s (%s) not supported; ignored", name, link, kind)
    return None


def bodies_from_urdf(arm: ArmModel, cell: float = DEFAULT_CELL) -> list[RobotBody]:
    """Collision bodies from the arm's URDF collision elements (meshes found as
    :mod:`arm.mesh_paths` says; mesh covers with tolerance ``mesh_tolerance(cell)``, see
    :func:`arm_bodies`). Missing meshes are refused, or replaced by the chain's capsules
    (:mod:`planning.collision.chain_capsules`) under ``arm.meshes.collision == "capsules"``."""
    path = Path(arm.urdf_path)
    resolved = resolve_urdf_meshes(path, arm.meshes)
    if resolved.missing:
        if arm.meshes.collision != "capsules":
            raise missing_mesh_error(path, resolved)
        log.info(capsule_warning(arm, resolved.missing))  # the CLI warns (plan header)
        return chain_capsule_bodies(arm)
    try:
        geom = pin.buildGeomFromUrdfString(
            arm.model, resolved.xml, pin.GeometryType.COLLISION, package_dirs=[str(path.parent)]
        )
    except (RuntimeError, ValueError, OSError) as error:
        raise FileFormatError(
            str(path), str(error).splitlines()[0], "a URDF with loadable collision meshes"
        ) from None
    A = _prefix_frames(arm)
    bodies = []
    for obj in geom.geometryObjects:
        link = arm.model.frames[obj.parentFrame].name
        X_PG = A[obj.parentJoint] @ obj.placement.homogeneous
        body = _body_from_coal(obj.name, link, int(obj.parentJoint), X_PG, obj.geometry, cell)
        if body is not None:
            bodies.append(body)
    return bodies


def _frame_in_prefix(arm: ArmModel, frame: str) -> tuple[int, np.ndarray]:
    """(joint index, X_P<frame>) of an arm frame relative to its joint's prefix frame."""
    A = _prefix_frames(arm)
    fid = arm.frame_id(frame)
    f = arm.model.frames[fid]
    return int(f.parentJoint), A[f.parentJoint] @ f.placement.homogeneous


def bodies_from_spec(arm: ArmModel, cell: float = 0.03) -> list[RobotBody]:
    """Collision bodies from a DH spec's ``collision`` list (link i geometry in frame link<i>)."""
    bodies = []
    for k, g in enumerate(arm.spec.collision):
        frame = "base_link" if g.link == 0 else f"link{g.link}"
        joint, X_PL = _frame_in_prefix(arm, frame)
        name = f"{frame}#{k}"
        if g.type == "capsule":
            X_LG = frame_along(g.p_from, g.p_to)
            length = float(np.linalg.norm(np.asarray(g.p_to) - np.asarray(g.p_from)))
            kind, size, radius = "capsule", None, g.radius
        elif g.type == "sphere":
            X_LG = np.eye(4)
            X_LG[:3, 3] = g.center
            kind, size, radius, length = "sphere", None, g.radius, 0.0
        elif g.type == "box":
            X_LG, kind, size, radius, length = g.X_LG, "box", g.size, 0.0, 0.0
        else:
            X_LG, kind, size, radius, length = g.X_LG, "cylinder", None, g.radius, g.length
        X_PG = X_PL @ X_LG
        cover = transform_spheres(X_PG, _primitive_cover(kind, size, radius, length, cell))
        bodies.append(
            RobotBody(
                name, frame, joint, X_PG, kind, cover, size=size, radius=radius, length=length
            )
        )
    return bodies


def body_from_attached(arm: ArmModel, att: Attached, cell: float = 0.03) -> RobotBody:
    """A body for an attached primitive (plane primitives are not attachable)."""
    p = att.primitive
    if p.type == "plane":
        raise UnknownName(
            f"attached[{att.name}].type", p.type, ["box", "sphere", "cylinder", "capsule"]
        )
    joint, X_PF = _frame_in_prefix(arm, att.frame)
    X_PG = X_PF @ p.X_BO
    cover = transform_spheres(X_PG, _primitive_cover(p.type, p.size, p.radius, p.length, cell))
    return RobotBody(
        att.name,
        att.name,
        joint,
        X_PG,
        p.type,
        cover,
        size=p.size,
        radius=p.radius,
        length=p.length,
    )


def read_srdf_disabled(path: str | Path) -> set[frozenset[str]]:
    """Link pairs of an SRDF's ``disable_collisions`` elements."""
    try:
        root = ET.parse(str(path)).getroot()
    except (OSError, ET.ParseError) as error:
        raise FileFormatError(str(path), type(error).__name__, "a readable SRDF file") from None
    return {frozenset((e.get("link1"), e.get("link2"))) for e in root.iter("disable_collisions")}


def self_pairs(
    bodies: list[RobotBody],
    disabled: set[frozenset[str]] | None,
    attached: dict[str, tuple[str, ...]] | None = None,
) -> np.ndarray:
    """Index pairs (P, 2) of bodies to check against each other.

    Bodies on the same joint never move relative to each other and are skipped. With an SRDF
    (``disabled`` given) its pairs are skipped; otherwise pairs on adjacent joints. An attached
    body skips the links it ``touches`` (default: its own and the preceding joint's links).
    """
    attached = attached or {}
    pairs = []
    for i, a in enumerate(bodies):
        for j in range(i + 1, len(bodies)):
            b = bodies[j]
            if a.joint == b.joint:
                continue
            if a.name in attached or b.name in attached:
                att, other = (a, b) if a.name in attached else (b, a)
                touches = attached[att.name]
                if touches:
                    if other.link in touches or other.name in touches:
                        continue
                elif abs(att.joint - other.joint) <= 1:
                    continue
                pairs.append((i, j))
                continue
            if disabled is not None:
                if a.link == b.link or frozenset((a.link, b.link)) in disabled:
                    continue
            elif abs(a.joint - b.joint) <= 1:
                continue
            pairs.append((i, j))
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def motion_rates(arm: ArmModel, bodies: list[RobotBody]) -> np.ndarray:
    """R (B, dof): any point of body b moves at most ``sum_j R[b, j] |dq_j|`` [m] when the joints
    move along a straight segment by dq [rad].

    For the body's own joint J the distance from its axis (the z axis of P_J) is used. For an
    earlier joint j, a point p turning about its axis moves r |dq_j| where r is its distance
    from the axis, at most its distance from joint j's origin. That distance is bounded, for
    every configuration, by the fixed offsets between the joint origins j, j+1, ..., J plus
    the body's extent from joint J's origin (largest |centre| + radius of its cover).
    """
    offsets = np.array(
        [np.linalg.norm(arm.model.jointPlacements[j].translation) for j in range(1, arm.dof + 1)]
    )  # |o_{j-1} o_j|, offsets[j-1]
    R = np.zeros((len(bodies), arm.dof))
    for b, body in enumerate(bodies):
        J = body.joint
        if J == 0:
            continue
        extent = float(np.max(np.linalg.norm(body.spheres[:, :3], axis=1) + body.spheres[:, 3]))
        radial = float(np.max(np.linalg.norm(body.spheres[:, :2], axis=1) + body.spheres[:, 3]))
        for j in range(1, J):
            R[b, j - 1] = extent + offsets[j:J].sum()  # offsets between origins j..J
        R[b, J - 1] = radial  # P_J's z axis is joint J's axis
    return R


def pair_motion_rates(bodies: list[RobotBody], pairs: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """RP (P, dof): the points of a pair (a, b) move relative to each other by at most
    ``sum_j RP[p, j] |dq_j|`` [m] along a straight segment.

    Joints up to the lower body's joint move both bodies rigidly together, so only the joints
    after it count, each with the outer body's rate.
    """
    RP = np.zeros((len(pairs), rates.shape[1]))
    for p, (a, b) in enumerate(pairs):
        lo, hi = sorted((bodies[a], bodies[b]), key=lambda x: x.joint)
        k = b if bodies[b] is hi else a
        RP[p, lo.joint :] = rates[k, lo.joint :]
    return RP
