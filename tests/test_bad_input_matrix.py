"""Bad input through the real CLI (issue 16, items 1-4): every case runs ``python -m planning.cli``
in a subprocess and must give exit 2, exactly one line on stderr naming the field, no
traceback, no new file in its folder (no partial output), every input byte-for-byte unchanged,
and a peak resident memory below 1 GB (the child's own ``ru_maxrss`` from ``wait4``).

The cases rebuild the issue's list (unbounded sizes, outputs found bad only after the work,
unsafe writes, undecodable or malformed input) and add neighbours of each. None of them needs
motion planning, so the whole matrix runs in about a minute.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
GB = 1 << 30

# ---- valid inputs, each case damages one thing ------------------------------------------------

SCENE = """obstacles:
  - {type: plane, normal: [0, 0, 1], offset: -0.3}
fruits:
  - {id: a1, kind: apple, center: [0.5, 0.1, 0.3], radius: 0.04}
"""
CAMERA = {"fx": 615.0, "fy": 615.0, "cx": 320.0, "cy": 240.0, "width": 640, "height": 480}
MOUNT = {"type": "eye_to_hand", "X_BC": np.eye(4).tolist()}
DETECTION = {"id": "d1", "class": "apple", "confidence": 0.9, "bbox": [300, 200, 340, 240],
             "depth": 0.8}  # fmt: skip
DETECTIONS = {"camera": CAMERA, "mount": MOUNT, "detections": [DETECTION]}
TARGETS = {"frame": "base", "fruits": [{"id": "t1", "kind": "apple", "center": [0.5, 0.1, 0.3],
                                         "radius": 0.04}]}  # fmt: skip
SAMPLES = {"mount": "eye_in_hand", "samples": [{"X_BT": np.eye(4).tolist(),
                                                "X_CM": np.eye(4).tolist()}]}  # fmt: skip
RANDOM = np.random.default_rng(16).integers(128, 256, 4096, dtype=np.uint8).tobytes()  # not UTF-8
BINARY = b"obstacles: []\n\x00\x01\x02fruits: []\n"
ALIAS_BOMB = (  # a 0.5 kB "billion laughs" (9 levels of 9 aliases) in the scene name
    'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    + "".join(
        f"{n}: &{n} [{','.join(['*' + p] * 9)}]\n"
        for p, n in zip("abcdefg", "bcdefgh", strict=True)
    )
    + "name: [*h,*h,*h,*h,*h,*h,*h,*h,*h]\n"
    + SCENE
)
TRAJ = ["trajectory", "ur5e", "--from", "0,0,0,0,0,0", "--to", "0,0,0,0,0,1"]
TRAJ += ["--profile", "quintic"]


def _trajectory_json() -> str:
    t = [0.0, 1.0]
    q = [[0.0] * 6, [0.0] * 5 + [0.1]]
    z = [[0.0] * 6, [0.0] * 6]
    return json.dumps({"t": t, "q": q, "qd": z, "qdd": z})


def _with(doc: dict, path: str, value) -> str:
    """``doc`` (deep-copied) with the dotted ``path`` set to ``value``, as JSON."""
    doc = json.loads(json.dumps(doc))
    keys = path.split(".")
    node = doc
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = keys[-1]
    node[int(last) if isinstance(node, list) else last] = value
    return json.dumps(doc)


@dataclass
class Case:
    """One bad invocation: ``files`` are written into an empty folder that is the cwd."""

    id: str
    argv: list[str]
    field: str  # must appear in the one stderr line
    files: dict[str, str | bytes] = field(default_factory=dict)
    links: dict[str, str] = field(default_factory=dict)  # symlink name -> target
    sparse: dict[str, int] = field(default_factory=dict)  # a file of this many (zero) bytes
    also: tuple[str, ...] = ()  # more text the line must hold (line and column, ...)


def _cases() -> list[Case]:
    traj, scene, det = _trajectory_json(), {"s.yaml": SCENE}, json.dumps(DETECTIONS)
    c = [
        # 1. unbounded sizes, refused before any work
        Case("traj-rate-1e9", [*TRAJ, "--rate", "1e9", "--out", "t.csv"], "--rate"),
        Case("traj-duration-1e9", [*TRAJ, "--duration", "1e9", "--out", "t.json"], "--duration"),
        Case("traj-rate-x-duration", [*TRAJ, "--rate", "5000", "--duration", "500", "--out",
             "t.csv"], "--rate", also=("samples",)),  # fmt: skip
        Case("traj-rate-nan", [*TRAJ, "--rate", "nan", "--out", "t.csv"], "--rate"),
        Case("traj-rate-negative", [*TRAJ, "--rate=-5", "--out", "t.csv"], "--rate"),
        Case("traj-vias", [*TRAJ, *["--via", "0,0,0,0,0,0.5"] * 1001, "--out", "t.json"],
             "--via"),  # fmt: skip
        Case("execute-rate-1e7", ["execute", "p.json", "--rate", "1e7"], "--rate",
             {"p.json": traj}),  # fmt: skip
        Case("execute-rate-0", ["execute", "p.json", "--rate", "0"], "--rate", {"p.json": traj}),
        Case("execute-rate-inf", ["execute", "p.json", "--rate", "inf"], "--rate",
             {"p.json": traj}),  # fmt: skip
        Case("workspace-samples-1e12", ["workspace", "ur5e", "--samples", "1e12", "--out", "ws"],
             "--samples"),  # fmt: skip
        Case("workspace-zone-spacing", ["workspace", "ur5e", "--zone-spacing", "1e-4", "--out",
             "ws"], "--zone-spacing"),  # fmt: skip
        Case("workspace-place-step", ["workspace", "ur5e", "--place", "--place-step", "0.001",
             "--out", "ws"], "--place-step"),  # fmt: skip
        Case("workspace-spot-check", ["workspace", "ur5e", "--spot-check", "1e9", "--out", "ws"],
             "--spot-check"),  # fmt: skip
        Case("scene-alias-bomb", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--out", "p.json"],
             "s.yaml", {"s.yaml": ALIAS_BOMB}, also=("aliases",)),  # fmt: skip
        Case("scene-many-aliases", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--out",
             "p.json"], "s.yaml", {"s.yaml": "x: &x 1\ny: [" + ",".join(["*x"] * 101) + "]\n"
             + SCENE}, also=("aliases",)),  # fmt: skip
        Case("scene-recursive-alias", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--out",
             "p.json"], "s.yaml", {"s.yaml": "x: &x [*x]\n" + SCENE}, also=("recursive",)),
        Case("spec-alias-bomb", ["fk", "arm.yaml", "0", "0", "0", "0", "0", "0"], "arm.yaml",
             {"arm.yaml": ALIAS_BOMB}, also=("aliases",)),  # fmt: skip
        Case("detections-50MB", ["locate", "d.json", "--out", "t.json"], "d.json",
             sparse={"d.json": 50 << 20}, also=("MiB",)),  # fmt: skip
        Case("plan-detections-50MB", ["plan", "--arm", "ur5e", "--scene", "s.yaml",
             "--detections", "d.json", "--out", "p.json"], "d.json", scene,
             sparse={"d.json": 50 << 20}),  # fmt: skip
        Case("scene-17MB", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--out", "p.json"],
             "s.yaml", sparse={"s.yaml": 17 << 20}),  # fmt: skip
        Case("plan-200MB", ["execute", "p.json"], "p.json", sparse={"p.json": 200 << 20}),
        Case("detections-count", ["locate", "d.json", "--out", "t.json"], "detections",
             {"d.json": _with(DETECTIONS, "detections", [DETECTION] * 10_001)}),
        Case("targets-count", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--targets",
             "t.json", "--out", "p.json"], "fruits", {**scene, "t.json": _with(TARGETS,
             "fruits", TARGETS["fruits"] * 10_001)}),  # fmt: skip
        Case("scene-obstacle-count", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--out",
             "p.json"], "obstacles", {"s.yaml": "obstacles:\n" + "  - {type: sphere, center: "
             "[2, 2, 2], radius: 0.1}\n" * 20_001}),  # fmt: skip
        Case("samples-count", ["calibrate", "c.json", "--out", "x.json"], "samples",
             {"c.json": _with(SAMPLES, "samples", SAMPLES["samples"] * 10_001)}),
        Case("points-file-size", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--out",
             "p.json"], "cloud.npy", {"s.yaml": "obstacles:\n  - {type: points, file: "
             "cloud.npy, voxel: 0.05}\n"}, sparse={"cloud.npy": 65 << 20}),  # fmt: skip
        # 2. outputs found bad only after the work: now before it
        Case("execute-log-proc", ["execute", "p.json", "--log", "/proc/x.csv"], "--log",
             {"p.json": traj}),  # fmt: skip
        Case("execute-plot-proc", ["execute", "p.json", "--plot", "/proc/x.png"], "--plot",
             {"p.json": traj}),  # fmt: skip
        Case("traj-plot-proc", [*TRAJ, "--out", "t.json", "--plot", "/proc/t.png"], "--plot"),
        Case("traj-out-proc", [*TRAJ, "--out", "/proc/t.json"], "--out"),
        Case("urdf-out-proc", ["urdf", "ur5e", "-o", "/proc/u.urdf"], "--out"),
        Case("workspace-out-proc", ["workspace", "ur5e", "--out", "/proc/ws"], "--out"),
        Case("locate-out-proc", ["locate", "d.json", "--out", "/proc/t.json"], "--out",
             {"d.json": det}),  # fmt: skip
        Case("demo-out-file", ["demo", "--out", "d.txt"], "--out", {"d.txt": "keep"}),
        # 3. unsafe writes: inputs, symlinks, folders, devices
        Case("plan-out-is-scene", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--out",
             "s.yaml"], "--out", scene, also=("--scene",)),  # fmt: skip
        Case("plan-out-is-targets", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--targets",
             "t.json", "--out", "./t.json"], "--out", {**scene, "t.json": json.dumps(TARGETS)}),
        Case("locate-out-is-input", ["locate", "d.json", "--out", "d.json"], "--out",
             {"d.json": det}, also=("detections",)),  # fmt: skip
        Case("calibrate-out-is-input", ["calibrate", "c.json", "--out", "c.json"], "--out",
             {"c.json": json.dumps(SAMPLES)}),  # fmt: skip
        Case("execute-log-is-plan", ["execute", "p.json", "--log", "p.json"], "--log",
             {"p.json": traj}),  # fmt: skip
        Case("urdf-out-is-spec", ["urdf", "arm.yaml", "-o", "arm.yaml"], "--out",
             {"arm.yaml": "name: x\n"}),  # fmt: skip
        Case("urdf-out-is-shipped-spec", ["urdf", "ur5e", "-o", str(ROOT / "urdf" / "ur5e.yaml")],
             "--out"),  # fmt: skip
        Case("execute-log-equals-plot", ["execute", "p.json", "--log", "x.png", "--plot",
             "x.png"], "--plot", {"p.json": traj}),  # fmt: skip
        Case("traj-out-symlink", [*TRAJ, "--out", "link.json"], "--out", {"real.json": "old"},
             links={"link.json": "real.json"}, also=("symbolic link",)),  # fmt: skip
        Case("plan-out-symlink-to-scene", ["plan", "--arm", "ur5e", "--scene", "s.yaml",
             "--out", "p.json"], "--out", scene, links={"p.json": "s.yaml"}),  # fmt: skip
        Case("traj-out-folder", [*TRAJ, "--out", "d.json"], "--out", {"d.json/keep": "x"}),
        Case("traj-out-under-file", [*TRAJ, "--out", "f.txt/t.json"], "--out", {"f.txt": "x"}),
        Case("traj-out-dev-null", [*TRAJ, "--out", "/dev/null"], "--out"),
        Case("traj-out-empty", [*TRAJ, "--out", ""], "--out"),
    ]
    # 4. input that is not text, not there, empty or malformed, in every reader
    readers = {
        "scene": (["plan", "--arm", "ur5e", "--scene", "X", "--out", "p.json"], {}),
        "targets": (["plan", "--arm", "ur5e", "--scene", "s.yaml", "--targets", "X", "--out",
                     "p.json"], scene),  # fmt: skip
        "detections": (["locate", "X", "--out", "t.json"], {}),
        "plan-detections": (["plan", "--arm", "ur5e", "--scene", "s.yaml", "--detections", "X",
                             "--out", "p.json"], scene),  # fmt: skip
        "samples": (["calibrate", "X", "--out", "x.json"], {}),
        "calibration": (["locate", "d.json", "--calibration", "X", "--out", "t.json"],
                        {"d.json": det}),  # fmt: skip
        "plan": (["execute", "X"], {}),
        "zone": (["workspace", "ur5e", "--zone", "X", "--out", "ws"], {}),
        "spec": (["fk", "X", "0", "0", "0", "0", "0", "0"], {}),
    }
    for name, (argv, extra) in readers.items():
        suffix = ".yaml" if name in ("scene", "zone", "spec") else ".json"
        path = "in" + suffix
        args = [path if a == "X" else a for a in argv]
        # cut short: the parser meets the end of the text, at line 3 column 1 of the YAML
        # (after its last newline) and just past the 11th character of the JSON
        truncated, where = (
            ("obstacles: [\n  {type: box\n", "line 3 column 1")
            if suffix == ".yaml"
            else ('{"a": [1, 2', "line 1 column 12")
        )
        for kind, data, also in (
            ("random-bytes", RANDOM, ("UTF-8",)),
            ("binary-nul", BINARY, ("binary",)),
            ("empty", b"", ("empty",)),
            ("blank", b"  \n\n\t\n", ("empty",)),
            ("truncated", truncated.encode(), (where,)),
        ):
            c.append(Case(f"{name}-{kind}", args, path, {**extra, path: data}, also=also))
        c.append(Case(f"{name}-missing", args, path, extra))
        c.append(Case(f"{name}-folder", args, path, {**extra, f"{path}/keep": "x"}))
    c += [
        Case("traj-arm-random-bytes", ["trajectory", "a.urdf", *TRAJ[2:], "--out", "t.json"],
             "a.urdf", {"a.urdf": RANDOM}, also=("UTF-8",)),  # fmt: skip
        Case("json-deep-nesting", ["locate", "d.json", "--out", "t.json"], "d.json",
             {"d.json": "[" * 100_000 + "]" * 100_000}, also=("nesting",)),  # fmt: skip
        Case("yaml-duplicate-key", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--out",
             "p.json"], "s.yaml", {"s.yaml": SCENE + "fruits: []\n"},
             also=("given twice", "line 5")),  # fmt: skip
        Case("camera-fx-string", ["locate", "d.json", "--out", "t.json"], "camera.fx",
             {"d.json": _with(DETECTIONS, "camera.fx", "615")}),  # fmt: skip
        Case("camera-distortion-strings", ["locate", "d.json", "--out", "t.json"],
             "camera.distortion", {"d.json": _with(DETECTIONS, "camera.distortion",
             ["0.1", 0, 0, 0, 0])}),  # fmt: skip
        Case("mount-matrix-strings", ["locate", "d.json", "--out", "t.json"], "mount.X_BC",
             {"d.json": _with(DETECTIONS, "mount.X_BC", [["1", "0", "0", "0"], [0, 1, 0, 0],
                                                           [0, 0, 1, 0], [0, 0, 0, 1]])}),
        Case("scene-centre-1e300", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--out",
             "p.json"], "fruits[0].center[0]", {"s.yaml": SCENE.replace("0.5, 0.1", "1e300, "
             "0.1")}),  # fmt: skip
        Case("targets-centre-1e300", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--targets",
             "t.json", "--out", "p.json"], "fruits[0].center[0]", {**scene, "t.json":
             _with(TARGETS, "fruits.0.center.0", 1e300)}),  # fmt: skip
        Case("scene-centre-string", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--out",
             "p.json"], "fruits[0].center[0]", {"s.yaml": SCENE.replace("0.5, 0.1",
             '"0.5", 0.1')}),  # fmt: skip
        Case("targets-top-level-list", ["plan", "--arm", "ur5e", "--scene", "s.yaml",
             "--targets", "t.json", "--out", "p.json"], "targets", {**scene, "t.json": "[]"}),
        Case("scene-top-level-list", ["plan", "--arm", "ur5e", "--scene", "s.yaml", "--out",
             "p.json"], "scene", {"s.yaml": "- 1\n- 2\n"}),  # fmt: skip
        Case("plan-json-nan-times", ["execute", "p.json"], "p.json",
             {"p.json": traj.replace("1.0]", "NaN]", 1)}),  # fmt: skip
    ]
    return c


CASES = _cases()


def _snapshot(folder: Path) -> dict[str, bytes | str]:
    out: dict[str, bytes | str] = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_symlink():
            out[rel] = "-> " + os.readlink(p)
        elif p.is_file():
            out[rel] = p.read_bytes() if p.stat().st_size < (1 << 20) else f"{p.stat().st_size} B"
        else:
            out[rel] = "dir"
    return out


def _run(argv: list[str], cwd: Path, logs: Path) -> tuple[int, str, str, int]:
    """(exit code, stdout, stderr, peak RSS [bytes]) of the CLI run in ``cwd``."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), HARVEST_ARM_CACHE="")
    out_path, err_path = logs / "stdout", logs / "stderr"
    with out_path.open("wb") as out, err_path.open("wb") as err:
        proc = subprocess.Popen(
            [sys.executable, "-m", "planning.cli", *argv], cwd=cwd, stdout=out, stderr=err,
            stdin=subprocess.DEVNULL, env=env,
        )  # fmt: skip
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
    peak = usage.ru_maxrss * 1024  # kB on Linux
    text = out_path.read_text(errors="replace"), err_path.read_text(errors="replace")
    return proc.returncode, text[0], text[1], peak


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_is_one_line_exit_2_and_touches_nothing(case: Case, tmp_path: Path):
    work = tmp_path / "work"
    work.mkdir()
    for name, data in case.files.items():
        path = work / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data if isinstance(data, bytes) else data.encode())
    for name, size in case.sparse.items():
        with (work / name).open("wb") as handle:
            handle.truncate(size)
    for name, target in case.links.items():
        (work / name).symlink_to(target)
    before = _snapshot(work)
    code, stdout, stderr, peak = _run(case.argv, work, tmp_path)
    assert code == 2, f"exit {code}; stderr: {stderr[-2000:]}"
    assert "Traceback" not in stderr and "Warning" not in stderr, stderr[-2000:]
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr[-2000:]
    assert case.field in lines[0], lines[0]
    for text in case.also:
        assert text in lines[0], lines[0]
    assert _snapshot(work) == before  # no partial output, no temporary file, inputs unchanged
    assert peak < GB, f"peak RSS {peak / GB:.2f} GB"

