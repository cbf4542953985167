"""The arm model: a Pinocchio model built from a DH spec or loaded from any URDF.

Frames: B is the arm base (the DH base frame, or the URDF's root link), F the flange, T the TCP.
``fk`` returns X_B<frame> as a 4x4 array; ``jacobian`` is expressed in the base-aligned frame at
the frame's origin (Pinocchio's LOCAL_WORLD_ALIGNED), rows [v (m/s); w (rad/s)].
"""

from __future__ import annotations

import logging
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from arm.errors import FileFormatError, InvalidInput, UnknownName, check_finite_vector
from arm.io.read import read_text
from arm.limits import JointLimits
from arm.mesh_paths import MeshOptions
from arm.spec import ArmSpec, load_spec
from arm.urdf import urdf_from_spec

log = logging.getLogger(__name__)

# The repo's top-level urdf/ folder, installed as the package arm._shipped (setup.py); a wheel
# or a plain `pip install .` holds it as files, so it is an ordinary folder at run time.
URDF_DIR = Path(str(resources.files("arm._shipped")))
DEFAULT_URDF_ACCELERATION = 2 * np.pi  # [rad/s^2]; URDF carries no acceleration limits


def shipped_arms() -> list[str]:
    """Names of the arm specs shipped in ``urdf/``."""
    return sorted(p.stem for p in URDF_DIR.glob("*.yaml"))


@dataclass(frozen=True)
class ChainConstants:
    """The chain as fixed transforms and joint rotations about local z.

    ``X_BF = C[0] Rz(q1) C[1] Rz(q2) ... Rz(q6) C[6]`` and ``X_BT = X_BF X_FT``; the URDF's
    joint axes are folded into the constants. Arrays: ``C`` shape (dof + 1, 4, 4).
    """

    C: np.ndarray
    X_FT: np.ndarray


class ArmModel:
    """A serial arm: Pinocchio model, limits, tool transform and (for DH arms) its spec.

    Use :func:`load_arm` to build one from a name or a file.
    """

    def __init__(
        self,
        *,
        name: str,
        model: pin.Model,
        limits: JointLimits,
        flange_frame: str,
        X_FT: np.ndarray,
        spec: ArmSpec | None = None,
        urdf_path: Path | None = None,
        geometry_model: pin.GeometryModel | None = None,
        meshes: MeshOptions | None = None,
    ):
        self.name = name
        self.model = model
        self.data = model.createData()
        self.limits = limits
        self.spec = spec
        self.urdf_path = urdf_path
        self.X_FT = np.array(X_FT, dtype=float)
        self.geometry_model = geometry_model
        self.meshes = meshes or MeshOptions()  # where a URDF arm's collision meshes are found
        if not model.existFrame(flange_frame):
            raise UnknownName("tip", flange_frame, [f.name for f in model.frames])
        self.flange_frame = flange_frame
        self._flange_id = model.getFrameId(flange_frame)
        self._tcp_id = model.getFrameId("tcp") if model.existFrame("tcp") else self._add_tcp_frame()

    def _add_tcp_frame(self) -> int:
        parent = self.model.frames[self._flange_id]
        placement = parent.placement * pin.SE3(self.X_FT[:3, :3], self.X_FT[:3, 3])
        frame = pin.Frame("tcp", parent.parentJoint, self._flange_id, placement, pin.OP_FRAME)
        frame_id = self.model.addFrame(frame)
        self.data = self.model.createData()
        return frame_id

    @property
    def dof(self) -> int:
        """Number of joints (6)."""
        return int(self.model.nq)

    @property
    def joint_names(self) -> list[str]:
        """Names of the actuated joints, base to tip."""
        return list(self.model.names)[1:]

    def link_frames(self) -> list[str]:
        """Names of every frame FK can be asked for (besides ``tcp`` and ``flange``)."""
        return [f.name for f in self.model.frames if f.name != "universe"]

    def frame_id(self, frame: str) -> int:
        """Pinocchio frame id of ``frame`` (``tcp``, ``flange`` or any frame name)."""
        if frame == "tcp":
            return self._tcp_id
        if frame == "flange":
            return self._flange_id
        if not self.model.existFrame(frame):
            raise UnknownName("frame", frame, ["tcp", "flange", *self.link_frames()])
        return self.model.getFrameId(frame)

    def check_q(self, q: np.ndarray, field: str = "q") -> np.ndarray:
        """``q`` as a finite float vector of length dof, or InvalidInput naming ``field``."""
        return check_finite_vector(field, q, self.dof)

    def fk(self, q: np.ndarray, frame: str = "tcp") -> np.ndarray:
        """Pose X_B<frame> of ``frame`` at joint positions ``q`` [rad], shape (6,) -> (4, 4)."""
        q = self.check_q(q)
        frame_id = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[frame_id].homogeneous.copy()

    def jacobian(self, q: np.ndarray, frame: str = "tcp") -> np.ndarray:
        """Frame Jacobian at ``q`` [rad], shape (6, dof), rows [v; w] in base-aligned axes."""
        q = self.check_q(q)
        frame_id = self.frame_id(frame)
        return pin.computeFrameJacobian(
            self.model, self.data, q, frame_id, pin.LOCAL_WORLD_ALIGNED
        ).copy()

    def manipulability(self, q: np.ndarray, frame: str = "tcp") -> float:
        """Yoshikawa manipulability sqrt(det(J J^T)) of the frame Jacobian at ``q``."""
        J = self.jacobian(q, frame)
        return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))

    @cached_property
    def chain(self) -> ChainConstants:
        """The chain as constants for fast batched FK (see :class:`ChainConstants`)."""
        C = []
        carry = np.eye(4)
        for joint_id in range(1, self.model.njoints):
            joint = self.model.joints[joint_id]
            X_parent_joint = self.model.jointPlacements[joint_id].homogeneous
            axis = _joint_axis(joint)
            A = _frame_with_z(axis)
            C.append(carry @ X_parent_joint @ A)
            carry = A.T
        flange = self.model.frames[self._flange_id]
        C.append(carry @ flange.placement.homogeneous)
        return ChainConstants(C=np.array(C), X_FT=self.X_FT.copy())

    def __repr__(self) -> str:
        kind = f"{self.spec.convention} DH" if self.spec else f"URDF {self.urdf_path}"
        return f"ArmModel({self.name!r}, {kind}, dof={self.dof})"


def _joint_axis(joint) -> np.ndarray:
    """Unit rotation axis of a revolute Pinocchio joint model, in its joint frame."""
    shortname = joint.shortname()
    axes = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1)}
    if shortname in axes:
        return np.array(axes[shortname], dtype=float)
    if shortname == "JointModelRevoluteUnaligned":  # URDF axes such as "0 0 -1"
        axis = np.array(joint.extract().axis, dtype=float)
        return axis / np.linalg.norm(axis)
    raise InvalidInput("joint type", shortname, "revolute joints (RX, RY, RZ or unaligned)")


def _frame_with_z(axis: np.ndarray) -> np.ndarray:
    """A 4x4 rotation whose z column is the unit vector ``axis``: the smallest rotation taking
    z to ``axis`` (about y by +90 deg for x, about x by -90 deg for y, about x by 180 deg
    for -z)."""
    z = np.array([0.0, 0.0, 1.0])
    A = np.eye(4)
    c = float(axis @ z)
    if c > 1 - 1e-12:
        return A
    if c < -1 + 1e-12:
        A[:3, :3] = np.diag([1.0, -1.0, -1.0])
        return A
    k = np.cross(z, axis)
    s = float(np.linalg.norm(k))
    k /= s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    A[:3, :3] = np.eye(3) + s * K + (1 - c) * (K @ K)
    return A


def arm_from_spec(spec: ArmSpec) -> ArmModel:
    """Build the Pinocchio model of a DH spec (through its generated URDF)."""
    xml = urdf_from_spec(spec)
    model = pin.buildModelFromXML(xml)
    try:
        geometry = pin.buildGeomFromUrdfString(model, xml, pin.GeometryType.COLLISION)
    except Exception as error:  # noqa: BLE001 - geometry is optional for kinematics
        log.warning("no collision geometry for %s: %s", spec.name, error)
        geometry = None
    return ArmModel(
        name=spec.name,
        model=model,
        limits=spec.limits,
        flange_frame="flange",
        X_FT=spec.X_FT,
        spec=spec,
        geometry_model=geometry,
    )


@contextmanager
def _native_stderr() -> Iterator[list[str]]:
    """Capture what native code writes to file descriptor 2 (urdfdom's multi-line errors).

    Yields a list that holds the captured text once the block exits.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    captured: list[str] = []
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.append(sink.read().decode("utf-8", "replace"))


def _parser_errors(text: str) -> list[str]:
    """urdfdom's ``Error:   ...`` lines (without the ``at line N in file.cpp`` lines)."""
    return [m.strip() for m in re.findall(r"Error:\s*(.+)", text)]


def arm_from_urdf(
    path: str | Path,
    *,
    tip: str | None = None,
    X_FT: np.ndarray | None = None,
    acceleration: float = DEFAULT_URDF_ACCELERATION,
) -> ArmModel:
    """Load any URDF as an arm: the chain from its root link to ``tip``.

    Joints off that chain (gripper fingers) are locked at 0. Velocity limits come from the
    URDF; acceleration limits are ``acceleration`` [rad/s^2] on every joint.

    Args:
        path: URDF file.
        tip: tip link of the chain (default ``tool0`` when present, else the deepest link).
        X_FT: tip -> TCP transform, 4x4 (default identity).
        acceleration: acceleration limit for every joint [rad/s^2].
    """
    path = Path(path)
    read_text(path, "URDF", expected="a valid URDF file")  # size, UTF-8, empty: before urdfdom
    try:
        with _native_stderr() as native:
            full = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError, OSError) as error:
        # urdfdom explains on stderr (several lines per error); Pinocchio's exception only says
        # the file is invalid: report urdfdom's first reason on one line instead
        reasons = _parser_errors(native[0] if native else "")
        first = str(error).strip().splitlines()[0] if str(error).strip() else "unreadable"
        raise FileFormatError(
            str(path), reasons[0] if reasons else first, "a valid URDF file"
        ) from None
    for line in native[0].splitlines():  # warnings of a file that parsed: logged, not printed
        if line.strip() and not line.strip().startswith("at line"):
            log.warning("%s: %s", path, line.strip())
    names = [f.name for f in full.frames]
    if tip is None:
        tip = "tool0" if "tool0" in names else _deepest_body(full)
    if tip not in names:
        raise UnknownName("tip", tip, [n for n in names if n != "universe"])
    chain_joint = full.frames[full.getFrameId(tip)].parentJoint
    on_chain = set()
    while chain_joint > 0:
        on_chain.add(chain_joint)
        chain_joint = full.parents[chain_joint]
    locked = [j for j in range(1, full.njoints) if j not in on_chain]
    model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
    if model.nq != 6 or model.nv != 6:
        raise InvalidInput(f"{path}: chain to {tip}", model.nq, "6 revolute joints")
    limits = JointLimits(
        lower=np.array(model.lowerPositionLimit),
        upper=np.array(model.upperPositionLimit),
        velocity=np.array(model.velocityLimit),
        acceleration=np.full(6, acceleration),
    )
    return ArmModel(
        name=path.stem,
        model=model,
        limits=limits,
        flange_frame=tip,
        X_FT=_tool_from_urdf(model, tip, X_FT),
        urdf_path=path,
    )


def _tool_from_urdf(model: pin.Model, tip: str, X_FT: np.ndarray | None) -> np.ndarray:
    """tip -> TCP: the URDF's own ``tcp`` frame when it has one (ArmModel uses that frame),
    else ``X_FT`` (identity by default)."""
    if not model.existFrame("tcp") or tip == "tcp":
        return np.eye(4) if X_FT is None else np.asarray(X_FT, dtype=float)
    flange = model.frames[model.getFrameId(tip)]
    tcp = model.frames[model.getFrameId("tcp")]
    if tcp.parentJoint != flange.parentJoint:
        raise InvalidInput("tip", tip, "a link on the same body as the URDF's tcp frame")
    X_urdf = (flange.placement.inverse() * tcp.placement).homogeneous
    if X_FT is not None and not np.allclose(X_FT, X_urdf, atol=1e-9):
        raise InvalidInput("X_FT", X_FT, "the URDF's own tcp frame (it defines one)")
    return X_urdf


def _deepest_body(model: pin.Model) -> str:
    """The body frame deepest in the tree: most joints from the root, then most fixed links."""
    bodies = [f for f in model.frames if f.type == pin.FrameType.BODY]
    depth = {0: 0}
    for j in range(1, model.njoints):
        depth[j] = depth[model.parents[j]] + 1

    def fixed_depth(frame: pin.Frame) -> int:
        hops = 0
        while frame.type != pin.FrameType.JOINT and frame.parentFrame != 0 and hops < 1000:
            frame = model.frames[frame.parentFrame]
            hops += 1
        return hops

    return max(bodies, key=lambda f: (depth[f.parentJoint], fixed_depth(f))).name


def load_arm(
    arm: str | Path | ArmSpec | ArmModel,
    *,
    tip: str | None = None,
    meshes: MeshOptions | None = None,
) -> ArmModel:
    """An arm from a shipped name (``ur5e``), a spec YAML path, a URDF path, or a spec.

    ``meshes`` says where a URDF arm's collision meshes are found (``package://`` folders) and
    whether capsules replace missing ones (:mod:`arm.mesh_paths`); spec arms ignore it.

    Raises:
        UnknownName: for a name that is neither shipped nor an existing file.
    """
    if isinstance(arm, ArmModel):
        return arm
    if isinstance(arm, ArmSpec):
        return arm_from_spec(arm)
    text = str(arm)
    path = Path(text)
    if path.suffix.lower() == ".urdf":
        if not path.exists():
            raise FileFormatError("arm", text, "an existing URDF file")
        loaded = arm_from_urdf(path, tip=tip)
        loaded.meshes = meshes or MeshOptions()
        return loaded
    if path.suffix.lower() in (".yaml", ".yml"):
        if not path.exists():
            raise FileFormatError("arm", text, "an existing arm spec file")
        return arm_from_spec(load_spec(path))
    if text in shipped_arms():
        return arm_from_spec(load_spec(URDF_DIR / f"{text}.yaml"))
    raise UnknownName("arm", text, [*shipped_arms(), "<spec.yaml>", "<robot.urdf>"])
