"""Contact classes of scene bodies: ``hard`` (never touched) or ``soft`` (may be pushed into).

A soft body may be pushed into by the gripper and the held fruit (never by the arm's links)
by at most its ``max_depth`` [m], only during the slow Cartesian stages of a pick
(:data:`SOFT_STAGES`, at TCP speeds up to :data:`SOFT_SPEED_CAP`); the bound is on the signed
distance (>= -max_depth). The target fruit is neither: the fingers enclose it.

Defaults, from an obstacle's name and group (case-insensitive) and type:

- a fruit that is not the target: soft, :data:`FRUIT_DEPTH` (0.02 m);
- a leaf (name or group containing ``leaf``, ``leaves`` or ``foliage``): soft,
  :data:`LEAF_DEPTH` (0.05 m);
- a thin shoot: a name or group containing ``shoot`` or ``twig``, or a capsule or cylinder
  named or grouped ``branch...`` of diameter <= :data:`THIN_BRANCH_DIAMETER` (2 cm): soft,
  :data:`SHOOT_DEPTH` (0.01 m);
- everything else (trunk, thicker branches, wires, posts, platform, ground planes, bin, point
  clouds, unnamed primitives): hard, max_depth 0.

A scene may override both per obstacle, per group or per fruit (:func:`parse_contact`).
"""

from __future__ import annotations

import math
from typing import Any

from arm.errors import InvalidInput, UnknownName

HARD = "hard"
SOFT = "soft"
CONTACT_CLASSES = (HARD, SOFT)
#: Fruit categories (optional ``category`` field of a fruit, set by canopy generators).
CATEGORIES = ("isolated", "cluster", "against_branch", "interior")

#: Default depth budgets [m].
FRUIT_DEPTH = 0.02
LEAF_DEPTH = 0.05
SHOOT_DEPTH = 0.01
#: Branches of at most this diameter [m] are thin shoots (soft); thicker ones are hard.
THIN_BRANCH_DIAMETER = 0.02
#: Largest accepted ``max_depth`` [m]: more is a unit slip (millimetres), not a depth.
MAX_DEPTH_LIMIT = 0.2
#: The only stages in which soft contact is allowed: the slow Cartesian ones of a pick.
SOFT_STAGES = ("approach", "grasp", "detach", "retreat")
#: Top TCP speed [m/s] of a motion allowed to push into soft bodies (the default approach
#: speed); a soft-contact stage runs at the lower of its own speed and this.
SOFT_SPEED_CAP = 0.35

_LEAF_WORDS = ("leaf", "leaves", "foliage")
_SHOOT_WORDS = ("shoot", "twig")


def default_contact(name: str, group: str, type_: str, radius: float) -> tuple[str, float]:
    """(contact class, max_depth [m]) of an obstacle primitive by its name, group and type
    (see the module docstring); ``radius`` [m] decides whether a branch is a thin shoot."""
    words = f"{name} {group}".lower()
    if type_ == "plane":
        return HARD, 0.0
    if any(w in words for w in _LEAF_WORDS):
        return SOFT, LEAF_DEPTH
    if any(w in words for w in _SHOOT_WORDS):
        return SOFT, SHOOT_DEPTH
    if (
        "branch" in words
        and type_ in ("capsule", "cylinder")
        and 2.0 * radius <= THIN_BRANCH_DIAMETER
    ):
        return SOFT, SHOOT_DEPTH
    return HARD, 0.0


def check_contact(field_name: str, contact: Any, max_depth: Any) -> tuple[str, float]:
    """Validate a (contact, max_depth) pair; raises InvalidInput naming ``field_name``."""
    if contact not in CONTACT_CLASSES:
        raise UnknownName(f"{field_name}.contact", contact, CONTACT_CLASSES)
    if (
        isinstance(max_depth, bool)
        or not isinstance(max_depth, (int, float))
        or not math.isfinite(max_depth)
        or max_depth < 0
    ):
        raise InvalidInput(f"{field_name}.max_depth", max_depth, "a finite depth >= 0 [m]")
    if max_depth > MAX_DEPTH_LIMIT:
        raise InvalidInput(
            f"{field_name}.max_depth", max_depth, f"metres, <= {MAX_DEPTH_LIMIT} (millimetres?)"
        )
    if contact == HARD and max_depth > 0:
        raise InvalidInput(
            f"{field_name}.max_depth", max_depth, "0 for a hard body (or contact: soft)"
        )
    return str(contact), float(max_depth)


def parse_contact(
    field_name: str, entry: dict, default: tuple[str, float], group: dict | None = None
) -> tuple[str, float]:
    """(contact, max_depth [m]) of a scene entry: its own ``contact`` / ``max_depth`` keys
    (either or both), else its group's (``group``: a ``{contact, max_depth}`` mapping),
    else ``default``.

    ``hard`` has depth 0; ``soft`` without a depth takes the body's default soft depth
    (:data:`LEAF_DEPTH` for a body that is hard by default); a depth > 0 without a class
    means ``soft``.
    """
    source = entry if ("contact" in entry or "max_depth" in entry) else (group or {})
    contact, depth = source.get("contact"), source.get("max_depth")
    if contact is None and depth is None:
        return default
    if contact is None:
        contact = SOFT if (isinstance(depth, (int, float)) and depth) else default[0]
    if depth is None:
        if contact == HARD:
            depth = 0.0
        elif default[0] == SOFT:
            depth = default[1]
        else:
            depth = LEAF_DEPTH
    return check_contact(field_name, contact, depth)


def check_category(field_name: str, value: Any) -> str | None:
    """A fruit's ``category`` (None when absent); raises UnknownName for any other value."""
    if value is None:
        return None
    if value not in CATEGORIES:
        raise UnknownName(field_name, value, CATEGORIES)
    return str(value)
