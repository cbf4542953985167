"""Plots of an execution log: tracking error over time; joint angles, velocities, accelerations."""

from __future__ import annotations

from pathlib import Path

from arm.controller.result import PHASE_STOP, ExecutionLog
from arm.io.write import save_figure


def plot_execution(log: ExecutionLog, path: str | Path, *, title: str = "") -> Path:
    """Write a PNG with four panels over time: TCP and joint tracking error, q, qd, qdd.

    References are solid lines, measured values dashed; a stop phase is shaded.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(4, 1, figsize=(10, 12), sharex=True)
    t = log.t
    ax = axes[0]
    ax.plot(t, log.tcp_error * 1e3, label="TCP error [mm]")
    ax2 = ax.twinx()
    ax2.plot(t, log.joint_error * 1e3, color="tab:orange", label="joint error max [mrad]")
    ax.set_ylabel("TCP error [mm]")
    ax2.set_ylabel("joint error [mrad]")
    ax.legend(loc="upper left")
    ax2.legend(loc="upper right")
    ax.set_title(title or "tracking error")
    panels = [
        (axes[1], log.q_ref, log.q, "q [rad]"),
        (axes[2], log.qd_ref, log.qd, "qd [rad/s]"),
        (axes[3], log.qdd_ref, log.qdd, "qdd [rad/s^2]"),
    ]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, ref, actual, label in panels:
        for j in range(ref.shape[1]):
            color = colors[j % len(colors)]
            ax.plot(t, ref[:, j], color=color, lw=1.2, label=f"joint {j + 1}")
            ax.plot(t, actual[:, j], color=color, lw=0.8, ls="--")
        ax.set_ylabel(label)
    axes[1].legend(loc="upper right", ncol=6, fontsize="small")
    stopping = log.phase == PHASE_STOP
    if stopping.any():
        for ax in axes:
            ax.axvspan(t[stopping][0], t[stopping][-1], color="red", alpha=0.1)
    axes[-1].set_xlabel("t [s]  (solid: reference, dashed: measured)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)
    plt.close(fig)
    return path


__all__ = ["plot_execution"]
