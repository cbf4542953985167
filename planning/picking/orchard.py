"""Generated orchard scenes for the picking benchmark, tests and demo.

Uses :func:`planning.generate_orchard` (a row of ``trees`` apple trees 1.5 m apart, the first in
front of the arm, ``fruits`` fruits shared out among them, the bin behind the arm) when the
checkout has it; otherwise (and always when
``own=True``) a small generator of its own: a row of trees in front of the arm (trunk
cylinders, branch capsules reaching toward the arm, fruits hanging under the branches), a
ground plane below the arm's platform, and some fruits out of reach.

The bin: the generator's drop pose, TCP pointing down 0.45 m behind the base at 0.1 m, is
kept. The generated fruits surround the arm (x from -0.3 to 0.7 m, y within +-1 m, 0.3 to
1.1 m above the shoulder), so "between the arm and the canopy, below the fruits" is under the
fruits themselves; measured over seeds 0-4 (arm time per fruit, with the joined stages): the
generator's bin 4.52 s; the planner's default drop poses (no scene bin: tool down, 35 deg from
the fruits' mean direction) 5.22 s; a drop 0.3-0.35 m in front, tool forward, at shoulder
height 5.85-6.00 s; a catching belt across the front 0.45 m out with the tool horizontal 5.16
s (seeds 0-2, vs 4.27 s) and two fruits fewer planned (the belt is in the way). The swing
behind the arm is mostly the base joint, which is as fast as any other; reaching down in
front needs the shoulder, the elbow and a wrist flip, and the transits from there more often
need the planner.
"""

from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger(__name__)


def orchard_scene(
    seed: int,
    *,
    trees: int = 3,
    fruits: int = 24,
    own: bool = False,
    canopy: str = "sparse",
    kind: str = "apple",
    form: str = "",
):
    """A generated orchard scene with about ``fruits`` fruits on ``trees`` trees.

    Args:
        seed: random seed (same seed, same scene).
        trees: number of trees in the row.
        fruits: number of fruits in total (the orchard canopy places fruit only near the arm:
            :data:`planning.canopy.FRUIT_RANGE`, so it may place fewer).
        own: use this module's generator even when ``planning.generate_orchard`` exists.
        canopy: ``sparse`` (the scenes of earlier versions) or ``orchard``
            (:mod:`planning.canopy`); kind, form: its fruit kind and tree form.

    Raises:
        InvalidInput: a negative seed, or fewer than one tree or fruit.
    """
    from arm.errors import InvalidInput

    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise InvalidInput("seed", seed, "an integer >= 0")
    for name, value in (("trees", trees), ("fruits", fruits)):
        if not (isinstance(value, (int, np.integer)) and value >= 1):
            raise InvalidInput(name, value, "an integer >= 1")
    if not own:
        try:
            from planning import generate_orchard
        except (ImportError, AttributeError):
            generate_orchard = None
        if generate_orchard is not None:  # its bad-input errors (InvalidInput) propagate
            if canopy == "sparse" and kind == "apple" and not form:
                return generate_orchard(seed, fruits=fruits, trees=trees)
            return generate_orchard(
                seed, fruits=fruits, trees=trees, canopy=canopy, kind=kind, form=form
            )
        log.info("planning.generate_orchard is absent; using the built-in generator")
    return _own_orchard(seed, trees, fruits)


def _own_orchard(seed: int, trees: int, n_fruits: int):
    from planning.scene import Fruit, Scene, capsule, cylinder, plane

    rng = np.random.default_rng(seed)
    obstacles = [plane("ground", [0, 0, 1], -0.45)]
    fruits: list = []
    ys = np.linspace(-0.55, 0.55, trees) if trees > 1 else np.array([0.0])
    per_tree = np.full(trees, n_fruits // trees)
    per_tree[: n_fruits % trees] += 1
    for t, y in enumerate(ys):
        x = rng.uniform(0.85, 1.0)
        y = y + rng.uniform(-0.05, 0.05)
        X = np.eye(4)
        X[:3, 3] = [x, y, 0.45]
        obstacles.append(cylinder(f"trunk{t}", rng.uniform(0.05, 0.08), 1.8, X))
        branch_tips = []
        for b in range(5):
            z0 = rng.uniform(0.0, 1.0)
            yaw = rng.uniform(-1.0, 1.0) + np.pi  # toward the arm, spread sideways
            length = rng.uniform(0.25, 0.4)
            tip = np.array([x, y, z0]) + length * np.array(
                [np.cos(yaw), np.sin(yaw), rng.uniform(0.1, 0.5)]
            )
            obstacles.append(capsule(f"branch_t{t}b{b}", [x, y, z0], tip, rng.uniform(0.012, 0.02)))
            branch_tips.append((np.array([x, y, z0]), tip))
        for k in range(per_tree[t]):
            start, tip = branch_tips[k % len(branch_tips)]
            s = rng.uniform(0.35, 1.0)
            on_branch = start + s * (tip - start)
            radius = rng.uniform(0.035, 0.045)
            center = on_branch + np.array(
                [rng.uniform(-0.04, 0.04), rng.uniform(-0.04, 0.04), -(0.03 + radius)]
            )
            fid = f"t{t}f{k}"
            clash = any(
                np.linalg.norm(center - f.center) < radius + f.radius + 0.005 for f in fruits
            )
            if clash:
                center = center + np.array([0.0, 0.0, -2.2 * radius])
            fruits.append(
                Fruit(
                    fid,
                    "apple",
                    center,
                    radius,
                    maturity=float(rng.uniform(0.6, 1.0)),
                    confidence=float(rng.uniform(0.7, 1.0)),
                )
            )
    return Scene(obstacles, fruits, None, None, f"orchard-{seed}")
