"""The one joint-trajectory type: a piecewise polynomial in time, sampled at any rate.

Every profile in :mod:`arm.trajectory` (cubic, quintic, spline, LSPB, toppra, ruckig) returns a
:class:`Trajectory`. It is continuous where its generator made it so; samples give position,
velocity, acceleration and jerk exactly (no finite differences).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from arm.errors import InvalidInput, check_finite_vector
from arm.trajectory import _poly


class TrajectorySample(NamedTuple):
    """Samples of a trajectory.

    Attributes:
        t: times [s], shape (N,) (or () for a scalar time).
        q: positions [rad], shape (N, dof) (or (dof,)).
        qd: velocities [rad/s], same shape as q.
        qdd: accelerations [rad/s^2], same shape as q.
        qddd: jerks [rad/s^3], same shape as q.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qddd: np.ndarray


def _check_times(field: str, t: Any) -> np.ndarray:
    times = check_finite_vector(field, t)
    if times.shape[0] < 2:
        raise InvalidInput(field, times, "at least 2 times [s]")
    steps = np.diff(times)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise InvalidInput(f"{field}[{k + 1}]", float(times[k + 1]), f"a time > {times[k]} s")
    return times


def _check_samples(field: str, value: Any, n: int, dof: int | None) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(field, value, "an (N, dof) array of numbers") from None
    if array.ndim == 1 and dof in (None, 1) and array.shape[0] == n:
        array = array[:, None]
    want = f"shape ({n}, {dof if dof is not None else 'dof'})"
    if array.ndim != 2 or array.shape[0] != n or (dof is not None and array.shape[1] != dof):
        raise InvalidInput(field, f"shape {array.shape}", want)
    if not np.all(np.isfinite(array)):
        bad = int(np.argwhere(~np.isfinite(array))[0][0])
        raise InvalidInput(f"{field}[{bad}]", array[bad], "finite numbers (no NaN or inf)")
    return array


class Trajectory:
    """A joint trajectory: piecewise polynomial of time, ``K`` pieces, ``dof`` joints.

    On piece ``k``, ``q(t) = sum_m coeffs[k, m] * (t - breaks[k]) ** m``.

    Args:
        breaks: piece boundaries [s], shape (K + 1,), strictly increasing. The trajectory runs
            from ``breaks[0]`` (usually 0) to ``breaks[-1]``.
        coeffs: local power-basis coefficients, shape (K, degree + 1, dof) [rad, rad/s, ...].

    Sampling clamps times to ``[t_start, t_end]``: before the start the arm holds the first
    sample, after the end the last one.
    """

    def __init__(self, breaks: Any, coeffs: Any):
        breaks = np.array(_check_times("breaks", breaks))  # own copies: frozen below
        coeffs = np.array(coeffs, dtype=float)
        k = breaks.shape[0] - 1
        if coeffs.ndim != 3 or coeffs.shape[0] != k or coeffs.shape[2] < 1:
            raise InvalidInput("coeffs", f"shape {coeffs.shape}", f"shape ({k}, degree + 1, dof)")
        if not np.all(np.isfinite(coeffs)):
            raise InvalidInput("coeffs", "non-finite values", "finite coefficients")
        breaks.setflags(write=False)
        coeffs.setflags(write=False)
        self._breaks = breaks
        self._coeffs = coeffs

    def _deriv(self, order: int) -> np.ndarray:
        """Coefficients of the ``order``-th derivative (computed when first needed)."""
        cache = self.__dict__.setdefault("_deriv_cache", {})
        if order not in cache:
            cache[order] = _poly.derivative_coeffs(self._coeffs, order) if order else self._coeffs
        return cache[order]

    # ---- construction -------------------------------------------------------------------

    @classmethod
    def from_samples(
        cls, t: Any, q: Any, qd: Any, qdd: Any | None = None, qdd_before: Any | None = None
    ) -> Trajectory:
        """Rebuild a continuous trajectory through samples.

        Piecewise quintic Hermite through q, qd, qdd at each sample (cubic Hermite through q, qd
        when ``qdd`` is None), so the result reproduces every sample exactly, and any piecewise
        polynomial of degree <= 5 sampled at its breaks (with ``qdd_before`` where its
        acceleration steps) is reproduced exactly everywhere.

        Args:
            t: sample times [s], shape (N,), N >= 2, strictly increasing.
            q: positions [rad], shape (N, dof).
            qd: velocities [rad/s], shape (N, dof).
            qdd: accelerations [rad/s^2], shape (N, dof), or None; where the acceleration
                steps at a sample, the value just after it.
            qdd_before: accelerations just before each sample [rad/s^2], shape (N, dof), or
                None when the acceleration is continuous (then ``qdd`` serves both sides).
        """
        times = _check_times("t", t)
        n = times.shape[0]
        q = _check_samples("q", q, n, None)
        dof = q.shape[1]
        qd = _check_samples("qd", qd, n, dof)
        h = np.diff(times)
        if qdd is None:
            coeffs = _poly.cubic_hermite(h, q[:-1], qd[:-1], q[1:], qd[1:])
        else:
            qdd = _check_samples("qdd", qdd, n, dof)
            end = qdd if qdd_before is None else _check_samples("qdd_before", qdd_before, n, dof)
            coeffs = _poly.quintic_hermite(h, q[:-1], qd[:-1], qdd[:-1], q[1:], qd[1:], end[1:])
        return cls(times, coeffs)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Trajectory:
        """Rebuild from the trajectory JSON layout ``{t, q, qd, qdd[, qdd_before]}``.

        See :meth:`to_dict`; ``qdd_before`` is optional (continuous acceleration without it).
        """
        if not isinstance(data, dict):
            raise InvalidInput("trajectory", type(data).__name__, "a mapping with t, q, qd, qdd")
        missing = [key for key in ("t", "q", "qd") if key not in data]
        if missing:
            raise InvalidInput(f"trajectory.{missing[0]}", "missing", "t, q, qd and qdd lists")
        return cls.from_samples(
            data["t"], data["q"], data["qd"], data.get("qdd"), data.get("qdd_before")
        )

    @classmethod
    def hold(cls, q: Any, duration: float) -> Trajectory:
        """Stand still at ``q`` [rad], shape (dof,), for ``duration`` [s] > 0."""
        q = check_finite_vector("q", q)
        if not (np.isfinite(duration) and duration > 0):
            raise InvalidInput("duration", duration, "a positive duration [s]")
        return cls([0.0, float(duration)], q[None, None, :])

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a trajectory written by :meth:`save` (.json or .csv)."""
        from arm.trajectory import io

        return io.load_trajectory(path)

    # ---- properties ---------------------------------------------------------------------

    @property
    def breaks(self) -> np.ndarray:
        """Piece boundaries [s], shape (K + 1,)."""
        return self._breaks

    @property
    def coeffs(self) -> np.ndarray:
        """Local power-basis coefficients, shape (K, degree + 1, dof)."""
        return self._coeffs

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(self._coeffs.shape[2])

    @property
    def degree(self) -> int:
        """Polynomial degree of the pieces."""
        return int(self._coeffs.shape[1] - 1)

    @property
    def t_start(self) -> float:
        """Start time [s] (0 unless shifted)."""
        return float(self._breaks[0])

    @property
    def t_end(self) -> float:
        """End time [s]."""
        return float(self._breaks[-1])

    @property
    def duration(self) -> float:
        """Duration [s]."""
        return float(self._breaks[-1] - self._breaks[0])

    @property
    def q_start(self) -> np.ndarray:
        """Position at the start [rad], shape (dof,)."""
        return self.sample(self.t_start).q

    @property
    def q_end(self) -> np.ndarray:
        """Position at the end [rad], shape (dof,)."""
        return self.sample(self.t_end).q

    def derivative(self, order: int = 1) -> Trajectory:
        """The ``order``-th time derivative as a trajectory on the same breaks (0 <= order <= 3)."""
        if order not in (0, 1, 2, 3):
            raise InvalidInput("order", order, "0, 1, 2 or 3")
        return Trajectory(self._breaks, self._deriv(order))

    def __repr__(self) -> str:
        return (
            f"Trajectory(dof={self.dof}, duration={self.duration:.6g} s, "
            f"pieces={self._coeffs.shape[0]}, degree={self.degree})"
        )

    # ---- sampling -----------------------------------------------------------------------

    def sample(self, t: Any) -> TrajectorySample:
        """Position, velocity, acceleration and jerk at time(s) ``t`` [s], clamped to the span.

        Args:
            t: a time or an array of times, shape (N,).

        Returns:
            a :class:`TrajectorySample`; arrays of shape (N, dof), or (dof,) for a scalar t.
        """
        scalar = np.ndim(t) == 0
        times = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        if not np.all(np.isfinite(times)):
            raise InvalidInput("t", t, "finite times [s]")
        times = np.clip(times, self._breaks[0], self._breaks[-1])
        index = np.searchsorted(self._breaks, times, side="right") - 1
        index = np.clip(index, 0, self._coeffs.shape[0] - 1)
        tau = times - self._breaks[index]
        values = _poly.evaluate_derivatives(self._coeffs, index, tau)
        if scalar:
            return TrajectorySample(times[0], *(v[0] for v in values))
        return TrajectorySample(times, *values)

    def sample_times(self, rate_hz: float) -> np.ndarray:
        """Times [s] at ``rate_hz`` from the start, the last one exactly at the end, shape (N,)."""
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise InvalidInput("rate_hz", rate_hz, "a positive rate [Hz]")
        dt = 1.0 / float(rate_hz)
        n = int(np.floor(self.duration / dt + 1e-9))
        times = self.t_start + dt * np.arange(n + 1)
        if self.t_end - times[-1] > 1e-9 * max(1.0, self.duration):
            times = np.append(times, self.t_end)
        else:
            times[-1] = self.t_end
        return times

    def resample(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Samples at a fixed rate, ending exactly at the end.

        Returns:
            (t [s] shape (N,), q (N, dof) [rad], qd (N, dof) [rad/s], qdd (N, dof) [rad/s^2]).
        """
        s = self.sample(self.sample_times(rate_hz))
        return s.t, s.q, s.qd, s.qdd

    # ---- transformation -----------------------------------------------------------------

    def shifted(self, dt: float) -> Trajectory:
        """The same motion starting ``dt`` [s] later."""
        if not np.isfinite(dt):
            raise InvalidInput("dt", dt, "a finite time shift [s]")
        return Trajectory(self._breaks + float(dt), self._coeffs)

    def time_scaled(self, factor: float) -> Trajectory:
        """The same path run ``factor`` times slower (duration x factor, qd / factor, ...)."""
        if not (np.isfinite(factor) and factor > 0):
            raise InvalidInput("factor", factor, "a positive time-scale factor")
        powers = float(factor) ** -np.arange(self._coeffs.shape[1])
        breaks = self.t_start + (self._breaks - self.t_start) * float(factor)
        return Trajectory(breaks, self._coeffs * powers[None, :, None])

    def window(self, t0: float, t1: float) -> Trajectory:
        """The part between times ``t0`` < ``t1`` [s] (clamped to the span), starting at 0."""
        lo = max(float(t0), self.t_start)
        hi = min(float(t1), self.t_end)
        if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
            raise InvalidInput(
                "window", [t0, t1], f"t0 < t1 overlapping [{self.t_start}, {self.t_end}] s"
            )
        inner = self._breaks[(self._breaks > lo) & (self._breaks < hi)]
        breaks = np.concatenate([[lo], inner, [hi]])
        starts = breaks[:-1]
        index = np.clip(
            np.searchsorted(self._breaks, starts, side="right") - 1, 0, self._coeffs.shape[0] - 1
        )
        tau = starts - self._breaks[index]
        n = self._coeffs.shape[1]
        values = _poly.evaluate_derivatives(self._coeffs, index, tau, orders=n)
        factorial = np.cumprod(np.concatenate([[1.0], np.arange(1, n)]))
        coeffs = np.stack([v / f for v, f in zip(values, factorial, strict=True)], axis=1)
        return Trajectory(breaks - lo, coeffs)

    # ---- export -------------------------------------------------------------------------

    def to_dict(self, rate_hz: float | None = None) -> dict[str, list]:
        """The trajectory JSON layout ``{t, q, qd, qdd}``, times in s from 0, joints in rad.

        Where the acceleration steps at a sample (toppra, LSPB), ``qdd`` holds the value just
        after it and an extra field ``qdd_before`` the value just before, for every sample; it is
        absent when the acceleration is continuous.

        Args:
            rate_hz: sample at this rate; None samples at the piece breaks, which is lossless
                (:meth:`from_dict` rebuilds pieces of degree <= 5 exactly).
        """
        times = self._breaks if rate_hz is None else self.sample_times(rate_hz)
        s = self.sample(times)
        data = {
            "t": (s.t - self.t_start).tolist(),
            "q": s.q.tolist(),
            "qd": s.qd.tolist(),
            "qdd": s.qdd.tolist(),
        }
        before = self.acceleration_before(times)
        scale = max(1.0, float(np.abs(s.qdd).max()))
        if np.abs(before - s.qdd).max() > 1e-12 * scale:
            data["qdd_before"] = before.tolist()
        return data

    def acceleration_before(self, t: Any) -> np.ndarray:
        """Accelerations just before times ``t`` (left limits) [rad/s^2], shape (N, dof).

        Equal to ``sample(t).qdd`` except at a break where the acceleration steps; at the start
        the value at the start.
        """
        times = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), self.t_start, self.t_end)
        index = np.searchsorted(self._breaks, times, side="left") - 1
        index = np.clip(index, 0, self._coeffs.shape[0] - 1)
        tau = times - self._breaks[index]
        return _poly.horner(self._deriv(2), index, tau)

    def save(self, path: str | Path, rate_hz: float | None = None) -> Path:
        """Write as .json (the trajectory JSON) or .csv (t, q1.., qd1.., qdd1.. [qdd_before1..])."""
        from arm.trajectory import io

        return io.save_trajectory(self, path, rate_hz=rate_hz)


def concatenate(trajectories: Sequence[Trajectory], *, tolerance: float = 1e-6) -> Trajectory:
    """Run trajectories one after another (each starts when the previous one ends).

    Args:
        trajectories: one or more trajectories with the same dof.
        tolerance: largest allowed position jump at a junction [rad].

    Raises:
        InvalidInput: empty list, mismatched dof, or a position jump larger than ``tolerance``.
    """
    items = list(trajectories)
    if not items:
        raise InvalidInput("trajectories", items, "at least one trajectory")
    dof = items[0].dof
    n_coeffs = max(tr.coeffs.shape[1] for tr in items)
    breaks = [items[0].breaks - items[0].t_start]
    coeffs = [_poly.pad_degree(items[0].coeffs, n_coeffs)]
    for i, tr in enumerate(items[1:], start=1):
        if tr.dof != dof:
            raise InvalidInput(f"trajectories[{i}].dof", tr.dof, f"{dof} joints")
        jump = float(np.max(np.abs(tr.q_start - items[i - 1].q_end)))
        if jump > tolerance:
            raise InvalidInput(
                f"trajectories[{i}]", f"position jump {jump:.3g} rad", f"<= {tolerance} rad"
            )
        breaks.append(tr.breaks[1:] - tr.t_start + breaks[-1][-1])
        coeffs.append(_poly.pad_degree(tr.coeffs, n_coeffs))
    return Trajectory(np.concatenate(breaks), np.concatenate(coeffs))
