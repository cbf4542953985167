"""Colours of the viewer: obstacles by contact class and type, fruits by plan status."""

from __future__ import annotations

from planning.scene import Primitive

RGB = tuple[int, int, int]

#: Fruits by plan status; ``none`` for fruits the plan does not list.
STATUS_COLORS: dict[str, RGB] = {
    "planned": (40, 180, 60),
    "unreachable": (245, 150, 20),
    "in_collision": (220, 30, 30),
    "rejected": (150, 150, 150),
    "failed": (200, 40, 200),
    "none": (120, 120, 120),
}
#: Fruits without a plan, by kind.
KIND_COLORS: dict[str, RGB] = {
    "apple": (200, 30, 30),
    "citrus": (250, 150, 0),
    "grape": (110, 40, 130),
}
DEFAULT_FRUIT: RGB = (200, 30, 30)

HARD_COLORS: dict[str, RGB] = {
    "plane": (150, 135, 110),  # ground
    "capsule": (110, 80, 50),  # trunk, branches (wires are thin capsules: see obstacle_color)
    "cylinder": (110, 80, 50),
    "box": (95, 120, 80),
    "sphere": (95, 120, 80),
}
WIRE: RGB = (170, 170, 180)
SOFT: RGB = (120, 200, 90)
SOFT_OPACITY = 0.45
ARM: RGB = (200, 205, 215)
GRIPPER: RGB = (60, 60, 70)
TCP_PATH: RGB = (30, 110, 230)
REFERENCE_PATH: RGB = (30, 110, 230)
MEASURED_PATH: RGB = (235, 120, 20)
SKY: RGB = (255, 255, 255)  # the hemisphere light that replaces the environment map
GROUND_LIGHT: RGB = (120, 110, 100)
SKY_LIGHT = 1.5
FAULT: RGB = (230, 0, 0)
ZONE: RGB = (250, 140, 30)
WIRE_RADIUS = 0.01  # [m] capsules this thin are drawn as wires


def contact_class(obstacle: Primitive) -> str:
    """``hard`` or ``soft`` (obstacles carry ``contact`` once contact classes exist)."""
    value = getattr(obstacle, "contact", None) or "hard"
    return "soft" if str(value) == "soft" else "hard"


def obstacle_material(obstacle: Primitive) -> str:
    """What an obstacle is drawn as (one mesh per contact class and material): ``canopy``
    (every soft obstacle), ``wire``, ``wood`` (capsules and cylinders: trunk, branches),
    ``ground`` (planes) or ``solid`` (boxes, spheres)."""
    if contact_class(obstacle) == "soft":
        return "canopy"
    if obstacle.type == "capsule" and obstacle.radius <= WIRE_RADIUS:
        return "wire"
    if obstacle.type in ("capsule", "cylinder"):
        return "wood"
    return "ground" if obstacle.type == "plane" else "solid"


def obstacle_color(obstacle: Primitive) -> tuple[RGB, float]:
    """(colour, opacity) of an obstacle: soft ones pale green and see-through."""
    if contact_class(obstacle) == "soft":
        return SOFT, SOFT_OPACITY
    if obstacle.type == "capsule" and obstacle.radius <= WIRE_RADIUS:
        return WIRE, 1.0
    return HARD_COLORS.get(obstacle.type, HARD_COLORS["box"]), 1.0


def fruit_color(status: str | None, kind: str = "") -> RGB:
    """Colour of a fruit: by status when a plan is shown, by kind otherwise."""
    if status is None:
        return KIND_COLORS.get(kind, DEFAULT_FRUIT)
    return STATUS_COLORS.get(status, STATUS_COLORS["none"])


def index_color(value: float) -> RGB:
    """A reachability index in [0, 1] as a viridis colour."""
    from matplotlib import colormaps

    r, g, b, _ = colormaps["viridis"](min(max(float(value), 0.0), 1.0))
    return int(r * 255), int(g * 255), int(b * 255)
