"""PNG figures of a workspace report (matplotlib, Agg backend, no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arm.io.write import save_figure
from arm.workspace.analysis import Workspace
from arm.workspace.coverage import Coverage, Placement
from arm.workspace.zone import FruitZone

DPI = 90


def _pyplot():
    import matplotlib  # noqa: PLC0415 - heavy, only when plotting

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def _save(fig, path: Path) -> Path:
    save_figure(fig, path, dpi=DPI, pil_kwargs={"compress_level": 1})
    _pyplot().close(fig)
    return path


def point_cloud(ws: Workspace, path: Path) -> Path:
    """TCP point cloud projected on XY, XZ and YZ (log sample density), extents marked."""
    plt = _pyplot()
    pr = ws.projections
    e = ws.extents
    n = pr.xy.shape[0]
    span = (pr.lo, pr.lo + n * pr.h)
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.6))
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.11, top=0.88, wspace=0.25)
    panels = [("XY", pr.xy, 0, 1), ("XZ", pr.xz, 0, 2), ("YZ", pr.yz, 1, 2)]
    for ax, (name, hist, i, j) in zip(axes, panels, strict=True):
        image = np.log10(1.0 + hist.T.astype(float))
        image[hist.T == 0] = np.nan
        ax.imshow(
            image,
            origin="lower",
            extent=(*span, *span),
            cmap="viridis",
            interpolation="nearest",
        )
        for value in (e.lo[i], e.hi[i]):
            ax.axvline(value, color="tab:red", lw=1, ls="--")
        for value in (e.lo[j], e.hi[j]):
            ax.axhline(value, color="tab:red", lw=1, ls="--")
        a, b = "xyz"[i], "xyz"[j]
        ax.set_title(
            f"{name}: {a} {e.lo[i]:+.3f}..{e.hi[i]:+.3f} m, {b} {e.lo[j]:+.3f}..{e.hi[j]:+.3f} m",
            fontsize=9,
        )
        ax.set_xlabel(f"{a} [m]")
        ax.set_ylabel(f"{b} [m]")
        ax.plot(0, 0, "k+", ms=10)
        ax.set_aspect("equal")
    fig.suptitle(
        f"{ws.arm}: TCP workspace, {ws.samples:,} samples "
        f"(colour: log10 samples per pixel; dashed: extents)",
        fontsize=10,
    )
    return _save(fig, path)


def _slices(ws: Workspace, values: np.ndarray) -> tuple[list, float, float]:
    """XZ slice through y = 0 and XY slice through the ellipsoid centre height."""
    g = ws.reach_map.grid
    V = values.reshape(g.shape)
    occupied = ws.reach_map.counts.reshape(g.shape) > 0
    jy = int(np.clip(np.floor((0.0 - g.lo[1]) / g.h), 0, g.shape[1] - 1))
    z0 = ws.ellipsoid.center[2]
    jz = int(np.clip(np.floor((z0 - g.lo[2]) / g.h), 0, g.shape[2] - 1))
    xz = np.where(occupied[:, jy, :], V[:, jy, :], np.nan)
    xy = np.where(occupied[:, :, jz], V[:, :, jz], np.nan)
    yc = g.lo[1] + (jy + 0.5) * g.h
    zc = g.lo[2] + (jz + 0.5) * g.h
    return [("XZ", xz, yc), ("XY", xy, zc)], yc, zc


def _slice_figure(ws: Workspace, values: np.ndarray, title: str, label: str, path: Path, vmax):
    plt = _pyplot()
    g = ws.reach_map.grid
    span = (g.lo[0], g.hi[0])
    panels, _, _ = _slices(ws, values)
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.6))
    fig.subplots_adjust(left=0.07, right=0.86, bottom=0.11, top=0.88, wspace=0.25)
    for ax, (name, image, at) in zip(axes, panels, strict=True):
        im = ax.imshow(
            image.T,
            origin="lower",
            extent=(*span, *span),
            cmap="magma",
            vmin=0,
            vmax=vmax,
            interpolation="nearest",
        )
        where = f"y = {at:+.2f} m" if name == "XZ" else f"z = {at:+.2f} m"
        ax.set_title(f"{name} slice at {where} (voxel layer)", fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]" if name == "XZ" else "y [m]")
        ax.plot(0, 0, "c+", ms=10)
        ax.set_aspect("equal")
    fig.colorbar(im, cax=fig.add_axes((0.89, 0.15, 0.02, 0.68)), label=label)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def reachability_slice(ws: Workspace, path: Path) -> Path:
    """Reachability index in an XZ and an XY voxel slice."""
    rm = ws.reach_map
    title = (
        f"{ws.arm}: reachability index ({rm.directions.count} directions, "
        f"{rm.grid.h:.3g} m voxels, {ws.samples:,} samples)"
    )
    return _slice_figure(ws, rm.index(), title, "reached directions / all", path, 1.0)


def manipulability_slice(ws: Workspace, path: Path) -> Path:
    """Best Yoshikawa manipulability per voxel in the same slices."""
    rm = ws.reach_map
    vmax = float(rm.best_manipulability.max()) or 1.0
    title = f"{ws.arm}: best Yoshikawa manipulability |det J| per voxel"
    return _slice_figure(ws, rm.best_manipulability, title, "|det J| [m^3]", path, vmax)


def _fraction_image(P: np.ndarray, ok: np.ndarray, i: int, j: int, h: float):
    """Per-cell fraction of points with ``ok`` on the (i, j) projection; extent."""
    lo = P[:, [i, j]].min(axis=0) - h / 2
    hi = P[:, [i, j]].max(axis=0) + h / 2
    n = np.maximum(np.ceil((hi - lo) / h).astype(int), 1)
    cell = np.clip(((P[:, [i, j]] - lo) / h).astype(int), 0, n - 1)
    total = np.zeros(n)
    good = np.zeros(n)
    np.add.at(total, (cell[:, 0], cell[:, 1]), 1)
    np.add.at(good, (cell[:, 0], cell[:, 1]), ok.astype(float))
    image = np.where(total > 0, good / np.maximum(total, 1), np.nan)
    return image, (lo[0], lo[0] + n[0] * h, lo[1], lo[1] + n[1] * h)


def zone_coverage(
    zone: FruitZone, coverages: list[tuple[str, Coverage]], path: Path, spacing: float
) -> Path:
    """Per arm: fraction of zone points reachable within the cone, top view and side view."""
    plt = _pyplot()
    from matplotlib.colors import ListedColormap  # noqa: PLC0415

    grey = ListedColormap(["#d9d9d9"])
    rows = len(coverages)
    height = 4.4 * rows
    fig, axes = plt.subplots(rows, 2, figsize=(12, height), squeeze=False)
    fig.subplots_adjust(
        left=0.06, right=0.88, bottom=0.5 / height, top=1 - 0.7 / height, wspace=0.2, hspace=0.35
    )
    P = zone.points_W
    for r, (name, cov) in enumerate(coverages):
        b = cov.X_WB[:3, 3]
        for c, (i, j, view) in enumerate([(0, 1, "top view XY"), (0, 2, "side view XZ")]):
            ax = axes[r, c]
            image, extent = _fraction_image(P, cov.in_cone, i, j, spacing)
            reach, _ = _fraction_image(P, cov.reachable, i, j, spacing)
            ax.imshow(
                np.where(np.isnan(image), np.nan, 0.0).T,
                origin="lower",
                extent=extent,
                cmap=grey,
                interpolation="nearest",
            )
            im = ax.imshow(
                np.where(reach > 0, image, np.nan).T,
                origin="lower",
                extent=extent,
                cmap="YlGn",
                vmin=0,
                vmax=1,
                interpolation="nearest",
            )
            ax.plot(b[i], b[j], "r^", ms=10, label="arm base")
            if j == 1:
                x_B = cov.X_WB[:2, 0] * 0.4
                ax.annotate(
                    "",
                    xy=(b[0] + x_B[0], b[1] + x_B[1]),
                    xytext=(b[0], b[1]),
                    arrowprops={"arrowstyle": "->", "color": "r"},
                )
                if zone.kind == "cylinder":
                    t = zone.params["trunk_xy"]
                    ax.plot(t[0], t[1], "ko", ms=6, label="trunk")
            ax.set_xlim(min(extent[0], b[i]) - 0.2, max(extent[1], b[i]) + 0.2)
            ax.set_ylim(min(extent[2], b[j]) - 0.2, max(extent[3], b[j]) + 0.2)
            ax.set_xlabel(f"{'xyz'[i]} (world) [m]")
            ax.set_ylabel(f"{'xyz'[j]} (world) [m]")
            ax.set_aspect("equal")
            ax.set_title(
                f"{name}, {view}: reachable {cov.fraction:.1%}, within "
                f"{np.degrees(cov.cone):.0f} deg cone {cov.cone_fraction:.1%}",
                fontsize=9,
            )
            ax.legend(loc="upper left", fontsize=7)
    fig.colorbar(
        im,
        cax=fig.add_axes((0.91, 0.15, 0.015, 0.7)),
        label="zone points reached in the cone, per cell (grey: none)",
    )
    fig.suptitle(f"Fruit zone ({zone.kind}, {zone.count} points) coverage", fontsize=10)
    return _save(fig, path)


def placement_map(zone: FruitZone, placements: list[tuple[str, Placement]], path: Path) -> Path:
    """Coverage (within the cone) per candidate base position, best pose marked."""
    plt = _pyplot()
    cols = len(placements)
    fig, axes = plt.subplots(1, cols, figsize=(5.8 * cols, 5.0), squeeze=False)
    fig.subplots_adjust(left=0.1 / cols, right=1 - 0.02 / cols, bottom=0.1, top=0.86, wspace=0.3)
    for ax, (name, p) in zip(axes[0], placements, strict=True):
        step = p.xs[1] - p.xs[0] if p.xs.size > 1 else 0.1
        data = p.cone_map if p.objective == "cone" else p.reach_map
        extent = (p.xs[0] - step / 2, p.xs[-1] + step / 2, p.ys[0] - step / 2, p.ys[-1] + step / 2)
        im = ax.imshow(
            data.T, origin="lower", extent=extent, cmap="viridis", vmin=0, interpolation="nearest"
        )
        if zone.keep_out_xy is not None and zone.keep_out_xy[0] == "disc":
            _, cx, cy, radius = zone.keep_out_xy
            t = np.linspace(0, 2 * np.pi, 200)
            ax.plot(
                cx + radius * np.cos(t), cy + radius * np.sin(t), "r--", lw=0.8, label="canopy edge"
            )
        b = p.X_WB[:3, 3]
        ax.plot(b[0], b[1], "r*", ms=14, label=f"best base ({b[0]:+.2f}, {b[1]:+.2f}) m")
        ax.set_title(
            f"{name}: base height {b[2]:.2f} m\nbest {p.coverage.cone_fraction:.1%} in cone, "
            f"{p.coverage.fraction:.1%} reachable",
            fontsize=9,
        )
        ax.set_xlabel("base x (world) [m]")
        ax.set_ylabel("base y (world) [m]")
        ax.set_aspect("equal")
        ax.legend(loc="upper right", fontsize=7)
        fig.colorbar(im, ax=ax, shrink=0.8, label=f"zone fraction ({p.objective})")
    fig.suptitle("Base placement: fruit-zone coverage per base position", fontsize=10)
    return _save(fig, path)
