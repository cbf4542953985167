"""Tools for honest benchmarks on a shared, noisy machine: one core, repeats, medians."""

from __future__ import annotations

import json
import logging
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from arm.errors import InvalidInput
from arm.io.write import write_text

log = logging.getLogger(__name__)


def pin_to_one_core(core: int | None = None) -> int | None:
    """Pin this process to one CPU core (the last allowed one by default).

    Returns:
        the core used, or None where affinity cannot be set (non-Linux).

    Raises:
        InvalidInput: ``core`` is not one this process may run on.
    """
    if not hasattr(os, "sched_setaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    chosen = allowed[-1] if core is None else core
    if chosen not in allowed:
        raise InvalidInput(
            "core", chosen, "one of the allowed cores " + ", ".join(map(str, allowed))
        )
    os.sched_setaffinity(0, {chosen})
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    return chosen


def time_repeats(fn: Callable[[], Any], repeats: int = 7, warmup: int = 1) -> list[float]:
    """Wall time of ``fn()`` [s] for each of ``repeats`` runs after ``warmup`` untimed runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times


def median(values: list[float]) -> float:
    """Median of a non-empty list."""
    return float(statistics.median(values))


def percentile(values: list[float], p: float) -> float:
    """The p-th percentile (0-100) of a non-empty list, linear interpolation."""
    ordered = sorted(values)
    if len(ordered) == 1:
        return float(ordered[0])
    rank = (len(ordered) - 1) * p / 100.0
    lo = int(rank)
    hi = min(lo + 1, len(ordered) - 1)
    return float(ordered[lo] + (ordered[hi] - ordered[lo]) * (rank - lo))


def format_table(headers: list[str], rows: list[list[Any]]) -> str:
    """A plain aligned text table."""
    cells = [[str(h) for h in headers]] + [
        [f"{v:.4g}" if isinstance(v, float) else str(v) for v in row] for row in rows
    ]
    widths = [max(len(row[i]) for row in cells) for i in range(len(headers))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def write_json(path: str | Path, payload: dict[str, Any]) -> Path:
    """Write a benchmark result as JSON (creating parent folders) and return the path."""
    path = write_text(path, json.dumps(payload, indent=2) + "\n")
    log.info("wrote %s", path)
    return path
