"""The live pen layer: a marker per pen in proximity (pure geometry in ``pen_marker``).

>>> from penwalk.view.pens import pen_marker
>>> from penwalk.view.session import PenState
>>> m = pen_marker(PenState(foot="left", pressure=0.5, tilt_x=32, tilt_y=0, state="IN_CONTACT"))
>>> m.ring_px, m.tilt_dx > 0, m.halo_px
(15.0, True, 0.0)
>>> pen_marker(PenState(state="IN_RANGE", distance=20)).halo_px > pen_marker(PenState(state="IN_RANGE")).halo_px
True

The marker (core dot, pressure ring, tilt line, hover halo) and the tilt's screen sign:
docs/window.md, "The live pens".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

from . import glsetup

glsetup.configure()

import pyglet  # noqa: E402 - pyglet's options must be set first (glsetup)

from . import palette  # noqa: E402
from .layout import Layout  # noqa: E402

CORE_PX: Final = 4.0
RING_MIN_PX: Final = 6.0
RING_GAIN_PX: Final = 18.0
TILT_PX: Final = 36.0  # length of the tilt line at full tilt (64 units)
TILT_MIN: Final = 10.0  # below this tilt magnitude there is no direction (docs/segmentation.md section 6)
HALO_MIN_PX: Final = 8.0
HALO_GAIN_PX: Final = 1.2  # pixels of halo radius per distance unit
DISTANCE_MAX: Final = 31


@dataclass(frozen=True)
class Marker:
    """What to draw for one pen, in pixels relative to its position."""

    color: palette.Color
    ring_px: float  # 0: no ring
    tilt_dx: float
    tilt_dy: float  # (0, 0): no tilt line
    halo_px: float  # 0: no halo
    halo_alpha: int


def pen_marker(pen: Any) -> Marker:
    """The marker of a pen state (see the module docstring)."""
    color = palette.foot_color(pen.foot)
    contact = pen.state == "IN_CONTACT"
    pressure = min(1.0, max(0.0, float(pen.pressure)))
    ring = RING_MIN_PX + RING_GAIN_PX * pressure if contact else 0.0
    tx, ty = float(pen.tilt_x), float(pen.tilt_y)
    if math.hypot(tx, ty) >= TILT_MIN:
        dx, dy = tx / 64.0 * TILT_PX, -ty / 64.0 * TILT_PX  # screen y grows up, tablet y down
    else:
        dx = dy = 0.0
    if contact:
        halo, alpha = 0.0, 0
    else:
        d = min(DISTANCE_MAX, max(0, int(pen.distance)))
        halo = HALO_MIN_PX + HALO_GAIN_PX * d
        alpha = round(150 * (1.0 - 0.8 * d / DISTANCE_MAX))
    return Marker(color, ring, dx, dy, halo, alpha)


class _PenShapes:
    def __init__(self, batch: Any, group: Any) -> None:
        self.halo = pyglet.shapes.Circle(0, 0, HALO_MIN_PX, color=palette.UNBOUND, batch=batch, group=group)
        self.ring = pyglet.shapes.Arc(0, 0, RING_MIN_PX, thickness=3.0, color=palette.UNBOUND, batch=batch,
                                      group=group)
        self.tilt = pyglet.shapes.Line(0, 0, 1, 1, thickness=3.0, color=palette.UNBOUND, batch=batch, group=group)
        self.core = pyglet.shapes.Circle(0, 0, CORE_PX, color=palette.UNBOUND, batch=batch, group=group)
        self.all = (self.halo, self.ring, self.tilt, self.core)

    def hide(self) -> None:
        for shape in self.all:
            shape.visible = False

    def show(self, x: float, y: float, m: Marker) -> None:
        self.core.position = (x, y)
        self.core.color = m.color
        self.core.visible = True
        self.ring.visible = m.ring_px > 0
        if m.ring_px > 0:
            self.ring.position = (x, y)
            self.ring.radius = m.ring_px
            self.ring.color = m.color
        self.tilt.visible = bool(m.tilt_dx or m.tilt_dy)
        if self.tilt.visible:
            self.tilt.position = (x, y)
            self.tilt.x2, self.tilt.y2 = x + m.tilt_dx, y + m.tilt_dy
            self.tilt.color = m.color
        self.halo.visible = m.halo_px > 0
        if m.halo_px > 0:
            self.halo.position = (x, y)
            self.halo.radius = m.halo_px
            self.halo.color = palette.with_alpha(m.color, m.halo_alpha)

    def delete(self) -> None:
        for shape in self.all:
            shape.delete()


class PenLayer:
    """Markers of the pens in proximity, updated every frame from ``session.pens``."""

    def __init__(self, batch: Any, group: Any, layout: Layout) -> None:
        self.batch, self.group, self.layout = batch, group, layout
        self._shapes: dict[int, _PenShapes] = {}
        self.shown: dict[int, tuple[float, float]] = {}  # serial -> window position, this frame

    def relayout(self, layout: Layout) -> None:
        """Use a new layout from the next update."""
        self.layout = layout

    def update(self, pens: dict[int, Any]) -> None:
        """Show the pens' latest states; hide pens out of range or gone."""
        self.shown = {}
        for serial, pen in pens.items():
            shapes = self._shapes.get(serial)
            if shapes is None:
                shapes = self._shapes[serial] = _PenShapes(self.batch, self.group)
            if pen.state not in ("IN_RANGE", "IN_CONTACT"):
                shapes.hide()
                continue
            x, y = self.layout.to_screen(pen.x_mm, pen.y_mm)
            if not self.layout.area.contains(x, y):  # outside a zoomed view: not drawn over the rest
                shapes.hide()
                continue
            shapes.show(x, y, pen_marker(pen))
            self.shown[serial] = (x, y)
        for serial, shapes in self._shapes.items():
            if serial not in pens:
                shapes.hide()

    def delete(self) -> None:
        """Remove all shapes."""
        for shapes in self._shapes.values():
            shapes.delete()
        self._shapes.clear()
