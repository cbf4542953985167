"""Keep numba's disk cache of kernels that call other modules' kernels current.

numba (``cache=True``) keys a cached function by its own source file only (numba 0.68: a
SHA-256 of the file's bytes). A kernel that calls a compiled function of another module has
that function compiled into its own cached machine code, so when only the other module
changes (an edited kernel, a changed constant or packed-row layout), the caller keeps the old
code: every user who upgrades would run a mix of old and new kernels.

A module whose kernels call other modules' kernels declares those modules at import, after its
imports and before its first ``@njit``::

    from planning.collision import kernels as K
    from arm.numba_cache import refresh

    refresh(__file__, [K.__file__])

:func:`refresh` records the dependencies, and a cache locator placed first in numba's list
adds a SHA-256 of their sources (and of their own declared dependencies, transitively) to the
source stamp of every kernel of the declaring module. A changed dependency therefore makes the
cached index stale and numba recompiles, with nothing written to the source files: it works for
read-only installs and for numba's user-wide cache directory alike. The locator delegates the
cache directory to the locator numba would have chosen, so files land where they always did.

Where numba's locator list cannot be extended (``NUMBA_CACHE_LOCATOR_CLASSES`` set, or a numba
without ``CacheImpl._locator_classes``), :func:`refresh` falls back to raising the module's
modification time to its dependencies' (effective only for numbas that stamp by time and size).
"""

from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path
from types import ModuleType

log = logging.getLogger(__name__)

_DEPENDENCIES: dict[str, tuple[str, ...]] = {}  # real path of a module -> its dependencies'
_DIGESTS: dict[str, str] = {}  # real path of a module -> SHA-256 of its dependencies' sources


def _real(path: str | Path | ModuleType) -> str:
    if isinstance(path, ModuleType):
        path = path.__file__ or ""
    return os.path.realpath(os.fspath(path))


def dependencies(path: str | Path) -> tuple[str, ...]:
    """The declared dependencies of the module at ``path``, transitively (real paths, sorted;
    empty for a module that declared none)."""
    return _DEPENDENCIES.get(_real(path), ())


def dependency_digest(path: str | Path) -> str | None:
    """SHA-256 (hex) of the sources of ``path``'s dependencies, as added to its kernels' cache
    stamps; None for a module that declared none."""
    return _DIGESTS.get(_real(path))


def refresh(path: str | Path, dependencies: list[str | Path | ModuleType]) -> None:
    """Make numba's cached code of the kernels in ``path`` depend on the sources of
    ``dependencies`` (module files or modules, whose own declared dependencies are included).

    Call at import of the module at ``path``, before its kernels are defined. Unreadable
    dependencies are skipped (logged), never an error.
    """
    own = _real(path)
    closure: set[str] = set()
    for dep in dependencies:
        real = _real(dep)
        closure.add(real)
        closure.update(_DEPENDENCIES.get(real, ()))
    closure.discard(own)
    files = tuple(sorted(closure))
    digest = hashlib.sha256()
    for file in files:
        digest.update(os.path.basename(file).encode() + b"\0")
        try:
            digest.update(Path(file).read_bytes())
        except OSError as exc:
            log.warning("numba cache: cannot read dependency %s of %s (%s)", file, own, exc)
    _DEPENDENCIES[own] = files
    _DIGESTS[own] = digest.hexdigest()
    if not _install_locator():
        _touch_to_newest(own, files)


def _touch_to_newest(path: str, dependencies: tuple[str, ...]) -> None:
    """Fallback: raise ``path``'s modification time to the newest of ``dependencies`` [s]."""
    try:
        own = os.stat(path).st_mtime
        newest = max(os.stat(d).st_mtime for d in dependencies)
        if newest > own:
            os.utime(path, (newest, newest))
    except (OSError, ValueError):
        pass


_INSTALLED: list[bool] = []


def _install_locator() -> bool:
    """Put :class:`_DependencyLocator` first in numba's locator list (once); False when numba
    does not use that list (then the fallback applies)."""
    from numba.core import caching, config

    if getattr(config, "CACHE_LOCATOR_CLASSES", ""):
        log.warning(
            "numba cache: NUMBA_CACHE_LOCATOR_CLASSES is set, so cached kernels are not keyed on "
            "their dependencies (they may be stale after an upgrade; clear the numba cache)"
        )
        return False
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    classes = getattr(impl, "_locator_classes", None)
    if not isinstance(classes, list):
        log.debug("numba cache: no locator list in this numba; raising file times instead")
        return False
    if not _INSTALLED:
        classes.insert(0, _locator_class(caching, classes))
        _INSTALLED.append(True)
    return True


def _locator_class(caching: ModuleType, classes: list) -> type:
    """Build the locator class (numba is imported only when a module declares dependencies)."""

    class _DependencyLocator(caching._CacheLocator):
        """numba's own locator for a function, with the dependency digest in its source stamp."""

        def __init__(self, inner, digest: str) -> None:
            self._inner = inner
            self._digest = digest

        def ensure_cache_path(self):
            return self._inner.ensure_cache_path()

        def get_cache_path(self):
            return self._inner.get_cache_path()

        def get_source_stamp(self):
            return (self._inner.get_source_stamp(), "dependencies", self._digest)

        def get_disambiguator(self):
            return self._inner.get_disambiguator()

        @classmethod
        def from_function(cls, py_func, py_file):
            digest = _DIGESTS.get(_real(py_file)) if py_file else None
            if digest is None:
                return None
            for other in classes:
                if other is cls:
                    continue
                inner = other.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner, digest)
            return None

    return _DependencyLocator
