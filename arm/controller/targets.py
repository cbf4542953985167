"""What the executor sends and tracks, cycle by cycle: a precomputed table or an online source.

:class:`TargetTable` samples a verified trajectory once, before motion, at the control period:
joint positions, speeds, accelerations and the TCP positions of every sample, and the guard's
verdict on every sample as a command (:meth:`arm.controller.safety.CommandGuard.check_table`).
A control cycle then only looks rows up (no trajectory evaluation, no FK of the reference, no
allocation); the only per-cycle geometry left is the FK of the measured joints
(:class:`TcpPoint`, a compiled kernel on preallocated buffers).

:class:`LiveTargets` serves an online source (``follow()``): every target is sampled and
checked as it comes (the guard with its acceleration and jerk history, and a collision check
when one is given).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from arm._fk_kernel import fk_points
from arm.controller import faults as fk
from arm.controller.safety import CollisionCheck, CommandGuard
from arm.kinematics import chain_for, fk_positions
from arm.model import ArmModel
from arm.trajectory import Trajectory

#: ``source(t) -> (q, qd, qdd)`` at time t [s] since the start.
TargetSource = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


class TcpPoint:
    """p_BT [m] of one joint vector through the compiled FK kernel, on reused buffers."""

    def __init__(self, arm: ArmModel):
        self._C = chain_for(arm, "tcp")
        self._Q = np.zeros((1, arm.dof))
        self._out = np.zeros((1, 3))

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """TCP position of ``q`` [rad], shape (dof,) -> (3,) (a view of the buffer: copy it
        to keep it past the next call)."""
        self._Q[0] = q
        fk_points(self._C, self._Q, self._out)
        return self._out[0]


class TargetTable:
    """A trajectory sampled every ``period`` [s] from 0 to its end (the end sample last, with
    zero acceleration: the end point is held), with the guard's verdict on each row.

    Attributes:
        q, qd, qdd: rows [rad, rad/s, rad/s^2], shape (N, dof).
        p: TCP positions of ``q`` [m], shape (N, 3).
        first_bad: index of the first row the guard refuses as a command (N when none).
        bad: (fault kind, message) for that row, or None.
    """

    def __init__(self, traj: Trajectory, arm: ArmModel, guard: CommandGuard, period: float):
        duration = float(traj.duration)
        n = int(math.floor(duration / period + 1e-9)) + 1
        times = np.arange(n) * period
        if times[-1] < duration - 1e-12:
            times = np.append(times, duration)
        times[-1] = duration
        s = traj.sample(times)
        self.period = period
        self.duration = duration
        self.q = np.ascontiguousarray(s.q, dtype=float)
        self.qd = np.ascontiguousarray(s.qd, dtype=float)
        self.qdd = np.ascontiguousarray(s.qdd, dtype=float)
        self.qdd[-1] = 0.0
        self.p = fk_positions(arm, self.q)
        self.n = len(times)
        self.first_bad, self.bad = guard.check_table(self.q, self.qd, period)

    def index(self, t: float) -> int:
        """The row nearest time ``t`` [s] (the last row from the end on)."""
        i = int(t / self.period + 0.5)
        return i if i < self.n else self.n - 1

    def ref(self, t: float):
        """(q, qd, qdd, p_BT) at ``t`` [s]: views into the table."""
        i = self.index(t)
        return self.q[i], self.qd[i], self.qdd[i], self.p[i]


class TableCommands:
    """Commands from a :class:`TargetTable`: each cycle the row ``lead`` ahead, refused from
    the first row the guard refused. The first command is checked for its step from the
    measured start; a later step that skips rows (after a late cycle) moves along verified
    rows over their own time, so it needs no new check."""

    def __init__(self, table: TargetTable, guard: CommandGuard, q_start: np.ndarray):
        self.table = table
        self.guard = guard
        self._last = -1
        self._q_start = np.array(q_start, dtype=float)

    def command(self, t: float, dt: float):
        """``(q, qd, qdd)`` to send at ``t`` [s] or a (kind, message) refusal; ``dt`` [s] is
        the time since the previous command."""
        tab = self.table
        j = tab.index(t)
        if j >= tab.first_bad:
            return tab.bad
        q = tab.q[j]
        if self._last < 0:
            bad = self.guard.check_step(q, self._q_start, dt)
            if bad is not None:
                return bad
        self._last = j
        return q, tab.qd[j], tab.qdd[j]


class LiveTargets:
    """References and commands of an online source (``Executor.follow``)."""

    def __init__(
        self,
        source: TargetSource,
        arm: ArmModel,
        guard: CommandGuard,
        duration: float,
        q_start: np.ndarray,
        collision_check: CollisionCheck | None = None,
    ):
        self.source = source
        self.duration = float(duration)
        self.guard = guard
        self.tcp = TcpPoint(arm)
        self.collision_check = collision_check
        self.history = guard.history(q_start)
        end = self._sample(self.duration)
        self.q_end = end[0]

    def _sample(self, t: float):
        if t < self.duration:
            q, qd, qdd = self.source(t)
            return np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float)
        q, qd, _ = self.source(self.duration)
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        return q, qd, np.zeros_like(q)

    def ref(self, t: float):
        """(q, qd, qdd, p_BT) at ``t`` [s]."""
        q, qd, qdd = self._sample(t)
        return q, qd, qdd, self.tcp(q).copy()

    def command(self, t: float, dt: float):
        """The target at ``t`` [s], checked (guard with history, collisions), or a refusal."""
        q, qd, qdd = self._sample(t)
        bad = self.guard.check(q, qd, self.history.q_previous, dt)
        if bad is None:
            bad = self.history.check(q, dt)
        if bad is None and self.collision_check is not None:
            hit = np.asarray(self.collision_check(q[None, :]), dtype=bool).reshape(-1)
            if hit.size and hit[0]:
                bad = (fk.COLLISION, "target in collision with the scene")
        if bad is not None:
            return bad
        self.history.push(q, dt)
        return q, qd, qdd
