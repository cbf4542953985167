"""``locate`` and ``calibrate``: the camera side from the command line (``bench handeye`` is
:mod:`planning.commands.bench_handeye`).

The eye-in-hand tool pose at capture comes from the arm model: ``X_BT = load_arm(ARM).fk(q)``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from arm.errors import FileFormatError, HarvestArmError, InvalidInput
from arm.io.read import load_json, load_yaml
from arm.io.sizes import MAX_CALIBRATION_SAMPLES, MAX_DETECTIONS, file_limit
from arm.io.write import write_text
from hand_eye.frames import quat_from_rotation, rpy_from_rotation
from hand_eye.locate import DEPTH_RANGES, LocateOptions, locate
from planning.commands._common import (
    add_json_flag,
    check_joint_limits,
    check_output_path,
    print_json,
    to_jsonable,
)

if TYPE_CHECKING:
    from hand_eye.calibration import NoiseModel


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``locate`` and ``calibrate``."""
    p = subparsers.add_parser(
        "locate",
        help="detections (pixels + depth or stereo boxes) -> fruit targets in the base frame",
        description="Every detection is printed once: kept (with its base-frame point) or "
        "dropped (with the reason). Targets JSON goes to --out.",
    )
    p.add_argument(
        "detections",
        help=f"detections JSON (DESIGN.md; at most {file_limit('detections')}, "
        f"{MAX_DETECTIONS:,} detections)",
    )
    p.add_argument("--out", required=True, help="targets JSON to write")
    p.add_argument("--arm", help="arm (name, spec or URDF) for X_BT = fk(q) of eye-in-hand mounts")
    p.add_argument("--min-confidence", type=float, default=0.0, help="drop below this confidence")
    p.add_argument("--classes", help="comma-separated classes to keep (default: all)")
    p.add_argument("--known-classes", help="comma-separated label set; others are unknown")
    p.add_argument("--depth-range", help="LO,HI [m]: drop points whose depth is outside")
    p.add_argument(
        "--camera-model", choices=sorted(DEPTH_RANGES), help="use this camera's depth range"
    )
    p.add_argument("--dedup-mm", type=float, default=20.0, help="merge radius [mm] (0: off)")
    p.add_argument("--pixel-sigma", type=float, default=1.0, help="pixel uncertainty [px]")
    p.add_argument("--disparity-sigma", type=float, default=0.5, help="disparity sigma [px]")
    p.add_argument("--depth-sigma-mm", type=float, default=2.0, help="depth sigma at 0 m [mm]")
    p.add_argument(
        "--calibration",
        help="calibrate's output file: its X_TC / X_BC and sigma replace the mount's",
    )
    p.add_argument(
        "--camera-info",
        metavar="YAML",
        help="ROS camera_info YAML: its intrinsics (and a stereo pair's baseline) replace the "
        "detections file's camera",
    )
    p.add_argument(
        "--surface-to-centre",
        action="store_true",
        help="the measured point is the fruit's front surface: move it one radius deeper",
    )
    add_json_flag(p)
    p.set_defaults(run=run_locate)

    p = subparsers.add_parser(
        "calibrate",
        help="hand-eye calibration from robot poses and board poses",
        description="Solves X_TC (eye-in-hand) or X_BC (eye-to-hand); prints the transform, "
        "per-sample residuals and a quality verdict; writes --out unless degenerate.",
    )
    p.add_argument(
        "samples",
        help=f"calibration samples JSON (DESIGN.md; at most "
        f"{file_limit('calibration samples')}, {MAX_CALIBRATION_SAMPLES:,} samples)",
    )
    p.add_argument("--out", required=True, help="calibration JSON to write")
    p.add_argument("--arm", help="arm for samples that give q instead of X_BT")
    p.add_argument(
        "--method",
        default="joint",
        choices=["joint", "park_martin", "tsai_lenz", "dual_quaternion"],
    )
    p.add_argument("--no-outliers", action="store_true", help="keep every sample")
    p.add_argument(
        "--board-sigma", default="0.1,1.0", help="board pose noise: DEG,MM per axis (0.1,1.0)"
    )
    p.add_argument(
        "--robot-sigma", default="0.02,0.1", help="tool pose noise: DEG,MM per axis (0.02,0.1)"
    )
    p.add_argument(
        "--board-depth-factor",
        type=float,
        default=1.0,
        help="board translation noise along the optical axis / lateral (same mean variance)",
    )
    add_json_flag(p)
    p.set_defaults(run=run_calibrate)


# ---------------------------------------------------------------------------------------------


def _image_reader(folder: Path):
    """``(name, scale) -> array * scale`` for PNG images named relative to ``folder`` (the
    detections file's); each file is read once. Unreadable images drop their detection."""
    cache: dict[str, np.ndarray] = {}

    def read(name: str, scale: float) -> np.ndarray:
        from PIL import Image

        if name not in cache:
            path = folder / name
            try:
                with Image.open(path) as image:
                    cache[name] = np.asarray(image)
            except (OSError, ValueError) as error:
                raise InvalidInput("depth_image", str(path), f"a readable PNG ({error})") from None
            if cache[name].ndim != 2:
                raise InvalidInput("depth_image", str(path), "a single-channel image")
        return cache[name].astype(float) * scale

    return read


def _read_yaml(path: str, what: str = "camera_info") -> Any:
    return load_yaml(path, what, expected="a YAML document")


def _read_json(path: str, what: str) -> Any:
    return load_json(path, what, expected="a JSON document")


def _pair(flag: str, text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise InvalidInput(flag, text, "two comma-separated numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0 or hi < 0:
        raise InvalidInput(flag, text, "two finite numbers >= 0")
    return lo, hi


def _names(text: str | None, flag: str = "--classes") -> tuple[str, ...] | None:
    if text is None:
        return None
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    if not names:
        raise InvalidInput(flag, text, "one or more comma-separated class names")
    return names


def _tool_pose(arm_name: str | None):
    if arm_name is None:
        return None
    from arm.model import load_arm

    arm = load_arm(arm_name)

    def tool_pose(q: np.ndarray) -> np.ndarray:
        """X_BT at the capture joint vector ``q`` [rad]; InvalidInput ``q`` outside the limits."""
        q = arm.check_q(q)
        check_joint_limits("q", q, arm.limits.lower, arm.limits.upper, False, "convert to rad")
        return arm.fk(q)

    return tool_pose


def _apply_calibration(document: Any, path: str) -> None:
    calibration = _read_json(path, "calibration")
    if not isinstance(calibration, dict) or not isinstance(document, dict):
        raise FileFormatError(path, type(calibration).__name__, "a calibration JSON object")
    mount = document.get("mount")
    if not isinstance(mount, dict):
        raise InvalidInput("mount", mount, "a mapping with type eye_in_hand or eye_to_hand")
    key = "X_TC" if mount.get("type") == "eye_in_hand" else "X_BC"
    if calibration.get(key) is None:
        other = {"X_TC": "X_BC", "X_BC": "X_TC"}[key]
        found = (
            f"an {calibration.get('mount', '?')} calibration ({other})"
            if other in calibration
            else None
        )
        raise FileFormatError(
            f"{path}: {key}", found, f"{key}: the detections' mount is {mount.get('type')}"
        )
    mount[key] = calibration[key]
    if isinstance(calibration.get("sigma"), dict):
        mount["sigma"] = calibration["sigma"]


def run_locate(args: argparse.Namespace) -> int:
    inputs = [("detections", args.detections), ("--calibration", args.calibration)]
    check_output_path("--out", args.out, inputs=[*inputs, ("--arm", args.arm)])
    document = _read_json(args.detections, "detections")
    if args.calibration:
        _apply_calibration(document, args.calibration)
    if args.camera_info:
        from hand_eye.camera_info import camera_from_info

        camera = camera_from_info(_read_yaml(args.camera_info), args.camera_info)
        if isinstance(document.get("camera"), dict) and "baseline" not in camera:
            camera.setdefault("baseline", document["camera"].get("baseline"))
        document["camera"] = {k: v for k, v in camera.items() if v is not None}
    depth_range = (0.0, math.inf)
    if args.camera_model:
        depth_range = DEPTH_RANGES[args.camera_model]
    if args.depth_range:
        depth_range = _pair("--depth-range", args.depth_range)
        if not depth_range[0] < depth_range[1]:
            raise InvalidInput("--depth-range", args.depth_range, "LO,HI [m] with LO < HI")
    if not 0 <= args.min_confidence <= 1:
        raise InvalidInput("--min-confidence", args.min_confidence, "a confidence in [0, 1]")
    for flag, value in (
        ("--min-confidence", args.min_confidence),
        ("--dedup-mm", args.dedup_mm),
        ("--pixel-sigma", args.pixel_sigma),
        ("--disparity-sigma", args.disparity_sigma),
        ("--depth-sigma-mm", args.depth_sigma_mm),
    ):
        if not (math.isfinite(value) and value >= 0):
            raise InvalidInput(flag, value, "a finite number >= 0")
    options = LocateOptions(
        min_confidence=args.min_confidence,
        classes=_names(args.classes),
        known_classes=_names(args.known_classes, "--known-classes"),
        depth_range=depth_range,
        dedup_radius=args.dedup_mm / 1000.0,
        pixel_sigma=args.pixel_sigma,
        disparity_sigma=args.disparity_sigma,
        depth_sigma=args.depth_sigma_mm / 1000.0,
        surface_to_centre=args.surface_to_centre,
        depth_images=_image_reader(Path(args.detections).parent),
    )
    result = locate(document, tool_pose=_tool_pose(args.arm), options=options)
    targets = result.targets_document()
    out = write_text(args.out, json.dumps(to_jsonable(targets), indent=2) + "\n")
    if args.json:
        print_json(targets)
        return 0
    for record in result.records:
        if record.status == "kept":
            p = record.fruit["center"]
            sigma = 1000 * math.sqrt(max(np.linalg.eigvalsh(record.fruit["covariance"])))
            print(
                f"kept     {record.id:12s} {record.cls:12s} conf {record.confidence:.2f}  "
                f"p_B [{p[0]:+.4f}, {p[1]:+.4f}, {p[2]:+.4f}] m  sigma {sigma:.1f} mm  "
                f"({record.reason})"
            )
        else:
            print(f"dropped  {record.id:12s} {record.reason}")
    summary = targets["summary"]
    print(f"{summary['kept']} kept, {summary['dropped']} dropped -> {out}")
    return 0


def _noise(board: str, robot: str, depth_factor: float = 1.0) -> NoiseModel:
    """The noise model from the DEG,MM flags; ``depth_factor`` makes the board translation
    noise along the optical axis that many times the lateral one, keeping the mean per-axis
    variance equal to the flag's (so the total noise energy is unchanged)."""
    b_deg, b_mm = _pair("--board-sigma", board)
    r_deg, r_mm = _pair("--robot-sigma", robot)
    if not (math.isfinite(depth_factor) and depth_factor > 0):
        raise InvalidInput("--board-depth-factor", depth_factor, "a positive factor")
    from hand_eye.calibration import NoiseModel

    lateral = b_mm / 1000.0 * math.sqrt(3.0 / (2.0 + depth_factor**2))
    board_t = (lateral, lateral, depth_factor * lateral) if depth_factor != 1.0 else b_mm / 1e3
    return NoiseModel(
        board_rotation=math.radians(b_deg),
        board_translation=board_t,
        robot_rotation=math.radians(r_deg),
        robot_translation=r_mm / 1000.0,
    )


def run_calibrate(args: argparse.Namespace) -> int:
    check_output_path("--out", args.out, inputs=[("samples", args.samples), ("--arm", args.arm)])
    from hand_eye.calibration import CalibrationOptions, calibrate_document

    document = _read_json(args.samples, "calibration samples")
    options = CalibrationOptions(
        method=args.method,
        noise=_noise(args.board_sigma, args.robot_sigma, args.board_depth_factor),
        reject_outliers=not args.no_outliers,
    )
    result = calibrate_document(document, tool_pose=_tool_pose(args.arm), options=options)
    payload = result.to_dict()
    if result.ok:
        write_text(args.out, json.dumps(to_jsonable(payload), indent=2) + "\n")
    if args.json:
        print_json(payload)
    else:
        _print_calibration(result, payload)
    if not result.ok:
        raise HarvestArmError(
            "calibration degenerate, nothing written: " + "; ".join(result.warnings[:1])
        )
    if not args.json:
        print(f"wrote {args.out}")
    return 0


def _print_calibration(result: Any, payload: dict[str, Any]) -> None:
    x_name, _ = result.names
    print(f"mount {result.mount}   method {result.method}   verdict {result.verdict.upper()}")
    if result.X is not None:
        X = result.X
        rpy = np.degrees(rpy_from_rotation(X[:3, :3]))
        quat = quat_from_rotation(X[:3, :3])
        print(f"{x_name}:")
        for row in X:
            print("  [" + ", ".join(f"{v:+.6f}" for v in row) + "]")
        print(f"  xyz [m]   {X[0, 3]:+.5f} {X[1, 3]:+.5f} {X[2, 3]:+.5f}")
        print(f"  rpy [deg] {rpy[0]:+.4f} {rpy[1]:+.4f} {rpy[2]:+.4f}")
        print("  quat (x, y, z, w) " + " ".join(f"{v:+.6f}" for v in quat))
        print(
            f"  1-sigma: rotation {payload['sigma']['rotation_deg']:.4f} deg, "
            f"translation {payload['sigma']['translation_mm']:.3f} mm"
        )
        print(
            f"  rms residual: rotation {payload['rms']['rotation_deg']:.4f} deg, "
            f"translation {payload['rms']['translation_mm']:.3f} mm"
        )
    if result.residuals:
        print("sample  rot [deg]  trans [mm]  normalized  status")
        for r in result.residuals:
            status = "inlier" if r.inlier else "OUTLIER"
            print(
                f"{r.index:6d}  {r.rotation_deg:9.4f}  {r.translation_mm:10.3f}  "
                f"{r.normalized:10.2f}  {status}"
            )
    for warning in result.warnings:
        print(f"warning: {warning}")
