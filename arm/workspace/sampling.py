"""Seeded uniform sampling of joint space within the position limits, in fixed-size chunks.

Samples are drawn as integer codes k in [0, 2^22) per joint, q = lo + (k + 1/2) (hi - lo) / 2^22:
uniform on a grid finer than 3e-6 rad for a 4 pi range (micrometres at the TCP), and the codes
let the compiled kernel take cos q and sin q from two small tables by angle addition instead of
evaluating 12 transcendental functions per sample.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from arm.errors import InvalidInput
from arm.limits import JointLimits

CHUNK = 1 << 17  # samples per chunk: bounds memory (~3 MB of joint codes) whatever N is
CODE_BITS = 22
HALF_BITS = CODE_BITS // 2


def check_count(field: str, value: object, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum``, or InvalidInput naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InvalidInput(field, value, f"an integer >= {minimum}")
    return int(value)


def sample_codes(n: int, dof: int, *, seed: int = 0, chunk: int = CHUNK) -> Iterator[np.ndarray]:
    """Uniform integer joint codes in [0, 2^22), shape (k, dof) int32 per chunk (k <= chunk).

    The sequence depends only on ``seed``, ``n`` and ``dof``.
    """
    n = check_count("samples", n)
    seed = check_count("seed", seed, 0)
    rng = np.random.default_rng(seed)
    done = 0
    while done < n:
        k = min(chunk, n - done)
        yield rng.integers(0, 1 << CODE_BITS, size=(k, dof), dtype=np.int32)
        done += k


def step(limits: JointLimits) -> np.ndarray:
    """Joint increment of one code [rad], shape (dof,)."""
    return (np.asarray(limits.upper, dtype=float) - np.asarray(limits.lower)) / (1 << CODE_BITS)


def joints_from_codes(limits: JointLimits, codes: np.ndarray) -> np.ndarray:
    """Joint positions [rad] of integer codes (N, dof): lo + (k + 1/2) step."""
    return np.asarray(limits.lower) + (codes + 0.5) * step(limits)


def trig_tables(limits: JointLimits) -> np.ndarray:
    """cos/sin tables for the split code k = k_hi 2^11 + k_lo, shape (4, dof, 2^11):
    cos, sin of lo + (k_hi 2^11 + 1/2) step, then cos, sin of k_lo step."""
    d = step(limits)[:, None]
    j = np.arange(1 << HALF_BITS)[None, :]
    hi = np.asarray(limits.lower)[:, None] + (j * (1 << HALF_BITS) + 0.5) * d
    lo = j * d
    return np.ascontiguousarray(np.stack([np.cos(hi), np.sin(hi), np.cos(lo), np.sin(lo)]))


def sample_joints(
    limits: JointLimits, n: int, *, seed: int = 0, chunk: int = CHUNK
) -> Iterator[np.ndarray]:
    """Uniform joint samples within ``limits``, yielded in chunks (the same samples the
    workspace analysis uses for that seed).

    Args:
        limits: position limits [rad], shape (dof,) each.
        n: total number of samples.
        seed: seed of numpy's default generator (PCG64).
        chunk: largest chunk size.

    Yields:
        joint positions [rad], shape (k, dof) with k <= chunk.
    """
    for codes in sample_codes(n, limits.dof, seed=seed, chunk=chunk):
        yield joints_from_codes(limits, codes)
