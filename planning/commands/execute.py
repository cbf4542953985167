"""``execute PLAN``: run a plan on the simulated arm or a UR arm; ``bench controller``.

Every segment is proven again before it moves by planning's own certification of the timed
curve, with the rules it was planned under (the plan's scene, gripper and held fruit, each
segment's or stage span's allowed names, held radius and soft-contact rule):
:mod:`planning.picking.plan_proof`. Without a scene it is skipped, and the output says so.
On the UR backend every client call is bounded (:mod:`arm.controller.call_watchdog`): a call
that never returns ends the run as a fault with the log and the fault report written, exit 1.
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
    p.add_argument(
        "--ur-mode",
        choices=["stream", "script"],
        default="stream",
        help="ur: stream a servoJ target every cycle from this PC, or upload each segment as "
        "a URScript servoj table that the controller runs while this PC monitors (for a "
        "loaded PC)",
    )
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
        help="TCP box 'xmin,ymin,zmin,xmax,ymax,zmax' [m] (default: a cube of the arm's reach "
        "cut at the scene's ground plane)",
    )
    p.add_argument(
        "--max-late-cycles",
        type=int,
        default=5,
        help="streamed: late cycles (> 1.5 periods, each at most 10 ms) tolerated within any "
        "1 s before the watchdog stops the arm (default 5; 0: the first late cycle stops)",
    )
    p.add_argument(
        "--late-limit-ms",
        type=float,
        default=10.0,
        help="streamed: the longest late cycle the budget tolerates [ms] (default 10)",
    )
    p.add_argument(
        "--stale-cycles",
        type=int,
        default=3,
        help="cycles in a row without a fresh arm state before the arm is stopped",
    )
    p.add_argument(
        "--rtde-watchdog",
        type=float,
        default=10.0,
        metavar="HZ",
        help="ur: the arm stops its control script when the PC sends nothing for 1/HZ s "
        "(default 10 Hz; 0 turns it off)",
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
        "--check-jerk",
        action="store_true",
        help="fail on jerk above the arm spec's max_jerk and guard each command's jerk (for "
        "motions jerk-limited throughout; a plan's toppra transits step their acceleration)",
    )
    p.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="run the control loop (only the loop, not the checks before it) under SCHED_FIFO "
        "at this priority, the ur_rtde receive threads one above; without the privilege one "
        "warning and normal scheduling (default 0: normal)",
    )
    p.add_argument(
        "--slice-ms",
        type=float,
        default=None,
        help="at normal priority, the EEVDF time slice [ms] the loop (and the ur_rtde receive "
        "threads) ask for, so that they run at once on waking beside a busy process (0.1..100, "
        "0 = the kernel's default; default 0.1; Linux >= 6.12, else the default)",
    )
    p.add_argument("--log", default=None, metavar="CSV", help="write the per-cycle log")
    p.add_argument(
        "--fault-report",
        default=None,
        metavar="JSON",
        help="on a fault, write the result with every fault here (default: beside --log, "
        "LOG.fault.json)",
    )
    p.add_argument("--plot", default=None, metavar="PNG", help="write tracking plots")
    add_json_flag(p)
    p.set_defaults(run=run_execute)


def scene_floor(plan) -> float | None:
    """Height [m] of the ground in the plan's scene (the highest plane whose outward normal
    points up within 25 degrees, taken where it passes above the base), or None."""

    if not plan.scene:
        return None
    from planning import load_scene

    path = Path(plan.scene)
    if not path.is_absolute() and plan.path is not None and (plan.path.parent / path).exists():
        path = plan.path.parent / path
    if not path.exists():
        return None
    heights = []
    for o in load_scene(path).obstacles:
        if o.type != "plane":
            continue
        n, p0 = o.X_BO[:3, 2], o.X_BO[:3, 3]
        if n[2] > math.cos(math.radians(25)):
            heights.append(float(n @ p0) / float(n[2]))  # where it crosses the base's z axis
    return max(heights) if heights else None


def _workspace(text: str | None, arm, plan=None):
    from arm.controller import Workspace

    if text is None:
        floor = None if plan is None else scene_floor(plan)
        return Workspace.around_arm(arm, floor=floor)
    parts = text.replace(",", " ").split()
    try:
        values = [float(v) for v in parts]
    except ValueError:
        raise InvalidInput("--workspace", text, "6 numbers xmin,ymin,zmin,xmax,ymax,zmax") from None
    if len(values) != 6:
        raise InvalidInput("--workspace", text, "6 numbers xmin,ymin,zmin,xmax,ymax,zmax")
    return Workspace(values[:3], values[3:])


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
    from arm.controller.plan import PlanProgress, load_plan, run_plan
    from arm.model import load_arm
    from planning.picking.plan_proof import collision_checks

    report_path = args.fault_report
    if report_path is None and args.log:
        report_path = str(Path(args.log).with_suffix(".fault.json"))
    check_output_paths(
        [("--log", args.log), ("--plot", args.plot), ("--fault-report", report_path)],
        inputs=[("plan", args.plan), ("--arm", args.arm)],
    )
    watchdog = args.rtde_watchdog
    if not (math.isfinite(watchdog) and 0 <= watchdog <= 1000):
        raise InvalidInput("--rtde-watchdog", watchdog, "a rate in [0, 1000] Hz (0: off)")
    if not (math.isfinite(args.mass_error) and args.mass_error > -1.0):
        raise InvalidInput("--mass-error", args.mass_error, "a finite fraction > -1 (0.1: heavier)")
    if args.rate is not None:
        check_range("--rate", args.rate, MIN_CONTROL_RATE, MAX_CONTROL_RATE, "Hz")
    plan = load_plan(args.plan)
    _check_cycles(plan, 500.0 if args.rate is None else args.rate)
    from planning.commands._meshes import plan_mesh_options

    # the collision re-check uses the plan's own collision model (meshes or capsules)
    arm = load_arm(args.arm or plan.arm or "ur5e", meshes=plan_mesh_options(plan.document))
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
    if not (math.isfinite(args.late_limit_ms) and args.late_limit_ms > 0):
        raise InvalidInput("--late-limit-ms", args.late_limit_ms, "a positive time [ms]")
    if args.stale_cycles < 1:
        raise InvalidInput("--stale-cycles", args.stale_cycles, "a count >= 1")
    for name in ("deceleration", "tracking_limit_mm", "tracking_limit_rad"):
        value = getattr(args, name)
        if not value > 0:
            raise InvalidInput(f"--{name.replace('_', '-')}", value, "a positive number")
    _check_rt_priority(args.rt_priority)
    slice_s = _slice_seconds(args)
    options = ExecutorOptions(
        rt_priority=args.rt_priority,
        slice=slice_s,
        deceleration=args.deceleration,
        tracking_limit_tcp=args.tracking_limit_mm * 1e-3,
        tracking_limit_joint=args.tracking_limit_rad,
        workspace=_workspace(args.workspace, arm, None if args.no_scene else plan),
        max_late_cycles=args.max_late_cycles,
        late_limit=args.late_limit_ms * 1e-3,
        stale_cycles=args.stale_cycles,
        check_jerk=args.check_jerk,
    )
    if args.check_jerk and arm.limits.jerk is None:
        raise InvalidInput("--check-jerk", arm.name, "an arm spec that states max_jerk")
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
        from arm.controller.ur_script import URScriptBackend

        ur_options = UROptions(
            frequency=args.rate,
            lookahead=args.lookahead,
            gain=args.gain,
            watchdog_hz=watchdog or None,
            rt_priority=_client_priority(args.rt_priority),
            slice=slice_s,
        )
        kind = URScriptBackend if args.ur_mode == "script" else URBackend
        backend = kind(args.host, options=ur_options)
    factory, note = collision_checks(arm, plan, skip=args.no_scene)
    from contextlib import nullcontext

    from arm.controller.native_stderr import native_stderr_captured

    # the ur_rtde client prints its own diagnostics to fd 2: they go to the fault report
    capture = (
        native_stderr_captured(silence_after=True) if args.backend == "ur" else nullcontext([])
    )
    executor = Executor(backend, arm, options=options)
    progress = PlanProgress()
    watchdog = getattr(backend, "watchdog", None)
    if watchdog is not None:
        watchdog.handler = _hang_handler(args, executor, progress, note, report_path)
    with capture as client_lines:
        try:
            backend.connect()
            if args.backend == "ur" and args.move_to_start:
                progress.current = "move to start"
                backend.move_path(plan.q_start[None, :], speed=0.5, acceleration=1.0)
                progress.current = ""
            run = run_plan(executor, plan, collision_for=factory, progress=progress)
        finally:
            backend.close()
    for line in client_lines:
        log.info("ur_rtde: %s", line)
    return _report(args, run, note, list(client_lines), report_path)


def _hang_handler(args, executor, progress, note: str, report_path: str | None):
    """The handler of the UR backend's call watchdog (:mod:`arm.controller.call_watchdog`):
    a client call that never returns (a killed or frozen controller) becomes a
    ``backend_error`` fault; the arm is told to stop on the dashboard (a socket of our own,
    with a timeout), the log so far and the fault report are written and the fault line
    printed; the watchdog then ends the process with exit 1."""

    def handler(what: str, seconds: float) -> None:
        from arm.controller import faults as fk
        from arm.controller.native_stderr import captured_so_far
        from arm.controller.ur_probe import dashboard_stop

        sent = dashboard_stop(args.host, timeout=0.5)
        message = (
            f"{what} did not return within {seconds:g} s: the controller stopped answering "
            "(call abandoned); "
            + ("dashboard stop sent" if sent else "the dashboard does not answer either")
        )
        run = progress.abandoned(executor, fk.BACKEND_ERROR, message)
        _report(args, run, note, captured_so_far(), report_path)

    return handler


def _report(args, run, note: str, client_lines: list[str], report_path: str | None) -> int:
    """Write the log, the fault report and the plot, print the result; the exit status."""
    result = run.result
    if args.log:
        result.log.write_csv(args.log)
    if report_path and result.faults:
        _write_fault_report(report_path, run, note, client_lines)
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
    if result.faults:
        first = result.faults[0]
        written = [f"log {args.log}"] if args.log else []
        written += [f"fault report {report_path}"] if report_path else []
        sys.stderr.write(
            f"fault: {first.kind}: {first.message}"
            + (f" ({', '.join(written)} written)" if written else "")
            + "\n"
        )
    return 0 if result.ok else 1


def _write_fault_report(path: str, run, note: str, client_lines: list[str]) -> None:
    """The result (every fault, the stop, tracking, timing), each segment's and what the
    ur_rtde client printed, as JSON."""
    import json

    out = run.result.to_dict()
    out["collision_check"] = note
    out["client_messages"] = client_lines
    out["segments"] = [
        {
            "name": n,
            "status": r.status,
            "reason": r.reason,
            "faults": [f.to_dict() for f in r.faults],
        }
        for n, r in zip(run.names, run.segments, strict=True)
    ]
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(out, indent=2) + "\n")


def _check_rt_priority(priority: int) -> None:
    if not 0 <= priority <= 99:
        raise InvalidInput("--rt-priority", priority, "1..99, or 0 for normal scheduling")


def _check_slice(slice_ms: float) -> None:
    if not (slice_ms == 0 or 0.1 <= slice_ms <= 100):
        raise InvalidInput("--slice-ms", slice_ms, "0 (the kernel's default) or 0.1..100 [ms]")


def _slice_seconds(args) -> float:
    """``--slice-ms`` checked, in [s] (None: the executor's default)."""
    if args.slice_ms is None:
        from arm.controller.time_slice import DEFAULT_SLICE

        args.slice_ms = DEFAULT_SLICE * 1e3
    _check_slice(args.slice_ms)
    return args.slice_ms * 1e-3


def _client_priority(priority: int) -> int:
    """The ur_rtde receive threads' SCHED_FIFO priority: one above the loop's (0: none)."""
    return min(priority + 1, 99) if priority else 0


def _scheduling(priority: int, slice_ms: float = 0.0) -> str:
    """What ``--rt-priority`` and ``--slice-ms`` give the loop here, for the report (tried
    once, undone)."""
    from arm.controller.realtime import realtime_scheduling
    from arm.controller.time_slice import custom_slice

    with custom_slice(slice_ms * 1e-3) as sliced, realtime_scheduling(priority) as effect:
        if effect.startswith("SCHED_FIFO"):
            return effect + " (the loop)"
        return f"{effect}, {sliced} (the loop)"


def _run_sim(args, arm, motion, core, period: float, make_row) -> tuple[list, list]:
    """Executions against the simulated arm in this process, paced to wall time."""
    from arm.controller import Executor, ExecutorOptions, SimOptions
    from arm.controller.busy import busy_processes
    from planning.commands.bench_probe import ProbedArm

    rows, runs = [], []
    capacity = int((motion.duration + 2.0) / period) + 64
    with busy_processes(args.load, core):
        if args.load:
            import time

            time.sleep(0.5)  # let the busy processes start spinning
        for r in range(args.repeats):
            sim = ProbedArm(
                arm,
                q0=motion.q_start,
                options=SimOptions(mode=args.mode, period=period, realtime=True),
                capacity=capacity,
            )
            executor = Executor(
                sim,
                arm,
                options=ExecutorOptions(
                    rt_priority=args.rt_priority,
                    slice=args.slice_ms * 1e-3,
                    max_late_cycles=10**9,
                    late_limit=1e9,
                    stale_cycles=10**9,
                    tracking_limit_joint=1e9,
                    tracking_limit_tcp=1e9,
                    hold=0.0,
                ),
            )
            result = executor.execute(motion)
            sim.close()
            run = _run_figures(result, period)
            causes = sim.late_causes(period)
            run["late_waited"], run["late_held"] = causes["waited"], causes["held"]
            runs.append(run)
            rows.append(make_row(f"run {r + 1}", run))
    return rows, runs


def _run_figures(result, period: float) -> dict:
    """Cycle-time and CPU figures of one benchmark run."""
    import numpy as np

    dt = result.log.cycle_dt[np.isfinite(result.log.cycle_dt)]
    cpu = result.log.cpu[np.isfinite(result.log.cpu)]
    late = int(np.sum(dt > 1.5 * period))
    return {
        "cycles": int(dt.size),
        "p50_ms": float(np.percentile(dt, 50) * 1e3) if dt.size else 0.0,
        "p99_ms": float(np.percentile(dt, 99) * 1e3) if dt.size else 0.0,
        "max_ms": float(dt.max() * 1e3) if dt.size else 0.0,
        "late": late,
        "late_fraction": late / max(1, dt.size),
        "cpu_p50_ms": float(np.percentile(cpu, 50) * 1e3) if cpu.size else 0.0,
        "cpu_p99_ms": float(np.percentile(cpu, 99) * 1e3) if cpu.size else 0.0,
        "status": result.status,
        "reason": result.reason,
    }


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
        "one core, --repeats times; reports cycle-time p50/p99/max against the period, the "
        "late cycles (longer than 1.5 periods) and the executor's CPU time per cycle. "
        "--load N runs N busy processes on the same core meanwhile. Medians over the repeats.",
    )
    p.add_argument("--arm", default="ur5e")
    p.add_argument("--rate", type=float, default=500.0, help="control rate [Hz]")
    p.add_argument(
        "--seconds", type=float, default=5.0, help="run length [s] (at least one pick: 5.1 s)"
    )
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument(
        "--load",
        type=int,
        default=0,
        help="busy processes on the same core during the runs (0..16; a loaded computer)",
    )
    p.add_argument("--mode", choices=["dynamic", "kinematic"], default="dynamic")
    p.add_argument(
        "--backend",
        choices=["sim", "ur"],
        default="sim",
        help="sim: the simulated arm in this process (stops relaxed: timing only); ur: the "
        "loopback UR simulator on another core, the executor's default stops",
    )
    p.add_argument("--ur-mode", choices=["stream", "script"], default="stream")
    p.add_argument(
        "--rt-priority",
        type=int,
        default=0,
        help="run under SCHED_FIFO at this priority (1-99; needs the privilege), 0 = normal",
    )
    p.add_argument(
        "--slice-ms",
        type=float,
        default=None,
        help="at normal priority, the loop thread's EEVDF time slice [ms] (0.1..100, 0 = the "
        "kernel's default; default: arm.controller.time_slice.DEFAULT_SLICE; Linux >= 6.12)",
    )
    p.add_argument(
        "--goals",
        action="store_true",
        help="run every configuration issue 21's goals name (sim at no load and one busy "
        "process, UR stream at no load, UR script with two busy processes) and print each "
        "goal beside its figure and the load average",
    )
    p.add_argument("--out", default="bench_controller.json", help="JSON result file")
    add_json_flag(p)
    p.set_defaults(run=run_bench)


def run_bench(args: argparse.Namespace) -> int:
    from arm.benchmark import pin_to_one_core, write_json
    from arm.controller.demo_motion import picking_motion
    from arm.model import load_arm

    values = [args.rate, args.seconds, args.repeats]
    if not (args.rate > 0 and args.seconds > 0 and args.repeats >= 1):
        raise InvalidInput("--rate/--seconds/--repeats", values, "positive (repeats >= 1)")
    if not 0 <= args.load <= 16:
        raise InvalidInput("--load", args.load, "a number of busy processes in 0..16")
    check_output_path("--out", args.out)
    core = pin_to_one_core()
    _check_rt_priority(args.rt_priority)
    _slice_seconds(args)
    scheduling = _scheduling(args.rt_priority, args.slice_ms)
    arm = load_arm(args.arm)
    motion = picking_motion(arm.limits, speed=0.8)
    if args.seconds > motion.duration:  # slower, never faster than the picking motion
        motion = motion.time_scaled(args.seconds / motion.duration)
    if args.goals:
        from planning.commands.bench_goals import run_goals

        payload, text = run_goals(args, lambda a: _measure(a, arm, motion, core, scheduling))
    else:
        payload, text = _measure(args, arm, motion, core, scheduling)
    write_json(args.out, payload)
    if args.json:
        print_json(payload)
        return 0
    sys.stdout.write(text + f"wrote {args.out}\n")
    return 0


def _measure(args, arm, motion, core: int, scheduling: str) -> tuple[dict, str]:
    """One configuration of ``bench controller``: (JSON payload, printed text)."""
    import os

    from arm.benchmark import format_table, median

    load_before = os.getloadavg()
    period = 1.0 / args.rate

    def make_row(name, run):
        return [
            name, run["cycles"], run["p50_ms"], run["p99_ms"], run["max_ms"], run["late"],
            f"{run['late_fraction'] * 100:.2f}", run["cpu_p50_ms"], run["cpu_p99_ms"],
            run["status"],
        ]  # fmt: skip

    details: dict = {"backend": "sim"}
    if args.backend == "ur":
        from planning.commands.bench_ur import run_ur

        rows, runs, details = run_ur(args, arm, motion, core, make_row, _run_figures)
        period = details["cycle_period_ms"] * 1e-3
    else:
        rows, runs = _run_sim(args, arm, motion, core, period, make_row)
    keys = ("p50_ms", "p99_ms", "max_ms", "late", "late_fraction", "cpu_p50_ms", "cpu_p99_ms")
    med = {k: median([run[k] for run in runs]) for k in keys}
    compute = _compute_per_cycle(arm, motion, 1.0 / args.rate, args.mode)
    med["cpu_per_cycle_ms"] = compute * 1e3
    if args.backend == "ur":
        med["tracking_max_mm"] = median([run["tracking_max_mm"] for run in runs])
        med["completed"] = sum(run["status"] == "completed" for run in runs)
    causes = ""
    if runs and runs[0].get("late_waited") is not None:
        waited = sum(run["late_waited"] for run in runs)
        held = sum(run["late_held"] for run in runs)
        causes = (
            f"late cycles by cause, all runs: {waited} waited >= 0.5 ms for the CPU (another "
            f"process on the core), {held} held up without waiting for it (the machine: "
            "hypervisor or kernel)\n"
        )
    if args.backend == "ur":
        causes += (
            f"simulator (the arm's controller, core {details.get('simulator_core')}, "
            f"{details['simulator_fifo_threads']} of {details['simulator_threads']} threads "
            f"SCHED_FIFO): {details['simulator_late_ticks']} controller cycles late, RTDE "
            f"packages sent {details['simulator_late_packages']} late (> 1.5 periods), longest "
            f"gap {details['simulator_max_gap_ms']:.2f} ms\n"
        )
    rows.append(
        ["median", "", med["p50_ms"], med["p99_ms"], med["max_ms"], med["late"],
         f"{med['late_fraction'] * 100:.2f}", med["cpu_p50_ms"], med["cpu_p99_ms"], ""]
    )  # fmt: skip
    table = format_table(
        ["run", "cycles", "p50 [ms]", "p99 [ms]", "max [ms]", "late", "late %",
         "CPU p50 [ms]", "CPU p99 [ms]", "status"],
        rows,
    )  # fmt: skip
    payload = {
        "benchmark": "controller",
        "rate_hz": args.rate,
        "period_ms": period * 1e3,
        "seconds": motion.duration,
        "mode": args.mode,
        "core": core,
        "scheduling": scheduling,
        "load": args.load,
        **details,
        "runs": runs,
        "median": med,
    }
    load_after = os.getloadavg()
    payload["load_average"] = {"before": list(load_before), "after": list(load_after)}
    against = (
        f"simulated arm ({args.mode})"
        if args.backend == "sim"
        else f"loopback UR simulator (core {details.get('simulator_core')}), {args.ur_mode} "
        f"mode, default stops, tracking max median {med['tracking_max_mm']:.3f} mm, "
        f"{med['completed']}/{args.repeats} completed"
    )
    text = (
        f"executor vs {against} in real time at {args.rate:.0f} Hz "
        f"(cycle {period * 1e3:.3f} ms), {motion.duration:.2f} s x {args.repeats}, "
        f"core {core}, {scheduling}, {args.load} busy process(es) on the same core; "
        f"load average {load_before[0]:.2f} before, {load_after[0]:.2f} after\n"
        f"{table}\nlate = cycle longer than 1.5 periods; CPU = the executor's own CPU time "
        f"per cycle (state read, checks, command) beside the {period * 1e3:.3f} ms period\n"
        f"executor + simulated arm dynamics CPU time per cycle (simulated time, no pacing): "
        f"{compute * 1e3:.3f} ms of the {period * 1e3:.3f} ms period\n{causes}"
    )
    return payload, text
