"""A seeded orchard scene generator: apple trees (trunk, branches, leaves, fruit) in a row, or a
grape trellis row (posts, wires, hanging bunches), in the arm base frame B.

Fruit placement follows the apple-harvesting paper's distribution: most fruits 1-2 m above the
ground and 1-2 m from the trunk axis, here on the side facing the arm. Grape bunches hang below
the top trellis wire (about 2 m up) with their stems on it. The same seed gives the same scene.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from arm.errors import InvalidInput, UnknownName
from planning.scene import DropPose, Fruit, Primitive, Scene, Stem, box, capsule, cylinder, plane

KINDS = ("apple", "grape", "citrus")
#: ``sparse``: the generator of earlier versions (apple, grape; the default, the same scenes
#: for the same seed); ``orchard``: :mod:`planning.canopy` (clusters, fruit against branches
#: and behind leaves; apple, citrus, grape).
CANOPIES = ("sparse", "orchard")


@dataclass(frozen=True)
class OrchardOptions:
    """Options of :func:`generate_orchard` (lengths in [m]).

    Attributes:
        kind: ``apple`` (a tree) or ``grape`` (a trellis row).
        fruits: number of fruits (bunches for grapes).
        base_height: height of the arm base above the ground (the ground is z = -base_height).
        distance: horizontal distance from the arm base to the trunk axis (apple) or to the
            trellis row (grape), along +x; None: 1.7 m for the sparse canopy, and for the
            orchard canopy :data:`planning.canopy.DISTANCES` (its trees are smaller).
        branches: number of branches (apple, per tree).
        trees: number of apple trees in the row (along y): the first in front of the arm, the
            others alternately at +-``tree_spacing``, +-2 ``tree_spacing``...; ``fruits`` are
            shared out evenly (the first trees get one more). With 1 tree the scene is the one
            earlier versions generated for the same seed.
        tree_spacing: distance between neighbouring trunks in the row [m].
        leaves: number of leaf boxes (apple canopy, per tree).
        fruit_height: range of fruit heights above the ground.
        fruit_radius: range of fruit radii (grape: bunch radius).
        canopy: one of :data:`CANOPIES`.
        form: the orchard canopy's tree form: apple ``spindle`` (default) or ``planar``
            (a trellis wall), citrus ``round``; empty: the kind's default.
    """

    kind: str = "apple"
    fruits: int = 12
    base_height: float = 0.6
    distance: float | None = None
    branches: int = 8
    leaves: int = 60
    trees: int = 1
    tree_spacing: float = 1.5
    fruit_height: tuple[float, float] = (1.0, 2.0)
    fruit_radius: tuple[float, float] = (0.035, 0.045)
    canopy: str = "sparse"
    form: str = ""


def _clear_of(p: np.ndarray, r: float, obstacles: list[Primitive], margin: float) -> bool:
    for o in obstacles:
        if o.type == "capsule":
            z = o.X_BO[:3, 2]
            c = o.X_BO[:3, 3]
            t = np.clip((p - c) @ z, -o.length / 2, o.length / 2)
            if np.linalg.norm(p - (c + t * z)) < r + o.radius + margin:
                return False
        elif o.type == "box":
            local = o.X_BO[:3, :3].T @ (p - o.X_BO[:3, 3])
            if np.linalg.norm(np.maximum(np.abs(local) - o.size / 2, 0)) < r + margin:
                return False
        elif o.type == "cylinder":
            local = o.X_BO[:3, :3].T @ (p - o.X_BO[:3, 3])
            dr = max(np.hypot(local[0], local[1]) - o.radius, 0)
            dz = max(abs(local[2]) - o.length / 2, 0)
            if np.hypot(dr, dz) < r + margin:
                return False
    return True


def _apple_tree(opt: OrchardOptions, rng: np.random.Generator):
    ground = -opt.base_height
    counts = np.full(opt.trees, opt.fruits // opt.trees)
    counts[: opt.fruits % opt.trees] += 1
    obstacles: list[Primitive] = []
    fruits: list[Fruit] = []
    leaves: list[Primitive] = []
    for k in range(opt.trees):
        side = (k + 1) // 2 * (1 if k % 2 else -1)  # 0, +1, -1, +2, -2 ...
        trunk_xy = np.array([opt.distance, side * opt.tree_spacing])
        prefix = f"tree{k}_" if k else ""  # the first tree keeps the one-tree names
        _one_tree(opt, rng, trunk_xy, prefix, int(counts[k]), obstacles, fruits, leaves)
    return [plane("ground", [0, 0, 1], ground), *obstacles, *leaves], fruits


def _one_tree(opt, rng, trunk_xy, prefix, n_fruits, obstacles, fruits, leaves) -> None:
    """Add one tree's trunk and branches to ``obstacles``, its fruits to ``fruits`` and its leaf
    boxes to ``leaves``; a branch of a later tree through an earlier tree's fruit is drawn
    again (up to 20 times, then left out)."""
    ground = -opt.base_height
    top = ground + 2.6
    first = len(obstacles)
    obstacles.append(capsule(f"{prefix}trunk", [*trunk_xy, ground], [*trunk_xy, top], 0.08))
    for k in range(opt.branches):
        for _ in range(20):
            h = ground + rng.uniform(0.8, 2.3)
            yaw = rng.uniform(0, 2 * np.pi)
            length = rng.uniform(1.2, 2.0)
            rise = rng.uniform(0.1, 0.5)
            start = np.array([*trunk_xy, h])
            end = start + np.array([np.cos(yaw) * length, np.sin(yaw) * length, rise])
            branch = capsule(
                f"{prefix}branch{k}", start, end, rng.uniform(0.015, 0.035), group="branches"
            )
            if all(_clear_of(f.center, f.radius, [branch], 0.03) for f in fruits):
                obstacles.append(branch)
                break
    own_branches = obstacles[first + 1 :]
    placed = 0
    tries = 0
    while placed < n_fruits and tries < 5000:
        tries += 1
        r = rng.uniform(*opt.fruit_radius)
        # facing the arm: yaw within +-60 deg of the direction trunk -> arm (-x)
        yaw = np.pi + rng.uniform(-np.pi / 3, np.pi / 3)
        rho = rng.uniform(1.0, 2.0)
        p = np.array(
            [
                *(trunk_xy + rho * np.array([np.cos(yaw), np.sin(yaw)])),
                ground + rng.uniform(*opt.fruit_height),
            ]
        )
        if not _clear_of(p, r, obstacles, 0.03) or not _clear_of(p, r, leaves, 0.03):
            continue
        if any(np.linalg.norm(p - f.center) < r + f.radius + 0.03 for f in fruits):
            continue
        fruits.append(
            Fruit(
                id=f"apple{len(fruits)}",
                kind="apple",
                center=p,
                radius=float(r),
                maturity=float(rng.uniform(0.5, 1.0)),
                confidence=1.0,
                stem=Stem(p + np.array([0, 0, r]), np.array([0.0, 0.0, 1.0])),
            )
        )
        placed += 1
    for k in range(opt.leaves):
        for _ in range(50):
            branch = (
                own_branches[int(rng.integers(len(own_branches)))]
                if own_branches
                else (obstacles[first])
            )
            z = branch.X_BO[:3, 2]
            t = rng.uniform(-0.5, 0.5) * branch.length
            p = branch.X_BO[:3, 3] + t * z + rng.normal(0, 0.12, 3)
            size = rng.uniform(0.03, 0.06, 3) * np.array([1, 1, 0.3])
            X = np.eye(4)
            X[:3, 3] = p
            if all(np.linalg.norm(p - f.center) > f.radius + 0.08 for f in fruits):
                leaves.append(box(f"{prefix}leaf{k}", size, X, group="canopy"))
                break


def _grape_row(opt: OrchardOptions, rng: np.random.Generator):
    ground = -opt.base_height
    x = opt.distance
    span = 3.0
    obstacles: list[Primitive] = [plane("ground", [0, 0, 1], ground)]
    for k, y in enumerate(np.arange(-span / 2, span / 2 + 1e-9, 1.5)):
        X = np.eye(4)
        X[:3, 3] = (x, y, ground + 1.1)
        obstacles.append(cylinder(f"post{k}", 0.05, 2.2, X))
    wire_heights = (1.0, 1.5, 2.0)
    for k, h in enumerate(wire_heights):
        obstacles.append(
            capsule(
                f"wire{k}",
                [x, -span / 2, ground + h],
                [x, span / 2, ground + h],
                0.002,
                group="wires",
            )
        )
    fruits: list[Fruit] = []
    top = ground + wire_heights[-1]
    tries = 0
    while len(fruits) < opt.fruits and tries < 5000:
        tries += 1
        r = rng.uniform(0.05, 0.07)
        y = rng.uniform(-span / 2 + 0.15, span / 2 - 0.15)
        stem_len = rng.uniform(0.05, 0.1)
        c = np.array([x + rng.uniform(-0.03, 0.03), y, top - stem_len - r])
        if any(np.linalg.norm(c - f.center) < r + f.radius + 0.05 for f in fruits):
            continue
        if not _clear_of(c, r, [o for o in obstacles if o.type == "cylinder"], 0.05):
            continue
        fruits.append(
            Fruit(
                id=f"grape{len(fruits)}",
                kind="grape",
                center=c,
                radius=float(r),
                maturity=float(rng.uniform(0.6, 1.0)),
                confidence=1.0,
                stem=Stem(c + np.array([0, 0, r + stem_len / 2]), np.array([0.0, 0.0, 1.0])),
            )
        )
    return obstacles, fruits


def generate_orchard(
    seed: int = 0, options: OrchardOptions | None = None, **overrides: Any
) -> Scene:
    """A reproducible orchard scene (same seed and options, same scene).

    Args:
        seed: random seed.
        options: :class:`OrchardOptions`; keyword ``overrides`` replace single fields
            (``generate_orchard(3, kind="grape", fruits=6)``).
    """
    opt = _resolved(options or OrchardOptions(), overrides)
    _check_values(opt, seed)
    forms = _forms(opt.kind)
    rng = np.random.default_rng(seed)
    if opt.canopy == "orchard" and opt.kind != "grape":
        from planning.canopy import orchard_canopy

        obstacles, fruits = orchard_canopy(opt, rng, opt.form or forms[0])
    elif opt.kind == "apple":
        obstacles, fruits = _apple_tree(opt, rng)
    else:
        obstacles, fruits = _grape_row(opt, rng)
        if opt.canopy == "orchard":  # bunches hang alone under the top wire
            fruits = [dataclasses.replace(f, category="isolated") for f in fruits]
    X_BD = np.eye(4)
    X_BD[:3, :3] = np.diag([1.0, -1.0, -1.0])  # tool pointing down
    X_BD[:3, 3] = (-0.45, 0.0, 0.1)
    label = f"orchard-{opt.kind}-{seed}"
    if opt.canopy == "orchard":
        label = f"orchard-{opt.kind}-{opt.form or (forms or ('trellis',))[0]}-{seed}"
    return Scene(obstacles, fruits, None, DropPose(X_BD=X_BD), label)


def _forms(kind: str) -> tuple[str, ...]:
    from planning.canopy import FORMS

    return FORMS.get(kind, ())


def _resolved(opt: OrchardOptions, overrides: dict) -> OrchardOptions:
    """``opt`` with ``overrides`` applied and its distance defaulted; UnknownName for an
    unknown option, canopy, kind or form."""
    if overrides:
        unknown = sorted(set(overrides) - set(OrchardOptions.__dataclass_fields__))
        if unknown:
            raise UnknownName(
                "orchard option", unknown[0], sorted(OrchardOptions.__dataclass_fields__)
            )
        opt = OrchardOptions(**{**opt.__dict__, **overrides})
    if opt.canopy not in CANOPIES:
        raise UnknownName("canopy", opt.canopy, CANOPIES)
    if opt.distance is None:
        from planning.canopy import DISTANCES

        far = DISTANCES.get(opt.form or opt.kind, 1.7) if opt.canopy == "orchard" else 1.7
        opt = dataclasses.replace(opt, distance=far)
    kinds = KINDS if opt.canopy == "orchard" else KINDS[:2]
    if opt.kind not in kinds:
        raise UnknownName("kind", opt.kind, kinds)
    forms = _forms(opt.kind)
    if opt.canopy == "orchard" and opt.form and opt.form not in forms:
        raise UnknownName("form", opt.form, forms)
    return opt


def _check_values(opt: OrchardOptions, seed: int) -> None:
    """InvalidInput naming the first seed, count, length or range that is out of bounds."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInput("seed", seed, "an integer >= 0")
    for name, ok, expected in (
        (
            "fruits",
            isinstance(opt.fruits, (int, np.integer)) and opt.fruits >= 0,
            "an integer >= 0",
        ),
        (
            "branches",
            isinstance(opt.branches, (int, np.integer)) and opt.branches >= 0,
            "an integer >= 0",
        ),
        ("trees", isinstance(opt.trees, (int, np.integer)) and opt.trees >= 1, "an integer >= 1"),
        (
            "tree_spacing",
            np.isfinite(opt.tree_spacing) and opt.tree_spacing > 0,
            "a distance > 0 [m]",
        ),
        (
            "leaves",
            isinstance(opt.leaves, (int, np.integer)) and opt.leaves >= 0,
            "an integer >= 0",
        ),
        ("base_height", np.isfinite(opt.base_height) and opt.base_height >= 0, "a height >= 0 [m]"),
        ("distance", np.isfinite(opt.distance) and opt.distance > 0, "a distance > 0 [m]"),
    ):
        if not ok:
            raise InvalidInput(name, getattr(opt, name), expected)
    for name in ("fruit_height", "fruit_radius"):
        lo, hi = getattr(opt, name)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi):
            raise InvalidInput(name, getattr(opt, name), "(lo, hi) [m] with 0 < lo <= hi")
