"""The lifted foot's recorded path: each pen's last seconds in the air, drawn in full-frame mode.

>>> from penwalk.view.trail import AirTrail
>>> trail = AirTrail(span_s=1.0)
>>> for i, state in enumerate(["IN_RANGE", "IN_RANGE", "IN_RANGE", "IN_CONTACT", "IN_RANGE", "IN_RANGE"]):
...     _ = trail.add(t=0.1 * i, x_mm=10.0 * i, y_mm=0.0, state=state)
>>> [(round(a[0]), round(b[0])) for a, b in trail.segments(now=0.5)]   # contact breaks the path
[(0, 10), (10, 20), (40, 50)]
>>> trail.segments(now=1.35)                                          # older than span_s: gone
[((40.0, 0.0), (50.0, 0.0))]

What is drawn, when a stretch ends and why drawing is incremental: docs/window.md,
"The lifted feet's trails".
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any, Final

TRAIL_S: Final = 2.0
TRAIL_PX: Final = 2.5  # line thickness
MAX_POINTS: Final = 600  # per pen: 2 s at up to 300 frames/s


@dataclass(frozen=True)
class _Point:
    seq: int  # running number of the point (for the shape pool)
    t: float
    x_mm: float
    y_mm: float
    joined: bool  # a segment runs from the previous point to this one


Segment = tuple[tuple[float, float], tuple[float, float]]


class AirTrail:
    """One pen's recent positions in the air (pure; see the module docstring)."""

    def __init__(self, span_s: float = TRAIL_S, max_points: int = MAX_POINTS) -> None:
        self.span_s = span_s
        self.max_points = max_points
        self.points: deque[_Point] = deque(maxlen=max_points)
        self._in_air = False
        self._last_t: float | None = None
        self._seq = 0

    def add(self, *, t: float, x_mm: float, y_mm: float, state: str) -> bool:
        """Note the pen's state at take time ``t``; returns True if a point was added.

        A point is added while the pen is ``IN_RANGE`` and its state is newer than the
        last one noted (the window may draw several frames per sample).
        """
        if self._last_t is not None and t <= self._last_t and state == "IN_RANGE" and self._in_air:
            return False
        self._last_t = t
        if state != "IN_RANGE":
            self._in_air = False
            return False
        self._seq += 1
        self.points.append(_Point(self._seq, float(t), float(x_mm), float(y_mm), self._in_air and bool(self.points)))
        self._in_air = True
        return True

    def expire(self, now: float) -> None:
        """Forget points older than ``span_s`` before ``now``."""
        while self.points and self.points[0].t < now - self.span_s:
            self.points.popleft()

    def numbered_segments(self, now: float) -> list[tuple[int, Segment]]:
        """``(number of the segment's end point, segment)`` for the trail at take time ``now``."""
        self.expire(now)
        pts = list(self.points)
        return [(b.seq, ((a.x_mm, a.y_mm), (b.x_mm, b.y_mm))) for a, b in zip(pts, pts[1:], strict=False) if b.joined]

    def segments(self, now: float) -> list[Segment]:
        """The trail's line segments (tablet mm) at take time ``now``."""
        return [seg for _, seg in self.numbered_segments(now)]

    def clear(self) -> None:
        """Forget everything (full-frame switched off)."""
        self.points.clear()
        self._in_air = False
        self._last_t = None


class TrailLayer:
    """The trails of all pens, as line shapes in one batch group.

    Segment number ``n`` of a pen always uses shape slot ``n % MAX_POINTS`` of that
    pen's pool, so a frame only moves the shapes of new segments and hides expired ones.
    """

    def __init__(self, batch: Any, group: Any, layout: Any) -> None:
        self.batch, self.group, self.layout = batch, group, layout
        self.trails: dict[int, AirTrail] = {}
        self._lines: dict[int, dict[int, Any]] = {}  # serial -> slot -> Line
        self._drawn: dict[int, dict[int, tuple[int, Any]]] = {}  # serial -> slot -> (segment number, colour)
        self.enabled = False

    def relayout(self, layout: Any) -> None:
        """Use a new layout: every segment is placed again at the next update."""
        self.layout = layout
        for drawn in self._drawn.values():
            drawn.clear()

    def update(self, pens: dict[int, Any], now: float, enabled: bool) -> None:
        """Record the pens' latest states and redraw the trails (nothing when not ``enabled``)."""
        from . import palette

        if not enabled:
            if self.enabled:
                for serial, trail in self.trails.items():
                    trail.clear()
                    self._draw(serial, [], palette.UNBOUND)
            self.enabled = False
            return
        self.enabled = True
        for serial, pen in pens.items():
            trail = self.trails.setdefault(serial, AirTrail())
            trail.add(t=float(pen.t), x_mm=pen.x_mm, y_mm=pen.y_mm, state=str(pen.state))
        for serial, trail in self.trails.items():
            color = palette.foot_color(getattr(pens.get(serial), "foot", None))
            self._draw(serial, trail.numbered_segments(now), color)

    @property
    def visible_segments(self) -> int:
        """How many trail segments are shown now (all pens)."""
        return sum(len(d) for d in self._drawn.values())

    def _draw(self, serial: int, segments: list[tuple[int, Segment]], color: Any) -> None:
        import pyglet

        lines = self._lines.setdefault(serial, {})
        drawn = self._drawn.setdefault(serial, {})
        wanted = {n % MAX_POINTS: (n, seg) for n, seg in segments}
        for slot in [s for s in drawn if s not in wanted]:
            lines[slot].visible = False
            del drawn[slot]
        for slot, (n, ((xa, ya), (xb, yb))) in wanted.items():
            if drawn.get(slot) == (n, color):
                continue
            x0, y0 = self.layout.to_screen(xa, ya)
            x1, y1 = self.layout.to_screen(xb, yb)
            area = self.layout.area
            if not (area.contains(x0, y0) and area.contains(x1, y1)):  # outside a zoomed view
                if slot in lines:
                    lines[slot].visible = False
                drawn[slot] = (n, color)
                continue
            line = lines.get(slot)
            if line is None:
                line = lines[slot] = pyglet.shapes.Line(
                    x0, y0, x1, y1, thickness=TRAIL_PX, color=color, batch=self.batch, group=self.group
                )
            else:
                line.position = (x0, y0)
                line.x2, line.y2 = x1, y1
                line.color = color
                line.visible = True
            drawn[slot] = (n, color)

    def delete(self) -> None:
        """Remove all shapes."""
        for lines in self._lines.values():
            for line in lines.values():
                line.delete()
        self._lines.clear()
        self._drawn.clear()
        self.trails.clear()
