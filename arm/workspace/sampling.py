"""Seeded uniform sampling of joint space within the position limits, in fixed-size chunks."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from arm.errors import InvalidInput
from arm.limits import JointLimits

CHUNK = 1 << 17  # samples per chunk: bounds memory (~6 MB of joint values) whatever N is


def check_count(field: str, value: object, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum``, or InvalidInput naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InvalidInput(field, value, f"an integer >= {minimum}")
    return int(value)


def sample_joints(
    limits: JointLimits, n: int, *, seed: int = 0, chunk: int = CHUNK
) -> Iterator[np.ndarray]:
    """Uniform joint samples within ``limits``, yielded in chunks.

    The sequence depends only on ``seed`` and ``n`` (chunks of at most ``chunk`` rows are
    drawn from one generator in order), so two runs with the same arguments see the same
    samples.

    Args:
        limits: position limits [rad], shape (dof,) each.
        n: total number of samples.
        seed: seed of numpy's default generator (PCG64).
        chunk: largest chunk size.

    Yields:
        joint positions [rad], shape (k, dof) with k <= chunk.
    """
    n = check_count("samples", n)
    seed = check_count("seed", seed, 0)
    rng = np.random.default_rng(seed)
    lo = np.asarray(limits.lower, dtype=float)
    span = np.asarray(limits.upper, dtype=float) - lo
    done = 0
    while done < n:
        k = min(chunk, n - done)
        yield lo + span * rng.random((k, lo.shape[0]))
        done += k
