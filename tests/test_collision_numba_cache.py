"""planning/collision/_numba_cache.refresh: a module older than a kernel module it calls into
gets that module's modification time (so numba's cache, keyed by the module's own file,
recompiles it); a newer module is left alone."""

from __future__ import annotations

import os

from planning.collision._numba_cache import refresh


def test_older_module_takes_the_dependency_time(tmp_path):
    own, dep = tmp_path / "own.py", tmp_path / "dep.py"
    own.write_text("x = 1\n")
    dep.write_text("y = 2\n")
    os.utime(own, (1_000_000.0, 1_000_000.0))
    os.utime(dep, (2_000_000.0, 2_000_000.0))
    refresh(own, [dep])
    assert os.stat(own).st_mtime == 2_000_000.0


def test_newer_module_and_missing_files_are_left_alone(tmp_path):
    own, dep = tmp_path / "own.py", tmp_path / "dep.py"
    own.write_text("x = 1\n")
    dep.write_text("y = 2\n")
    os.utime(own, (3_000_000.0, 3_000_000.0))
    os.utime(dep, (2_000_000.0, 2_000_000.0))
    refresh(own, [dep])
    assert os.stat(own).st_mtime == 3_000_000.0
    refresh(tmp_path / "absent.py", [dep])  # no error
    assert not (tmp_path / "absent.py").exists()
