"""``harvest-arm bench workspace``: workspace report time and peak memory for 100 k, 1 M and
10 M samples (moved out of :mod:`planning.commands.workspace`, which keeps ``workspace``)."""

from __future__ import annotations

import argparse
import resource
import sys
import time
import tracemalloc

import numpy as np

from planning.commands._common import add_json_flag, check_output_path, print_json
from planning.commands.workspace import parse_count


def register_bench(topics: argparse._SubParsersAction) -> None:
    """Add ``bench workspace``."""
    p = topics.add_parser(
        "workspace",
        help="workspace report time for 100 k, 1 M and 10 M samples, and peak memory",
    )
    p.add_argument("--arm", default="ur5e")
    p.add_argument("--sizes", default="100k,1M,10M", help="sample counts (comma-separated)")
    p.add_argument("--repeats", default="3", help="timed repeats per size (10 M: 1)")
    p.add_argument("--out", default="bench_workspace.json", help="JSON result file")
    add_json_flag(p)
    p.set_defaults(run=run_bench)


def _peer_fk_rate(arm, n: int = 20_000) -> dict:
    """FK samples per CPU second of the project's batched FK (full 4x4 poses, no binning) and,
    when installed, roboticstoolbox-python's ``fkine`` on the same DH table, for comparison
    with the fused workspace kernel (FK + Jacobian + binning)."""
    from arm.kinematics import fk_batch  # noqa: PLC0415

    rng = np.random.default_rng(1)
    Q = arm.limits.lower + (arm.limits.upper - arm.limits.lower) * rng.random((1_000_000, 6))
    fk_batch(arm, Q[:100])
    start = time.process_time()
    fk_batch(arm, Q)
    rates = {"arm.kinematics.fk_batch (poses only)": 1_000_000 / (time.process_time() - start)}
    try:
        import roboticstoolbox as rtb  # noqa: PLC0415
    except ImportError:
        rates["roboticstoolbox fkine"] = None
        return rates
    if arm.spec is None or arm.spec.convention != "standard":
        rates["roboticstoolbox fkine"] = None
        return rates
    links = [
        rtb.RevoluteDH(d=j.d, a=j.a, alpha=j.alpha, offset=j.theta_offset) for j in arm.spec.joints
    ]
    robot = rtb.DHRobot(links, name=arm.name)
    robot.fkine(Q[:10])
    start = time.process_time()
    robot.fkine(Q[:n])
    rates["roboticstoolbox fkine"] = n / (time.process_time() - start)
    return rates


def _timed(fn, repeats: int) -> tuple[float, float]:
    """Median wall and CPU time [s] of ``fn()`` over ``repeats`` runs."""
    wall, cpu = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        fn()
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - w)
    return float(np.median(wall)), float(np.median(cpu))


def run_bench(args: argparse.Namespace) -> int:
    import os  # noqa: PLC0415
    import tempfile  # noqa: PLC0415

    from arm.benchmark import format_table, pin_to_one_core, write_json  # noqa: PLC0415
    from arm.model import load_arm  # noqa: PLC0415
    from arm.workspace import WorkspaceOptions  # noqa: PLC0415
    from arm.workspace.report import ReportOptions, write_report  # noqa: PLC0415
    from arm.workspace.zone import cylinder_shell_zone  # noqa: PLC0415

    check_output_path("--out", args.out)
    core = pin_to_one_core()
    arm = load_arm(args.arm)
    sizes = [parse_count("--sizes", s) for s in str(args.sizes).split(",") if s]
    repeats = parse_count("--repeats", args.repeats)
    zone = cylinder_shell_zone()
    # warm the numba caches and matplotlib once
    with tempfile.TemporaryDirectory() as tmp:
        write_report([arm], tmp, ReportOptions(workspace=WorkspaceOptions(samples=10_000)))
    rows, results = [], []
    for k, n in enumerate(sizes):
        reps = 1 if n >= 5_000_000 else repeats
        print(f"bench workspace: [{k + 1}/{len(sizes)}] {n:,} samples x {reps}", file=sys.stderr)
        entry = _bench_size(arm, zone, n, reps)
        results.append(entry)
        rows.append(_bench_row(entry))
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    peers = _peer_fk_rate(arm)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    payload = {
        "benchmark": "workspace",
        "arm": arm.name,
        "core": core,
        "load_average_1min": load,
        "goal": "1 M samples with the full report <= 2 s on one core",
        "report": "write_report: sampling, binning, shape, reachability map, IK spot check, "
        "zone coverage, 5 PNGs, report.md/.html/workspace.json (no placement search)",
        "samples": "binned samples; each FK sample is binned at 8 rotations about joint 1 "
        "(fk_samples = samples / 8); 'no copies' times the same count with one FK per sample",
        "results": results,
        "process_peak_rss_mb": rss_mb,
        "peer_fk_samples_per_s": peers,
    }
    write_json(args.out, payload)
    if args.json:
        print_json(payload)
        return 0
    headers = ["samples", "reps", "report wall/cpu [s]", "sample+bin wall/cpu [s]",
               "rate (cpu)", "no copies wall/cpu [s]", "placement wall/cpu [s]",
               "peak traced [MB]"]  # fmt: skip
    print(format_table(headers, rows))
    print(f"process peak RSS {rss_mb:.0f} MB; pinned to core {core}; load average {load}")
    for name, rate in peers.items():
        text = "not installed" if rate is None else f"{rate / 1e6:.3f} M samples/s"
        print(f"peer FK: {name}: {text}")
    sys.stdout.flush()
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _bench_size(arm, zone, n: int, reps: int) -> dict:
    """One sample count: the full report, sampling and binning with and without the rotated
    copies, and the placement search, each as wall and CPU medians [s]; peak traced memory."""
    import tempfile  # noqa: PLC0415

    from arm.workspace import WorkspaceOptions, analyze_workspace  # noqa: PLC0415
    from arm.workspace.coverage import PlacementOptions, search_base_placement  # noqa: PLC0415
    from arm.workspace.report import ReportOptions, write_report  # noqa: PLC0415

    opts = WorkspaceOptions(samples=n)
    with tempfile.TemporaryDirectory() as tmp:
        report_wall, report_cpu = _timed(
            lambda o=opts, t=tmp: write_report([arm], t, ReportOptions(workspace=o)), reps
        )
        tracemalloc.start()
        write_report([arm], tmp, ReportOptions(workspace=opts))
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    holder = {}
    sample_wall, sample_cpu = _timed(
        lambda o=opts, h=holder: h.update(ws=analyze_workspace(arm, o)), reps
    )
    plain = WorkspaceOptions(samples=n, symmetry=False)
    plain_wall, plain_cpu = _timed(lambda o=plain: analyze_workspace(arm, o), reps)
    place_wall, place_cpu = _timed(
        lambda h=holder: search_base_placement(h["ws"], zone, PlacementOptions()), reps
    )
    return {
        "samples": n,
        "repeats": reps,
        "report_wall_s": report_wall,
        "report_cpu_s": report_cpu,
        "sampling_binning_wall_s": sample_wall,
        "sampling_binning_cpu_s": sample_cpu,
        "samples_per_cpu_s": n / sample_cpu,
        "fk_samples": holder["ws"].fk_samples,
        "no_rotated_copies_wall_s": plain_wall,
        "no_rotated_copies_cpu_s": plain_cpu,
        "placement_search_wall_s": place_wall,
        "placement_search_cpu_s": place_cpu,
        "peak_traced_mb": peak / 2**20,
    }


def _bench_row(e: dict) -> list:
    """One sample count's table row."""
    return [
        f"{e['samples']:,}",
        e["repeats"],
        f"{e['report_wall_s']:.3f} / {e['report_cpu_s']:.3f}",
        f"{e['sampling_binning_wall_s']:.3f} / {e['sampling_binning_cpu_s']:.3f}",
        f"{e['samples_per_cpu_s'] / 1e6:.2f} M/s",
        f"{e['no_rotated_copies_wall_s']:.3f} / {e['no_rotated_copies_cpu_s']:.3f}",
        f"{e['placement_search_wall_s']:.3f} / {e['placement_search_cpu_s']:.3f}",
        f"{e['peak_traced_mb']:.0f}",
    ]
