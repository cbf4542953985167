"""The kinematic arm inside the simulated UR controller.

Joint positions are integrated from the active motion command under velocity and acceleration
limits; there are no dynamics (the arm is where its commanded trajectory says it is). Motions:

- ``move_j``: UR ``movej`` semantics, a joint-synchronised trapezoidal profile whose leading
  joint moves at speed ``v`` [rad/s] with acceleration ``a`` [rad/s^2], both reduced so that
  no joint exceeds its own limits. Starts from the current position (from rest).
- ``servo_j``: tracks a streamed joint target. Each new target is reached by a linear reference
  in ``time`` [s]; the arm follows the reference with velocity feedforward plus a proportional
  correction whose time constant is ``10 * lookahead_time / gain`` [s] (3.3 ms at UR's
  defaults 0.1 s / 300: a shorter lookahead or a higher gain tracks tighter), capped so that
  large errors (targets arriving in bursts) are closed without overshooting into a limit
  cycle; accelerations stay within twice the arm's limits.
- ``move_l``: UR ``movel``: the TCP on a straight line (:mod:`arm.controller.ursim.linear`
  gives the joint samples) under a trapezoid on the path length, ``v`` [m/s] and ``a``
  [m/s^2], slowed so that no joint exceeds its velocity limit.
- ``speed_j``: ramps the joint velocity to a target with acceleration ``a`` and holds it.
- ``stop``: joint-synchronised deceleration at ``deceleration`` [rad/s^2] to rest.

Positions are clamped to the joint limits every step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from arm.limits import JointLimits

IDLE = "idle"
MOVE = "movej"
LINE = "movel"
SERVO = "servoj"
SPEED = "speedj"
STOP = "stop"


@dataclass
class _Profile:
    """A trapezoidal profile along the straight joint-space line q0 -> q0 + dq."""

    q0: np.ndarray
    direction: np.ndarray  # dq / D, shape (6,)
    length: float  # D = max |dq_i| [rad]
    a: float
    v_peak: float
    t_acc: float
    duration: float
    t: float = 0.0

    def sample(self, t: float) -> tuple[float, float, float]:
        """Path position s [rad], speed [rad/s] and acceleration [rad/s^2] at time t [s]."""
        t = min(max(t, 0.0), self.duration)
        a, tacc, T, vp = self.a, self.t_acc, self.duration, self.v_peak
        if t < tacc:
            return 0.5 * a * t * t, a * t, a
        if t <= T - tacc:
            return 0.5 * a * tacc * tacc + vp * (t - tacc), vp, 0.0
        rest = T - t
        return self.length - 0.5 * a * rest * rest, a * rest, -a


def trapezoid(
    q0: np.ndarray, q1: np.ndarray, v: float, a: float, limits: JointLimits
) -> _Profile | None:
    """The movej profile from q0 to q1, or None when they coincide.

    The leading joint (largest |dq|) runs at ``v`` and ``a``; both are lowered so that every
    joint's share stays within its own velocity and acceleration limit.
    """
    dq = np.asarray(q1, dtype=float) - q0
    distances = np.abs(dq)
    length = float(distances.max())
    if length < 1e-12:
        return None
    moving = distances > 0
    ratio = length / distances[moving]
    v = min(float(v), float(np.min(limits.velocity[moving] * ratio)))
    a = min(float(a), float(np.min(limits.acceleration[moving] * ratio)))
    if length <= v * v / a:
        t_acc = math.sqrt(length / a)
        v_peak = a * t_acc
        duration = 2.0 * t_acc
    else:
        t_acc = v / a
        v_peak = v
        duration = length / v + t_acc
    return _Profile(q0.copy(), dq / length, length, a, v_peak, t_acc, duration)


def _scalar_trapezoid(length: float, v: float, a: float) -> _Profile:
    if length <= v * v / a:
        t_acc = math.sqrt(length / a)
        return _Profile(np.zeros(6), np.zeros(6), length, a, a * t_acc, t_acc, 2.0 * t_acc)
    return _Profile(np.zeros(6), np.zeros(6), length, a, v, v / a, length / v + v / a)


@dataclass
class _Line:
    """A joint path Q (K, 6) at path lengths s (K,) run under a scalar trapezoid."""

    Q: np.ndarray
    s: np.ndarray
    profile: _Profile

    def at(self, s: float) -> np.ndarray:
        return np.array([np.interp(s, self.s, self.Q[:, j]) for j in range(self.Q.shape[1])])


class KinematicArm:
    """Joint state of the simulated arm and the motion it is executing.

    Args:
        q0: initial joint positions [rad], shape (6,).
        limits: joint limits (positions, velocities, accelerations).
        servo_acceleration_margin: servoj may accelerate up to this times the arm's limits.
    """

    def __init__(self, q0: np.ndarray, limits: JointLimits, servo_acceleration_margin: float = 2.0):
        self.limits = limits
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros_like(self.q)
        self.qdd = np.zeros_like(self.q)
        self.mode = IDLE
        self._profile: _Profile | None = None
        self._servo_ref = self.q.copy()
        self._servo_target = self.q.copy()
        self._servo_velocity = np.zeros_like(self.q)
        self._servo_remaining = 0.0
        self._servo_k = 300.0
        self._servo_acc = limits.acceleration * servo_acceleration_margin
        self._speed_target = np.zeros_like(self.q)
        self._line: _Line | None = None
        self._speed_acc = 1.0
        self._stop_dec = 1.0

    # -- commands ------------------------------------------------------------------------
    def move_j(self, target: np.ndarray, speed: float, acceleration: float) -> None:
        """Start a movej to ``target`` [rad] with leading-joint ``speed`` and ``acceleration``."""
        target = np.clip(np.asarray(target, dtype=float), self.limits.lower, self.limits.upper)
        self._profile = trapezoid(
            self.q, target, max(speed, 1e-6), max(acceleration, 1e-6), self.limits
        )
        self.qd[:] = 0.0
        self.mode = MOVE if self._profile is not None else IDLE

    def move_l(self, Q: np.ndarray, s: np.ndarray, speed: float, acceleration: float) -> None:
        """Run along joint samples ``Q`` (K, 6) at TCP path lengths ``s`` (K,) [m] with TCP
        ``speed`` [m/s] and ``acceleration`` [m/s^2] (see the module docstring)."""
        length = float(s[-1])
        self.qd[:] = 0.0
        if length < 1e-9:
            self.mode = IDLE
            return
        slope = np.max(np.abs(np.diff(Q, axis=0)) / np.diff(s)[:, None], axis=0)  # dq/ds
        moving = slope > 1e-12
        v = max(float(speed), 1e-6)
        if moving.any():
            v = min(v, float(np.min(self.limits.velocity[moving] / slope[moving])))
        self._line = _Line(Q, s, _scalar_trapezoid(length, v, max(float(acceleration), 1e-6)))
        self.mode = LINE

    def servo_j(self, target: np.ndarray, time: float, lookahead_time: float, gain: float) -> None:
        """Set (or update) the servo target [rad], reached by the reference in ``time`` [s]."""
        target = np.asarray(target, dtype=float)
        if self.mode != SERVO:
            self.mode = SERVO
            self._servo_ref = self.q.copy()
            self._servo_target = self.q.copy()
            self._servo_remaining = 0.0
        self._servo_k = max(gain, 1.0) / (10.0 * max(lookahead_time, 1e-3))
        if not np.array_equal(target, self._servo_target):
            self._servo_target = target.copy()
            self._servo_remaining = max(time, 1e-4)
            self._servo_velocity = (target - self._servo_ref) / self._servo_remaining

    def speed_j(self, qd: np.ndarray, acceleration: float) -> None:
        """Ramp the joint velocity to ``qd`` [rad/s] at ``acceleration`` [rad/s^2] and hold it."""
        self.mode = SPEED
        self._speed_target = np.clip(
            np.asarray(qd, dtype=float), -self.limits.velocity, self.limits.velocity
        )
        self._speed_acc = max(acceleration, 1e-6)

    def stop(self, deceleration: float) -> None:
        """Decelerate all joints together at ``deceleration`` [rad/s^2] to rest."""
        self._stop_dec = max(deceleration, 1e-6)
        self.mode = STOP if np.any(self.qd != 0.0) else IDLE
        if self.mode == IDLE:
            self.qdd[:] = 0.0

    @property
    def busy(self) -> bool:
        """True while a movej or a stop is still under way."""
        return self.mode in (MOVE, LINE, STOP)

    # -- integration -----------------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Advance the arm by ``dt`` [s]."""
        qd_old = self.qd.copy()
        if self.mode == MOVE:
            prof = self._profile
            prof.t += dt
            s, sd, _ = prof.sample(prof.t)
            self.q = prof.q0 + prof.direction * s
            self.qd = prof.direction * sd
            if prof.t >= prof.duration - 1e-9:
                self.q = prof.q0 + prof.direction * prof.length
                self.qd[:] = 0.0
                self.mode = IDLE
        elif self.mode == LINE:
            prof = self._line.profile
            prof.t += dt
            s, _, _ = prof.sample(prof.t)
            q_new = self._line.at(s)
            self.qd = (q_new - self.q) / dt
            self.q = q_new
            if prof.t >= prof.duration - 1e-9:
                self.q = self._line.Q[-1].copy()
                self.qd[:] = 0.0
                self.mode = IDLE
        elif self.mode == SERVO:
            self._step_servo(dt)
        elif self.mode == SPEED:
            dv = self._speed_target - self.qd
            peak = float(np.max(np.abs(dv)))
            limit = self._speed_acc * dt
            self.qd = self.qd + (dv if peak <= limit else dv * (limit / peak))
            self.q = self.q + 0.5 * (qd_old + self.qd) * dt
        elif self.mode == STOP:
            peak = float(np.max(np.abs(self.qd)))
            limit = self._stop_dec * dt
            if peak <= limit:
                self.qd[:] = 0.0
                self.mode = IDLE
            else:
                self.qd = self.qd * ((peak - limit) / peak)
            self.q = self.q + 0.5 * (qd_old + self.qd) * dt
        else:
            self.qd[:] = 0.0
        clamped = np.clip(self.q, self.limits.lower, self.limits.upper)
        hit = clamped != self.q
        if np.any(hit):
            self.q = clamped
            self.qd[hit] = 0.0
        self.qdd = (self.qd - qd_old) / dt

    def _step_servo(self, dt: float) -> None:
        qd_old = self.qd
        # the correction closes the error at the step's start; the feedforward carries the
        # arm along the reference's motion (measured after the ref moved, the error would
        # count that motion twice and the arm would lead the reference by a cycle)
        error = self._servo_ref - self.q
        if self._servo_remaining > 0.0:
            step = min(dt, self._servo_remaining)
            self._servo_ref = self._servo_ref + self._servo_velocity * step
            self._servo_remaining -= step
            feedforward = self._servo_velocity * (step / dt)
            if self._servo_remaining <= 0.0:
                self._servo_ref = self._servo_target.copy()
        else:
            feedforward = np.zeros_like(self.q)
        k = min(self._servo_k, 1.0 / dt)
        # proportional correction, never faster than what half the acceleration budget can
        # brake to rest within the error: no limit cycle when the targets come in bursts
        magnitude = np.minimum(k * np.abs(error), np.sqrt(self._servo_acc * np.abs(error)))
        qd = feedforward + np.sign(error) * magnitude
        qd = np.clip(qd, -self.limits.velocity, self.limits.velocity)
        dv_max = self._servo_acc * dt
        qd = np.clip(qd, qd_old - dv_max, qd_old + dv_max)
        self.qd = qd
        self.q = self.q + 0.5 * (qd_old + qd) * dt
