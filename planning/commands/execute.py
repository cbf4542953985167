"""``execute PLAN``: run a plan on the simulated arm or a UR arm; ``bench controller``.

Collision re-verification uses the plan's ``scene`` (``planning.load_scene`` and
``planning.collision.CollisionChecker``, with the plan's gripper body attached, its held fruit
attached on segments that hold one, and each segment's ``allowed`` names ignored); without a
scene it is skipped, and the output says so. The held fruit of a segment is a sphere of that
segment's ``held_radius`` (the radius it was certified with), placed as the plan's
``gripper.held`` sphere is: on the same ray from the frame origin, touching the same
innermost point; a segment without ``held_radius`` gets ``gripper.held`` itself. A segment
of joined stages (``stages``) is checked span by span, each with its stage's own rules.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path

from arm.errors import InvalidInput
from arm.io.sizes import (
    MAX_CONTROL_CYCLES,
    MAX_CONTROL_RATE,
    MIN_CONTROL_RATE,
    check_range,
    file_limit,
)
from planning.commands._common import (
    add_json_flag,
    check_output_path,
    check_output_paths,
    print_json,
)

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``execute``."""
    p = subparsers.add_parser(
        "execute",
        help="run a plan (or a trajectory JSON) on the simulated arm or a UR arm",
        description="Verifies every segment again (limits, TCP box, collisions against the "
        "plan's scene), streams it at the controller rate, stops on any fault, and prints "
        "the tracking error. Exits 0 when every segment completed, 1 otherwise.",
    )
    p.add_argument(
        "plan",
        help="plan JSON (from `harvest-arm plan`) or trajectory JSON (at most "
        f"{file_limit('plan')})",
    )
    p.add_argument("--backend", choices=["sim", "ur"], default="sim")
    p.add_argument("--host", default="127.0.0.1", help="UR controller address (ur backend)")
    p.add_argument("--arm", default=None, help="arm (default: the plan's, else ur5e)")
    p.add_argument(
        "--mode", choices=["dynamic", "kinematic"], default="dynamic", help="sim arm model"
    )
    p.add_argument(
        "--rate",
        type=float,
        default=None,
        help=f"control rate [Hz] (sim default 500; ur: ask; {MIN_CONTROL_RATE:g} to "
        f"{MAX_CONTROL_RATE:g} Hz, at most {MAX_CONTROL_CYCLES:,} cycles per run)",
    )
    p.add_argument(
        "--mass-error",
        type=float,
        default=0.0,
        help="sim plant mass error, a fraction (0.1: 10%% heavier than the model)",
    )
    p.add_argument("--realtime", action="store_true", help="pace the sim to wall time")
    p.add_argument("--deceleration", type=float, default=4.0, help="stop [rad/s^2]")
    p.add_argument("--tracking-limit-mm", type=float, default=10.0, help="TCP error stop [mm]")
    p.add_argument("--tracking-limit-rad", type=float, default=0.05, help="joint error stop")
    p.add_argument(
        "--workspace",
        default=None,
        help="TCP box 'xmin,ymin,zmin,xmax,ymax,zmax' [m] (default: a cube around the arm)",
    )
    p.add_argument(
        "--max-late-cycles",
        type=int,
        default=0,
        help="late cycles (> 1.5 periods) tolerated before the watchdog stops the arm",
    )
    p.add_argument(
        "--stale-cycles",
        type=int,
        default=3,
        help="cycles in a row without a fresh arm state before the arm is stopped",
    )
    p.add_argument("--lookahead", type=float, default=0.1, help="servoJ lookahead [s] (ur)")
    p.add_argument("--gain", type=float, default=300.0, help="servoJ gain (ur)")
    p.add_argument(
        "--move-to-start",
        action="store_true",
        help="ur: moveJ to the plan's start first (that move is not collision-checked)",
    )
    p.add_argument("--no-scene", action="store_true", help="skip the collision re-check")
    p.add_argument(
        "--rt-priority", type=int, default=0, help="SCHED_FIFO priority of the loop (0: normal)"
    )
    p.add_argument("--log", default=None, metavar="CSV", help="write the per-cycle log")
    p.add_argument("--plot", default=None, metavar="PNG", help="write tracking plots")
    add_json_flag(p)
    p.set_defaults(run=run_execute)


def _workspace(text: str | None, arm):
    from arm.controller import Workspace

    if text is None:
        return Workspace.around_arm(arm)
    parts = text.replace(",", " ").split()
    try:
        values = [float(v) for v in parts]
    except ValueError:
        raise InvalidInput("--workspace", text, "6 numbers xmin,ymin,zmin,xmax,ymax,zmax") from None
    if len(values) != 6:
        raise InvalidInput("--workspace", text, "6 numbers xmin,ymin,zmin,xmax,ymax,zmax")
    return Workspace(values[:3], values[3:])


def collision_checks(arm, plan, *, skip: bool = False):
    """``(factory, note)``: a per-segment collision-check factory (or None) and what it does."""
    if skip:
        return None, "skipped (--no-scene)"
    if not plan.scene:
        return None, "skipped: the plan names no scene"
    try:
        from planning import load_scene
        from planning.collision import Attached, CollisionChecker
        from planning.scene import capsule, sphere
    except ImportError as error:
        return None, f"skipped: planning offers no collision checker ({error})"
    scene_path = Path(plan.scene)
    if not scene_path.is_absolute() and plan.path is not None:
        candidate = plan.path.parent / scene_path
        scene_path = candidate if candidate.exists() else scene_path
    if not scene_path.exists():  # refusing beats moving unchecked: --no-scene says so
        raise InvalidInput(
            "scene", plan.scene, "an existing scene file for the collision re-check (or --no-scene)"
        )
    scene = load_scene(scene_path)
    known = set(scene.names())
    grip = plan.document.get("gripper") or {}

    def attached(entry):
        if not isinstance(entry, dict):
            return None
        if entry.get("type") == "capsule":
            primitive = capsule(entry["name"], entry["from"], entry["to"], entry["radius"])
        else:
            primitive = sphere(entry["name"], entry["center"], entry["radius"])
        return Attached(entry["name"], entry.get("frame", "tcp"), primitive)

    body, held = attached(grip.get("body")), attached(grip.get("held"))
    cache: dict[tuple, object] = {}

    def held_of(radius):
        if held is None or radius is None or radius == held.primitive.radius:
            return held
        entry = dict(grip["held"], **held_sphere(grip["held"], radius))
        return attached(entry)

    def check_for(rules):
        """The batch check for a segment's (or a stage span's) allowed, attached, radius."""
        holding = bool(rules.attached) and held is not None
        allowed = tuple(sorted(n for n in rules.allowed if n in known))
        radius = rules.held_radius if holding else None
        key = (allowed, holding, radius)
        checker = cache.get(key)
        if checker is None:
            grip_held = held_of(radius) if holding else None
            bodies = tuple(b for b in (body, grip_held) if b is not None)
            checker = CollisionChecker(arm, scene, attached=bodies, allowed=allowed)
            cache[key] = checker
        return checker.in_collision_batch

    def factory(segment):
        if not segment.stages:
            return check_for(segment)
        return stage_check(segment, check_for)

    note = f"scene {scene_path}" + (
        ", gripper body attached" if body is not None else ", no gripper geometry in the plan"
    )
    note += (
        ", the held fruit attached while holding (each segment or stage span with its own "
        "held_radius)"
        if held is not None
        else "; no held-fruit geometry in the plan"
    )
    return factory, note


STAGE_STEP = 0.01  # [rad] largest joint step between the samples of a stage span


def span_samples(traj, t0: float, t1: float, max_step: float = STAGE_STEP):
    """Samples of ``traj`` over [t0, t1] [s], both ends included, no joint moving more than
    ``max_step`` [rad] between neighbours; shape (N, dof)."""
    import numpy as np

    n = max(2, int(np.ceil((t1 - t0) * 500.0)) + 1)
    while True:
        Q = traj.sample(np.linspace(t0, t1, n)).q
        step = float(np.max(np.abs(np.diff(Q, axis=0)))) if n > 1 else 0.0
        if step <= max_step:
            return Q
        n = int(np.ceil((n - 1) * step / max_step * 1.05)) + 1


def stage_check(segment, check_for):
    """The collision check of a segment of joined stages: each stage span is sampled (every
    ``STAGE_STEP`` rad or finer) and checked with its own rules (``check_for(span)``); time
    not covered by a span is checked with the segment's rules. The returned check marks the
    executor's samples nearest the configurations found in collision (none when every span
    is free), so a refusal points at the right place.
    """
    import numpy as np

    traj = segment.trajectory
    spans = sorted(segment.stages, key=lambda s: s.t0)
    parts, t = [], 0.0
    for span in spans:
        if span.t0 > t + 1e-9:
            parts.append((t, span.t0, segment))
        parts.append((span.t0, span.t1, span))
        t = max(t, span.t1)
    if traj.duration > t + 1e-9:
        parts.append((t, traj.duration, segment))
    found: list = []

    def collision_check(Q):
        if not found:
            bad = [np.zeros((0, traj.dof))]
            for t0, t1, rules in parts:
                S = span_samples(traj, t0, t1)
                bad.append(S[np.asarray(check_for(rules)(S), dtype=bool)])
            found.append(np.vstack(bad))
        Q = np.asarray(Q, dtype=float)
        out = np.zeros(len(Q), dtype=bool)
        if len(found[0]) and len(Q):
            for q in found[0]:
                out[int(np.argmin(np.max(np.abs(Q - q), axis=1)))] = True
        return out

    return collision_check


def held_sphere(held: dict, radius: float) -> dict:
    """``{center, radius}`` of the plan's held-fruit sphere ``held`` resized to ``radius`` [m]:
    the centre moves along the ray from the frame origin through the old centre so that the
    innermost point (the one that rests against the gripper) stays where it is.

    Args:
        held: the plan's ``gripper.held`` entry (``center`` (3,) [m] in its frame, ``radius``).
        radius: the new radius [m].
    """
    import numpy as np

    c = np.asarray(held["center"], dtype=float)
    norm = float(np.linalg.norm(c))
    if norm == 0.0:
        return {"center": c.tolist(), "radius": float(radius)}
    return {"center": (c + (radius - float(held["radius"])) * c / norm).tolist(), "radius": radius}


def _check_cycles(plan, rate: float) -> None:
    """Refuse a run of more than ``MAX_CONTROL_CYCLES`` control cycles before any motion."""
    duration = sum(segment.trajectory.duration for segment in plan.segments)
    if rate * duration > MAX_CONTROL_CYCLES:
        raise InvalidInput(
            "--rate", rate, f"at most {MAX_CONTROL_CYCLES:,} control cycles (rate x "
            f"{duration:.1f} s of motion here: a rate <= {MAX_CONTROL_CYCLES / duration:g} Hz)"
        )  # fmt: skip


def run_execute(args: argparse.Namespace) -> int:
    from arm.controller import (
        Executor,
        ExecutorOptions,
        SimOptions,
        SimulatedArm,
    )
    from arm.controller.plan import load_plan, run_plan
    from arm.model import load_arm

    check_output_paths(
        [("--log", args.log), ("--plot", args.plot)],
        inputs=[("plan", args.plan), ("--arm", args.arm)],
    )
    if not (math.isfinite(args.mass_error) and args.mass_error > -1.0):
        raise InvalidInput("--mass-error", args.mass_error, "a finite fraction > -1 (0.1: heavier)")
    if args.rate is not None:
        check_range("--rate", args.rate, MIN_CONTROL_RATE, MAX_CONTROL_RATE, "Hz")
    plan = load_plan(args.plan)
    _check_cycles(plan, 500.0 if args.rate is None else args.rate)
    arm = load_arm(args.arm or plan.arm or "ur5e")
    for k, segment in enumerate(plan.segments):
        if segment.trajectory.dof != arm.dof:
            where = f"{segment.fruit}/{segment.name}" if segment.fruit else segment.name
            raise InvalidInput(
                f"{args.plan}: segment {k} ({where}) q",
                f"{segment.trajectory.dof} joints",
                f"{arm.dof} joints, one per joint of {arm.name}",
            )
    if args.max_late_cycles < 0:
        raise InvalidInput("--max-late-cycles", args.max_late_cycles, "a count >= 0")
    if args.stale_cycles < 1:
        raise InvalidInput("--stale-cycles", args.stale_cycles, "a count >= 1")
    for name in ("deceleration", "tracking_limit_mm", "tracking_limit_rad"):
        value = getattr(args, name)
        if not value > 0:
            raise InvalidInput(f"--{name.replace('_', '-')}", value, "a positive number")
    options = ExecutorOptions(
        deceleration=args.deceleration,
        tracking_limit_tcp=args.tracking_limit_mm * 1e-3,
        tracking_limit_joint=args.tracking_limit_rad,
        workspace=_workspace(args.workspace, arm),
        max_late_cycles=args.max_late_cycles,
        stale_cycles=args.stale_cycles,
    )
    if args.backend == "sim":
        rate = 500.0 if args.rate is None else args.rate
        if not rate > 0:
            raise InvalidInput("--rate", rate, "a positive rate [Hz]")
        backend = SimulatedArm(
            arm,
            q0=plan.q_start,
            options=SimOptions(
                mode=args.mode,
                period=1.0 / rate,
                mass_error=args.mass_error,
                realtime=args.realtime,
            ),
        )
    else:
        from arm.controller.ur import URBackend, UROptions

        backend = URBackend(
            args.host,
            options=UROptions(frequency=args.rate, lookahead=args.lookahead, gain=args.gain),
        )
    factory, note = collision_checks(arm, plan, skip=args.no_scene)
    _set_rt_priority(args.rt_priority)
    try:
        backend.connect()
        if args.backend == "ur" and args.move_to_start:
            backend.move_path(plan.q_start[None, :], speed=0.5, acceleration=1.0)
        run = run_plan(Executor(backend, arm, options=options), plan, collision_for=factory)
    finally:
        backend.close()
    result = run.result
    if args.log:
        result.log.write_csv(args.log)
    if args.plot:
        from arm.controller.plots import plot_execution

        plot_execution(result.log, args.plot, title=f"{Path(args.plan).name} on {result.backend}")
    if args.json:
        out = result.to_dict()
        out["collision_check"] = note
        out["segments"] = [
            {"name": n, "status": r.status, "reason": r.reason, "tracking": r.tracking.to_dict()}
            for n, r in zip(run.names, run.segments, strict=True)
        ]
        print_json(out)
    else:
        lines = [result.summary(), f"collision re-check: {note}"]
        for n, r in zip(run.names, run.segments, strict=True):
            lines.append(
                f"  {n}: {r.status}, {r.duration:.3f} s, TCP max {r.tracking.max_tcp * 1e3:.3f} "
                f"mm RMS {r.tracking.rms_tcp * 1e3:.3f} mm"
            )
        if args.log:
            lines.append(f"log: {args.log}")
        if args.plot:
            lines.append(f"plot: {args.plot}")
        sys.stdout.write("\n".join(lines) + "\n")
    return 0 if result.ok else 1


def _set_rt_priority(priority: int) -> str:
    """Switch this process to SCHED_FIFO at ``priority``; returns what is in effect."""
    import os

    if not 0 <= priority <= 99:
        raise InvalidInput("--rt-priority", priority, "1..99, or 0 for normal scheduling")
    if priority == 0:
        return "normal scheduling"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, PermissionError, OSError) as error:
        log.warning("SCHED_FIFO refused (%s): normal scheduling", error)
        return "normal scheduling (SCHED_FIFO refused)"
    return f"SCHED_FIFO priority {priority}"


def _compute_per_cycle(arm, motion, period: float, mode: str) -> float:
    """CPU time per control cycle [s] of the executor and the simulated arm, unpaced
    (process time, so that other processes on the core do not count)."""
    import time

    from arm.controller import Executor, ExecutorOptions, SimOptions, SimulatedArm

    sim = SimulatedArm(arm, q0=motion.q_start, options=SimOptions(mode=mode, period=period))
    executor = Executor(sim, arm, options=ExecutorOptions(hold=0.0))
    start = time.process_time()
    result = executor.execute(motion)
    return (time.process_time() - start) / max(1, result.cycles.count)


# ---- bench controller ---------------------------------------------------------------------


def register_bench(topics: argparse._SubParsersAction) -> None:
    """Add ``bench controller``."""
    p = topics.add_parser(
        "controller",
        help="control-loop jitter of the executor against the simulated arm in real time",
        description="Runs the executor against the simulated arm paced to wall time at "
        "--rate Hz (a picking-like motion, dynamic arm unless --mode kinematic), pinned to "
        "one core, --repeats times; reports cycle-time p50/p99/max against the period and "
        "the late cycles (longer than 1.5 periods). Medians over the repeats.",
    )
    p.add_argument("--arm", default="ur5e")
    p.add_argument("--rate", type=float, default=500.0, help="control rate [Hz]")
    p.add_argument(
        "--seconds", type=float, default=3.0, help="run length [s] (at least one pick: 5.2 s)"
    )
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--mode", choices=["dynamic", "kinematic"], default="dynamic")
    p.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="run under SCHED_FIFO at this priority (1-99; needs the privilege), 0 = normal",
    )
    p.add_argument("--out", default="bench_controller.json", help="JSON result file")
    add_json_flag(p)
    p.set_defaults(run=run_bench)


def run_bench(args: argparse.Namespace) -> int:
    import numpy as np

    from arm.benchmark import format_table, median, pin_to_one_core, write_json
    from arm.controller import Executor, ExecutorOptions, SimOptions, SimulatedArm
    from arm.controller.demo_motion import picking_motion
    from arm.model import load_arm

    values = [args.rate, args.seconds, args.repeats]
    if not (args.rate > 0 and args.seconds > 0 and args.repeats >= 1):
        raise InvalidInput("--rate/--seconds/--repeats", values, "positive (repeats >= 1)")
    check_output_path("--out", args.out)
    core = pin_to_one_core()
    scheduling = _set_rt_priority(args.rt_priority)
    arm = load_arm(args.arm)
    motion = picking_motion(arm.limits, speed=0.8)
    if args.seconds > motion.duration:  # slower, never faster than the picking motion
        motion = motion.time_scaled(args.seconds / motion.duration)
    period = 1.0 / args.rate
    rows, runs = [], []
    for r in range(args.repeats):
        sim = SimulatedArm(
            arm,
            q0=motion.q_start,
            options=SimOptions(mode=args.mode, period=period, realtime=True),
        )
        executor = Executor(
            sim,
            arm,
            options=ExecutorOptions(
                max_late_cycles=10**9,
                stale_cycles=10**9,
                tracking_limit_joint=1e9,
                tracking_limit_tcp=1e9,
                hold=0.0,
            ),
        )
        result = executor.execute(motion)
        dt = result.log.cycle_dt[np.isfinite(result.log.cycle_dt)]
        late = int(np.sum(dt > 1.5 * period))
        run = {
            "cycles": int(dt.size),
            "p50_ms": float(np.percentile(dt, 50) * 1e3),
            "p99_ms": float(np.percentile(dt, 99) * 1e3),
            "max_ms": float(dt.max() * 1e3),
            "late": late,
            "late_fraction": late / max(1, dt.size),
            "status": result.status,
        }
        runs.append(run)
        rows.append(
            [f"run {r + 1}", run["cycles"], run["p50_ms"], run["p99_ms"], run["max_ms"], late]
        )
    med = {k: median([run[k] for run in runs]) for k in ("p50_ms", "p99_ms", "max_ms", "late")}
    compute = _compute_per_cycle(arm, motion, period, args.mode)
    med["cpu_per_cycle_ms"] = compute * 1e3
    rows.append(["median", "", med["p50_ms"], med["p99_ms"], med["max_ms"], med["late"]])
    table = format_table(["run", "cycles", "p50 [ms]", "p99 [ms]", "max [ms]", "late"], rows)
    payload = {
        "benchmark": "controller",
        "rate_hz": args.rate,
        "period_ms": period * 1e3,
        "seconds": motion.duration,
        "mode": args.mode,
        "core": core,
        "scheduling": scheduling,
        "runs": runs,
        "median": med,
    }
    write_json(args.out, payload)
    if args.json:
        print_json(payload)
        return 0
    sys.stdout.write(
        f"executor vs simulated arm ({args.mode}) in real time at {args.rate:.0f} Hz "
        f"(period {period * 1e3:.3f} ms), {motion.duration:.2f} s x {args.repeats}, "
        f"core {core}, {scheduling}\n"
        f"{table}\nlate = cycle longer than 1.5 periods\n"
        f"executor + simulated arm CPU time per cycle (simulated time, no pacing): "
        f"{compute * 1e3:.3f} ms of the {period * 1e3:.3f} ms period\n"
    )
    sys.stdout.write(f"wrote {args.out}\n")
    return 0
