"""``ik()``: one entry point choosing the analytic solver when the arm allows it."""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from arm.errors import InvalidInput, UnknownName, check_finite_vector
from arm.ik.analytic import INVALID_POSE, OK, RIGID_TOL, AnalyticSolver, describe_status
from arm.ik.geometry import ur_geometry
from arm.ik.numeric import NumericIkOptions, solve_numeric
from arm.ik.result import IkResult
from arm.model import ArmModel

SOLVERS = ("auto", "analytic", "numeric")
FRAMES = ("tcp", "flange")

_SOLVERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def check_pose(field: str, X: np.ndarray) -> np.ndarray:
    """``X`` as a float64 4x4 rigid transform, or InvalidInput naming ``field``."""
    try:
        X = np.ascontiguousarray(X, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(field, X, "a 4x4 rigid transform") from None
    if X.shape != (4, 4):
        raise InvalidInput(field, f"shape {X.shape}", "a 4x4 rigid transform")
    if not np.all(np.isfinite(X)):
        raise InvalidInput(field, X, "finite numbers (no NaN or inf)")
    R = X[:3, :3]
    if (
        np.abs(R.T @ R - np.eye(3)).max() > RIGID_TOL
        or np.linalg.det(R) < 0
        or np.abs(X[3] - (0, 0, 0, 1)).max() > 1e-12
    ):
        raise InvalidInput(field, X, "a rigid transform (orthonormal rotation, last row 0 0 0 1)")
    return X


def analytic_solver(arm: ArmModel, frame: str = "tcp") -> AnalyticSolver | None:
    """The closed-form solver of ``arm`` for ``frame`` (tcp or flange), or None when the arm
    is not verified UR-type. Cached per arm."""
    cache = _SOLVERS.setdefault(arm, {})
    if frame not in cache:
        geometry, _ = ur_geometry(arm)
        if geometry is None:
            cache[frame] = None
        else:
            X_FT = arm.X_FT if frame == "tcp" else np.eye(4)
            cache[frame] = AnalyticSolver.for_frame(
                geometry, X_FT, arm.limits.lower, arm.limits.upper
            )
    return cache[frame]


def default_reference(arm: ArmModel) -> np.ndarray:
    """The reference used when none is given: 0 clipped into the limits [rad], shape (6,)."""
    return np.clip(np.zeros(arm.dof), arm.limits.lower, arm.limits.upper)


def _reference(arm: ArmModel, q_ref) -> np.ndarray:
    if q_ref is None:
        cache = _SOLVERS.setdefault(arm, {})
        if "q_ref" not in cache:
            cache["q_ref"] = default_reference(arm)
        return cache["q_ref"]
    return np.ascontiguousarray(check_finite_vector("q_ref", q_ref, arm.dof), dtype=float)


def _is_plain_pose(X) -> bool:
    return type(X) is np.ndarray and X.dtype == np.float64 and X.shape == (4, 4)


def ik(
    arm: ArmModel,
    X_BT: np.ndarray,
    q_ref: np.ndarray | None = None,
    *,
    seed: int = 0,
    solver: str = "auto",
    frame: str = "tcp",
    options: NumericIkOptions | None = None,
) -> IkResult:
    """Inverse kinematics: every joint vector within the limits that puts ``frame`` at ``X_BT``.

    The analytic solver (all up to 8 solutions) is used when the arm's chain is verified to
    have the UR-type geometry (see :mod:`arm.ik.geometry`); otherwise numeric IK (LM with
    random restarts) returns the solution(s) it finds. Failure is a value: an empty
    ``solutions`` with the reason.

    Args:
        arm: the arm.
        X_BT: target pose of the TCP (or flange) in the base frame, shape (4, 4).
        q_ref: reference joint positions [rad], shape (6,): each solution takes the 2 pi
            representative nearest it, solutions are sorted by distance to it, the numeric
            solver starts from it, and it fixes q6 (q1) at a wrist (shoulder) singularity.
            Default: zeros clipped into the limits.
        seed: seed of the numeric solver's random restarts.
        solver: ``auto``, ``analytic`` (InvalidInput when the arm is not UR-type) or
            ``numeric``.
        frame: ``tcp`` or ``flange``.
        options: numeric solver options.

    Returns:
        IkResult(solver, solutions (K, 6), reason).

    Raises:
        InvalidInput: X_BT not a finite rigid transform, q_ref of the wrong size, unknown
            solver or frame.
    """
    if solver not in SOLVERS:
        raise UnknownName("solver", solver, SOLVERS)
    if frame not in FRAMES:
        raise UnknownName("frame", frame, FRAMES)
    q = _reference(arm, q_ref)
    closed = analytic_solver(arm, frame) if solver != "numeric" else None
    if solver == "analytic" and closed is None:
        why = ur_geometry(arm)[1]
        raise InvalidInput("solver", "analytic", f"an arm with UR-type geometry ({why})")
    if closed is not None:
        X = X_BT if _is_plain_pose(X_BT) else check_pose("X_BT", X_BT)
        solutions, status, excess = closed.solve(X, q)
        if status == INVALID_POSE:
            check_pose("X_BT", X)  # raises with the precise message
            raise InvalidInput("X_BT", X, "a finite rigid transform")
        reason = "ok" if status == OK else describe_status(status, excess)
        return IkResult("analytic", solutions, reason)
    X = check_pose("X_BT", X_BT)
    X_FT = arm.X_FT if frame == "tcp" else np.eye(4)
    solutions, reason = solve_numeric(
        arm.chain.C,
        X_FT,
        X,
        q,
        arm.limits.lower,
        arm.limits.upper,
        seed=seed,
        options=options or NumericIkOptions(),
    )
    return IkResult("numeric", solutions, reason)


@dataclass(frozen=True)
class IkBatchResult:
    """Solutions of many IK queries.

    Attributes:
        solver: ``analytic`` or ``numeric``.
        solutions: shape (N, 8, 6) [rad]; rows beyond ``count[k]`` are NaN.
        count: number of solutions per pose, shape (N,).
        status: analytic status code per pose (0 ok; see :mod:`arm.ik.analytic`), or for the
            numeric solver 0 ok and NUMERIC_FAILED otherwise, shape (N,).
        excess: how far beyond reach [m] (analytic, unreachable poses), shape (N,).
        messages: the numeric solver's reasons, or None (analytic reasons are built on demand).
    """

    solver: str
    solutions: np.ndarray
    count: np.ndarray
    status: np.ndarray
    excess: np.ndarray
    messages: tuple[str, ...] | None = None

    @property
    def ok(self) -> np.ndarray:
        """True where a pose has at least one solution, shape (N,)."""
        return self.count > 0

    def reason(self, k: int) -> str:
        """``ok`` or one line saying why pose k has no solution."""
        if self.messages is not None:
            return self.messages[k]
        return describe_status(int(self.status[k]), float(self.excess[k]))


NUMERIC_FAILED = 5


def ik_batch(
    arm: ArmModel,
    X_BT: np.ndarray,
    q_ref: np.ndarray | None = None,
    *,
    seed: int = 0,
    frame: str = "tcp",
    options: NumericIkOptions | None = None,
) -> IkBatchResult:
    """IK of N poses at once (compiled loop for UR-type arms, a loop of :func:`ik` otherwise).

    Args:
        X_BT: target poses, shape (N, 4, 4), each a finite rigid transform.
        q_ref: reference [rad], shape (6,) or (N, 6).
    """
    if frame not in FRAMES:
        raise UnknownName("frame", frame, FRAMES)
    X = np.ascontiguousarray(X_BT, dtype=float)
    if X.ndim != 3 or X.shape[1:] != (4, 4):
        raise InvalidInput("X_BT", f"shape {X.shape}", "poses of shape (N, 4, 4)")
    n = X.shape[0]
    if q_ref is None:
        Q_ref = default_reference(arm)[None, :]
    else:
        Q_ref = np.atleast_2d(np.asarray(q_ref, dtype=float))
        if Q_ref.shape not in ((1, arm.dof), (n, arm.dof)) or not np.all(np.isfinite(Q_ref)):
            raise InvalidInput("q_ref", f"shape {Q_ref.shape}", f"(6,) or ({n}, 6) finite")
    closed = analytic_solver(arm, frame)
    if closed is not None:
        out, count, status, excess = closed.solve_batch(X, Q_ref)
        bad = np.flatnonzero(status == INVALID_POSE)
        if bad.size:
            check_pose(f"X_BT[{bad[0]}]", X[bad[0]])
            raise InvalidInput(f"X_BT[{bad[0]}]", X[bad[0]], "a finite rigid transform")
        return IkBatchResult("analytic", out, count, status, excess)
    out = np.full((n, 8, arm.dof), np.nan)
    count = np.zeros(n, dtype=np.int64)
    messages = []
    for k in range(n):
        ref = Q_ref[0] if Q_ref.shape[0] == 1 else Q_ref[k]
        result = ik(arm, X[k], ref, seed=seed, solver="numeric", frame=frame, options=options)
        m = min(len(result), 8)
        out[k, :m] = result.solutions[:m]
        count[k] = m
        messages.append(result.reason)
    status = np.where(count > 0, OK, NUMERIC_FAILED)
    return IkBatchResult("numeric", out, count, status, np.zeros(n), tuple(messages))
