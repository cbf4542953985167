"""Moved to :mod:`arm.numba_cache` (importable from every package); kept as a re-export."""

from __future__ import annotations

from arm.numba_cache import refresh

__all__ = ["refresh"]
