"""A fruit's centre from the depth pixels inside its box (or mask) of an aligned depth image.

The visible surface of a round fruit is a spherical cap. Steps:

1. Valid pixels (depth > 0) inside the box, and inside the mask when one is given.
2. Foreground: the fruit is the nearest surface in its box. ``z_front`` is a low percentile of
   the depths; its radius r [m] follows from the box size, r = k (z_front + r) with
   k = min(w, h) / (2 fx); pixels deeper than ``z_front + depth_window * r`` (the background
   seen past the fruit's silhouette, in the box corners) are dropped.
3. The pixels are deprojected (with the lens model) and a sphere of radius r is fitted to them
   (Gauss-Newton on sum (|p_i - c| - r)^2, then refitted without residuals beyond 3 robust
   sigmas).
4. Covariance: the fit's s^2 (J^T J)^-1 plus the radius's uncertainty (one pixel of box size)
   along the viewing ray, since moving c along the ray and growing r fits the cap alike.

Frames: everything in the camera frame C (z forward), metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hand_eye.camera import Intrinsics

__all__ = ["CentreEstimate", "DepthCentreOptions", "centre_from_depth"]


@dataclass(frozen=True)
class DepthCentreOptions:
    """Tuning of :func:`centre_from_depth`.

    Attributes:
        front_percentile: percentile of the box's depths taken as the fruit's front [%].
        depth_window: keep pixels up to this many radii behind the front.
        min_pixels: fewer foreground pixels -> no estimate.
        box_sigma_px: 1-sigma of the box size [px], for the radius uncertainty.
        iterations: Gauss-Newton iterations per fit.
    """

    front_percentile: float = 5.0
    depth_window: float = 1.2
    min_pixels: int = 12
    box_sigma_px: float = 1.0
    iterations: int = 15


@dataclass(frozen=True)
class CentreEstimate:
    """The fitted centre ``p_C`` [m] (3,) and ``covariance`` [m^2] (3, 3), or None with a
    ``reason``; ``radius`` [m] and ``pixels`` (foreground pixels used)."""

    p_C: np.ndarray | None
    covariance: np.ndarray | None
    radius: float
    pixels: int
    reason: str = ""


def _fit(P: np.ndarray, r: float, c: np.ndarray, iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """Sphere centre of radius r through points P (N, 3) from c; returns (c, residuals)."""
    for _ in range(iterations):
        d = c - P
        n = np.linalg.norm(d, axis=1)
        res = n - r
        J = d / n[:, None]
        step = np.linalg.lstsq(J, -res, rcond=None)[0]
        c = c + step
        if np.linalg.norm(step) < 1e-7:
            break
    return c, np.linalg.norm(c - P, axis=1) - r


def centre_from_depth(
    depth: np.ndarray,
    camera: Intrinsics,
    bbox: np.ndarray,
    *,
    mask: np.ndarray | None = None,
    options: DepthCentreOptions | None = None,
) -> CentreEstimate:
    """The centre of the fruit in ``bbox`` of an aligned depth image (see the module docstring).

    Args:
        depth: z [m] per pixel, shape (H, W); 0 or NaN marks no measurement.
        camera: intrinsics of the (colour-aligned) depth image.
        bbox: [u1, v1, u2, v2] [px].
        mask: optional boolean (H, W), True on the fruit.
        options: tuning.
    """
    options = options or DepthCentreOptions()
    h, w = depth.shape
    u1, v1, u2, v2 = (float(x) for x in bbox)
    cols = np.arange(max(0, int(np.floor(u1))), min(w, int(np.ceil(u2))))
    rows = np.arange(max(0, int(np.floor(v1))), min(h, int(np.ceil(v2))))
    if not len(cols) or not len(rows):
        return CentreEstimate(None, None, 0.0, 0, "box outside the depth image")
    U, V = np.meshgrid(cols, rows)
    Z = depth[V, U].astype(float)
    keep = np.isfinite(Z) & (Z > 0)
    if mask is not None:
        keep &= mask[V, U]
    if keep.sum() < options.min_pixels:
        return CentreEstimate(None, None, 0.0, int(keep.sum()), "too few depth pixels in the box")
    z_front = float(np.percentile(Z[keep], options.front_percentile))
    k = min(u2 - u1, v2 - v1) / (2.0 * camera.fx)
    r = k * z_front / (1.0 - k)
    keep &= Z <= z_front + options.depth_window * r
    if keep.sum() < options.min_pixels:
        return CentreEstimate(None, None, r, int(keep.sum()), "too few foreground pixels")
    uv = np.column_stack([U[keep], V[keep]]).astype(float)
    P = camera.deproject(uv, Z[keep])
    good = np.all(np.isfinite(P), axis=1)
    P = P[good]
    front = np.median(P, axis=0)
    c, res = _fit(P, r, front + r * front / np.linalg.norm(front), options.iterations)
    sigma = 1.4826 * np.median(np.abs(res - np.median(res)))
    inliers = np.abs(res) <= max(3.0 * sigma, 1e-6)
    if inliers.sum() >= options.min_pixels and not inliers.all():
        P = P[inliers]
        c, res = _fit(P, r, c, options.iterations)
    d = c - P
    J = d / np.linalg.norm(d, axis=1)[:, None]
    s2 = float(res @ res) / max(len(P) - 3, 1)
    cov = s2 * np.linalg.inv(J.T @ J)
    ray = c / np.linalg.norm(c)
    sigma_r = r * options.box_sigma_px / max(min(u2 - u1, v2 - v1), 1.0)
    cov = cov + sigma_r**2 * np.outer(ray, ray)
    return CentreEstimate(c, 0.5 * (cov + cov.T), float(r), len(P))
