"""Camera intrinsics from a ROS ``sensor_msgs/CameraInfo`` YAML (camera_calibration's file, or
``ros2 topic echo --once /camera/color/camera_info`` output).

Read: ``image_width``/``image_height`` (or ``width``/``height``), ``camera_matrix``
(or ``K``/``k``: row-major 3x3, fx = K[0], cx = K[2], fy = K[4], cy = K[5]),
``distortion_model`` ``plumb_bob`` (or ``rational_polynomial``, whose first five are the same
k1, k2, p1, p2, k3) with ``distortion_coefficients`` (or ``D``/``d``), and the projection
matrix ``P`` of a rectified stereo camera: for the right camera ``P[3] = -fx * baseline``.
The result is the detections file's ``camera`` mapping (DESIGN.md). The CLI parses the YAML
(``locate --camera-info``); this module takes the parsed mapping (hand_eye needs no YAML).
"""

from __future__ import annotations

from typing import Any

from arm.errors import InvalidInput

MODELS = ("plumb_bob", "rational_polynomial", "none", "")


def _matrix(doc: dict, names: tuple[str, ...], size: int, where: str) -> list[float] | None:
    for name in names:
        if name in doc and doc[name] is not None:
            raw = doc[name]
            data = raw.get("data") if isinstance(raw, dict) else raw
            try:
                values = [float(v) for v in data]
            except (TypeError, ValueError):
                raise InvalidInput(f"{where}.{name}", raw, f"{size} numbers") from None
            if size and len(values) != size:
                raise InvalidInput(f"{where}.{name}", raw, f"{size} numbers (row-major)")
            return values
    return None


def camera_from_info(doc: Any, where: str = "camera_info") -> dict[str, Any]:
    """The detections ``camera`` mapping of a CameraInfo mapping (see the module docstring)."""
    if not isinstance(doc, dict):
        raise InvalidInput(where, doc, "a CameraInfo mapping (camera_matrix, image_width, ...)")
    K = _matrix(doc, ("camera_matrix", "K", "k"), 9, where)
    if K is None:
        raise InvalidInput(f"{where}.camera_matrix", None, "the 3x3 camera matrix (K)")
    if not (K[0] > 0 and K[4] > 0):
        raise InvalidInput(f"{where}.camera_matrix", K, "positive fx (K[0]) and fy (K[4]) [px]")
    camera: dict[str, Any] = {"fx": K[0], "fy": K[4], "cx": K[2], "cy": K[5]}
    for key, names in (("width", ("image_width", "width")), ("height", ("image_height", "height"))):
        value = next((doc[n] for n in names if doc.get(n) is not None), None)
        if value is not None:
            camera[key] = int(value)
    model = str(doc.get("distortion_model") or "")
    if model not in MODELS:
        raise InvalidInput(f"{where}.distortion_model", model, " or ".join(m for m in MODELS if m))
    D = _matrix(doc, ("distortion_coefficients", "D", "d"), 0, where) or []
    if any(D):
        camera["distortion"] = (D + [0.0] * 5)[:5]
    P = _matrix(doc, ("projection_matrix", "P", "p"), 12, where)
    if P is not None and P[3] != 0:
        camera["baseline"] = -P[3] / P[0]  # the right camera of a rectified pair
    return camera
