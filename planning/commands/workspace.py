"""``workspace``: Monte Carlo workspace report of one or more arms (``bench workspace`` is
:mod:`planning.commands.bench_workspace`)."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from arm.errors import InvalidInput
from arm.io.sizes import MAX_PLACE_CELLS, MAX_SPOT_CHECK, MAX_WORKSPACE_SAMPLES, MAX_ZONE_POINTS
from planning.commands._common import add_json_flag, check_output_path, print_json

if TYPE_CHECKING:
    from arm.workspace.report import ReportOptions
    from arm.workspace.zone import FruitZone

log = logging.getLogger(__name__)

ZONE_HELP = (
    "fruit zone: 'cylinder[:R_IN,R_OUT,Z_LO,Z_HI[,TRUNK_X,TRUNK_Y]]' (default 1,2,1,2: the "
    "apple study's 1-2 m from the trunk, 1-2 m above ground), 'box:X0,Y0,Z0,X1,Y1,Z1', or a "
    "scene YAML (its fruit centres; base frame)"
)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``workspace``."""
    p = subparsers.add_parser(
        "workspace",
        help="Monte Carlo workspace, reachability map, orchard coverage and base placement",
        description="Sample joint space, bin the TCP, and write DIR/report.md, report.html, "
        "workspace.json and PNG figures. Several arms give a side-by-side comparison.",
    )
    p.add_argument("arms", nargs="+", metavar="ARM", help="shipped name, spec YAML or URDF")
    p.add_argument(
        "--samples",
        default="4M",
        help="binned samples per arm (e.g. 100000, 1M; default 4M: 500 k FK evaluations, each "
        "binned at 8 rotations about joint 1 when it turns a full turn; at most "
        f"{MAX_WORKSPACE_SAMPLES // 1_000_000}M)",
    )
    p.add_argument("--seed", default="0", help="random seed (default 0)")
    p.add_argument("--voxel", default="0.05", help="occupancy voxel [m] (default 0.05)")
    p.add_argument("--ri-voxel", default="0.1", help="reachability-map voxel [m] (default 0.1)")
    p.add_argument("--directions", default="100", help="approach directions (default 100)")
    p.add_argument("--frame", default="tcp", help="point analysed: tcp (default) or flange")
    p.add_argument("--zone", default="cylinder", help=ZONE_HELP)
    p.add_argument(
        "--zone-spacing",
        default="0.1",
        help=f"zone sample spacing [m] (at most {MAX_ZONE_POINTS:,} zone points)",
    )
    p.add_argument(
        "--approach",
        default=None,
        help="picking direction: trunk, outward or X,Y,Z (default trunk; outward for scenes)",
    )
    p.add_argument("--cone", default="30", help="picking cone half-angle [deg] (default 30)")
    p.add_argument(
        "--base",
        default=None,
        help="arm base in the world: X,Y,Z[,YAW_DEG] [m, deg] (default 2.1,0,1,180; "
        "identity for a scene zone)",
    )
    p.add_argument("--place", action="store_true", help="search the best base position and yaw")
    p.add_argument(
        "--place-step",
        default="0.2",
        help="base search map step [m] (best refined 4x finer; at most "
        f"{MAX_PLACE_CELLS:,} base positions)",
    )
    p.add_argument("--place-height", default=None, help="base height for the search [m]")
    p.add_argument(
        "--spot-check",
        default="40",
        help=f"voxels in the IK spot check (0: skip; at most {MAX_SPOT_CHECK:,})",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--out", required=True, help="output folder")
    add_json_flag(p)
    p.set_defaults(run=run_workspace)


def parse_count(field: str, text: str, minimum: int = 1, maximum: int | None = None) -> int:
    """An integer from ``100000``, ``100k``, ``1M`` or ``1e6``; InvalidInput outside
    [``minimum``, ``maximum``]."""
    t = str(text).strip()
    scale = 1
    if t[-1:] in ("k", "K", "m", "M"):
        scale = 1000 if t[-1] in "kK" else 1_000_000
        t = t[:-1]
    try:
        value = float(t) * scale
    except ValueError:
        raise InvalidInput(field, text, f"an integer >= {minimum}") from None
    if not np.isfinite(value) or value != int(value) or value < minimum:
        raise InvalidInput(field, text, f"an integer >= {minimum}")
    if maximum is not None and value > maximum:
        raise InvalidInput(field, text, f"an integer in [{minimum:,}, {maximum:,}]")
    return int(value)


def parse_float(field: str, text: str, *, positive: bool = False) -> float:
    """A finite float (positive when asked) or InvalidInput naming ``field``."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise InvalidInput(field, text, "a number") from None
    if not np.isfinite(value) or (positive and value <= 0):
        raise InvalidInput(field, text, "a positive number" if positive else "a finite number")
    return value


def parse_numbers(field: str, text: str, counts: tuple[int, ...]) -> list[float]:
    """Comma-separated numbers, as many as one of ``counts``."""
    parts = [p for p in str(text).replace(" ", "").split(",") if p]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InvalidInput(field, text, "comma-separated numbers") from None
    if len(values) not in counts or not all(np.isfinite(values)):
        want = " or ".join(str(c) for c in counts)
        raise InvalidInput(field, text, f"{want} comma-separated finite numbers")
    return values


def _approach(text: str | None, default: str):
    if text is None:
        return default
    if text in ("trunk", "outward"):
        return text
    return np.array(parse_numbers("--approach", text, (3,)))


def _scene_points(path: Path) -> np.ndarray:
    from planning.scene import load_scene  # noqa: PLC0415 - only for scene zones

    scene = load_scene(path)
    if not scene.fruits:
        raise InvalidInput("--zone", str(path), "a scene with at least one fruit")
    return np.array([f.center for f in scene.fruits])


def build_zone(args: argparse.Namespace) -> tuple[FruitZone, bool]:
    """The fruit zone and whether it came from a scene (base frame)."""
    from arm.workspace.zone import box_zone, cylinder_shell_zone, points_zone  # noqa: PLC0415

    spacing = parse_float("--zone-spacing", args.zone_spacing, positive=True)
    text = str(args.zone)
    kind, _, rest = text.partition(":")
    if kind == "cylinder":
        values = parse_numbers("--zone", rest, (4, 6)) if rest else [1.0, 2.0, 1.0, 2.0]
        trunk = tuple(values[4:6]) if len(values) == 6 else (0.0, 0.0)
        return cylinder_shell_zone(
            r_in=values[0],
            r_out=values[1],
            z_lo=values[2],
            z_hi=values[3],
            trunk_xy=trunk,
            spacing=spacing,
            approach=_approach(args.approach, "trunk"),
        ), False
    if kind == "box":
        v = parse_numbers("--zone", rest, (6,))
        return box_zone(
            v[:3], v[3:], spacing=spacing, approach=_approach(args.approach, "trunk")
        ), False
    path = Path(text[6:] if text.startswith("scene:") else text)
    if path.suffix.lower() in (".yaml", ".yml"):
        if not path.exists():
            raise InvalidInput("--zone", text, "an existing scene file (no such file)")
        return points_zone(
            _scene_points(path), approach=_approach(args.approach, "outward"), source=str(path)
        ), True
    raise InvalidInput(
        "--zone", text, "cylinder[:R_IN,R_OUT,Z_LO,Z_HI[,X,Y]], box:X0,Y0,Z0,X1,Y1,Z1 or a scene"
    )


def build_options(args: argparse.Namespace) -> ReportOptions:
    """ReportOptions from the flags (every value validated, InvalidInput naming the flag)."""
    from arm.workspace import WorkspaceOptions  # noqa: PLC0415
    from arm.workspace.coverage import PlacementOptions, base_pose  # noqa: PLC0415
    from arm.workspace.report import DEFAULT_X_WB, ReportOptions  # noqa: PLC0415

    samples = parse_count("--samples", args.samples, maximum=MAX_WORKSPACE_SAMPLES)
    directions = parse_count("--directions", args.directions, 2)
    ws = WorkspaceOptions(
        samples=samples,
        seed=parse_count("--seed", args.seed, 0),
        voxel=parse_float("--voxel", args.voxel, positive=True),
        ri_voxel=parse_float("--ri-voxel", args.ri_voxel, positive=True),
        directions=directions,
        frame=args.frame,
        progress=True,
    )
    try:
        zone, from_scene = build_zone(args)
    except InvalidInput as error:
        raise error.renamed("zone spacing", "--zone-spacing") from None
    if args.base is not None:
        v = parse_numbers("--base", args.base, (3, 4))
        X_WB = base_pose(v[0], v[1], v[2], np.radians(v[3] if len(v) == 4 else 0.0))
    else:
        X_WB = np.eye(4) if from_scene else DEFAULT_X_WB.copy()
    cone = np.radians(parse_float("--cone", args.cone, positive=True))
    if cone > np.pi:
        raise InvalidInput("--cone", args.cone, "a half-angle in (0, 180] deg")
    place = None
    if args.place:
        height = (
            parse_float("--place-height", args.place_height)
            if args.place_height is not None
            else float(X_WB[2, 3])
        )
        place = PlacementOptions(
            height=height,
            step=parse_float("--place-step", args.place_step, positive=True),
            cone=cone,
        )
    return ReportOptions(
        workspace=ws,
        zone=zone,
        X_WB=X_WB,
        cone=cone,
        place=place,
        spot_check_voxels=parse_count("--spot-check", args.spot_check, 0, MAX_SPOT_CHECK),
        plots=not args.no_plots,
    )


def _check_place_cells(arm, zone, step: float) -> None:
    """Refuse a base search of more than ``MAX_PLACE_CELLS`` positions before sampling: the
    search spans the zone plus the arm's reach, bounded here by the sum of its link offsets."""
    m = arm.model
    reach = sum(float(np.linalg.norm(m.jointPlacements[j].translation)) for j in range(m.njoints))
    flange = m.frames[m.getFrameId(arm.flange_frame)]
    reach += float(np.linalg.norm(flange.placement.translation) + np.linalg.norm(arm.X_FT[:3, 3]))
    span = np.ptp(zone.points_W[:, :2], axis=0) + 2 * reach
    cells = float(np.prod(np.floor(span / step) + 1))
    if cells > MAX_PLACE_CELLS:
        raise InvalidInput(
            "--place-step", step, f"a step giving at most {MAX_PLACE_CELLS:,} base positions "
            f"(this zone and arm: about {cells:,.0f})"
        )  # fmt: skip


def run_workspace(args: argparse.Namespace) -> int:
    from arm.model import load_arm  # noqa: PLC0415
    from arm.workspace.report import write_report  # noqa: PLC0415

    zone_file = args.zone if Path(str(args.zone)).is_file() else None
    inputs = [("ARM", a) for a in args.arms] + [("--zone", zone_file)]
    check_output_path("--out", args.out, folder=True, inputs=inputs)
    options = build_options(args)
    from planning.commands._progress import stage_printer  # noqa: PLC0415

    arms = [load_arm(a) for a in args.arms]
    if options.place is not None:
        for arm in arms:
            _check_place_cells(arm, options.zone, options.place.step)
    result = write_report(arms, args.out, options, progress=stage_printer("workspace"))
    if args.json:
        print_json(result.summary)
        return 0
    for a in result.summary["arms"]:
        e, c = a["extents"], a["coverage"]
        print(
            f"{a['name']}: {a['sampling']['frame'].split()[0]} at most "
            f"{e['distance_from_base_origin_m'][1]:.3f} m from the base origin (sampled), "
            f"x {e['min_m'][0]:+.3f}..{e['max_m'][0]:+.3f}, "
            f"y {e['min_m'][1]:+.3f}..{e['max_m'][1]:+.3f}, "
            f"z {e['min_m'][2]:+.3f}..{e['max_m'][2]:+.3f} m, "
            f"volume {a['volume']['voxel_volume_m3']:.3f} m^3 (hull "
            f"{a['volume']['convex_hull_m3']:.3f}), mean reachability index "
            f"{a['reachability']['index_mean']:.2f}, zone reachable {c['reachable_fraction']:.1%}"
            f" ({c['reachable_in_cone_fraction']:.1%} in cone)"
        )
        if "placement" in a:
            b = a["placement"]["best"]
            xyz = ", ".join(f"{v:+.2f}" for v in b["base"]["xyz_m"])
            print(
                f"  best base ({xyz}) m, yaw {b['base']['yaw_deg']:.0f} deg: "
                f"{b['reachable_fraction']:.1%} reachable, {b['reachable_in_cone_fraction']:.1%}"
                " in cone"
            )
    print(f"wrote {result.out_dir}/report.md, report.html, workspace.json "
          f"({result.summary['seconds']:.2f} s)")  # fmt: skip
    return 0
