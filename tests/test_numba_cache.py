"""arm.numba_cache: cached kernels follow the kernels of other modules they compile in.

The end-to-end test compiles, in subprocesses with their own NUMBA_CACHE_DIR, a module ``a``
whose kernel calls a kernel of module ``b``, then changes ``b`` and runs again: the declaring
module follows the new ``b`` while an undeclared copy of ``a`` keeps the old ``b`` (the hazard),
and an unchanged run loads from the cache (first use compiles, later uses do not). The
completeness test checks that every module of the repository whose kernels reference another
module's kernels declares that module.
"""

from __future__ import annotations

import ast
import importlib
import json
import os
import subprocess
import sys
import types
from pathlib import Path

import numba
import pytest

from arm import numba_cache
from arm.numba_cache import _touch_to_newest, dependencies, dependency_digest, refresh

REPO = Path(__file__).resolve().parents[1]

B_SOURCE = """
from numba import njit


@njit(cache=True)
def f(x):
    return x + {k}
"""

A_SOURCE = """
from numba import njit

import b
from b import f
{declare}


@njit(cache=True)
def g(x):
    return f(x) * 10
"""

RUN = """
import json, a_declared, a_plain, a_touched
out = {}
for m in (a_declared, a_plain, a_touched):
    value = int(m.g(1))
    out[m.__name__] = [value, len(m.g.stats.cache_hits), len(m.g.stats.cache_misses)]
print(json.dumps(out))
"""


def _run(tmp_path: Path, cache_dir: bool) -> dict:
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)  # without it: numba's __pycache__ next to the sources
    if cache_dir:
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path / "src"), str(REPO)])
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env.pop("NUMBA_CACHE_LOCATOR_CLASSES", None)
    done = subprocess.run(
        [sys.executable, "-c", RUN], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def _write_b(src: Path, k: int, mtime: float) -> None:
    path = src / "b.py"
    path.write_text(B_SOURCE.format(k=k))
    os.utime(path, (mtime, mtime))


@pytest.mark.parametrize("cache_dir", [True, False], ids=["NUMBA_CACHE_DIR", "in-tree"])
def test_a_declared_kernel_follows_the_changed_kernel_it_calls(tmp_path, cache_dir):
    src = tmp_path / "src"
    src.mkdir()
    declare = "from arm.numba_cache import refresh\n\nrefresh(__file__, [b.__file__])"
    (src / "a_declared.py").write_text(A_SOURCE.format(declare=declare))
    (src / "a_plain.py").write_text(A_SOURCE.format(declare=""))
    touch = (
        "from arm.numba_cache import _touch_to_newest\n\n_touch_to_newest(__file__, (b.__file__,))"
    )
    (src / "a_touched.py").write_text(A_SOURCE.format(declare=touch))  # the earlier mechanism
    _write_b(src, 1, 1_000_000.0)

    first = _run(tmp_path, cache_dir)  # g(1) = (1 + 1) * 10, compiled and saved
    assert first["a_declared"] == [20, 0, 1]
    assert first["a_plain"] == [20, 0, 1]
    where = tmp_path / "cache" if cache_dir else src / "__pycache__"
    assert list(where.rglob("a_declared.g-*.nbi"))  # saved where numba would have put it

    again = _run(tmp_path, cache_dir)  # nothing changed: both load from the cache, no compile
    assert again["a_declared"] == [20, 1, 0]
    assert again["a_plain"] == [20, 1, 0]

    _write_b(src, 2, 2_000_000.0)  # b now adds 2: g(1) = 30
    changed = _run(tmp_path, cache_dir)
    assert changed["a_declared"] == [30, 0, 1]  # recompiled with the new b
    assert changed["a_plain"] == [20, 1, 0]  # the hazard: old b's code from a's cache
    if hasattr(numba.core.caching, "_hash_source_file"):  # numba stamps by content, not time
        assert changed["a_touched"] == [20, 1, 0]  # so raising a's file time does not help

    _write_b(src, 1, 3_000_000.0)  # back to the first b: the first cached code is right again
    back = _run(tmp_path, cache_dir)
    assert back["a_declared"][0] == 20


def test_an_overridden_locator_list_falls_back_without_error(tmp_path):
    env = dict(os.environ)
    env["NUMBA_CACHE_LOCATOR_CLASSES"] = "UserProvidedCacheLocator"
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    code = "from arm.ik import analytic, numeric; print(numeric._wrap is analytic._wrap)"
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True"
    assert "NUMBA_CACHE_LOCATOR_CLASSES is set" in done.stderr  # the user is told


def test_dependencies_are_transitive_and_the_digest_follows_their_sources(tmp_path):
    c, b, a = tmp_path / "c.py", tmp_path / "b.py", tmp_path / "a.py"
    for p in (c, b, a):
        p.write_text("x = 1\n")
    refresh(b, [c])
    refresh(a, [b])
    assert dependencies(a) == tuple(sorted([os.path.realpath(b), os.path.realpath(c)]))
    before = dependency_digest(a)
    c.write_text("x = 2\n")  # a change two levels down
    refresh(b, [c])
    refresh(a, [b])
    assert dependency_digest(a) != before
    c.write_text("x = 1\n")
    refresh(b, [c])
    refresh(a, [b])
    assert dependency_digest(a) == before  # content, not time
    assert dependencies(tmp_path / "never_declared.py") == ()


def test_fallback_raises_an_older_module_to_its_dependencies_time(tmp_path):
    own, dep = tmp_path / "own.py", tmp_path / "dep.py"
    own.write_text("x = 1\n")
    dep.write_text("y = 2\n")
    os.utime(own, (1_000_000.0, 1_000_000.0))
    os.utime(dep, (2_000_000.0, 2_000_000.0))
    _touch_to_newest(str(own), (str(dep),))
    assert os.stat(own).st_mtime == 2_000_000.0
    os.utime(own, (3_000_000.0, 3_000_000.0))
    _touch_to_newest(str(own), (str(dep),))  # newer: left alone
    assert os.stat(own).st_mtime == 3_000_000.0
    _touch_to_newest(str(tmp_path / "absent.py"), (str(dep),))  # no error, nothing created
    assert not (tmp_path / "absent.py").exists()


def test_old_import_path_is_the_same_function():
    from planning.collision._numba_cache import refresh as old

    assert old is numba_cache.refresh


def _numba_modules() -> list[str]:
    names = []
    for package in ("arm", "hand_eye", "planning"):
        for path in sorted((REPO / package).rglob("*.py")):
            text = path.read_text()
            if "cache=True" in text and ("njit" in text or "numba" in text):
                names.append(".".join(path.relative_to(REPO).with_suffix("").parts))
    return names


def _codes(code: types.CodeType):
    yield code
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            yield from _codes(const)


FIRST_PARTY = ("arm", "hand_eye", "planning")


def _first_party(name: str) -> bool:
    return name.split(".")[0] in FIRST_PARTY


def _imported_names(module: types.ModuleType) -> dict[str, str]:
    """{name: module it is imported from} for the ``from X import name`` lines of a module."""
    tree = ast.parse(Path(module.__file__).read_text())
    names = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                names[alias.asname or alias.name] = node.module
    return names


def _foreign_sources(module: types.ModuleType) -> dict[str, set[str]]:
    """{kernel name: files of other first-party modules its code names}: kernels (``K.f``,
    ``f``) and constants (``K.C``, ``C``), which numba compiles into the kernel's code."""
    own = os.path.realpath(module.__file__)
    imported = _imported_names(module)
    found: dict[str, set[str]] = {}
    for name, obj in vars(module).items():
        if not isinstance(obj, numba.core.dispatcher.Dispatcher):
            continue
        if obj.py_func.__module__ != module.__name__:
            continue
        glob = obj.py_func.__globals__
        files = set()
        for code in _codes(obj.py_func.__code__):
            for ref in code.co_names:
                value = glob.get(ref)
                if isinstance(value, types.ModuleType):
                    if _first_party(value.__name__):
                        if any(hasattr(value, a) for a in code.co_names if a != ref):
                            files.add(value.__file__)
                elif isinstance(value, numba.core.dispatcher.Dispatcher):
                    files.add(value.py_func.__code__.co_filename)
                elif ref in imported and _first_party(imported[ref]):
                    files.add(importlib.import_module(imported[ref]).__file__)
        files = {os.path.realpath(f) for f in files} - {own}
        if files:
            found[name] = files
    return found


def test_every_cross_module_kernel_call_is_declared():
    modules = _numba_modules()
    assert "arm.ik.numeric" in modules and "planning.collision.sphere_rrt" in modules
    callers = {}
    for name in modules:
        module = importlib.import_module(name)
        for kernel, files in _foreign_sources(module).items():
            callers[f"{name}.{kernel}"] = files
            missing = files - set(dependencies(module.__file__))
            assert not missing, (
                f"{name}.{kernel} compiles in {missing}: declare them with refresh()"
            )
    # the calls known when this test was written are among those found (the scan works)
    assert {"arm.ik.numeric._solve_restarts", "planning.collision.sphere_rrt.rrtc_run"} <= set(
        callers
    )


@pytest.mark.skipif(
    bool(os.environ.get("NUMBA_CACHE_LOCATOR_CLASSES")), reason="locator list overridden"
)
def test_declaring_modules_kernels_carry_the_dependency_stamp():
    from arm.ik import numeric
    from planning.collision import sphere_rrt

    for module in (numeric, sphere_rrt):
        digest = dependency_digest(module.__file__)
        kernels = [
            obj
            for obj in vars(module).values()
            if isinstance(obj, numba.core.dispatcher.Dispatcher)
            and obj.py_func.__module__ == module.__name__
        ]
        assert kernels
        for kernel in kernels:
            stamp = kernel._cache._impl.locator.get_source_stamp()
            assert stamp[1:] == ("dependencies", digest)
