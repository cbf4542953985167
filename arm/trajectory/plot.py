"""PNG plots of a joint trajectory: angle, angular velocity and angular acceleration of every
joint over time, limits drawn dashed (the layout of the apple-picking paper's Fig. 9 and 12)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arm.errors import InvalidInput
from arm.io.write import save_figure
from arm.limits import JointLimits
from arm.trajectory.trajectory import Trajectory


def plot_trajectory(
    traj: Trajectory,
    path: str | Path,
    *,
    limits: JointLimits | None = None,
    rate_hz: float = 500.0,
    title: str = "",
    degrees: bool = True,
) -> Path:
    """Write a three-panel PNG (angle, velocity, acceleration vs time) of ``traj``.

    Args:
        traj: the trajectory.
        path: output file, ``.png``.
        limits: joint limits to draw (position limits only when in view).
        rate_hz: sampling rate of the curves [Hz].
        title: figure title.
        degrees: plot in deg, deg/s, deg/s^2 (the paper's units) rather than rad.

    Returns:
        the path written.
    """
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InvalidInput("plot", str(path), "a .png file name")
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    t, q, qd, qdd = traj.resample(rate_hz)
    t = t - traj.t_start
    scale = 180.0 / np.pi if degrees else 1.0
    unit = "deg" if degrees else "rad"
    panels = [
        ("angle", q, f"{unit}", None),
        ("angular velocity", qd, f"{unit}/s", None if limits is None else limits.velocity),
        (
            "angular acceleration",
            qdd,
            f"{unit}/s²",
            None if limits is None else limits.acceleration,
        ),
    ]
    colours = plt.get_cmap("tab10").colors
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    for ax, (name, values, label, bound) in zip(axes, panels, strict=True):
        for j in range(traj.dof):
            colour = colours[j % len(colours)]
            ax.plot(t, values[:, j] * scale, color=colour, label=f"joint {j + 1}")
            if bound is not None:
                for sign in (1, -1):
                    ax.axhline(sign * bound[j] * scale, color=colour, ls="--", lw=0.8, alpha=0.6)
        ax.set_ylabel(f"{name} [{label}]")
        ax.grid(True, alpha=0.3)
    if limits is not None:
        lo, hi = q.min(axis=0), q.max(axis=0)
        span = max(float((hi - lo).max()), 1e-6)
        for j in range(traj.dof):
            for value in (limits.lower[j], limits.upper[j]):
                if lo[j] - 0.2 * span <= value <= hi[j] + 0.2 * span:
                    axes[0].axhline(value * scale, color=colours[j % len(colours)], ls=":", lw=0.8)
    axes[0].legend(loc="upper right", fontsize=8, ncol=min(traj.dof, 6))
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title or f"joint trajectory, {traj.duration:.3f} s")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
