"""``harvest-arm warmup``: compile every numba kernel once, so no later command waits for it.

It runs the real code paths on small inputs (a 4-fruit demo without plots, a small workspace,
numeric IK, a mesh cover, pair tables are built by the demo's checker when it needs them) in
a temporary folder; numba caches what they compile beside the sources (or in
``NUMBA_CACHE_DIR``). A second run finds everything cached and takes a few seconds.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

from planning.commands._common import add_json_flag, print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``warmup``."""
    p = subparsers.add_parser(
        "warmup",
        help="compile every numba kernel once (first use on a machine; cached after that)",
        description="Runs a small demo, a small workspace analysis, numeric IK and a mesh "
        "cover in a temporary folder so that numba compiles (and caches) every kernel now "
        "rather than during the first real command.",
    )
    add_json_flag(p)
    p.set_defaults(run=run_warmup)


def _steps():
    """(name, function) pairs; each runs one family of kernels on small inputs."""

    def demo(folder: Path) -> None:
        from planning.cli import run

        with contextlib.redirect_stdout(io.StringIO()):
            argv = ["demo", "--out", str(folder / "demo"), "--fruits", "4", "--no-plots", "--json"]
            code = run(argv)
        if code != 0:
            raise RuntimeError(f"warmup demo exited {code}")

    def kinematics(folder: Path) -> None:
        import numpy as np

        from arm.ik import ik
        from arm.kinematics import fk_batch, fk_positions
        from arm.model import load_arm

        arm = load_arm("ur5e")
        Q = np.random.default_rng(0).uniform(arm.limits.lower, arm.limits.upper, (64, 6))
        fk_batch(arm, Q)
        fk_positions(arm, Q)
        ik(arm, arm.fk(Q[0]), q_ref=Q[1], solver="numeric")
        ik(arm, arm.fk(Q[0]), q_ref=Q[1])

    def workspace(folder: Path) -> None:
        from arm.model import load_arm
        from arm.workspace import WorkspaceOptions, analyze_workspace

        analyze_workspace(load_arm("ur5e"), WorkspaceOptions(samples=2000, seed=0))

    def mesh_cover(folder: Path) -> None:
        import numpy as np

        from planning.collision.spheres import cover_mesh

        V = np.array([[x, y, z] for x in (0, 0.1) for y in (0, 0.1) for z in (0, 0.1)], float)
        T = np.array(
            [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
             [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
        )  # fmt: skip
        cover_mesh(V, T, cache=False)

    return [("kinematics", kinematics), ("workspace", workspace), ("mesh cover", mesh_cover),
            ("demo", demo)]  # fmt: skip


def run_warmup(args: argparse.Namespace) -> int:
    times = {}
    with tempfile.TemporaryDirectory(prefix="harvest-arm-warmup-") as tmp:
        for name, step in _steps():
            t0 = time.perf_counter()
            if not args.json:
                sys.stderr.write(f"warmup: {name}...\n")
                sys.stderr.flush()
            step(Path(tmp))
            times[name] = round(time.perf_counter() - t0, 2)
    total = round(sum(times.values()), 2)
    if args.json:
        print_json({"steps_s": times, "total_s": total})
    else:
        print(
            "warmup: kernels compiled and cached ("
            + ", ".join(f"{k} {v:.1f} s" for k, v in times.items())
            + f"; {total:.1f} s)"
        )
    return 0
