"""hand_eye: cameras, depth, stereo, detections -> base-frame fruit targets, hand-eye calibration.

Depends on numpy and scipy only (and :mod:`arm.errors` for the exception hierarchy); it knows
nothing of the arm model or of planning: eye-in-hand callers pass ``X_BT`` or a ``q -> X_BT``
callable. Conventions (frames, quaternion order x, y, z, w, RPY) are fixed in
:mod:`hand_eye.frames`.
"""

import importlib
from typing import Any

from hand_eye.camera import Intrinsics, distort, undistort
from hand_eye.depth import DepthEstimate, DepthPatchOptions, depth_from_patch
from hand_eye.frames import (
    apply,
    check_rotation,
    check_transform,
    compose,
    invert,
    make_transform,
    quat_from_rotation,
    rotation_from_quat,
    rotation_from_rotvec,
    rotation_from_rpy,
    rotvec_from_rotation,
    rpy_from_rotation,
    transform_from_pq,
)
from hand_eye.locate import DEPTH_RANGES, DetectionRecord, LocateOptions, LocateResult, locate
from hand_eye.mounts import EyeInHand, EyeToHand, mount_from_dict
from hand_eye.stereo import (
    BoxMatchOptions,
    box_match_reason,
    depth_sigma_from_disparity,
    match_boxes,
    triangulate,
)

#: Names imported on first use: calibration needs scipy (about 1 s to import), which locating
#: fruit does not.
_LAZY = {
    name: "hand_eye.handeye_closed_form"
    for name in ("dual_quaternion", "motion_pairs", "park_martin", "tsai_lenz")
}
_LAZY |= dict.fromkeys(
    (
        "CalibrationOptions",
        "CalibrationResult",
        "NoiseModel",
        "SampleResidual",
        "calibrate",
        "calibrate_document",
        "cramer_rao_bound",
        "perturb_pose",
    ),
    "hand_eye.calibration",
)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hand_eye' has no attribute {name!r}")


__all__ = [
    "DEPTH_RANGES",
    "BoxMatchOptions",
    "CalibrationOptions",
    "CalibrationResult",
    "DepthEstimate",
    "DepthPatchOptions",
    "DetectionRecord",
    "EyeInHand",
    "EyeToHand",
    "Intrinsics",
    "LocateOptions",
    "LocateResult",
    "NoiseModel",
    "SampleResidual",
    "apply",
    "box_match_reason",
    "calibrate",
    "calibrate_document",
    "check_rotation",
    "check_transform",
    "compose",
    "cramer_rao_bound",
    "depth_from_patch",
    "depth_sigma_from_disparity",
    "distort",
    "dual_quaternion",
    "invert",
    "locate",
    "make_transform",
    "match_boxes",
    "motion_pairs",
    "mount_from_dict",
    "park_martin",
    "perturb_pose",
    "quat_from_rotation",
    "rotation_from_quat",
    "rotation_from_rotvec",
    "rotation_from_rpy",
    "rotvec_from_rotation",
    "rpy_from_rotation",
    "transform_from_pq",
    "triangulate",
    "tsai_lenz",
    "undistort",
]
