"""The trajectory verifier: everything downstream checks a trajectory with it before use.

A trajectory that fails :func:`verify_trajectory` never reaches an arm. The check samples the
trajectory at a fixed rate (>= 1 kHz by default) plus at every piece break, refines the peak of
every polynomial piece (so a peak between samples is not missed), and reports the
largest ratio of |qd|, |qdd| (and |qddd|) to each joint's limit, position-limit excursions,
continuity (largest change between consecutive samples) and optional collisions.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from arm.errors import InvalidInput
from arm.limits import JointLimits
from arm.trajectory.peaks import peak_abs
from arm.trajectory.trajectory import Trajectory

CollisionCheck = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class TrajectoryReport:
    """What :func:`verify_trajectory` found.

    Attributes:
        ok: every check passed.
        duration: trajectory duration [s].
        max_velocity_ratio: max over joints and samples of |qd| / velocity limit.
        max_acceleration_ratio: the same for |qdd|.
        max_jerk_ratio: the same for |qddd|, None when the limits state no jerk.
        velocity_ratio: per-joint max |qd| / limit, shape (dof,).
        acceleration_ratio: per-joint max |qdd| / limit, shape (dof,).
        jerk_ratio: per-joint max |qddd| / limit, shape (dof,), or None.
        position_violation: largest excursion outside the position limits [rad] (0 if none).
        max_jump_q: largest |q| change between consecutive samples [rad].
        max_jump_qd: the same for qd [rad/s].
        max_jump_qdd: the same for qdd [rad/s^2].
        sample_rate_hz: rate of the uniform samples [Hz].
        n_samples: number of samples checked.
        n_collisions: samples found in collision (0 without a collision check).
        reasons: one human-readable line per failed check.
    """

    ok: bool
    duration: float
    max_velocity_ratio: float
    max_acceleration_ratio: float
    max_jerk_ratio: float | None
    velocity_ratio: np.ndarray
    acceleration_ratio: np.ndarray
    jerk_ratio: np.ndarray | None
    position_violation: float
    max_jump_q: float
    max_jump_qd: float
    max_jump_qdd: float
    sample_rate_hz: float
    n_samples: int
    n_collisions: int = 0
    reasons: list[str] = field(default_factory=list)

    def summary(self) -> dict:
        """The scalar figures as a plain dict (for ``--json`` output)."""
        return {
            "ok": self.ok,
            "duration_s": self.duration,
            "max_velocity_ratio": self.max_velocity_ratio,
            "max_acceleration_ratio": self.max_acceleration_ratio,
            "max_jerk_ratio": self.max_jerk_ratio,
            "velocity_ratio": self.velocity_ratio.tolist(),
            "acceleration_ratio": self.acceleration_ratio.tolist(),
            "jerk_ratio": None if self.jerk_ratio is None else self.jerk_ratio.tolist(),
            "position_violation_rad": self.position_violation,
            "max_jump_q": self.max_jump_q,
            "max_jump_qd": self.max_jump_qd,
            "max_jump_qdd": self.max_jump_qdd,
            "sample_rate_hz": self.sample_rate_hz,
            "n_samples": self.n_samples,
            "n_collisions": self.n_collisions,
            "reasons": list(self.reasons),
        }


def _ratio_check(
    name: str,
    values: np.ndarray,
    limit: np.ndarray,
    times: np.ndarray,
    tolerance: float,
    exact: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, list[str]]:
    """Per-joint max |values| / limit (samples and exact piece peaks) and reason lines."""
    ratios = np.abs(values) / limit[None, :]
    sampled = ratios.max(axis=0)
    peak, peak_t = exact
    refined = peak / limit
    per_joint = np.maximum(sampled, refined)
    at = np.where(refined >= sampled, peak_t, times[np.argmax(ratios, axis=0)])
    reasons = [
        f"joint {j + 1} {name} {per_joint[j]:.6g} x limit at t={at[j]:.4g} s"
        for j in np.flatnonzero(per_joint > 1.0 + tolerance)
    ]
    return per_joint, reasons


def verify_trajectory(
    traj: Trajectory,
    limits: JointLimits,
    *,
    rate_hz: float = 1000.0,
    collision_check: CollisionCheck | None = None,
    tolerance: float = 1e-6,
    check_jerk: bool = True,
) -> TrajectoryReport:
    """Check a trajectory against joint limits, continuity and (optionally) collisions.

    Args:
        traj: the trajectory.
        limits: joint limits, dof matching ``traj``.
        rate_hz: uniform sampling rate [Hz]; the piece breaks are checked as well.
        collision_check: optional ``f(q_batch (N, dof)) -> bool (N,)``, True where in collision,
            applied to the uniform samples.
        tolerance: relative slack on the ratios, and absolute slack [rad] on positions.
        check_jerk: when False, jerk ratios are still reported (if the limits state jerk) but do
            not fail the check (for profiles that do not limit jerk, such as toppra or cubic).

    Returns:
        a :class:`TrajectoryReport`; ``ok`` is False with one reason per failed check.
    """
    if not isinstance(traj, Trajectory):
        raise InvalidInput("traj", type(traj).__name__, "a Trajectory")
    if limits.dof != traj.dof:
        raise InvalidInput("limits.dof", limits.dof, f"{traj.dof} joints (the trajectory's)")
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise InvalidInput("rate_hz", rate_hz, "a positive rate [Hz]")
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise InvalidInput("tolerance", tolerance, "a tolerance >= 0")

    uniform_t = traj.sample_times(rate_hz)
    uniform = traj.sample(uniform_t)
    # Breaks are sampled from both sides so that values at a discontinuity are both seen.
    eps = 1e-9 * max(1.0, traj.duration)
    edges = np.concatenate([traj.breaks[1:-1] - eps, traj.breaks])
    at_breaks = traj.sample(edges)
    times = np.concatenate([uniform.t, at_breaks.t])
    qd = np.vstack([uniform.qd, at_breaks.qd])
    qdd = np.vstack([uniform.qdd, at_breaks.qdd])
    q = np.vstack([uniform.q, at_breaks.q])

    reasons: list[str] = []
    velocity_ratio, lines = _ratio_check(
        "velocity", qd, limits.velocity, times, tolerance, peak_abs(traj, 1)
    )
    reasons += lines
    acceleration_ratio, lines = _ratio_check(
        "acceleration", qdd, limits.acceleration, times, tolerance, peak_abs(traj, 2)
    )
    reasons += lines
    jerk_ratio = None
    if limits.jerk is not None:
        qddd = np.vstack([uniform.qddd, at_breaks.qddd])
        jerk_ratio, lines = _ratio_check(
            "jerk", qddd, limits.jerk, times, tolerance, peak_abs(traj, 3)
        )
        if check_jerk:
            reasons += lines

    position_violation, lines = _position_check(q, times, limits, tolerance)
    reasons += lines
    jumps, lines = _jump_checks(
        uniform, limits, velocity_ratio, acceleration_ratio, tolerance, check_jerk
    )
    reasons += lines
    jump_q, jump_qd, jump_qdd = jumps
    n_collisions, lines = _collision_samples(collision_check, uniform)
    reasons += lines

    return TrajectoryReport(
        ok=not reasons,
        duration=traj.duration,
        max_velocity_ratio=float(velocity_ratio.max()),
        max_acceleration_ratio=float(acceleration_ratio.max()),
        max_jerk_ratio=None if jerk_ratio is None else float(jerk_ratio.max()),
        velocity_ratio=velocity_ratio,
        acceleration_ratio=acceleration_ratio,
        jerk_ratio=jerk_ratio,
        position_violation=position_violation,
        max_jump_q=jump_q,
        max_jump_qd=jump_qd,
        max_jump_qdd=jump_qdd,
        sample_rate_hz=float(rate_hz),
        n_samples=int(times.shape[0]),
        n_collisions=n_collisions,
        reasons=reasons,
    )


def _position_check(
    q: np.ndarray, times: np.ndarray, limits: JointLimits, tolerance: float
) -> tuple[float, list[str]]:
    """The largest excursion outside the position limits [rad] and its reason (if over)."""
    below = limits.lower[None, :] - q
    above = q - limits.upper[None, :]
    excursion = np.maximum(below, above)
    violation = float(max(0.0, excursion.max()))
    if violation <= tolerance:
        return violation, []
    k, j = np.unravel_index(int(np.argmax(excursion)), excursion.shape)
    side = "below lower" if below[k, j] > above[k, j] else "above upper"
    return violation, [
        f"joint {j + 1} position {q[k, j]:.6g} rad {side} limit by "
        f"{excursion[k, j]:.3g} rad at t={times[k]:.4g} s"
    ]


def _largest_jump(values: np.ndarray) -> tuple[float, np.ndarray]:
    """The largest step between consecutive samples, overall and per joint."""
    if values.shape[0] < 2:
        return 0.0, np.zeros(values.shape[1])
    steps = np.abs(np.diff(values, axis=0))
    return float(steps.max()), steps.max(axis=0)


def _jump_checks(
    uniform, limits: JointLimits, velocity_ratio: np.ndarray, acceleration_ratio: np.ndarray,
    tolerance: float, check_jerk: bool,
) -> tuple[tuple[float, float, float], list[str]]:  # fmt: skip
    """Discontinuities between the uniform samples: ``((jump_q, jump_qd, jump_qdd), reasons)``.

    Between two samples a continuous trajectory moves at most (its peak rate) x dt; more than
    that (with a 5% margin for peaks between samples) is a discontinuity.
    """
    t = uniform.t
    dt = float(np.max(np.diff(t))) if t.shape[0] > 1 else 0.0
    jump_q, per_q = _largest_jump(uniform.q)
    jump_qd, per_qd = _largest_jump(uniform.qd)
    jump_qdd, _ = _largest_jump(uniform.qdd)
    peak_qd = velocity_ratio * limits.velocity  # exact per-joint peaks (samples and pieces)
    peak_qdd = acceleration_ratio * limits.acceleration
    allowed_q = 1.05 * peak_qd * dt + tolerance
    allowed_qd = 1.05 * peak_qdd * dt + tolerance
    reasons = [
        f"joint {j + 1} position jumps {per_q[j]:.3g} rad between samples"
        for j in np.flatnonzero(per_q > allowed_q)
    ]
    reasons += [
        f"joint {j + 1} velocity jumps {per_qd[j]:.3g} rad/s between samples"
        for j in np.flatnonzero(per_qd > allowed_qd)
    ]
    if limits.jerk is not None and check_jerk:
        # With a jerk limit the acceleration must not step either.
        dof = uniform.q.shape[1]
        per_qdd = np.abs(np.diff(uniform.qdd, axis=0)).max(axis=0) if dt else np.zeros(dof)
        allowed_qdd = limits.jerk * dt * (1 + 1e-3) + tolerance
        reasons += [
            f"joint {j + 1} acceleration jumps {per_qdd[j]:.3g} rad/s^2 between samples"
            for j in np.flatnonzero(per_qdd > allowed_qdd)
        ]
    return (jump_q, jump_qd, jump_qdd), reasons


def _collision_samples(collision_check: CollisionCheck | None, uniform) -> tuple[int, list[str]]:
    """The uniform samples in collision: ``(count, reasons)``."""
    if collision_check is None:
        return 0, []
    hits = np.asarray(collision_check(uniform.q), dtype=bool).reshape(-1)
    if hits.shape[0] != uniform.q.shape[0]:
        raise InvalidInput(
            "collision_check", f"{hits.shape[0]} results", f"{uniform.q.shape[0]} booleans"
        )
    n = int(hits.sum())
    if not n:
        return 0, []
    first = int(np.argmax(hits))
    return n, [f"in collision at t={uniform.t[first]:.4g} s ({n} of {hits.shape[0]} samples)"]
