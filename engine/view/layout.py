"""Where things go in the window: tablet millimetres <-> window pixels (pure, no pyglet).

>>> from penwalk.view.layout import Layout
>>> lay = Layout(1024, 768, width_mm=304.8, height_mm=240.6)
>>> x, y = lay.to_screen(0.0, 0.0)          # the active area's top-left corner
>>> (x, y) == (lay.area.x, lay.area.top)
True
>>> lay.to_tablet(*lay.to_screen(100.0, 50.0))
(100.0, 50.0)
>>> round(lay.area.width / lay.area.height, 4) == round(304.8 / 240.6, 4)
True

The split (status line, active area, timeline), the two coordinate systems, and a ``view``
zooming onto part of the tablet: docs/window.md, "Layout".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final

STATUS_HEIGHT: Final = 26
"""Pixels of the status line at the top."""
TIMELINE_HEIGHT: Final = 64
"""Pixels of the gait timeline strip at the bottom."""
MARGIN: Final = 8
"""Pixels between the parts and around the window's edge."""
FIT_MARGIN_MM: Final = 12.0
"""Tablet millimetres kept around a take's footprints when the view frames them (half a sole and its number)."""
MIN_VIEW_MM: Final = 20.0
"""The narrowest view (tablet mm): a turn in place is framed with room around it, never a few soles wide."""

View = tuple[float, float, float, float]
"""A part of the tablet shown in the area: (left, top, width, height), tablet millimetres."""


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle in window pixels (origin bottom-left, y up)."""

    x: float
    y: float
    width: float
    height: float

    @property
    def right(self) -> float:
        """The x of the right edge."""
        return self.x + self.width

    @property
    def top(self) -> float:
        """The y of the top edge."""
        return self.y + self.height

    def contains(self, px: float, py: float) -> bool:
        """Whether a window point lies inside (edges included)."""
        return self.x <= px <= self.right and self.y <= py <= self.top


def heading_vector(heading_deg: float) -> tuple[float, float]:
    """Unit vector on screen (x right, y up) of a heading: 0 deg = up, 90 deg = left."""
    a = math.radians(heading_deg)
    return (-math.sin(a), math.cos(a))


@dataclass(frozen=True)
class Layout:
    """Maps tablet millimetres to window pixels for one window size and tablet.

    Args:
        width: window width in pixels.
        height: window height in pixels.
        width_mm: the tablet's active area width (``TabletSpec.width_mm``).
        height_mm: its height.
        status_height: pixels of the status line (0 hides it).
        timeline_height: pixels of the gait timeline (0 hides it).
        margin: pixels around and between the parts.
        view: the part of the tablet the area shows (``View``), or None for all of it.

    Raises:
        ValueError: a size is not positive, or the window leaves no room for the area.
    """

    width: int
    height: int
    width_mm: float
    height_mm: float
    status_height: int = STATUS_HEIGHT
    timeline_height: int = TIMELINE_HEIGHT
    margin: int = MARGIN
    view: View | None = None
    area: Rect = field(init=False)
    px_per_mm: float = field(init=False)
    origin: tuple[float, float] = field(init=False)  # the window pixel of tablet (0, 0)

    def __post_init__(self) -> None:
        if not (self.width > 0 and self.height > 0):
            raise ValueError(f"window size must be positive, not {self.width}x{self.height}")
        if not (self.width_mm > 0 and self.height_mm > 0):
            raise ValueError(f"tablet size must be positive, not {self.width_mm}x{self.height_mm} mm")
        m = self.margin
        bottom = m + (self.timeline_height + m if self.timeline_height else 0)
        top = self.height - m - (self.status_height if self.status_height else 0)
        avail_w, avail_h = self.width - 2 * m, top - bottom
        if avail_w <= 0 or avail_h <= 0:
            raise ValueError(f"a {self.width}x{self.height} window leaves no room for the tablet area")
        k = min(avail_w / self.width_mm, avail_h / self.height_mm)
        w, h = self.width_mm * k, self.height_mm * k
        area = Rect(m + (avail_w - w) / 2, bottom + (avail_h - h) / 2, w, h)
        object.__setattr__(self, "area", area)
        origin = (area.x, area.top)
        if self.view is not None:
            vx, vy, vw, vh = self.view
            if not (vw > 0 and vh > 0 and all(math.isfinite(v) for v in self.view)):
                raise ValueError(f"a view must have a positive size, not {vw}x{vh} mm")
            k = min(w / vw, h / vh)
            cx, cy = area.x + w / 2, area.y + h / 2
            origin = (cx - (vx + vw / 2) * k, cy + (vy + vh / 2) * k)
        object.__setattr__(self, "px_per_mm", k)
        object.__setattr__(self, "origin", origin)

    @property
    def timeline(self) -> Rect:
        """The gait timeline strip along the bottom (full width inside the margins)."""
        m = self.margin
        return Rect(m, m, self.width - 2 * m, self.timeline_height)

    @property
    def status(self) -> Rect:
        """The status line along the top."""
        m = self.margin
        return Rect(m, self.height - self.status_height, self.width - 2 * m, self.status_height)

    def to_screen(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        """Window pixel of a tablet point."""
        k = self.px_per_mm
        return (self.origin[0] + x_mm * k, self.origin[1] - y_mm * k)

    def to_tablet(self, px: float, py: float) -> tuple[float, float]:
        """Tablet point (mm, rounded to 1 nm) of a window pixel."""
        k = self.px_per_mm
        return (round((px - self.origin[0]) / k, 6), round((self.origin[1] - py) / k, 6))

    def mm_to_px(self, mm: float) -> float:
        """A tablet length in pixels."""
        return mm * self.px_per_mm


def fit_view(points_mm: list[tuple[float, float]], width_mm: float, height_mm: float) -> View | None:
    """The view that frames these tablet points, with the tablet's aspect; None: the whole tablet.

    The points' bounding box, ``FIT_MARGIN_MM`` around it, at least ``MIN_VIEW_MM`` across,
    grown to the tablet's aspect (the area's) about its centre; None when that is no
    smaller than the tablet or there are no points.

    >>> fit_view([(150.0, 120.0), (155.0, 122.0)], 304.8, 240.6)   # a turn in place
    (136.031172, 108.0, 32.937656, 26.0)
    >>> fit_view([(0.0, 0.0), (300.0, 240.0)], 304.8, 240.6) is None
    True
    """
    if not points_mm:
        return None
    xs, ys = [p[0] for p in points_mm], [p[1] for p in points_mm]
    w = max(max(xs) - min(xs) + 2 * FIT_MARGIN_MM, MIN_VIEW_MM)
    h = max(max(ys) - min(ys) + 2 * FIT_MARGIN_MM, MIN_VIEW_MM)
    aspect = width_mm / height_mm
    w, h = max(w, h * aspect), max(h, w / aspect)
    if w >= width_mm or h >= height_mm:
        return None
    cx, cy = (max(xs) + min(xs)) / 2, (max(ys) + min(ys)) / 2
    return (round(cx - w / 2, 6), round(cy - h / 2, 6), round(w, 6), round(h, 6))
