"""The map of misses along the rows (PNG): every fruit at its place, coloured by outcome."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from planning.block.spec import BlockSpec

#: outcome -> (colour, marker); planned and picked fruits are small, misses stand out.
STYLE = {
    "picked": ("#2ca02c", "o"),
    "planned": ("#98df8a", "o"),
    "unreachable": ("#d62728", "X"),
    "in_collision": ("#ff7f0e", "X"),
    "rejected": ("#9467bd", "X"),
    "failed": ("#8c564b", "X"),
    "never seen": ("#7f7f7f", "s"),
    "out of reach": ("#000000", "x"),
    "stop failed": ("#e377c2", "D"),
}


def plot_misses(figures: dict, records: list[dict], spec: BlockSpec, path: Path) -> None:
    """One strip per row (position along the row [m] x height [m]), fruits by outcome, the
    platform stops as triangles on the axis; written to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planning.block.layout import p_K

    fruits = figures["fruits_detail"]
    rows = sorted({f["row"] for f in fruits} | {r["row"] for r in records})
    fig, axes = plt.subplots(
        len(rows), 1, figsize=(12, 1.0 + 2.0 * len(rows)), squeeze=False, sharex=True
    )
    for ax, row in zip(axes[:, 0], rows, strict=True):
        mine = [f for f in fruits if f["row"] == row]
        for outcome, (colour, marker) in STYLE.items():
            pts = np.array([f["p_K"] for f in mine if f["outcome"] == outcome]).reshape(-1, 3)
            if len(pts):
                big = outcome not in ("picked", "planned")
                ax.scatter(
                    pts[:, 1],
                    pts[:, 2] + spec.base_height,
                    c=colour,
                    marker=marker,
                    s=40 if big else 14,
                    label=f"{outcome} ({len(pts)})",
                )
        stops = np.array(
            [p_K(r["row"], np.asarray(r["p_WB"]), spec) for r in records if r["row"] == row]
        ).reshape(-1, 3)
        bad = [r["status"] != "done" for r in records if r["row"] == row]
        if len(stops):
            ax.scatter(
                stops[:, 1],
                np.zeros(len(stops)),
                marker="^",
                c=["#e377c2" if b else "#1f77b4" for b in bad],
                s=50,
                label="platform stop",
            )
        ax.set_ylabel(f"row {row}\nheight [m]")
        ax.legend(loc="upper left", fontsize=7, ncol=5, framealpha=0.8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("position along the row [m]")
    fig.suptitle("misses along the rows (crosses: not planned; grey squares: never seen)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
