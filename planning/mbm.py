"""The MotionBenchMaker UR5 benchmark: problems, an independent mesh judge, and the runner.

Problems are read from the ``problems.tar.bz2`` of ``../shared/benchmarks/mbm-ur5`` (extracted
once into a cache folder, never into the repository) or from a folder given by the user.
Validity of a problem and the dense re-check of every returned path use an independent judge:
Pinocchio's coal (``computeCollisions``) on the URDF's collision meshes with the SRDF's
disabled pairs, not the planner's own checker.
"""

from __future__ import annotations

import logging
import os
import tarfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arm.errors import FileFormatError, InvalidInput

log = logging.getLogger(__name__)

REPO = Path(__file__).resolve().parent.parent
DEFAULT_DIR = REPO.parent / "shared" / "benchmarks" / "mbm-ur5"
FAMILIES = (
    "table_pick",
    "table_under_pick",
    "box",
    "bookshelf_small",
    "bookshelf_tall",
    "bookshelf_thin",
    "cage",
)


@dataclass(frozen=True)
class MbmProblem:
    """One problem: family, index, and its MoveIt scene and request files."""

    family: str
    index: int
    scene: Path
    request: Path


def cache_dir() -> Path:
    """Where extracted benchmark data goes (``$XDG_CACHE_HOME/harvest-arm`` or ~/.cache)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "harvest-arm"


def problems_root(path: str | Path | None = None) -> Path:
    """The folder holding ``<family>_ur5/sceneNNNN.yaml`` files.

    ``path`` may be such a folder, a folder containing ``problems/`` or ``problems.tar.bz2``,
    or the tarball itself; default: the shared benchmark copy.
    """
    p = Path(path) if path is not None else DEFAULT_DIR
    if p.is_dir() and any(p.glob("*_ur5")):
        return p
    if p.is_dir() and (p / "problems").is_dir():
        return p / "problems"
    tar = p / "problems.tar.bz2" if p.is_dir() else p
    if not tar.is_file():
        raise FileFormatError("--problems", str(p), "a folder of MBM problems or problems.tar.bz2")
    stamp = f"{tar.stat().st_size}-{int(tar.stat().st_mtime)}"
    out = cache_dir() / f"mbm-{stamp}"
    if not (out / "problems").is_dir():
        out.mkdir(parents=True, exist_ok=True)
        with tarfile.open(tar) as archive:
            if hasattr(tarfile, "data_filter"):  # Python >= 3.11.4
                archive.extractall(out, filter="data")
            else:
                for member in archive.getmembers():
                    name = Path(member.name)
                    if (
                        name.is_absolute()
                        or ".." in name.parts
                        or not (member.isfile() or member.isdir())
                    ):
                        raise FileFormatError(str(tar), member.name, "plain files inside it")
                archive.extractall(out)
    return out / "problems"


def list_problems(
    root: Path, families: list[str] | None = None, limit: int | None = None
) -> list[MbmProblem]:
    """Problems of the chosen families (all by default), the first ``limit`` of each."""
    found = sorted(d.name[: -len("_ur5")] for d in root.glob("*_ur5") if d.is_dir())
    chosen = families or [f for f in FAMILIES if f in found] + [
        f for f in found if f not in FAMILIES
    ]
    unknown = [f for f in chosen if f not in found]
    if unknown:
        raise InvalidInput("--families", unknown[0], "one of " + ", ".join(found))
    out = []
    for fam in chosen:
        scenes = sorted((root / f"{fam}_ur5").glob("scene*.yaml"))
        for scene in scenes[:limit] if limit else scenes:
            index = int(scene.stem[len("scene") :])
            request = scene.with_name(f"request{index:04d}.yaml")
            if request.exists():
                out.append(MbmProblem(fam, index, scene, request))
    return out


_JUDGE_BASE: dict[tuple, tuple] = {}
_WARM: list[bool] = []


class MeshJudge:
    """Independent exact checker: coal on the URDF meshes, SRDF pairs disabled."""

    def __init__(self, urdf: Path, srdf: Path | None, arm, scene):
        import coal
        import pinocchio as pin

        self.pin = pin
        self.model = arm.model
        self.data = self.model.createData()
        key = (id(arm), str(urdf), str(srdf))
        hit = _JUDGE_BASE.get(key)
        if hit is None or hit[0] is not arm:
            base = pin.buildGeomFromUrdf(
                self.model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(urdf.parent)]
            )
            base.addAllCollisionPairs()
            if srdf is not None and srdf.exists():
                pin.removeCollisionPairs(self.model, base, str(srdf))
            hit = (arm, base)
            _JUDGE_BASE[key] = hit
        geom = hit[1].copy()
        n_robot = len(geom.geometryObjects)
        for k, p in enumerate(scene.primitives()):
            if p.type == "box":
                shape = coal.Box(*map(float, p.size))
            elif p.type == "sphere":
                shape = coal.Sphere(p.radius)
            elif p.type == "cylinder":
                shape = coal.Cylinder(p.radius, p.length)
            elif p.type == "capsule":
                shape = coal.Capsule(p.radius, p.length)
            else:
                raise InvalidInput("scene", p.type, "box, sphere, cylinder or capsule obstacles")
            obj = pin.GeometryObject(f"obs{k}:{p.name}", 0, 0, pin.SE3(p.X_BO), shape)
            gid = geom.addGeometryObject(obj)
            for r in range(n_robot):
                geom.addCollisionPair(pin.CollisionPair(r, gid))
        self.geom = geom
        self.gdata = geom.createData()

    def in_collision(self, q: np.ndarray) -> bool:
        """True if any enabled pair touches at ``q``."""
        return bool(
            self.pin.computeCollisions(self.model, self.data, self.geom, self.gdata, q, True)
        )

    def first_hit(self, path: np.ndarray, max_step: float) -> int:
        """Index of the first dense sample in collision along ``path`` (-1: none); samples
        every ``max_step`` [rad] of the largest joint motion on each segment."""
        count = 0
        for a, b in zip(path[:-1], path[1:], strict=True):
            n = max(1, int(np.ceil(np.max(np.abs(b - a)) / max_step)))
            for t in np.linspace(0.0, 1.0, n + 1):
                if self.in_collision(a + t * (b - a)):
                    return count
                count += 1
        return -1


def run_problem(arm, problem: MbmProblem, options, recheck_step: float, judge_srdf) -> dict:
    """Plan one problem; returns a result record (validity, status, times, re-check)."""
    from planning.collision import CollisionChecker
    from planning.motion import plan_motion
    from planning.moveit_import import load_moveit_request, load_moveit_scene

    scene = load_moveit_scene(problem.scene)
    q_start, q_goal = load_moveit_request(problem.request, arm.joint_names)
    judge = MeshJudge(Path(arm.urdf_path), judge_srdf, arm, scene)
    rec = {"family": problem.family, "index": problem.index}
    rec["valid"] = not judge.in_collision(q_start) and not judge.in_collision(q_goal)
    if not rec["valid"]:
        return rec
    t = time.perf_counter()
    checker = CollisionChecker(arm, scene)
    rec["setup_s"] = time.perf_counter() - t
    if getattr(options, "planner", "") == "spheres" and not _WARM:
        from planning.collision.sphere_rrt import warm_up

        warm_up(checker)  # numba compilation is not planning time
        _WARM.append(True)
    plan = plan_motion(checker, q_start, q_goal, options)
    rec.update(
        status=plan.status,
        reason=plan.reason,
        time_s=plan.planning_time_s,
        solve_s=plan.stats.get("solve", 0.0),
        simplify_s=plan.stats.get("simplify", 0.0),
        certify_s=plan.stats.get("certify", 0.0),
        waypoints=0 if plan.path is None else len(plan.path),
        length=plan.length,
        direct=plan.path is not None and len(plan.path) == 2,
    )
    if plan.ok:
        rec["recheck_hit"] = judge.first_hit(plan.path, recheck_step) >= 0
        rec["path"] = np.asarray(plan.path).tolist()  # [rad]; dropped unless --paths
    return rec


def same_paths(records: list[dict], reference: list[dict]) -> tuple[int, list[str]]:
    """(problems whose path equals the reference's waypoint for waypoint, or neither has
    one; the other problems as ``family index``), over the problems both lists hold."""
    ref = {(r["family"], r["index"]): r.get("path") for r in reference}
    same, differ = 0, []
    for r in records:
        key = (r["family"], r["index"])
        if key not in ref:
            continue
        if r.get("path") == ref[key]:
            same += 1
        else:
            differ.append(f"{key[0]} {key[1]}")
    return same, differ


def summarize(records: list[dict], timeout: float) -> list[dict]:
    """Per-family and overall rows: valid, solved, success %, median/p95 time, length, bad."""
    from arm.benchmark import median, percentile

    rows = []
    families = list(dict.fromkeys(r["family"] for r in records))
    for fam in [*families, "all"]:
        rs = [r for r in records if fam == "all" or r["family"] == fam]
        valid = [r for r in rs if r["valid"]]
        ok = [r for r in valid if r.get("status") == "ok" and r["time_s"] <= timeout]
        times = [r["time_s"] for r in ok]
        rows.append(
            {
                "family": fam,
                "problems": len(rs),
                "valid": len(valid),
                "solved": len(ok),
                "success_pct": 100.0 * len(ok) / len(valid) if valid else float("nan"),
                "median_ms": 1e3 * median(times) if times else float("nan"),
                "p95_ms": 1e3 * percentile(times, 95) if times else float("nan"),
                "median_length_rad": median([r["length"] for r in ok]) if ok else float("nan"),
                "direct": sum(1 for r in ok if r["direct"]),
                "in_collision": sum(1 for r in ok if r.get("recheck_hit")),
            }
        )
    return rows
