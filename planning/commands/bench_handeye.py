"""``harvest-arm bench handeye``: hand-eye calibration accuracy against OpenCV on synthetic
eye-in-hand data (moved out of :mod:`planning.commands.vision`, which keeps ``locate`` and
``calibrate``)."""

from __future__ import annotations

import argparse
import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from arm.errors import InvalidInput
from hand_eye.frames import rotation_angle
from planning.commands._common import add_json_flag, check_output_path, print_json, to_jsonable
from planning.commands.vision import _noise, _pair

if TYPE_CHECKING:
    from hand_eye.calibration import CalibrationOptions, NoiseModel


def register_bench(topics: argparse._SubParsersAction) -> None:
    """Add ``bench handeye``."""
    p = topics.add_parser(
        "handeye",
        help="hand-eye calibration accuracy vs OpenCV on synthetic eye-in-hand data",
        description="Random robot poses looking at a board; noise on board and robot poses; "
        "median and p95 rotation/translation error of X_TC per method.",
    )
    p.add_argument("--trials", type=int, default=100, help="seeded trials")
    p.add_argument("--poses", type=int, default=15, help="samples per trial")
    p.add_argument("--seed", type=int, default=0, help="first seed")
    p.add_argument("--roll-deg", type=float, default=45.0, help="max camera roll [deg]")
    p.add_argument("--cone-deg", type=float, default=35.0, help="max view angle off-normal [deg]")
    p.add_argument("--distance", default="0.3,0.6", help="camera-board distance LO,HI [m]")
    p.add_argument("--board-sigma", default="0.1,1.0", help="DEG,MM per axis")
    p.add_argument("--robot-sigma", default="0.02,0.1", help="DEG,MM per axis")
    p.add_argument(
        "--outliers", type=int, default=0, help="gross board-pose errors per trial (2 deg, 10 mm)"
    )
    p.add_argument(
        "--board-depth-factor",
        type=float,
        default=1.0,
        help="board translation noise along the optical axis / lateral (1: isotropic, the spec)",
    )
    p.add_argument("--out", default="bench_handeye.json", help="JSON result file")
    add_json_flag(p)
    p.set_defaults(run=run_bench_handeye)


def _errors(X: np.ndarray, X_true: np.ndarray) -> tuple[float, float]:
    """(rotation [deg], translation [mm]) error; rotation inf if X's block is not a rotation."""
    trans = 1000.0 * float(np.linalg.norm(X[:3, 3] - X_true[:3, 3]))
    R = X[:3, :3]
    if np.max(np.abs(R.T @ R - np.eye(3))) > 1e-6 or np.linalg.det(R) <= 0:
        return math.inf, trans
    return math.degrees(rotation_angle(R.T @ X_true[:3, :3])), trans


def _closed_form(fn: Any):
    from hand_eye.handeye_closed_form import motion_pairs

    return lambda scene: fn(*motion_pairs(scene.X_BT, scene.X_CM))


def _corrupt(scene: Any, count: int, rng: np.random.Generator) -> Any:
    """Replace ``count`` board poses with gross errors (2 deg and 10 mm off, random axes)."""
    from dataclasses import replace

    from hand_eye.calibration import perturb_pose

    X_CM = scene.X_CM.copy()
    for i in rng.choice(len(X_CM), size=count, replace=False):
        axis = rng.normal(size=(2, 3))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        X_CM[i] = perturb_pose(
            X_CM[i], np.concatenate([math.radians(2.0) * axis[0], 0.010 * axis[1]])
        )
    return replace(scene, X_CM=X_CM)


def run_bench_handeye(args: argparse.Namespace) -> int:
    from arm.benchmark import pin_to_one_core, write_json
    from hand_eye.calibration import CalibrationOptions

    check_output_path("--out", args.out)
    noise = _noise(args.board_sigma, args.robot_sigma, args.board_depth_factor)
    lo, hi = _pair("--distance", args.distance)
    if not 0 < lo < hi:
        raise InvalidInput("--distance", args.distance, "LO,HI [m] with 0 < LO < HI")
    core = pin_to_one_core()
    if args.trials < 1 or args.poses < 3 or not 0 <= args.outliers < args.poses:
        raise InvalidInput(
            "--trials/--poses/--outliers",
            (args.trials, args.poses, args.outliers),
            ">= 1 trial, >= 3 poses, 0 <= outliers < poses",
        )
    cv2 = _opencv()
    opts = CalibrationOptions(noise=noise)
    methods = _bench_methods(opts, cv2)
    errors, times, failures, bound = _bench_trials(args, methods, noise, (lo, hi))
    rows, table = _bench_rows(methods, errors, times, failures)
    crb_rms = 1000.0 * math.sqrt(sum(bound) / len(bound))
    degenerate = _degenerate_cases(methods, noise, opts)
    goal = _bench_goal(rows)
    payload = {
        "benchmark": "handeye",
        "config": {
            "trials": args.trials,
            "poses": args.poses,
            "seed": args.seed,
            "roll_deg": args.roll_deg,
            "cone_deg": args.cone_deg,
            "distance_m": [lo, hi],
            "outliers_per_trial": args.outliers,
            "board_depth_factor": args.board_depth_factor,
            "board_sigma_deg_mm": args.board_sigma,
            "robot_sigma_deg_mm": args.robot_sigma,
            "noise": "per-axis Gaussian; rotation exp([d]x) R on the left, translation added",
            "core": core,
        },
        "opencv": None if cv2 is None else cv2.__version__,
        "results": rows,
        "cramer_rao_rms_translation_mm": crb_rms,
        "degenerate_cases": degenerate,
        "goal": goal,
    }
    write_json(args.out, to_jsonable(payload))
    if args.json:
        print_json(payload)
        return 0
    _print_bench(table, crb_rms, degenerate, methods, cv2, goal, rows[0])
    print(f"wrote {args.out}")
    return 0


def _opencv():
    """OpenCV's module with its logging silenced, or None when it is not installed."""
    try:
        import cv2

        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    except ImportError:
        return None
    except AttributeError:  # an OpenCV build without the logging utilities
        pass
    return cv2


def _bench_methods(opts: CalibrationOptions, cv2) -> dict[str, Any]:
    """The hand-eye methods compared, by name: ours first, then OpenCV's when installed."""
    from hand_eye.calibration import calibrate
    from hand_eye.handeye_closed_form import dual_quaternion, park_martin, tsai_lenz

    methods: dict[str, Any] = {
        "ours joint (AX=ZB, whitened LSQ)": lambda s: calibrate(s.X_BT, s.X_CM, options=opts).X,
        "ours park_martin (all pairs)": _closed_form(park_martin),
        "ours tsai_lenz (all pairs)": _closed_form(tsai_lenz),
        "ours dual_quaternion (all pairs)": _closed_form(dual_quaternion),
    }
    if cv2 is not None:
        for name in ("TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS"):
            methods[f"opencv {name.lower()}"] = _opencv_method(cv2, name)
    return methods


def _bench_trials(
    args: argparse.Namespace, methods: dict[str, Any], noise: NoiseModel, distance: tuple
) -> tuple[dict, dict, dict, list]:
    """Every method on every seeded trial: (errors, times [s], failures) per method and the
    Cramer-Rao bound of each trial's translation variance [m^2]."""
    from hand_eye.calibration import cramer_rao_bound
    from hand_eye.synthetic import random_eye_in_hand

    errors: dict[str, list[tuple[float, float]]] = {m: [] for m in methods}
    times: dict[str, list[float]] = {m: [] for m in methods}
    failures: dict[str, int] = {m: 0 for m in methods}
    bound = []
    rng = np.random.default_rng(args.seed)
    for trial in range(args.trials):
        scene = random_eye_in_hand(
            args.poses,
            noise,
            seed=args.seed + trial,
            distance=distance,
            cone=math.radians(args.cone_deg),
            roll=math.radians(args.roll_deg),
        )
        if args.outliers:
            scene = _corrupt(scene, args.outliers, rng)
        crb = cramer_rao_bound(scene.X_BT_true, scene.X_CM_true, scene.X, scene.Z, noise=noise)
        bound.append(float(np.trace(crb[3:6, 3:6])))
        for name, fn in methods.items():
            start = time.perf_counter()
            try:
                X = fn(scene)
            except Exception:  # a peer that throws counts as a failure, like one returning NaN
                X = None
            times[name].append(time.perf_counter() - start)
            error = (math.inf, math.inf)
            if X is not None and np.all(np.isfinite(X)):
                error = _errors(X, scene.X)
            if math.isinf(error[0]):
                failures[name] += 1
                error = (math.inf, math.inf)
            errors[name].append(error)
    return errors, times, failures, bound


def _bench_rows(methods, errors, times, failures) -> tuple[list[dict], list[list]]:
    """Per method the medians, p95s and failures, as JSON rows and as table rows."""
    from arm.benchmark import median, percentile

    rows, table = [], []
    for name in methods:
        rot = [e[0] for e in errors[name]]
        trans = [e[1] for e in errors[name]]
        row = {
            "method": name,
            "median_rotation_deg": median(rot),
            "p95_rotation_deg": percentile(rot, 95),
            "median_translation_mm": median(trans),
            "p95_translation_mm": percentile(trans, 95),
            "rms_translation_mm": math.sqrt(sum(t * t for t in trans) / len(trans)),
            "median_time_ms": 1000.0 * median(times[name]),
            "failures": failures[name],
        }
        rows.append(row)
        table.append([name, *(row[k] for k in list(row)[1:])])
    return rows, table


def _bench_goal(rows: list[dict]) -> dict | None:
    """Ours against the best OpenCV method (goal: a 20% lower median translation error)."""
    ours = rows[0]["median_translation_mm"]
    cv_rows = [r for r in rows if r["method"].startswith("opencv")]
    if not cv_rows:
        return None
    best_cv = min(cv_rows, key=lambda r: r["median_translation_mm"])
    ratio = ours / best_cv["median_translation_mm"]
    return {
        "best_opencv": best_cv["method"],
        "best_opencv_median_translation_mm": best_cv["median_translation_mm"],
        "ours_median_translation_mm": ours,
        "reduction_percent": 100.0 * (1.0 - ratio),
        "target_reduction_percent": 20.0,
        "met": bool(ratio <= 0.8),
    }


def _print_bench(table, crb_rms, degenerate, methods, cv2, goal, ours_row) -> None:
    from arm.benchmark import format_table

    headers = [
        "method",
        "med rot deg",
        "p95 rot deg",
        "med trans mm",
        "p95 trans mm",
        "rms trans mm",
        "med time ms",
        "failures",
    ]
    print(format_table(headers, table))
    print(
        f"Cramer-Rao bound on the RMS translation error (no unbiased estimator does better): "
        f"{crb_rms:.3f} mm"
    )
    print("\ndegenerate input (X_TC cannot be determined): what each method returns")
    print(
        format_table(
            ["method", *degenerate],
            [[m, *(degenerate[k][m] for k in degenerate)] for m in methods],
        )
    )
    if cv2 is None:
        print("opencv not installed: peer skipped (pip install opencv-python-headless)")
    if goal:
        print(
            f"ours {ours_row['median_translation_mm']:.3f} mm vs best OpenCV "
            f"({goal['best_opencv']}) {goal['best_opencv_median_translation_mm']:.3f} mm median "
            f"translation error: {goal['reduction_percent']:.1f}% lower (goal >= 20%: "
            f"{'met' if goal['met'] else 'NOT met'})"
        )


def _degenerate_cases(
    methods: dict[str, Any], noise: NoiseModel, opts: CalibrationOptions
) -> dict[str, dict[str, str]]:
    """What every method returns on motions that cannot determine X (noisy, 8 poses)."""
    import logging
    import warnings
    from dataclasses import replace

    from hand_eye.calibration import calibrate
    from hand_eye.synthetic import degenerate_eye_in_hand

    logging.getLogger("hand_eye.calibration").setLevel(logging.ERROR)  # refusals are expected
    cases = {}
    for kind in ("pure_translation", "single_axis"):
        scene = degenerate_eye_in_hand(kind, 8, noise, seed=3)
        outcome = {}
        for name, fn in methods.items():
            if name.startswith("ours"):  # through calibrate(), the guarded API
                method = name.split()[1]
                result = calibrate(scene.X_BT, scene.X_CM, options=replace(opts, method=method))
                if not result.ok:
                    outcome[name] = "refused: degenerate"
                    continue
                X = result.X
            else:
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        with np.errstate(all="ignore"):
                            X = fn(scene)
                except Exception as error:  # noqa: BLE001 - report whatever the peer does
                    outcome[name] = f"raised {type(error).__name__}"
                    continue
            if X is None or not np.all(np.isfinite(X)):
                outcome[name] = "NaN"
                continue
            rot, trans = _errors(X, scene.X)
            shape = "not a rotation, " if math.isinf(rot) else ""
            outcome[name] = f"silent, {shape}{trans:.3g} mm off"
        cases[kind] = outcome
    return cases


def _opencv_method(cv2: Any, name: str):
    flag = getattr(cv2, f"CALIB_HAND_EYE_{name}")

    def solve(scene: Any) -> np.ndarray:
        R, t = cv2.calibrateHandEye(
            list(scene.X_BT[:, :3, :3]),
            list(scene.X_BT[:, :3, 3].reshape(-1, 3, 1)),
            list(scene.X_CM[:, :3, :3]),
            list(scene.X_CM[:, :3, 3].reshape(-1, 3, 1)),
            method=flag,
        )
        X = np.eye(4)
        X[:3, :3] = R
        X[:3, 3] = np.asarray(t).reshape(3)
        return X

    return solve
