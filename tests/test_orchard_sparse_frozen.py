"""The sparse canopy (today's generator) stays exactly as it was.

The fingerprints below were computed from the generator on main at edccd62, before the orchard
canopy was added (``/tmp`` script: the same ``_fingerprint`` over seeds 0-4), so a change to the
sparse generator, or to the order in which it draws random numbers, fails here. Positions are
rounded to 1e-9 m before hashing so that a last-bit difference of a libm ``cos`` cannot fail it.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from planning.orchard import generate_orchard
from planning.picking.orchard import orchard_scene

#: seed -> (bench's orchard_scene(seed, trees=3, fruits=72), generate_orchard(seed),
#: generate_orchard(seed, kind="grape")) at edccd62.
FROZEN = {
    0: ("c5db03d4403c9b0b", "091a7bf2e23801ab", "631fd7770888a70e"),
    1: ("48f86c63c95fc05c", "8d999e0e2dff8bdb", "c693439ded2458e0"),
    2: ("dbdfee0947e51910", "5b9e01830f7f90eb", "80131078d4313a64"),
    3: ("5d1c7ae8f7a2b886", "b9fcffcdee45b750", "62a231a12f1ca183"),
    4: ("bc63ee675ea74ebd", "d1de285089b9856e", "f353ac3549afe4bf"),
}


def _fingerprint(scene) -> str:
    """sha256 (16 hex digits) of every field the sparse generator sets, rounded to 1e-9."""

    def r(a):
        return np.round(np.asarray(a, dtype=float), 9).tolist()

    parts: list = [scene.name]
    for o in scene.obstacles:
        parts.append((o.name, o.type, o.group, r(o.X_BO), r(o.size), r(o.radius), r(o.length)))
    for f in scene.fruits:
        stem = None if f.stem is None else (r(f.stem.point), r(f.stem.axis))
        parts.append((f.id, f.kind, r(f.center), r(f.radius), r(f.maturity), r(f.confidence), stem))
    if scene.bin is not None:
        parts.append(r(scene.bin.X_BD))
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:16]


@pytest.mark.parametrize("seed", sorted(FROZEN))
def test_sparse_canopy_is_todays(seed):
    bench, tree, grape = FROZEN[seed]
    assert _fingerprint(orchard_scene(seed, trees=3, fruits=72)) == bench
    assert _fingerprint(generate_orchard(seed)) == tree
    assert _fingerprint(generate_orchard(seed, kind="grape")) == grape


def test_fingerprint_sees_a_moved_fruit():
    """The fingerprint is not blind: moving one fruit by 1 mm changes it."""
    import dataclasses

    scene = generate_orchard(0)
    moved = dataclasses.replace(
        scene,
        fruits=[
            dataclasses.replace(scene.fruits[0], center=scene.fruits[0].center + [0.001, 0, 0]),
            *scene.fruits[1:],
        ],
    )
    assert _fingerprint(moved) != FROZEN[0][1]
