"""IK spot check of a reachability map: is each sampled (voxel, direction) verdict right?

For random occupied voxels the check takes one direction the map marks reached and one it
marks missed, and asks inverse kinematics for a TCP pose at the voxel centre with its z axis
along that direction (several roll angles about it, since only the approach is fixed). It
reports how many "reached" verdicts IK confirms and how many "missed" verdicts IK overturns
(the map's false negatives: sampling that never hit a direction the arm can take).

IK is the closed-form solver of :mod:`arm.ik` (``ik_batch``) when the arm has UR-type geometry;
otherwise (or without :mod:`arm.ik`) a batched damped least-squares solve of the 5-D task
(position and approach axis, roll free) over this package's own Jacobian kernel, with random
restarts: one vectorised solve instead of hundreds of numeric 6-D IK calls.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from arm.ik import analytic_solver, ik_batch
from arm.ik.dls import dls_step
from arm.model import ArmModel
from arm.workspace import _kernel
from arm.workspace.analysis import Workspace, tool_transform
from arm.workspace.sampling import check_count

log = logging.getLogger(__name__)

POSITION_TOL = 1e-4  # [m]
AXIS_TOL = np.radians(0.1)  # [rad]


@dataclass(frozen=True)
class SpotCheck:
    """Agreement between a reachability map and IK.

    Attributes:
        solver: which IK answered (``arm.ik`` solver name, or ``dls-5d``).
        hits: (voxel, direction) pairs the map marks reached.
        hits_confirmed: of those, how many IK reaches at the voxel centre.
        misses: pairs the map marks not reached (in occupied voxels).
        misses_reachable: of those, how many IK reaches (false negatives of the map).
        rolls: roll angles tried about each approach direction (0: roll left free).
    """

    solver: str
    hits: int
    hits_confirmed: int
    misses: int
    misses_reachable: int
    rolls: int

    @property
    def precision(self) -> float:
        """hits_confirmed / hits (NaN without hits)."""
        return self.hits_confirmed / self.hits if self.hits else float("nan")

    @property
    def false_negative_rate(self) -> float:
        """misses_reachable / misses (NaN without misses)."""
        return self.misses_reachable / self.misses if self.misses else float("nan")


def frames_with_z(z: np.ndarray, rolls: int) -> np.ndarray:
    """Rotations with z column ``z`` (N, 3) and ``rolls`` roll angles about it, (N, rolls, 3, 3)."""
    z = z / np.linalg.norm(z, axis=1, keepdims=True)
    helper = np.where(np.abs(z[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    x0 = np.cross(helper, z)
    x0 /= np.linalg.norm(x0, axis=1, keepdims=True)
    y0 = np.cross(z, x0)
    angles = 2 * np.pi * np.arange(rolls) / rolls
    c, s = np.cos(angles)[None, :, None], np.sin(angles)[None, :, None]
    x = c * x0[:, None] + s * y0[:, None]
    y = -s * x0[:, None] + c * y0[:, None]
    zz = np.broadcast_to(z[:, None], x.shape)
    return np.stack([x, y, zz], axis=-1)


def _reach_closed_form(
    arm: ArmModel, p: np.ndarray, z: np.ndarray, rolls: int, frame: str
) -> tuple[str, np.ndarray] | None:
    """(solver, reached (N,)) by the arm's closed-form IK over ``rolls`` rolls about each
    approach axis z, or None when the arm has no closed-form IK."""
    if analytic_solver(arm, frame) is None:
        return None

    R = frames_with_z(z, rolls)
    n = p.shape[0]
    X = np.tile(np.eye(4), (n, rolls, 1, 1))
    X[:, :, :3, :3] = R
    X[:, :, :3, 3] = p[:, None]
    result = ik_batch(arm, X.reshape(-1, 4, 4), frame=frame)
    return result.solver, (result.count.reshape(n, rolls) > 0).any(axis=1)


def reach_dls(
    arm: ArmModel,
    p: np.ndarray,
    z: np.ndarray,
    *,
    restarts: int = 12,
    iterations: int = 80,
    damping: float = 1e-2,
    seed: int = 0,
    frame: str = "tcp",
) -> np.ndarray:
    """Whether some q within the limits puts the TCP (or flange) at ``p`` (N, 3) [m] with its
    z axis along ``z`` (N, 3).

    Batched damped least squares on the residual [p* - p; a x a*] from ``restarts`` random
    starts per target. Returns shape (N,) bool.
    """
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(arm.limits.lower), np.asarray(arm.limits.upper)
    n = p.shape[0]
    target_p = np.repeat(p, restarts, axis=0)
    target_a = np.repeat(z / np.linalg.norm(z, axis=1, keepdims=True), restarts, axis=0)
    Q = lo + (hi - lo) * rng.random((n * restarts, arm.dof))
    C = np.ascontiguousarray(arm.chain.C)
    X_FT = tool_transform(arm, frame)
    for _ in range(iterations):
        P, A, J = _kernel.pose_axis_jacobian(Q, C, X_FT)
        r = np.concatenate([target_p - P, np.cross(A, target_a)], axis=1)
        Q = np.clip(Q + dls_step(J, r, damping), lo, hi)
    P, A, _ = _kernel.pose_axis_jacobian(Q, C, X_FT)
    ok = (np.linalg.norm(P - target_p, axis=1) < POSITION_TOL) & (
        np.einsum("ij,ij->i", A, target_a) > np.cos(AXIS_TOL)
    )
    return ok.reshape(n, restarts).any(axis=1)


def spot_check(
    arm: ArmModel, ws: Workspace, *, voxels: int = 40, rolls: int = 8, seed: int = 0
) -> SpotCheck:
    """Check ``voxels`` random occupied voxels of ``ws.reach_map`` against IK (see module doc)."""
    voxels = check_count("spot-check voxels", voxels)
    rm = ws.reach_map
    rng = np.random.default_rng(seed)
    occupied = rm.occupied
    chosen = rng.choice(occupied, size=min(voxels, occupied.size), replace=False)
    reached = rm.reached(chosen)
    hit_p, hit_d, miss_p, miss_d = [], [], [], []
    centres = rm.grid.centers(chosen)
    for k in range(chosen.size):
        yes = np.flatnonzero(reached[k])
        no = np.flatnonzero(~reached[k])
        if yes.size:
            hit_p.append(centres[k])
            hit_d.append(rm.directions.vectors[rng.choice(yes)])
        if no.size:
            miss_p.append(centres[k])
            miss_d.append(rm.directions.vectors[rng.choice(no)])
    p = np.array(hit_p + miss_p).reshape(-1, 3)
    d = np.array(hit_d + miss_d).reshape(-1, 3)
    frame = ws.options.frame
    found = _reach_closed_form(arm, p, d, rolls, frame)
    if found is None:
        solver, ok = "dls-5d", reach_dls(arm, p, d, seed=seed, frame=frame)
        rolls = 0  # the 5-D task leaves the roll free
    else:
        solver, ok = found
    nh = len(hit_p)
    return SpotCheck(
        solver=solver,
        hits=nh,
        hits_confirmed=int(ok[:nh].sum()),
        misses=len(miss_p),
        misses_reachable=int(ok[nh:].sum()),
        rolls=rolls,
    )
