"""Cache files carry a content hash: a corrupted or tampered mesh-cover or pair-table cache is
rebuilt, and the result equals a fresh build (issue 16 item 8).

Reference: the builders run directly, without any cache (``medial_cover``, ``build_rows``).
"""

from __future__ import annotations

import numpy as np
import pytest

from planning.collision import disk_cache
from planning.collision import mesh_cover as MC
from planning.collision import pair_tables as PT


def _box_mesh(size) -> tuple[np.ndarray, np.ndarray]:
    V = (np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]) - 0.5) * size
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    T = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return V.astype(float), np.array(T, dtype=np.int64)


def _tamper(path, change) -> None:
    """Rewrite the cache file with its data changed by ``change`` and the OLD hash kept."""
    with np.load(path) as archive:
        data, digest = archive["data"], archive["sha256"]
    np.savez(path.open("wb"), data=change(data.copy()), sha256=digest)


@pytest.fixture
def cache_root(tmp_path, monkeypatch):
    monkeypatch.setenv("HARVEST_ARM_CACHE", str(tmp_path))
    return tmp_path


def test_round_trip_and_each_kind_of_damage_is_refused(tmp_path):
    rows = np.arange(60, dtype=np.int64).reshape(5, 12)
    path = tmp_path / f"k{disk_cache.SUFFIX}"
    disk_cache.save_cached(path, rows, "test", "k")
    back = disk_cache.load_cached(path, "test", "k")
    assert back is not None and back.dtype == rows.dtype and np.array_equal(back, rows)
    assert disk_cache.load_cached(path, "test", "other key") is None  # renamed from another key
    _tamper(path, lambda d: d + (np.arange(d.size).reshape(d.shape) == 17))  # one entry +1
    assert disk_cache.load_cached(path, "test", "k") is None
    disk_cache.save_cached(path, rows, "test", "k")
    raw = bytearray(path.read_bytes())
    path.write_bytes(bytes(raw[: len(raw) // 2]))  # truncated (a crash mid-write elsewhere)
    assert disk_cache.load_cached(path, "test", "k") is None
    path.write_bytes(b"\x93NUMPY garbage")
    assert disk_cache.load_cached(path, "test", "k") is None
    assert disk_cache.load_cached(tmp_path / "absent.npz", "test", "k") is None


def test_a_tampered_mesh_cover_is_rebuilt_equal_to_a_fresh_build(cache_root):
    V, T = _box_mesh(np.array([0.06, 0.04, 0.025]))
    fresh = MC.medial_cover(V, T, 0.002)
    first = MC.cached_medial_cover(V, T, 0.002)
    files = list((cache_root / "mesh-covers").glob(f"*{disk_cache.SUFFIX}"))
    assert len(files) == 1 and np.array_equal(first, fresh)
    _tamper(files[0], lambda S: S * [1, 1, 1, 0.5])  # spheres half as big: unsound if used
    again = MC.cached_medial_cover(V, T, 0.002)
    assert np.array_equal(again, fresh)
    with np.load(files[0]) as archive:  # and the file itself was rewritten correctly
        assert np.array_equal(archive["data"], fresh)


def test_a_tampered_pair_table_is_rebuilt_equal_to_a_fresh_build(cache_root, monkeypatch):
    builds = []
    n = 16

    def build_rows(bodies, n_arm, pairs, pair_rates, C, n):  # a deterministic stand-in
        builds.append(1)
        rng = np.random.default_rng(len(pairs))
        return rng.integers(-5, 10_000, size=(len(pairs), PT.HEAD + n)).astype(np.int64)

    monkeypatch.setattr(PT, "build_rows", build_rows)
    monkeypatch.setattr(PT, "_MEMO", {})
    pairs = np.array([[6, 7], [6, 8]])  # bodies beyond the arm: the key needs no RobotBody
    args = ([], 6, pairs, np.ones((2, 6)), np.zeros((6, 6)), n)
    fresh = build_rows(*args)
    builds.clear()
    first = PT.pair_rows(*args)
    assert builds == [1] and np.array_equal(first, fresh)
    (path,) = (cache_root / "pair-tables").glob(f"*{disk_cache.SUFFIX}")
    PT._MEMO.clear()
    assert np.array_equal(PT.pair_rows(*args), fresh) and builds == [1]  # read back, not built
    _tamper(path, lambda rows: rows + 1000)  # every bound 1000 nm wider: unsound if used
    PT._MEMO.clear()
    assert np.array_equal(PT.pair_rows(*args), fresh) and builds == [1, 1]
