"""``arms``, ``fk``, ``ik``, ``urdf``: the arm model from the command line (``bench kinematics``
is :mod:`planning.commands.bench_kinematics`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from arm.errors import InvalidInput
from arm.spec import load_spec
from arm.transforms import rotation_from_rotvec, rotvec_from_rotation
from arm.urdf import write_urdf
from planning.commands._common import (
    add_json_flag,
    check_joint_limits,
    check_output_path,
    parse_joint_vector,
    print_json,
)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the kinematics subcommands."""
    p = subparsers.add_parser("arms", help="list the shipped arms")
    add_json_flag(p)
    p.set_defaults(run=run_arms)

    p = subparsers.add_parser("fk", help="forward kinematics: pose of the TCP (or a frame)")
    p.add_argument("arm", help="shipped name, spec YAML or URDF")
    p.add_argument("q", nargs=6, metavar="Q", help="joint values [rad, or deg with --deg]")
    p.add_argument("--deg", action="store_true", help="joint values are in degrees")
    p.add_argument("--frame", default="tcp", help="frame to report (default tcp)")
    add_json_flag(p)
    p.set_defaults(run=run_fk)

    p = subparsers.add_parser(
        "ik",
        help="inverse kinematics: every joint solution for a TCP pose",
        description="All IK solutions (analytic for UR-type arms, numeric otherwise), sorted "
        "by distance to --ref. Exits 1 with one line when the pose has no solution.",
    )
    p.add_argument("arm", help="shipped name, spec YAML or URDF")
    for name in ("x", "y", "z"):
        p.add_argument(name, metavar=name.upper(), help="TCP position [m]")
    for name in ("rx", "ry", "rz"):
        p.add_argument(name, metavar=name.upper(), help="rotation vector [rad, deg with --deg]")
    p.add_argument("--deg", action="store_true", help="rotation vector and --ref in degrees")
    p.add_argument(
        "--ref", default=None, help="reference joint vector 'q1,...,q6' [rad, deg with --deg]"
    )
    p.add_argument("--frame", default="tcp", choices=["tcp", "flange"], help="target frame")
    p.add_argument("--solver", default="auto", choices=["auto", "analytic", "numeric"])
    p.add_argument("--seed", type=int, default=0, help="seed of the numeric solver")
    add_json_flag(p)
    p.set_defaults(run=run_ik)

    p = subparsers.add_parser("urdf", help="write the URDF generated from an arm spec")
    p.add_argument("arm", help="shipped name or spec YAML")
    p.add_argument("-o", "--out", required=True, help="output URDF path")
    p.set_defaults(run=run_urdf)


def run_arms(args: argparse.Namespace) -> int:
    from arm.ik.geometry import ur_geometry
    from arm.model import URDF_DIR, load_arm, shipped_arms

    rows = []
    for name in shipped_arms():
        spec = load_spec(URDF_DIR / f"{name}.yaml")
        reach = sum(abs(j.a) for j in spec.joints) + abs(spec.joints[3].d)
        analytic = ur_geometry(load_arm(spec))[0] is not None
        rows.append(
            {
                "name": name,
                "convention": spec.convention,
                "spec": str(URDF_DIR / f"{name}.yaml"),
                "max_velocity_rad_s": spec.limits.velocity.tolist(),
                "reach_m_approx": round(reach, 4),
                "reach_measures": "DH sum |a| + |d4|: flange from the shoulder, arm stretched, "
                "no tool (`workspace` samples the TCP's distance from the base origin)",
                "ik": "analytic" if analytic else "numeric",
            }
        )
    if args.json:
        print_json({"arms": rows})
    else:
        for row in rows:
            print(
                f"{row['name']:10s} {row['convention']:9s} reach ~{row['reach_m_approx']} m "
                "(DH |a| + |d4|, no tool)"
                f"  ik: {row['ik']}"
            )
    return 0


def run_fk(args: argparse.Namespace) -> int:
    from arm.model import load_arm

    arm = load_arm(args.arm)
    q = parse_joint_vector("Q", args.q, arm.dof, args.deg)
    check_joint_limits("Q", q, arm.limits.lower, arm.limits.upper, args.deg)
    frame = args.frame
    if frame == "tcp" and np.allclose(arm.X_FT, np.eye(4)):
        frame_name = "flange"
    else:
        frame_name = frame
    X = arm.fk(q, frame)
    if args.json:
        print_json({"frame": frame_name, "matrix": X})
        return 0
    p, r = X[:3, 3], rotvec_from_rotation(X[:3, :3])
    print(f"X_B{frame_name} at q = {np.round(q, 6).tolist()} rad")
    print(f"  position [m]:        {p[0]: .6f} {p[1]: .6f} {p[2]: .6f}")
    print(f"  rotation vector [rad]: {r[0]: .6f} {r[1]: .6f} {r[2]: .6f}")
    np.savetxt(sys.stdout, X, fmt="% .6f")
    return 0


def _parse_pose(values: list[str], degrees: bool) -> np.ndarray:
    try:
        numbers = np.array([float(v) for v in values])
    except ValueError:
        raise InvalidInput("pose", " ".join(values), "6 numbers X Y Z RX RY RZ") from None
    if not np.all(np.isfinite(numbers)):
        raise InvalidInput("pose", " ".join(values), "6 finite numbers X Y Z RX RY RZ")
    angle = float(np.linalg.norm(numbers[3:]))
    if not degrees and angle > 2 * np.pi + 1e-9:
        raise InvalidInput(
            "RX RY RZ",
            " ".join(values[3:]),
            f"a rotation vector [rad] of norm <= 2 pi (norm {angle:.4g}: degrees? add --deg)",
        )
    rotvec = np.radians(numbers[3:]) if degrees else numbers[3:]
    X = np.eye(4)
    X[:3, :3] = rotation_from_rotvec(rotvec)
    X[:3, 3] = numbers[:3]
    return X


def run_ik(args: argparse.Namespace) -> int:
    from arm.ik import ik  # compiled kernels: import only when needed
    from arm.model import load_arm

    if args.seed < 0:
        raise InvalidInput("--seed", args.seed, "an integer >= 0")
    arm = load_arm(args.arm)
    X_BT = _parse_pose([args.x, args.y, args.z, args.rx, args.ry, args.rz], args.deg)
    q_ref = None
    if args.ref is not None:
        q_ref = parse_joint_vector("--ref", args.ref, arm.dof, args.deg)
        check_joint_limits("--ref", q_ref, arm.limits.lower, arm.limits.upper, args.deg)
    result = ik(arm, X_BT, q_ref, seed=args.seed, solver=args.solver, frame=args.frame)
    if not result.ok:
        print(f"error: {result.reason}", file=sys.stderr)
        return 1
    if args.json:
        print_json({"solver": result.solver, "solutions": result.solutions})
        return 0
    unit = "deg" if args.deg else "rad"
    shown = np.degrees(result.solutions) if args.deg else result.solutions
    print(
        f"{len(result)} solution(s) ({result.solver} solver) [{unit}], nearest the reference first:"
    )
    for row in shown:
        print("  " + " ".join(f"{v: .6f}" for v in row))
    return 0


def run_urdf(args: argparse.Namespace) -> int:
    from arm.model import load_arm

    check_output_path("--out", args.out, inputs=[("arm", args.arm)])
    arm = load_arm(args.arm)
    if arm.spec is None:
        raise InvalidInput("arm", args.arm, "a shipped name or spec YAML (this is already a URDF)")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    path = write_urdf(arm.spec, args.out)
    print(f"wrote {path}")
    return 0
