"""What an execution returns: the log of every control cycle, tracking statistics and faults.

Tracking error compares the reference (the trajectory at the cycle's time) with the measured
state at that time: joint error is max over joints of |q_ref - q| [rad], Cartesian error the
distance between the TCP positions of q_ref and q [m] (both from the arm model's FK).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

import numpy as np

from arm.controller.faults import Fault
from arm.io.write import atomic_open

PHASE_TRACK = 0  # streaming the trajectory
PHASE_STOP = 1  # stopping after a fault


@dataclass
class ExecutionLog:
    """One row per control cycle; arrays of shape (N,) or (N, dof) / (N, 3).

    Attributes:
        t: time since the start [s].
        phase: ``PHASE_TRACK`` or ``PHASE_STOP``.
        q_ref, qd_ref, qdd_ref: the reference at ``t`` [rad, rad/s, rad/s^2].
        q_cmd: the target sent in this cycle [rad] (the reference ``lead`` ahead); NaN if none.
        q, qd: measured [rad, rad/s].
        p_ref, p: TCP positions of q_ref and q [m].
        cycle_dt: time since the previous cycle started [s] (NaN on the first).
        cpu: CPU time of the executor's work in the cycle [s] (its thread's time from the
            cycle's start to the wait for the next: state read, checks, command); NaN in
            stop-phase rows.
    """

    t: np.ndarray
    phase: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    q_cmd: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    p_ref: np.ndarray
    p: np.ndarray
    cycle_dt: np.ndarray
    cpu: np.ndarray

    @property
    def joint_error(self) -> np.ndarray:
        """max_j |q_ref - q| per row [rad], shape (N,)."""
        return np.max(np.abs(self.q_ref - self.q), axis=1)

    @property
    def tcp_error(self) -> np.ndarray:
        """|p_ref - p| per row [m], shape (N,)."""
        return np.linalg.norm(self.p_ref - self.p, axis=1)

    @property
    def qdd(self) -> np.ndarray:
        """Measured acceleration by finite differences of qd [rad/s^2], shape (N, dof)."""
        if len(self.t) < 2:
            return np.zeros_like(self.qd)
        return np.gradient(self.qd, self.t, axis=0)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def write_csv(self, path: str | Path) -> Path:
        """Write one row per cycle: t, phase, q_ref1.., q_cmd1.., q1.., qd1.., TCP, errors."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        dof = self.q.shape[1]
        header = ["t", "phase"]
        for name in ("q_ref", "qd_ref", "qdd_ref", "q_cmd", "q", "qd"):
            header += [f"{name}{j + 1}" for j in range(dof)]
        header += ["x_ref", "y_ref", "z_ref", "x", "y", "z", "joint_error", "tcp_error", "cycle_dt"]
        header += ["cpu"]
        table = np.column_stack(
            [
                self.t,
                self.phase,
                self.q_ref,
                self.qd_ref,
                self.qdd_ref,
                self.q_cmd,
                self.q,
                self.qd,
                self.p_ref,
                self.p,
                self.joint_error,
                self.tcp_error,
                self.cycle_dt,
                self.cpu,
            ]
        )
        with atomic_open(path, newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(header)
            for row in table:
                writer.writerow([f"{v:.9g}" for v in row])
        return path


@dataclass(frozen=True)
class TrackingStats:
    """Tracking error over the tracking phase.

    Attributes:
        max_joint: max over cycles and joints of |q_ref - q| [rad].
        rms_joint: RMS over cycles and joints of q_ref - q [rad].
        max_tcp: max TCP position error [m].
        rms_tcp: RMS TCP position error [m].
        per_joint_max: max |q_ref - q| per joint [rad], shape (dof,).
        samples: number of cycles included.
    """

    max_joint: float
    rms_joint: float
    max_tcp: float
    rms_tcp: float
    per_joint_max: np.ndarray
    samples: int

    @classmethod
    def from_log(cls, log: ExecutionLog) -> TrackingStats:
        """Statistics over the log's tracking-phase rows."""
        rows = log.phase == PHASE_TRACK
        if not rows.any():
            dof = log.q.shape[1] if log.q.ndim == 2 else 0
            return cls(0.0, 0.0, 0.0, 0.0, np.zeros(dof), 0)
        e = log.q_ref[rows] - log.q[rows]
        d = log.tcp_error[rows]
        return cls(
            max_joint=float(np.max(np.abs(e))),
            rms_joint=float(np.sqrt(np.mean(e**2))),
            max_tcp=float(np.max(d)),
            rms_tcp=float(np.sqrt(np.mean(d**2))),
            per_joint_max=np.max(np.abs(e), axis=0),
            samples=int(rows.sum()),
        )

    def to_dict(self) -> dict:
        """Plain dict for JSON, Cartesian values in mm as well."""
        return {
            "max_joint_rad": self.max_joint,
            "rms_joint_rad": self.rms_joint,
            "max_tcp_mm": self.max_tcp * 1e3,
            "rms_tcp_mm": self.rms_tcp * 1e3,
            "per_joint_max_rad": self.per_joint_max.tolist(),
            "samples": self.samples,
        }


@dataclass(frozen=True)
class StopInfo:
    """A controlled stop after a fault.

    Attributes:
        detected_at: time the fault was seen (a cycle start) [s since start].
        speed_at_detection: largest measured joint speed then [rad/s].
        deceleration: deceleration requested of the leading joint [rad/s^2].
        stopped_at: first cycle at which the arm was measured at rest [s], or None.
        bound: detected_at + command latency + two cycles + speed_at_detection / deceleration [s].
    """

    detected_at: float
    speed_at_detection: float
    deceleration: float
    stopped_at: float | None
    bound: float

    def to_dict(self) -> dict:
        """Plain dict for JSON."""
        return {
            "detected_at_s": self.detected_at,
            "speed_at_detection_rad_s": self.speed_at_detection,
            "deceleration_rad_s2": self.deceleration,
            "stopped_at_s": self.stopped_at,
            "bound_s": self.bound,
        }


@dataclass(frozen=True)
class CycleStats:
    """Control-loop timing.

    Attributes:
        period: nominal period [s].
        p50, p99, max: cycle time percentiles [s].
        late: cycles longer than the late threshold.
        count: number of cycles.
        cpu_p50, cpu_p99: percentiles of the executor's CPU time per tracking cycle [s].
    """

    period: float
    p50: float
    p99: float
    max: float
    late: int
    count: int
    cpu_p50: float = 0.0
    cpu_p99: float = 0.0

    @classmethod
    def from_log(cls, log: ExecutionLog, period: float, late: int) -> CycleStats:
        """Timing statistics of a log's cycles (``late`` as counted by the executor)."""
        dt = log.cycle_dt[np.isfinite(log.cycle_dt)]
        cpu = log.cpu[np.isfinite(log.cpu)]

        def pct(x: np.ndarray, q: float) -> float:
            return float(np.percentile(x, q)) if x.size else 0.0

        return cls(
            period=period,
            p50=pct(dt, 50),
            p99=pct(dt, 99),
            max=float(dt.max()) if dt.size else 0.0,
            late=late,
            count=len(log),
            cpu_p50=pct(cpu, 50),
            cpu_p99=pct(cpu, 99),
        )

    def to_dict(self) -> dict:
        """Plain dict for JSON."""
        return {
            "period_s": self.period,
            "p50_s": self.p50,
            "p99_s": self.p99,
            "max_s": self.max,
            "late": self.late,
            "count": self.count,
            "cpu_p50_s": self.cpu_p50,
            "cpu_p99_s": self.cpu_p99,
        }


class ExecutionStatus(StrEnum):
    """How an execution ended (members compare equal to, and serialise as, their strings)."""

    COMPLETED = "completed"  # ran to the end
    STOPPED = "stopped"  # a fault stopped it
    REFUSED = "refused"  # never started: failed preflight, latched fault, wrong start


@dataclass(frozen=True)
class ExecutionResult:
    """The outcome of one execution.

    Attributes:
        status: how it ended (:class:`ExecutionStatus`).
        reason: one line explaining the status.
        backend: backend name.
        duration: time from the first to the last cycle [s].
        tracking: tracking statistics.
        faults: every fault seen, first first.
        cycles: control-loop timing.
        stop: the controlled stop, or None.
        preflight: the preflight report (None for unverified streams).
        log: the per-cycle log.
    """

    status: ExecutionStatus
    reason: str
    backend: str
    duration: float
    tracking: TrackingStats
    faults: tuple[Fault, ...]
    cycles: CycleStats
    stop: StopInfo | None = None
    preflight: object | None = None
    log: ExecutionLog | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """True when the execution completed without faults."""
        return self.status == ExecutionStatus.COMPLETED

    def summary(self) -> str:
        """A few human-readable lines."""
        tr = self.tracking
        lines = [
            f"status: {self.status} ({self.reason})",
            f"backend: {self.backend}, duration {self.duration:.3f} s, "
            f"{self.cycles.count} cycles at {1 / self.cycles.period:.0f} Hz, "
            f"{self.cycles.late} late, executor CPU {self.cycles.cpu_p50 * 1e3:.3f} ms per "
            f"cycle (p50)",
            f"tracking error: TCP max {tr.max_tcp * 1e3:.3f} mm, RMS {tr.rms_tcp * 1e3:.3f} mm; "
            f"joint max {tr.max_joint:.2e} rad, RMS {tr.rms_joint:.2e} rad",
        ]
        for f in self.faults:
            lines.append(f"fault at t={f.time:.3f} s: {f.kind}: {f.message}")
        if self.stop is not None:
            s = self.stop
            stopped = "not confirmed" if s.stopped_at is None else f"{s.stopped_at:.4f} s"
            lines.append(
                f"stop: detected {s.detected_at:.4f} s at {s.speed_at_detection:.3f} rad/s, "
                f"at rest {stopped} (bound {s.bound:.4f} s)"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain dict for JSON (without the per-cycle log)."""
        return {
            "status": self.status,
            "reason": self.reason,
            "backend": self.backend,
            "duration_s": self.duration,
            "tracking": self.tracking.to_dict(),
            "faults": [f.to_dict() for f in self.faults],
            "cycles": self.cycles.to_dict(),
            "stop": None if self.stop is None else self.stop.to_dict(),
            "preflight": None if self.preflight is None else self.preflight.to_dict(),
        }
