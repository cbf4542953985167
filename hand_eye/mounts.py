"""Camera mounts: where the camera frame C is in the arm base frame B at capture time.

- Eye-in-hand: the camera rides on the tool, ``X_TC`` fixed; ``X_BC = X_BT(q) @ X_TC`` with the
  tool pose at the capture joint vector q. This package does not know the arm: the caller passes
  ``X_BT`` (4x4) or a callable ``q -> X_BT`` (e.g. ``load_arm("ur5e").fk``).
- Eye-to-hand: the camera is fixed in the cell, ``X_BC`` given.

Each mount also carries the calibration uncertainty of its fixed transform: a rotation sigma
[rad] and a translation sigma [m] per axis (isotropic), used in target covariances.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from arm.errors import InvalidInput, UnknownName, check_finite_vector
from hand_eye.frames import check_transform, skew

__all__ = ["EyeInHand", "EyeToHand", "Mount", "mount_from_dict"]

ToolPose = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class EyeInHand:
    """A camera fixed on the tool.

    Attributes:
        X_TC: camera pose in the tool (TCP) frame, 4x4.
        q: joint vector at capture [rad], shape (dof,), or None when ``X_BT`` is given.
        X_BT: tool pose in the base at capture, 4x4, or None to compute it from ``q``.
        rotation_sigma: calibration uncertainty of X_TC's rotation [rad], per axis.
        translation_sigma: calibration uncertainty of X_TC's translation [m], per axis.
    """

    X_TC: np.ndarray
    q: np.ndarray | None = None
    X_BT: np.ndarray | None = None
    rotation_sigma: float = 0.0
    translation_sigma: float = 0.0
    kind: str = "eye_in_hand"

    def __post_init__(self) -> None:
        object.__setattr__(self, "X_TC", check_transform("mount.X_TC", self.X_TC))
        if self.X_BT is not None:
            object.__setattr__(self, "X_BT", check_transform("mount.X_BT", self.X_BT))
        if self.q is not None:
            object.__setattr__(self, "q", check_finite_vector("mount.q", self.q))
        _check_sigmas(self.rotation_sigma, self.translation_sigma)

    def tool_pose(
        self,
        tool_pose: ToolPose | None = None,
        q: np.ndarray | None = None,
        X_BT: np.ndarray | None = None,
        field: str = "mount",
    ) -> np.ndarray:
        """``X_BT`` at capture: the override, else this mount's, else ``tool_pose(q)``."""
        if X_BT is not None:
            return check_transform(f"{field}.X_BT", X_BT)
        q = self.q if q is None else q
        if q is None and self.X_BT is not None:
            return self.X_BT
        if q is None:
            raise InvalidInput(f"{field}.q", None, "the joint vector at capture (or X_BT)")
        if tool_pose is None:
            raise InvalidInput(
                "arm", None, "an arm (--arm) to compute X_BT from the capture joint vector q"
            )
        try:
            X_BT = tool_pose(np.asarray(q, dtype=float))
        except InvalidInput as error:  # the callee knows its argument as q
            raise error.renamed("q", f"{field}.q") from None
        return check_transform(f"{field}.X_BT (fk of q)", X_BT)

    def camera_pose(
        self,
        tool_pose: ToolPose | None = None,
        q: np.ndarray | None = None,
        X_BT: np.ndarray | None = None,
        field: str = "mount",
    ) -> np.ndarray:
        """``X_BC = X_BT @ X_TC`` at capture (see :meth:`tool_pose` for the arguments)."""
        return self.tool_pose(tool_pose, q, X_BT, field) @ self.X_TC

    def calibration_covariance(
        self,
        X_BC: np.ndarray,
        p_C: np.ndarray,
        rotation_sigma: float | None = None,
        translation_sigma: float | None = None,
    ) -> np.ndarray:
        """3x3 covariance [m^2] in B of ``X_BC @ p_C`` from the X_TC calibration uncertainty.

        The sigmas default to the mount's own.

        Rotation error applied on the camera side (``R_TC exp([dtheta]x)``) moves the point by
        ``-R_BC [p_C]x dtheta``; translation error in T moves it by ``R_BT dt``.
        """
        R_BC = X_BC[:3, :3]
        R_BT = R_BC @ self.X_TC[:3, :3].T
        return _point_covariance(
            R_BC,
            R_BT,
            p_C,
            _or(rotation_sigma, self.rotation_sigma),
            _or(translation_sigma, self.translation_sigma),
        )


@dataclass(frozen=True)
class EyeToHand:
    """A camera fixed in the cell: ``X_BC`` is its pose in the base frame (4x4)."""

    X_BC: np.ndarray
    rotation_sigma: float = 0.0
    translation_sigma: float = 0.0
    kind: str = "eye_to_hand"

    def __post_init__(self) -> None:
        object.__setattr__(self, "X_BC", check_transform("mount.X_BC", self.X_BC))
        _check_sigmas(self.rotation_sigma, self.translation_sigma)

    def camera_pose(
        self,
        tool_pose: ToolPose | None = None,
        q: np.ndarray | None = None,
        X_BT: np.ndarray | None = None,
        field: str = "mount",
    ) -> np.ndarray:
        """``X_BC`` (fixed; the arguments are accepted for a uniform interface and ignored)."""
        return self.X_BC

    def calibration_covariance(
        self,
        X_BC: np.ndarray,
        p_C: np.ndarray,
        rotation_sigma: float | None = None,
        translation_sigma: float | None = None,
    ) -> np.ndarray:
        """3x3 covariance [m^2] in B of ``X_BC @ p_C`` from the X_BC calibration uncertainty."""
        return _point_covariance(
            X_BC[:3, :3],
            np.eye(3),
            p_C,
            _or(rotation_sigma, self.rotation_sigma),
            _or(translation_sigma, self.translation_sigma),
        )


Mount = EyeInHand | EyeToHand


def _or(value: float | None, default: float) -> float:
    return default if value is None else value


def _check_sigmas(rotation_sigma: float, translation_sigma: float) -> None:
    for name, value in (("rotation", rotation_sigma), ("translation", translation_sigma)):
        if not (np.isfinite(value) and value >= 0):
            raise InvalidInput(f"mount.sigma.{name}", value, "a finite sigma >= 0")


def _point_covariance(
    R_BC: np.ndarray, R_BF: np.ndarray, p_C: np.ndarray, rot_sigma: float, trans_sigma: float
) -> np.ndarray:
    J_rot = -R_BC @ skew(p_C)
    return rot_sigma**2 * J_rot @ J_rot.T + trans_sigma**2 * R_BF @ R_BF.T


#: Farther than this [m] from the TCP (eye-in-hand) or the base (eye-to-hand) a camera pose is
#: a unit slip (millimetres), not a mount.
MAX_TOOL_CAMERA_DISTANCE = 1.0
MAX_BASE_CAMERA_DISTANCE = 10.0


def _near(field: str, X: np.ndarray, limit: float, what: str) -> np.ndarray:
    distance = float(np.linalg.norm(X[:3, 3]))
    if distance > limit:
        raise InvalidInput(
            field, f"translation {distance:.4g} m", f"{what} within {limit:g} m (millimetres?)"
        )
    return X


def mount_from_dict(doc: Any, field: str = "mount") -> Mount:
    """Parse the detections file's ``mount`` mapping.

    ``{type: eye_in_hand, X_TC: 4x4, q: [..] (or X_BT: 4x4)}`` or ``{type: eye_to_hand, X_BC}``;
    optional ``sigma: {rotation_deg, translation_mm}`` (the calibration's uncertainty).
    """
    if not isinstance(doc, dict):
        raise InvalidInput(field, doc, "a mapping with type eye_in_hand or eye_to_hand")
    kind = doc.get("type")
    sigma = doc.get("sigma") or {}
    if not isinstance(sigma, dict):
        raise InvalidInput(f"{field}.sigma", sigma, "a mapping {rotation_deg, translation_mm}")
    try:
        rot = np.radians(float(sigma.get("rotation_deg", 0.0)))
        trans = float(sigma.get("translation_mm", 0.0)) / 1000.0
    except (TypeError, ValueError):
        raise InvalidInput(
            f"{field}.sigma", sigma, "numbers rotation_deg, translation_mm"
        ) from None
    if kind == "eye_in_hand":
        if "X_TC" not in doc:
            raise InvalidInput(f"{field}.X_TC", None, "the camera pose in the tool frame (4x4)")
        X_TC = check_transform(f"{field}.X_TC", doc["X_TC"])
        return EyeInHand(
            X_TC=_near(f"{field}.X_TC", X_TC, MAX_TOOL_CAMERA_DISTANCE, "a camera on the tool"),
            q=None if doc.get("q") is None else check_finite_vector(f"{field}.q", doc["q"]),
            X_BT=None if doc.get("X_BT") is None else check_transform(f"{field}.X_BT", doc["X_BT"]),
            rotation_sigma=rot,
            translation_sigma=trans,
        )
    if kind == "eye_to_hand":
        if "X_BC" not in doc:
            raise InvalidInput(f"{field}.X_BC", None, "the camera pose in the base frame (4x4)")
        X_BC = check_transform(f"{field}.X_BC", doc["X_BC"])
        return EyeToHand(
            X_BC=_near(f"{field}.X_BC", X_BC, MAX_BASE_CAMERA_DISTANCE, "a camera near the arm"),
            rotation_sigma=rot,
            translation_sigma=trans,
        )
    raise UnknownName(f"{field}.type", kind, ("eye_in_hand", "eye_to_hand"))
