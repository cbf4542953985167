"""Pinhole camera with Brown-Conrady distortion: projection, deprojection, undistortion.

Pixel ``(u, v)``: u to the right, v down, origin at the centre of the top-left pixel's corner as
in OpenCV. Camera frame C: x right, y down, z forward along the optical axis. **Depth is the z
coordinate of the point in C [m]** (what depth cameras report), not the range along the ray.

Distortion (OpenCV's order ``k1, k2, p1, p2, k3``) maps normalised ideal coordinates (x, y) to
distorted ones::

    r2 = x^2 + y^2,  radial = 1 + k1 r2 + k2 r2^2 + k3 r2^3
    xd = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
    yd = y radial + p1 (r2 + 2 y^2) + 2 p2 x y

and ``u = fx xd + cx``, ``v = fy yd + cy``. Undistortion inverts this by Newton iteration.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from arm.errors import InvalidInput, numeric_array

__all__ = ["Intrinsics", "distort", "distortion_jacobian", "undistort"]

_NO_DISTORTION = np.zeros(5)


def distort(xy: np.ndarray, distortion: np.ndarray) -> np.ndarray:
    """Distorted normalised coordinates from ideal ones.

    Args:
        xy: ideal normalised coordinates (x/z, y/z), shape (2,) or (N, 2).
        distortion: (k1, k2, p1, p2, k3), shape (5,).

    Returns:
        distorted normalised coordinates, same shape as ``xy``.
    """
    k1, k2, p1, p2, k3 = distortion
    xy = np.asarray(xy, dtype=float)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return np.stack([xd, yd], axis=-1)


def distortion_jacobian(xy: np.ndarray, distortion: np.ndarray) -> np.ndarray:
    """d(xd, yd) / d(x, y), shape (..., 2, 2), at ideal normalised coordinates ``xy``."""
    k1, k2, p1, p2, k3 = distortion
    xy = np.asarray(xy, dtype=float)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)  # d radial / d r2
    J = np.empty(xy.shape[:-1] + (2, 2))
    J[..., 0, 0] = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x
    J[..., 0, 1] = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
    J[..., 1, 0] = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y
    J[..., 1, 1] = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x
    return J


def undistort(
    xy_d: np.ndarray, distortion: np.ndarray, iterations: int = 30, tolerance: float = 1e-15
) -> tuple[np.ndarray, np.ndarray]:
    """Ideal normalised coordinates from distorted ones, by Newton iteration.

    Args:
        xy_d: distorted normalised coordinates, shape (2,) or (N, 2).
        distortion: (k1, k2, p1, p2, k3), shape (5,).
        iterations: most Newton steps.
        tolerance: stop when every residual |distort(xy) - xy_d| is below this.

    Returns:
        (xy, converged): ideal coordinates (same shape as ``xy_d``) and a bool array (shape
        ``xy_d.shape[:-1]``) telling where the iteration converged; where it did not (points
        beyond the region where the distortion model is invertible) ``xy`` is NaN.
    """
    xy_d = np.asarray(xy_d, dtype=float)
    if not np.any(distortion):
        return xy_d.copy(), np.ones(xy_d.shape[:-1], dtype=bool)
    xy = xy_d.copy()
    scale = np.maximum(1.0, np.abs(xy_d).max(axis=-1, keepdims=True))
    for _ in range(iterations):
        residual = distort(xy, distortion) - xy_d
        if np.all(np.abs(residual) <= tolerance * scale):
            break
        J = distortion_jacobian(xy, distortion)
        det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
        det = np.where(np.abs(det) < 1e-12, np.nan, det)
        dx = (J[..., 1, 1] * residual[..., 0] - J[..., 0, 1] * residual[..., 1]) / det
        dy = (-J[..., 1, 0] * residual[..., 0] + J[..., 0, 0] * residual[..., 1]) / det
        xy = xy - np.stack([dx, dy], axis=-1)
    residual = distort(xy, distortion) - xy_d
    # Converged to the root on the invertible branch: small residual, positive Jacobian.
    J = distortion_jacobian(xy, distortion)
    det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
    ok = np.all(np.abs(residual) <= 1e-12 * scale, axis=-1) & (det > 0) & (J[..., 0, 0] > 0)
    ok &= np.all(np.isfinite(xy), axis=-1)
    xy = np.where(ok[..., None], xy, np.nan)
    return xy, ok


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics with optional Brown-Conrady distortion.

    Attributes:
        fx, fy: focal lengths [px].
        cx, cy: principal point [px].
        width, height: image size [px], or None when unknown (then boxes are not bounds-checked).
        distortion: (k1, k2, p1, p2, k3), shape (5,); zeros for an ideal pinhole.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int | None = None
    height: int | None = None
    distortion: np.ndarray = field(default_factory=lambda: _NO_DISTORTION.copy())

    def __post_init__(self) -> None:
        for name in ("fx", "fy"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InvalidInput(f"camera.{name}", value, "a positive focal length [px]")
        for name in ("cx", "cy"):
            if not np.isfinite(getattr(self, name)):
                raise InvalidInput(f"camera.{name}", getattr(self, name), "a finite number [px]")
        for name in ("width", "height"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise InvalidInput(f"camera.{name}", value, "a positive image size [px]")
        d = np.asarray(self.distortion, dtype=float).reshape(-1)
        if d.shape != (5,) or not np.all(np.isfinite(d)):
            raise InvalidInput("camera.distortion", self.distortion, "5 finite k1, k2, p1, p2, k3")
        d.setflags(write=False)
        object.__setattr__(self, "distortion", d)

    @classmethod
    def from_dict(cls, doc: Any, field_name: str = "camera") -> Intrinsics:
        """Build from the detections file's ``camera`` mapping (DESIGN.md).

        ``distortion`` may be a list ``[k1, k2, p1, p2, k3]`` (shorter lists are zero-padded) or
        a mapping with those keys.
        """
        if not isinstance(doc, dict):
            raise InvalidInput(field_name, doc, "a mapping with fx, fy, cx, cy")
        values = {}
        for key in ("fx", "fy", "cx", "cy"):
            if key not in doc:
                raise InvalidInput(f"{field_name}.{key}", None, "a number [px]")
            values[key] = _number(f"{field_name}.{key}", doc[key])
        for key in ("width", "height"):
            values[key] = None if doc.get(key) is None else _number(f"{field_name}.{key}", doc[key])
        raw = doc.get("distortion")
        if raw is None:
            dist = np.zeros(5)
        elif isinstance(raw, dict):
            unknown = set(raw) - {"k1", "k2", "p1", "p2", "k3"}
            if unknown:
                raise InvalidInput(
                    f"{field_name}.distortion", sorted(unknown), "k1, k2, p1, p2, k3"
                )
            dist = np.array(
                [
                    _number(f"{field_name}.distortion.{k}", raw.get(k, 0.0))
                    for k in ("k1", "k2", "p1", "p2", "k3")
                ]
            )
        else:
            expected = "numbers k1, k2, p1, p2, k3"
            dist = numeric_array(f"{field_name}.distortion", raw, expected).reshape(-1)
            if dist.size > 5:
                raise InvalidInput(f"{field_name}.distortion", raw, "at most 5 numbers")
            dist = np.concatenate([dist, np.zeros(5 - dist.size)])
        if not np.all(np.isfinite(dist)):
            raise InvalidInput(f"{field_name}.distortion", raw, "finite numbers")
        return cls(distortion=dist, **values)

    def to_dict(self) -> dict[str, Any]:
        """The ``camera`` mapping of the detections file."""
        return {
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "width": self.width,
            "height": self.height,
            "distortion": self.distortion.tolist(),
        }

    @property
    def K(self) -> np.ndarray:
        """The 3x3 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def contains(self, uv: np.ndarray) -> np.ndarray:
        """True where pixel coordinates lie inside the image [0, width] x [0, height]."""
        uv = np.asarray(uv, dtype=float)
        if self.width is None or self.height is None:
            return np.all(np.isfinite(uv), axis=-1)
        return (
            (uv[..., 0] >= 0)
            & (uv[..., 0] <= self.width)
            & (uv[..., 1] >= 0)
            & (uv[..., 1] <= self.height)
        )

    def project(self, p_C: np.ndarray) -> np.ndarray:
        """Pixels (u, v) of points in the camera frame, shape (3,) -> (2,) or (N, 3) -> (N, 2).

        Points with z <= 0 (behind the camera) project to NaN.
        """
        p_C = np.asarray(p_C, dtype=float)
        z = p_C[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = p_C[..., :2] / np.where(z > 0, z, np.nan)[..., None]
        xy_d = distort(xy, self.distortion)
        return np.stack([self.fx * xy_d[..., 0] + self.cx, self.fy * xy_d[..., 1] + self.cy], -1)

    def normalized(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ideal normalised coordinates (x/z, y/z) of pixels (undistorted) and a converged flag."""
        uv = np.asarray(uv, dtype=float)
        xy_d = np.stack([(uv[..., 0] - self.cx) / self.fx, (uv[..., 1] - self.cy) / self.fy], -1)
        return undistort(xy_d, self.distortion)

    def deproject(self, uv: np.ndarray, depth: np.ndarray | float) -> np.ndarray:
        """Points in the camera frame [m] from pixels and depths (z in C).

        Args:
            uv: pixels, shape (2,) or (N, 2).
            depth: z of each point [m], scalar or shape (N,).

        Returns:
            p_C, shape (3,) or (N, 3); NaN where the pixel cannot be undistorted.

        Raises:
            InvalidInput: a depth that is not a finite z > 0 (zero is the optical centre,
                negative is behind the camera: no pixel sees either).
        """
        xy, _ = self.normalized(uv)
        z = np.asarray(depth, dtype=float)
        bad = ~(np.isfinite(z) & (z > 0))
        if np.any(bad):
            shown = float(z) if z.ndim == 0 else z
            raise InvalidInput("depth", shown, "z > 0 [m] in front of the camera")
        return np.concatenate([xy * z[..., None], np.broadcast_to(z, xy.shape[:-1])[..., None]], -1)

    def deproject_jacobian(self, uv: np.ndarray, depth: float) -> np.ndarray:
        """d p_C / d(u, v, depth), shape (3, 3), of :meth:`deproject` at one pixel."""
        xy, _ = self.normalized(uv)
        J_d = distortion_jacobian(xy, self.distortion)  # d xy_d / d xy
        dxy_duv = np.linalg.inv(J_d) @ np.diag([1.0 / self.fx, 1.0 / self.fy])
        J = np.zeros((3, 3))
        J[:2, :2] = depth * dxy_duv
        J[:2, 2] = xy
        J[2, 2] = 1.0
        return J


def _number(field_name: str, value: Any) -> float:
    if isinstance(value, (bool, str)):  # "615" in a file is a slip, not a number
        raise InvalidInput(field_name, value, "a number")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(field_name, value, "a number") from None
    if not np.isfinite(number):
        raise InvalidInput(field_name, value, "a finite number")
    return number
