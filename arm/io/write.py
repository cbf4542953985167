"""Output files: every path checked before any work, every file written whole or not at all.

A command checks all its outputs first (:func:`check_outputs`): each must be a regular file path
(or a folder where one is wanted) whose folder accepts a new file, none may be one of the
command's inputs or another of its outputs, and an output that is itself a symbolic link is
refused rather than followed (give the file it points to; links among its parent folders are
followed, as for any path). Writing then goes to a temporary file in the same folder
that is flushed, synced and renamed over the target (``os.replace``), so a full disk, a crash
or an error leaves the previous file (or none), never a truncated one.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from arm.errors import HarvestArmError, InvalidInput

Named = tuple[str, "str | Path | None"]


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def _nearest_folder(path: Path) -> Path:
    parent = Path(os.path.abspath(path)).parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    return parent


def check_output(
    field: str,
    path: str | Path,
    *,
    inputs: Iterable[Named] = (),
    folder: bool = False,
) -> Path:
    """``path`` as a Path if it can be written; InvalidInput naming ``field`` if not.

    Args:
        field: the flag (``--out``).
        path: the output path; missing parent folders are created when written.
        inputs: ``(flag, path)`` of the same command's inputs (None entries are skipped); the
            output may be none of them.
        folder: the output is a folder of files (``workspace --out DIR``).
    """
    text = str(path)
    if text.strip() == "":
        raise InvalidInput(field, text, "a file path")
    target = Path(text)
    if target.is_symlink():
        raise InvalidInput(
            field, text, f"a path that is not a symbolic link (it points to "
            f"{os.readlink(target)!r}; give that path itself)"
        )  # fmt: skip
    if target.exists():
        mode = target.stat().st_mode
        if folder and not stat.S_ISDIR(mode):
            raise InvalidInput(field, text, "a folder (not an existing file)")
        if not folder and stat.S_ISDIR(mode):
            raise InvalidInput(field, text, "a file path (this is a folder)")
        if not folder and not stat.S_ISREG(mode):
            raise InvalidInput(field, text, "a regular file path (this is a device or pipe)")
    for name, other in inputs:
        if other is None or str(other) == "":
            continue
        other_path = Path(str(other))
        if other_path.exists() and target.exists() and _same_file(target, other_path):
            raise InvalidInput(field, text, f"a path other than the input {name} (not overwritten)")
    parent = _nearest_folder(target if not folder else target / "x")
    if not parent.is_dir():
        raise InvalidInput(field, text, f"a path whose parent {str(parent)!r} is a folder")
    try:  # the real test: can a new file be made there (root passes os.access on /proc)
        fd, probe = tempfile.mkstemp(dir=parent, prefix=".harvest-arm-probe-")
    except OSError as error:
        reason = error.strerror or "not writable"
        expected = f"a path in a writable folder ({parent}: {reason})"
        raise InvalidInput(field, text, expected) from None
    os.close(fd)
    os.unlink(probe)
    return target


def check_outputs(outputs: Iterable[Named], *, inputs: Iterable[Named] = ()) -> list[Path]:
    """:func:`check_output` for each ``(flag, path)`` (None paths skipped), and no two alike."""
    inputs = list(inputs)
    checked: list[tuple[str, Path]] = []
    for field, path in outputs:
        if path is None:
            continue
        target = check_output(field, path, inputs=inputs)
        for name, earlier in checked:
            if os.path.abspath(earlier) == os.path.abspath(target):
                raise InvalidInput(field, str(path), f"a path other than {name}'s")
        checked.append((field, target))
    return [p for _, p in checked]


def _file_mode(path: Path) -> int:
    try:
        return stat.S_IMODE(path.stat().st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


@contextlib.contextmanager
def atomic_open(
    path: str | Path, mode: str = "w", *, newline: str | None = None
) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on a clean exit it replaces ``path``.

    On any error (including a full disk) the temporary file is removed and ``path`` is left as it
    was; an OSError becomes a one-line :class:`HarvestArmError` naming the path.

    Args:
        path: the file to write; missing parent folders are created.
        mode: ``"w"`` (text, UTF-8) or ``"wb"``.
        newline: as for :func:`open` (``""`` for the csv module).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as error:
        raise HarvestArmError(f"{path}: not written ({error.strerror or error})") from None
    try:
        kwargs: dict[str, Any] = {} if "b" in mode else {"encoding": "utf-8", "newline": newline}
        with os.fdopen(fd, mode, **kwargs) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, _file_mode(path))
        os.replace(tmp, path)
    except BaseException as error:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(error, OSError):
            reason = error.strerror or str(error)
            raise HarvestArmError(
                f"{path}: not written ({reason}); any previous file is unchanged"
            ) from None
        raise


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` whole or not at all; returns the path."""
    with atomic_open(path, "w") as handle:
        handle.write(text)
    return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` whole or not at all; returns the path."""
    with atomic_open(path, "wb") as handle:
        handle.write(data)
    return Path(path)


def save_figure(fig: Any, path: str | Path, **kwargs: Any) -> Path:
    """``fig.savefig`` to ``path`` whole or not at all (format from the suffix)."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    with atomic_open(path, "wb") as handle:
        fig.savefig(handle, format=fmt, **kwargs)
    return path
