"""The bundled demo floor plan: its geometry in tablet millimetres, and where its image is.

>>> from penwalk.view.plan import DEMO_PLAN, demo_floorplan_path, room_at
>>> DEMO_PLAN.width_mm, DEMO_PLAN.height_mm        # the 9x12 active area (XD-0912-U)
(304.8, 240.6)
>>> room_at(60.0, 120.0).name
'living room'
>>> demo_floorplan_path().name
'floorplan.png'

The plan is a small flat at 1:25 (7.6 m x 6.0 m): a living room on the left with
the entrance at the bottom, a kitchen top right and a bedroom bottom right, doorways
between them, and furniture to walk around.  ``tools/make_floorplan.py`` draws
``penwalk/data/floorplan.png`` from this geometry (Pillow), so the image is
reproducible and a simulated walk (``DEMO_ROUTE``) can keep to the floor.
Rectangles are ``(x0, y0, x1, y1)`` in tablet mm: x right, y toward the user.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Final

RectMM = tuple[float, float, float, float]


@dataclass(frozen=True)
class Area:
    """A named, filled rectangle of the plan (a room's floor or a piece of furniture)."""

    name: str
    rect: RectMM
    fill: tuple[int, int, int]

    def contains(self, x_mm: float, y_mm: float) -> bool:
        """Whether a tablet point lies inside."""
        x0, y0, x1, y1 = self.rect
        return x0 <= x_mm <= x1 and y0 <= y_mm <= y1


@dataclass(frozen=True)
class Door:
    """A doorway: a gap in a wall from ``a`` to ``b`` along it (mm), on a horizontal or vertical wall."""

    wall: str  # "h": the wall runs along x at y = at; "v": along y at x = at
    at: float
    a: float
    b: float


@dataclass(frozen=True)
class Plan:
    """A floor plan's geometry."""

    width_mm: float
    height_mm: float
    wall_mm: float
    outer: RectMM
    rooms: tuple[Area, ...]
    walls: tuple[tuple[str, float, float, float], ...]  # (h|v, at, from, to) interior walls
    doors: tuple[Door, ...]
    furniture: tuple[Area, ...]


DEMO_PLAN: Final = Plan(
    width_mm=304.8,
    height_mm=240.6,
    wall_mm=4.0,
    outer=(10.0, 10.0, 294.8, 230.6),
    rooms=(
        Area("living room", (10.0, 10.0, 170.0, 230.6), (246, 234, 208)),
        Area("kitchen", (170.0, 10.0, 294.8, 120.0), (214, 232, 246)),
        Area("bedroom", (170.0, 120.0, 294.8, 230.6), (222, 240, 214)),
    ),
    walls=(("v", 170.0, 10.0, 230.6), ("h", 120.0, 170.0, 294.8)),
    doors=(
        Door("h", 230.6, 62.0, 100.0),  # entrance, bottom wall of the living room
        Door("v", 170.0, 52.0, 88.0),  # living room -> kitchen
        Door("v", 170.0, 150.0, 186.0),  # living room -> bedroom
        Door("h", 120.0, 196.0, 232.0),  # kitchen -> bedroom
    ),
    furniture=(
        Area("sofa", (22.0, 22.0, 100.0, 46.0), (150, 110, 90)),
        Area("table", (40.0, 110.0, 84.0, 146.0), (190, 150, 100)),
        Area("island", (210.0, 50.0, 270.0, 76.0), (120, 130, 150)),
        Area("bed", (236.0, 150.0, 286.0, 222.0), (110, 150, 120)),
        Area("wardrobe", (180.0, 208.0, 222.0, 222.0), (140, 120, 100)),
    ),
)
"""The demo flat (XD-0912-U active area, 1:25)."""

DEMO_ROUTE: Final[tuple[tuple[float, float], ...]] = (
    (81.0, 222.0),  # in at the entrance
    (110.0, 180.0),
    (130.0, 120.0),
    (162.0, 70.0),  # through the kitchen door
    (200.0, 95.0),
    (214.0, 112.0),  # through the kitchen-bedroom door
    (214.0, 160.0),
    (160.0, 168.0),  # back through the bedroom door into the living room
    (110.0, 200.0),
    (81.0, 222.0),
)
"""A walkable route in tablet mm (through the doorways, clear of the furniture)."""


def room_at(x_mm: float, y_mm: float, plan: Plan = DEMO_PLAN) -> Area | None:
    """The room containing a tablet point (None outside every room)."""
    for room in plan.rooms:
        if room.contains(x_mm, y_mm):
            return room
    return None


def furniture_at(x_mm: float, y_mm: float, plan: Plan = DEMO_PLAN) -> Area | None:
    """The piece of furniture at a tablet point (None if the floor is free there)."""
    for item in plan.furniture:
        if item.contains(x_mm, y_mm):
            return item
    return None


def demo_floorplan_path() -> Path:
    """Path of the bundled demo floor plan image (``penwalk/data/floorplan.png``)."""
    return Path(str(resources.files("penwalk") / "data" / "floorplan.png"))
