"""Batched forward kinematics: (N, 6) joint arrays -> N poses (or N points).

Uses the chain constants of :class:`arm.model.ArmModel` (``X_BF = C0 Rz(q1) C1 ... Rz(q6) C6``),
so DH and URDF arms share one kernel. The default backend is a fused numba kernel
(:mod:`arm._fk_kernel`, vectorised over blocks of configurations); ``backend="numpy"`` is the
plain array version kept as a second implementation (and for the benchmark).
"""

from __future__ import annotations

import weakref

import numpy as np

from arm._fk_kernel import LARGE_ANGLE, fk_points, fk_poses
from arm.errors import InvalidInput, UnknownName, check_joint_batch
from arm.model import ArmModel

FRAMES = ("tcp", "flange")
BACKENDS = ("numba", "numpy")

_CHAINS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def chain_for(arm: ArmModel, frame: str = "tcp") -> np.ndarray:
    """Chain constants (dof + 1, 4, 4) with the last one ending at ``frame`` (tcp or flange)."""
    if frame not in FRAMES:
        raise UnknownName("frame", frame, FRAMES)
    cache = _CHAINS.setdefault(arm, {})
    if frame not in cache:
        C = np.array(arm.chain.C, dtype=float)
        if frame == "tcp":
            C[-1] = C[-1] @ arm.chain.X_FT
        cache[frame] = np.ascontiguousarray(C)
    return cache[frame]


def _fk_numpy(C: np.ndarray, Q: np.ndarray) -> np.ndarray:
    n = Q.shape[0]
    X = np.broadcast_to(C[0], (n, 4, 4)).copy()
    c, s = np.cos(Q), np.sin(Q)
    for i in range(Q.shape[1]):
        # X @ Rz(q_i): mix the first two columns, then apply the constant.
        x0 = X[:, :, 0].copy()
        X[:, :, 0] = x0 * c[:, i, None] + X[:, :, 1] * s[:, i, None]
        X[:, :, 1] = -x0 * s[:, i, None] + X[:, :, 1] * c[:, i, None]
        X = X @ C[i + 1]
    return X


def _prepared(arm: ArmModel, Q: np.ndarray, frame: str, backend: str):
    if backend not in BACKENDS:
        raise UnknownName("backend", backend, BACKENDS)
    C = chain_for(arm, frame)
    Q = np.ascontiguousarray(check_joint_batch("Q", Q, arm.dof))
    use_numpy = backend == "numpy" or (Q.size and np.abs(Q).max() > LARGE_ANGLE)
    return C, Q, use_numpy


def _output(out: np.ndarray | None, shape: tuple[int, ...]) -> np.ndarray:
    if out is None:
        return np.empty(shape)
    if (
        not isinstance(out, np.ndarray)
        or out.shape != shape
        or out.dtype != np.float64
        or not out.flags.c_contiguous
    ):
        got = getattr(out, "shape", type(out).__name__)
        raise InvalidInput("out", got, f"a C-contiguous float64 array of shape {shape}")
    return out


def fk_batch(
    arm: ArmModel,
    Q: np.ndarray,
    frame: str = "tcp",
    *,
    backend: str = "numba",
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Poses X_B<frame> for many joint vectors.

    Args:
        arm: the arm.
        Q: joint positions [rad], shape (N, 6) (a single (6,) vector gives N = 1).
        frame: ``tcp`` or ``flange``.
        backend: ``numba`` (fused compiled kernel) or ``numpy``.
        out: optional float64 C-contiguous array of shape (N, 4, 4) to write into (reusing
            one buffer across calls avoids page faults on large fresh allocations).

    Returns:
        shape (N, 4, 4) (``out`` when given).
    """
    C, Q, use_numpy = _prepared(arm, Q, frame, backend)
    out = _output(out, (Q.shape[0], 4, 4))
    if use_numpy:
        out[:] = _fk_numpy(C, Q)
    else:
        fk_poses(C, Q, out)
    return out


def fk_positions(
    arm: ArmModel,
    Q: np.ndarray,
    frame: str = "tcp",
    *,
    backend: str = "numba",
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Positions p_B<frame> [m] for many joint vectors (workspace sampling), shape (N, 3).

    Args as :func:`fk_batch`.
    """
    C, Q, use_numpy = _prepared(arm, Q, frame, backend)
    out = _output(out, (Q.shape[0], 3))
    if use_numpy:
        out[:] = _fk_numpy(C, Q)[:, :3, 3]
    else:
        fk_points(C, Q, out)
    return out
