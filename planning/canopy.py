"""The orchard canopy: trees that grow fruit the way trees do, in the arm base frame B [m].

``generate_orchard(seed, canopy="orchard")`` (:mod:`planning.orchard`) builds these; the sparse
canopy of earlier versions stays the default there. Forms:

- apple ``spindle``: a central leader (the trunk) with scaffold branches all round, drooping or
  rising, longer low down; apple ``planar``: a trellis wall, branches along the row in the
  plane of the trunks, trellis wires at the branch tiers;
- citrus: a dense round canopy, branches from the crown to a leaf shell, most leaves on it.

Fruit, each with its ``category``:

- ``cluster``: 2-5 fruits on one spur: the king fruit hangs under the spur, the side fruits
  touch it (centre distance ``r_king + r_side + gap``, gap in [0, :data:`TOUCH_GAP`]);
- ``against_branch``: resting against a branch, surface gap in [0, :data:`BRANCH_GAP`];
- ``interior``: inside the canopy with a leaf across the line of sight from
  :data:`VIEW_POINT` (the arm's shoulder height above B's origin) to the fruit centre;
- ``isolated``: one fruit hanging under a branch on its stem.

Every fruit keeps :data:`CLEARANCE` from every hard body except the branch an
``against_branch`` fruit rests on, and no two fruits overlap. Bodies: trunk, scaffold
branches (diameter > 2 cm: hard), wires and posts (hard); shoots (soft, ``shoot...``) and leaves
(soft, ``leaf...``, group ``leaves``), whose contact classes are the defaults of
:mod:`planning.contact`. The same seed gives the same scene.
"""

from __future__ import annotations

import numpy as np

from planning.scene import Fruit, Primitive, Stem, box, capsule, plane

#: The arm's view point in B [m]: interior fruit are hidden behind a leaf from here.
VIEW_POINT = np.array([0.0, 0.0, 0.16])
#: Largest gap between touching cluster fruits [m] (centre distance - sum of radii).
TOUCH_GAP = 0.002
#: Largest gap between an against-branch fruit's surface and its branch's [m].
BRANCH_GAP = 0.004
#: Least distance from a fruit to any hard body or leaf it does not rest on [m].
CLEARANCE = 0.005
#: Fruit centres lie this far from VIEW_POINT [m] (most of them within a 6-DOF arm's reach).
FRUIT_RANGE = (0.35, 1.3)
#: Share of fruits by category (clusters count every fruit in them).
SHARES = {"cluster": 0.4, "isolated": 0.25, "against_branch": 0.15, "interior": 0.2}
FORMS = {"apple": ("spindle", "planar"), "citrus": ("round",)}
#: Default distance from the arm base to the trunks [m] per form (or kind).
DISTANCES = {"spindle": 0.95, "apple": 0.95, "planar": 0.7, "round": 1.0, "citrus": 1.0}


def unit(v: np.ndarray) -> np.ndarray:
    """``v`` / |v|."""
    return v / np.linalg.norm(v)


def _frame(normal: np.ndarray, p: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A pose at ``p`` whose z axis is ``normal`` and x axis random about it."""
    z = unit(normal)
    x = np.cross(z, rng.normal(size=3))
    x = unit(x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    X[:3, 3] = p
    return X


class _Tree:
    """One tree's bodies and fruits while they are placed (helper of :func:`orchard_canopy`)."""

    def __init__(self, opt, rng, root: np.ndarray, prefix: str, form: str, shared: tuple):
        self.opt, self.rng, self.root, self.prefix, self.form = opt, rng, root, prefix, form
        self.hard: list[Primitive] = []
        self.branches: list[Primitive] = []  # the ones fruit grow on
        self.soft: list[Primitive] = []
        # shared by all trees of the row (so nothing of one tree overlaps another's fruit):
        # the wood of every tree, the leaves and the fruits
        self.wood, self.leaves, self.fruits = shared
        self.kind = "citrus" if form == "round" else "apple"

    # ---- wood ------------------------------------------------------------------------------

    def grow(self) -> None:
        rng, o, (x0, y0, g) = self.rng, self.opt, self.root
        top = g + (1.3 if self.form == "round" else 2.8)  # a citrus trunk ends at the crown
        self.hard.append(capsule(f"{self.prefix}trunk", [x0, y0, g], [x0, y0, top], 0.05))
        for k in range(o.branches):
            if self.form == "spindle":
                h = g + rng.uniform(0.8, 2.2)
                yaw = np.pi + rng.normal(0.0, 1.0)
                reach = 0.9 - 0.35 * (h - g - 0.8) / 1.4
                length = rng.uniform(0.6, 1.0) * reach
                start = np.array([x0, y0, h])
                end = start + length * unit(
                    np.array([np.cos(yaw), np.sin(yaw), rng.uniform(-0.25, 0.25)])
                )
                radius = rng.uniform(0.011, 0.02)
            elif self.form == "planar":
                h = g + 0.8 + 0.3 * (k // 2) + rng.uniform(-0.05, 0.05)
                side = 1.0 if k % 2 else -1.0
                start = np.array([x0, y0, h])
                dx, dy = rng.uniform(-0.08, 0.04), side * rng.uniform(0.5, 0.75)
                end = start + np.array([dx, dy, rng.uniform(-0.1, 0.15)])
                radius = rng.uniform(0.011, 0.018)
            else:  # round: crown to shell
                crown = np.array([x0, y0, g + 1.3])
                yaw, el = np.pi + rng.normal(0.0, 1.1), rng.uniform(-0.6, 0.9)
                u = np.array([np.cos(el) * np.cos(yaw), np.cos(el) * np.sin(yaw), np.sin(el)])
                start, end = crown, crown + rng.uniform(0.55, 0.75) * u
                radius = rng.uniform(0.011, 0.02)
            branch = capsule(f"{self.prefix}branch{k}", start, end, radius, group="branches")
            self.hard.append(branch)
            self.branches.append(branch)
            for j in range(2):
                s = rng.uniform(0.3, 0.9)
                p = start + s * (end - start)
                tip = p + rng.uniform(0.1, 0.22) * unit(
                    np.array([*rng.normal(0.0, 0.5, 2), 1.0]) + 0.5 * unit(end - start)
                )
                shoot = capsule(
                    f"{self.prefix}shoot{k}_{j}", p, tip, rng.uniform(0.003, 0.006), group="shoots"
                )
                self.soft.append(shoot)
        if self.form == "planar":
            for k, h in enumerate(sorted({round(b.center[2] - g, 1) for b in self.branches})):
                self.hard.append(
                    capsule(
                        f"{self.prefix}wire{k}",
                        [x0 + 0.03, y0 - 0.75, g + h],
                        [x0 + 0.03, y0 + 0.75, g + h],
                        0.002,
                        group="wires",
                    )
                )

    # ---- fruit -----------------------------------------------------------------------------

    def _free(
        self, c: np.ndarray, r: float, rest_on: Primitive | None = None, cluster: int = -1
    ) -> bool:
        """``c`` [m] (3,) of a fruit of radius ``r`` [m] is in range and clear: of the bodies
        (but ``rest_on``) and of other fruit by :data:`CLEARANCE`, of the fruit of its own
        cluster (indices from ``cluster`` on) by 0."""
        from planning.orchard import _clear_of

        if not FRUIT_RANGE[0] <= np.linalg.norm(c - VIEW_POINT) <= FRUIT_RANGE[1]:
            return False
        if c[2] < self.root[2] + 0.3:
            return False
        others = [h for h in self.wood if h is not rest_on]
        if not _clear_of(c, r, others, CLEARANCE) or not _clear_of(c, r, self.leaves, CLEARANCE):
            return False
        return all(
            np.linalg.norm(c - f.center) >= r + f.radius + (0.0 if 0 <= cluster <= k else CLEARANCE)
            for k, f in enumerate(self.fruits)
        )

    def _radius(self) -> float:
        lo, hi = self.opt.fruit_radius
        if self.kind == "citrus":
            lo, hi = lo * 0.95, hi * 1.1
        return float(self.rng.uniform(lo, hi))

    def _add(self, c, r, category: str, stem_axis=(0.0, 0.0, 1.0)) -> None:
        axis = unit(np.asarray(stem_axis, dtype=float))
        self.fruits.append(
            Fruit(
                id=f"{self.kind}{len(self.fruits)}",
                kind=self.kind,
                center=np.asarray(c, dtype=float),
                radius=r,
                maturity=float(self.rng.uniform(0.5, 1.0)),
                confidence=1.0,
                stem=Stem(c + r * axis, axis),
                category=category,
            )
        )

    def _point_on_branch(self):
        b = self.branches[int(self.rng.integers(len(self.branches)))]
        s = self.rng.uniform(-0.45, 0.5)  # along the branch from its centre, toward its tip
        return b, b.center + s * b.length * b.X_BO[:3, 2]

    def isolated(self) -> int:
        b, p = self._point_on_branch()
        r, stem = self._radius(), self.rng.uniform(0.01, 0.04)
        c = p - np.array([0.0, 0.0, b.radius + stem + r])
        if not self._free(c, r):
            return 0
        self._add(c, r, "isolated")
        return 1

    def cluster(self, most: int) -> int:
        rng = self.rng
        b, p = self._point_on_branch()
        r = self._radius()
        king = p - np.array([0.0, 0.0, b.radius + rng.uniform(0.005, 0.02) + r])
        if not self._free(king, r):
            return 0
        first = len(self.fruits)
        self._add(king, r, "cluster")
        sides = int(rng.integers(1, min(4, most - 1) + 1))
        placed = 0
        for _ in range(3 * sides):
            if placed == sides:
                break
            rs = r * rng.uniform(0.85, 0.98)  # side fruits are smaller than the king
            yaw, el = rng.uniform(0, 2 * np.pi), rng.uniform(-0.5, 0.6)
            u = np.array([np.cos(el) * np.cos(yaw), np.cos(el) * np.sin(yaw), np.sin(el)])
            c = king + (r + rs + rng.uniform(0.0, TOUCH_GAP)) * u
            if self._free(c, rs, cluster=first):
                placed += 1
                self._add(c, rs, "cluster", p - c)
        if placed == 0:  # a king alone is not a cluster
            self.fruits.pop()
            return 0
        return placed + 1

    def against_branch(self) -> int:
        rng = self.rng
        b, p = self._point_on_branch()
        z = b.X_BO[:3, 2]
        side = unit(np.cross(z, rng.normal(size=3)))
        if side[2] > 0.3:  # rests beside or under the branch, not on top of it
            side = -side
        r = self._radius()
        c = p + (b.radius + r + rng.uniform(0.0, BRANCH_GAP)) * side
        if not self._free(c, r, rest_on=b):
            return 0
        self._add(c, r, "against_branch", -side)
        return 1

    def interior(self) -> int:
        rng = self.rng
        b, p = self._point_on_branch()
        r = self._radius()
        c = p - np.array([0.0, 0.0, b.radius + rng.uniform(0.01, 0.03) + r])
        if not self._free(c, r):
            return 0
        u = unit(c - VIEW_POINT)
        d = r + rng.uniform(0.03, 0.07)
        size = np.array([*rng.uniform(0.06, 0.09, 2), 0.004])
        leaf = box(
            f"{self.prefix}leaf{len(self.leaves)}", size, _frame(u, c - d * u, rng), group="leaves"
        )
        if not self._leaf_ok(leaf, extra=(c, r)):
            return 0
        self.leaves.append(leaf)
        self._add(c, r, "interior")
        return 1

    # ---- leaves ----------------------------------------------------------------------------

    def _leaf_ok(self, leaf: Primitive, extra=None) -> bool:
        from planning.orchard import _clear_of

        fruits = [(f.center, f.radius) for f in self.fruits] + ([extra] if extra else [])
        return all(_clear_of(c, r, [leaf], CLEARANCE) for c, r in fruits)

    def foliage(self, n: int) -> None:
        rng = self.rng
        for _ in range(n):
            for _ in range(20):
                if self.form == "round":  # a shell of leaves round the crown
                    u = unit(rng.normal(size=3))
                    q = self.root + [0.0, 0.0, 1.3] + rng.uniform(0.35, 0.8) * u
                else:
                    q = self._point_on_branch()[1] + rng.normal(0.0, 0.09, 3)
                size = np.array([*rng.uniform(0.04, 0.08, 2), 0.004])
                leaf = box(
                    f"{self.prefix}leaf{len(self.leaves)}",
                    size,
                    _frame(rng.normal(size=3), q, rng),
                    group="leaves",
                )
                if self._leaf_ok(leaf):
                    self.leaves.append(leaf)
                    break


def orchard_canopy(opt, rng: np.random.Generator, form: str) -> tuple[list[Primitive], list]:
    """(obstacles, fruits) of a row of ``opt.trees`` trees of ``form`` (see the module
    docstring); ``opt``: :class:`planning.orchard.OrchardOptions`."""
    ground = -opt.base_height
    counts = np.full(opt.trees, opt.fruits // opt.trees)
    counts[: opt.fruits % opt.trees] += 1
    shared: tuple[list, list, list] = ([], [], [])  # wood, leaves, fruits
    trees = []
    for k in range(opt.trees):
        side = (k + 1) // 2 * (1 if k % 2 else -1)  # 0, +1, -1, +2, -2 ...
        root = np.array([opt.distance, side * opt.tree_spacing, ground])
        tree = _Tree(opt, rng, root, f"tree{k}_" if k else "", form, shared)
        tree.grow()
        shared[0].extend(tree.hard + tree.soft)
        trees.append(tree)
    for tree, count in zip(trees, counts, strict=True):
        want = {c: int(round(s * count)) for c, s in SHARES.items()}
        want["cluster"] = int(count) - sum(v for c, v in want.items() if c != "cluster")
        for category in ("cluster", "against_branch", "interior", "isolated"):
            placed, tries = 0, 0
            while placed < want[category] and tries < 1500:
                tries += 1
                if category == "cluster":
                    left = want[category] - placed
                    placed += tree.cluster(left) if left >= 2 else tree.isolated()
                else:
                    placed += getattr(tree, category)()
    for tree in trees:
        tree.foliage(opt.leaves * (3 if form == "round" else 1))
    wood, leaves, fruits = shared
    return [plane("ground", [0, 0, 1], ground), *wood, *leaves], fruits
