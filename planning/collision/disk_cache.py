"""Cache files of derived collision data (mesh covers, pair tables) that carry a content hash.

A cache file is an ``.npz`` holding the array (``data``) and the SHA-256 (``sha256``) of its
key, dtype, shape and bytes. :func:`load_cached` returns the array only when that hash matches,
so a truncated, corrupted or edited file (or one renamed from another key) is rebuilt instead of
making collision checking unsound. The hash guards against accidents, not against someone who
can write the cache folder and recompute it (such a person can edit the sources too).
"""

from __future__ import annotations

import hashlib
import logging
import zipfile
from pathlib import Path

import numpy as np

from arm.errors import HarvestArmError
from arm.io.write import atomic_open

log = logging.getLogger(__name__)

SUFFIX = ".npz"


def content_hash(key: str, array: np.ndarray) -> bytes:
    """SHA-256 of ``key`` and ``array`` (dtype, shape, C-order bytes), 32 bytes."""
    array = np.ascontiguousarray(array)
    h = hashlib.sha256()
    h.update(f"{key}|{array.dtype.str}|{array.shape}|".encode())
    h.update(array.tobytes())
    return h.digest()


def save_cached(path: Path, array: np.ndarray, what: str, key: str) -> None:
    """Write ``array`` and its content hash to ``path`` whole or not at all (a temporary file
    renamed over it, so a parallel reader never sees half a file); a cache that cannot be
    written is logged, never an error."""
    digest = np.frombuffer(content_hash(key, array), dtype=np.uint8)
    try:
        with atomic_open(path, "wb") as handle:
            np.savez(handle, data=np.ascontiguousarray(array), sha256=digest)
    except HarvestArmError as error:
        log.info("%s cache not written (%s)", what, error)


def load_cached(path: Path, what: str, key: str) -> np.ndarray | None:
    """The array cached in ``path`` if its content hash matches ``key`` and the data, else None
    (a missing file silently; an unreadable or mismatching one with a warning)."""
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as archive:
            array = archive["data"]
            stored = archive["sha256"].tobytes()
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
        log.warning("%s cache %s unreadable (%s): rebuilt", what, path.name, error)
        return None
    if stored != content_hash(key, array):
        log.warning("%s cache %s failed its content hash: rebuilt", what, path.name)
        return None
    return array
