"""The gait timeline strip: each foot's stance bars over the last seconds, double support marked.

>>> from penwalk.view.timeline import TimeAxis
>>> axis = TimeAxis(x0=100.0, width=400.0, now=10.0, span_s=8.0)
>>> axis.x(10.0), axis.x(2.0), axis.x(6.0)
(500.0, 100.0, 300.0)

Two rows, left foot above right, over the time window ``[now - span_s, now]``
that scrolls with the session's ``now``: a bar per footprint (``penwalk.view.gait``)
and, for a pen in contact now, a live bar growing from its touch-down.  Where both
feet are down (double support) a band in ``palette.DOUBLE_SUPPORT`` joins the two
rows, showing in the gap between them.  Thin ticks mark whole seconds.  Shapes are
pooled: a frame moves a few dozen rectangles and creates none once warm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

from . import glsetup

glsetup.configure()

import pyglet  # noqa: E402 - pyglet's options must be set first (glsetup)

from ..take.footprints import Footprint, Take  # noqa: E402
from . import palette  # noqa: E402
from .gait import Interval, double_support, stance_intervals  # noqa: E402
from .layout import Layout, Rect  # noqa: E402

SPAN_S: Final = 8.0
LABEL_W: Final = 18.0
PAD: Final = 6.0
GAP: Final = 8.0
BAR_SLACK_PX: Final = 2.0
"""A press this many pixels beside a stance bar still takes it (a short step's bar is a few pixels wide)."""


@dataclass(frozen=True)
class TimeAxis:
    """Seconds <-> x pixels over the visible window ``[now - span_s, now]``."""

    x0: float
    width: float
    now: float
    span_s: float

    def x(self, t: float) -> float:
        """Pixel x of a time."""
        return self.x0 + (t - (self.now - self.span_s)) / self.span_s * self.width

    def seconds(self, dx: float) -> float:
        """The time a horizontal distance of ``dx`` pixels spans."""
        return dx / self.width * self.span_s


def rows(rect: Rect) -> dict[str, Rect]:
    """The bar rows of a timeline rectangle: left on top, right below, ``GAP`` between."""
    h = (rect.height - 2 * PAD - GAP) / 2
    x, w = rect.x + LABEL_W, rect.width - LABEL_W - PAD
    return {"left": Rect(x, rect.y + PAD + h + GAP, w, h), "right": Rect(x, rect.y + PAD, w, h)}


class _Pool:
    """Rectangles reused frame to frame; extra ones are hidden.

    Each pyglet property set rewrites the shape's vertices, so a rectangle is only told
    what changed since the last frame (a scrolling bar moves; its size and colour stay).
    """

    def __init__(self, batch: Any, group: Any) -> None:
        self.batch, self.group = batch, group
        self.items: list[Any] = []
        self._shown: list[tuple[float, float, float, float, palette.Color] | None] = []  # per item, or hidden

    def place(self, boxes: list[tuple[float, float, float, float, palette.Color]]) -> None:
        while len(self.items) < len(boxes):
            self.items.append(pyglet.shapes.Rectangle(0, 0, 1, 1, batch=self.batch, group=self.group))
            self._shown.append(None)
            self.items[-1].visible = False
        shown = self._shown
        for i, (rect, box) in enumerate(zip(self.items, boxes, strict=False)):
            old = shown[i]
            if old == box:
                continue
            x, y, w, h, color = box
            if old is None or old[:2] != (x, y):
                rect.position = (x, y)
            if old is None or old[2:4] != (w, h):
                rect.width, rect.height = max(1.0, w), h
            if old is None or old[4] != color:
                rect.color = color
            if old is None:
                rect.visible = True
            shown[i] = box
        for i in range(len(boxes), len(self.items)):
            if shown[i] is not None:
                self.items[i].visible = False
                shown[i] = None

    def delete(self) -> None:
        for rect in self.items:
            rect.delete()
        self.items.clear()
        self._shown.clear()


class TimelineLayer:
    """The gait diagram at the bottom of the window.

    Args:
        batch: the window's batch.
        group: the timeline group; its children order background, band, bars.
        layout: where the strip is (``layout.timeline``).
        span_s: seconds shown.
    """

    def __init__(self, batch: Any, group: Any, layout: Layout, span_s: float = SPAN_S) -> None:
        self.batch, self.span_s = batch, span_s
        self._g_bg = pyglet.graphics.Group(order=0, parent=group)
        self._g_band = pyglet.graphics.Group(order=1, parent=group)
        self._g_bar = pyglet.graphics.Group(order=2, parent=group)
        self._bands = _Pool(batch, self._g_band)
        self._bars = _Pool(batch, self._g_bar)
        self._ticks = _Pool(batch, self._g_band)
        self._static: list[Any] = []
        self._contact_since: dict[int, float] = {}
        self.bars: dict[str, list[Interval]] = {"left": [], "right": []}
        self.double: list[Interval] = []
        self.relayout(layout)

    def relayout(self, layout: Layout) -> None:
        """Rebuild the static parts for a new layout."""
        for shape in self._static:
            shape.delete()
        self.rect = layout.timeline
        self.rows = rows(self.rect)
        r = self.rect
        self._static = [pyglet.shapes.Rectangle(r.x, r.y, r.width, r.height, color=palette.TIMELINE_BG,
                                                batch=self.batch, group=self._g_bg)]
        for foot, letter in (("left", "L"), ("right", "R")):
            row = self.rows[foot]
            self._static.append(pyglet.text.Label(letter, x=r.x + LABEL_W / 2, y=row.y + row.height / 2,
                                                  anchor_x="center", anchor_y="center", font_size=9,
                                                  color=palette.foot_color(foot), batch=self.batch,
                                                  group=self._g_bar))
        top = self.rows["left"]
        low = self.rows["right"].y
        self._static.append(pyglet.shapes.Rectangle(top.right - 1, low, 2, top.top - low, color=palette.TIMELINE_NOW,
                                                    batch=self.batch, group=self._g_bar))

    def axis(self, now: float) -> TimeAxis:
        """The time axis for a given ``now``."""
        row = self.rows["left"]
        return TimeAxis(row.x, row.width, now, self.span_s)

    def update(self, take: Take, now: float, pens: dict[int, Any]) -> None:
        """Place bars, bands and ticks for the window ending at ``now``."""
        t0, t1 = now - self.span_s, now
        bars = stance_intervals(take.footprints, t0, t1)
        for serial, pen in pens.items():  # live contacts: from first seen in contact until now
            if pen.state == "IN_CONTACT":
                since = self._contact_since.setdefault(serial, min(now, float(pen.t)))
                if pen.foot in bars:
                    bars[pen.foot].append((max(since, t0), t1))
            else:
                self._contact_since.pop(serial, None)
        self.bars = {foot: sorted(iv) for foot, iv in bars.items() if foot in ("left", "right")}
        self.double = double_support(self.bars.get("left", []), self.bars.get("right", []))
        axis = self.axis(now)
        boxes = []
        for foot, intervals in self.bars.items():
            row = self.rows[foot]
            color = palette.foot_color(foot)
            for a, b in intervals:
                boxes.append((axis.x(a), row.y, axis.x(b) - axis.x(a), row.height, color))
        self._bars.place(boxes)
        low, high = self.rows["right"], self.rows["left"]
        self._bands.place([(axis.x(a), low.y, axis.x(b) - axis.x(a), high.top - low.y, palette.DOUBLE_SUPPORT)
                           for a, b in self.double])
        ticks = [(axis.x(float(s)), low.y + low.height, 1.0, GAP, palette.GRID_MAJOR)
                 for s in range(math.ceil(t0), math.floor(t1) + 1)]
        self._ticks.place(ticks)

    def footprint_at(self, take: Take, now: float, px: float, py: float) -> Footprint | None:
        """The footprint whose stance bar is under window pixel (px, py) at ``now``, or None."""
        axis = self.axis(now)
        for foot, row in self.rows.items():
            if not (row.y <= py <= row.top and row.x <= px <= row.right):
                continue
            hits = [fp for fp in reversed(take.footprints) if fp.foot == foot
                    and axis.x(fp.start) - BAR_SLACK_PX <= px <= axis.x(fp.end) + BAR_SLACK_PX]
            return min(hits, key=lambda fp: abs(axis.x((fp.start + fp.end) / 2) - px)) if hits else None
        return None

    def delete(self) -> None:
        """Remove all shapes."""
        for shape in self._static:
            shape.delete()
        for pool in (self._bands, self._bars, self._ticks):
            pool.delete()
