"""Keep numba's disk cache of cross-module kernels current.

numba keys a cached compiled function by its own source file (modification time and size)
only, so a function that calls compiled functions of another module keeps stale machine code
when only that other module changes (an edited kernel, a changed packed-row layout). A module
whose kernels call other modules' kernels calls :func:`refresh` at import, before any of its
kernels runs: when a dependency is newer, the module's modification time is raised to the
dependency's, so numba recompiles it.
"""

from __future__ import annotations

import os
from pathlib import Path


def refresh(path: str | Path, dependencies: list[str | Path]) -> None:
    """Raise ``path``'s modification time to the newest of ``dependencies`` when they are
    newer (no effect where the files cannot be read or touched, e.g. read-only installs)."""
    try:
        own = os.stat(path).st_mtime
        newest = max(os.stat(d).st_mtime for d in dependencies)
        if newest > own:
            os.utime(path, (newest, newest))
    except (OSError, ValueError):
        pass
