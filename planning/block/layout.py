"""The block's rows and platform stops, fixed before any planning so every stop is a task.

Row r is an orchard scene in its own frame W_r (the row along y, trees ahead along +x, the
platform path near x = 0); in the block frame K row r lies ``r * row_spacing`` along +x:
p_KP = p_WP + (r * row_spacing, 0, 0). Stops are chosen as ``demo`` chooses them (the greedy
set cover of :func:`planning.picking.stops.platform_stops`, here over the whole row) and
driven in a serpentine: even rows toward +y, odd rows toward -y.

Each fruit belongs to one stop, its zone: the nearest stop (horizontally) among those whose
reach shell holds it, else the nearest stop. A stop picks the targets it locates in its own
zone; fruits of zones driven before it are gone (picked there, or left), fruits of later
zones are still on the tree and in the way. That makes every stop independent of the others'
results, so the stops can be planned in any order, on any worker.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from planning.block.spec import BlockSpec

if TYPE_CHECKING:
    from planning.picking.stops import StopOptions
    from planning.scene import Scene


@dataclass
class Row:
    """One row: its scene in W_r, stops in driving order, and each fruit's zone (stop index)."""

    index: int
    world: object  # planning.scene.Scene in W_r
    stops: list  # planning.picking.stops.Stop, in driving order
    zones: np.ndarray  # (N,) stop index (driving order) of each of world.fruits
    in_reach: np.ndarray  # (N,) bool: inside some stop's reach shell


@dataclass(frozen=True)
class StopTask:
    """Everything one stop's task needs (sent to a worker as it is)."""

    key: str  # "r0s3": row 0, stop 3 in driving order
    index: int  # position in the block's driving order
    row: int
    stop: int
    world: object
    p_WB: np.ndarray  # (3,) [m] this stop's base position in W_r
    stops_WB: np.ndarray  # (S, 3) [m] every stop of the row, driving order (for the zones)
    remaining: tuple[str, ...]  # ids of the fruits still on the tree when the platform arrives
    spec: BlockSpec
    execute: bool
    zone_fruits: int = 0  # fruits in this stop's zone: its expected work (scheduling order)


def row_seed(seed: int, row: int) -> int:
    """The generator seed of ``row`` (an integer >= 0 drawn from (seed, row))."""
    return int(np.random.SeedSequence([seed, row]).generate_state(1)[0])


def generate_row(spec: BlockSpec, row: int) -> Scene:
    """Row ``row``'s scene in W_r: a generated row, or the row's scene file."""
    if spec.scenes:
        from planning.scene import load_scene

        return load_scene(spec.scenes[row])
    from planning.orchard import KINDS, generate_orchard

    options = {
        "trees": spec.trees_per_row,
        "tree_spacing": spec.tree_spacing,
        "fruits": spec.fruits_per_tree * spec.trees_per_row,
        "base_height": spec.base_height,
        **spec.canopy_options,
    }
    if spec.canopy in KINDS or "canopy" not in inspect.signature(generate_orchard).parameters:
        options["kind"] = spec.canopy  # the generator names unknown kinds in its error
    else:
        options["canopy"] = spec.canopy
    return generate_orchard(row_seed(spec.seed, row), **options)


def stop_options(spec: BlockSpec, centres_W: np.ndarray) -> StopOptions:
    """Stop options as ``demo``'s, with the candidate grid spanning the whole row."""
    from planning.picking.stops import StopOptions

    lo = float(centres_W[:, 1].min()) if len(centres_W) else 0.0
    hi = float(centres_W[:, 1].max()) if len(centres_W) else 0.0
    return StopOptions(
        column=(-spec.base_height, 0.25),
        y_range=(lo - 1.0, hi + 1.0),
        max_stops=4 * max(spec.trees_per_row, 1) + 4,
    )


def zones_of(
    p_W: np.ndarray, stops_WB: np.ndarray, reach: tuple[float, float], shoulder: float
) -> tuple[np.ndarray, np.ndarray]:
    """Zone (stop index) of each point ``p_W`` (N, 3) [m] and whether any stop reaches it."""
    p_W = np.asarray(p_W, dtype=float).reshape(-1, 3)
    shoulders = stops_WB + np.array([0.0, 0.0, shoulder])
    d = np.linalg.norm(p_W[:, None, :] - shoulders[None, :, :], axis=2)
    within = (d >= reach[0]) & (d <= reach[1])
    flat = np.linalg.norm(p_W[:, None, :2] - stops_WB[None, :, :2], axis=2)
    zone = np.where(within.any(axis=1), np.where(within, flat, np.inf).argmin(axis=1), -1)
    zone = np.where(zone < 0, flat.argmin(axis=1), zone)
    return zone.astype(int), within.any(axis=1)


def plan_rows(spec: BlockSpec) -> list[Row]:
    """Every row's scene, stops (driving order) and fruit zones."""
    from planning.picking.stops import platform_stops

    rows = []
    for r in range(spec.rows):
        world = generate_row(spec, r)
        centres = np.array([f.center for f in world.fruits]).reshape(-1, 3)
        options = stop_options(spec, centres)
        stops = platform_stops(centres, world.obstacles, options)  # sorted along +y
        if r % 2:
            stops = stops[::-1]
        if stops:
            stops_WB = np.array([s.p_WB for s in stops])
            zones, reach = zones_of(centres, stops_WB, options.reach, options.shoulder_height)
        else:
            zones = np.full(len(centres), -1)
            reach = np.zeros(len(centres), dtype=bool)
        rows.append(Row(r, world, stops, zones, reach))
    return rows


def block_tasks(spec: BlockSpec, rows: list[Row], *, execute_every: int) -> list[StopTask]:
    """One task per stop in the block's driving order; every ``execute_every``-th (0: none)
    runs its plan on the simulated arm."""
    tasks = []
    for row in rows:
        stops_WB = np.array([s.p_WB for s in row.stops]).reshape(-1, 3)
        for k, stop in enumerate(row.stops):
            index = len(tasks)
            remaining = tuple(
                f.id for f, z in zip(row.world.fruits, row.zones, strict=True) if z >= k
            )
            tasks.append(
                StopTask(
                    key=f"r{row.index}s{k}",
                    index=index,
                    row=row.index,
                    stop=k,
                    world=row.world,
                    p_WB=stop.p_WB,
                    stops_WB=stops_WB,
                    remaining=remaining,
                    spec=spec,
                    execute=execute_every > 0 and index % execute_every == 0,
                    zone_fruits=int(np.count_nonzero(row.zones == k)),
                )
            )
    return tasks


def p_K(row: int, p_W: np.ndarray, spec: BlockSpec) -> np.ndarray:
    """Points of row ``row`` (…, 3) [m] from W_r to the block frame K."""
    return np.asarray(p_W, dtype=float) + np.array([row * spec.row_spacing, 0.0, 0.0])
