"""Depth of a detected fruit from a depth-image patch: a robust statistic over the box.

A single depth pixel at the box centre can fall on a leaf edge, a hole (0) or a flying pixel;
the median (or a low percentile, to favour the fruit's front surface over the background) of the
valid pixels of the inner part of the box is far steadier.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DepthEstimate", "DepthPatchOptions", "depth_from_patch"]


@dataclass(frozen=True)
class DepthPatchOptions:
    """How to reduce a depth patch to one depth.

    Attributes:
        statistic: ``"median"`` or ``"percentile"``.
        percentile: the percentile (0-100) used when ``statistic == "percentile"``.
        inner_fraction: use only the central part of the patch, this fraction of its width and
            height (0 < f <= 1); the box corners are usually background.
        valid_range: depths outside [lo, hi] [m] (and 0, NaN) are holes, not measurements.
        min_valid_fraction: fewer valid pixels than this fraction of the inner patch -> no depth.
    """

    statistic: str = "median"
    percentile: float = 25.0
    inner_fraction: float = 0.5
    valid_range: tuple[float, float] = (1e-6, np.inf)
    min_valid_fraction: float = 0.1


@dataclass(frozen=True)
class DepthEstimate:
    """A depth [m], its robust spread [m] (1.4826 * MAD) and the count of pixels used.

    ``depth`` is None when no estimate could be made; ``reason`` then says why.
    """

    depth: float | None
    spread: float
    valid_pixels: int
    reason: str = ""


def depth_from_patch(patch: np.ndarray, options: DepthPatchOptions | None = None) -> DepthEstimate:
    """Robust depth of a patch of a depth image [m], shape (H, W).

    Args:
        patch: depths [m] of the pixels inside the detection box; 0 and NaN mark holes.
        options: statistic and validity settings.
    """
    options = options or DepthPatchOptions()
    patch = np.asarray(patch, dtype=float)
    if patch.ndim != 2 or patch.size == 0:
        return DepthEstimate(None, np.nan, 0, f"depth patch has shape {patch.shape}, need (H, W)")
    h, w = patch.shape
    f = float(np.clip(options.inner_fraction, 1e-9, 1.0))
    dh, dw = int(round(h * (1 - f) / 2)), int(round(w * (1 - f) / 2))
    inner = patch[dh : h - dh or None, dw : w - dw or None]
    if inner.size == 0:
        inner = patch
    lo, hi = options.valid_range
    values = inner[np.isfinite(inner) & (inner >= lo) & (inner <= hi)]
    if values.size == 0 or values.size < options.min_valid_fraction * inner.size:
        return DepthEstimate(
            None,
            np.nan,
            int(values.size),
            f"only {values.size} of {inner.size} depth pixels valid",
        )
    if options.statistic == "median":
        depth = float(np.median(values))
    elif options.statistic == "percentile":
        depth = float(np.percentile(values, options.percentile))
    else:
        return DepthEstimate(None, np.nan, 0, f"unknown depth statistic {options.statistic!r}")
    spread = float(1.4826 * np.median(np.abs(values - np.median(values))))
    return DepthEstimate(depth, spread, int(values.size))
