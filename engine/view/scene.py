"""Everything the window draws, in one ``pyglet.graphics.Batch``, and the footprint events.

>>> from penwalk.view.scene import GROUP_ORDER
>>> GROUP_ORDER
('board', 'timeline', 'trail', 'pens', 'banner', 'text')

The layers, how footprint events are noted and applied per frame, banners: docs/window.md,
"The scene and the footprint events".
"""

from __future__ import annotations

from collections import deque
from typing import Any, Final

from . import glsetup

glsetup.configure()

import pyglet  # noqa: E402 - pyglet's options must be set first (glsetup)

from ..take.footprints import Footprint  # noqa: E402
from ..take.stride import StrideChecker  # noqa: E402
from .floor import FloorLayer  # noqa: E402
from .hud import Hud, banner_text  # noqa: E402
from .layout import Layout  # noqa: E402
from .marks import FootprintLayer, mark_key  # noqa: E402
from .pens import PenLayer  # noqa: E402
from .status import format_status  # noqa: E402
from .timeline import TimelineLayer  # noqa: E402
from .tone import TonePlayer  # noqa: E402
from .trail import TrailLayer  # noqa: E402

GROUP_ORDER: Final = ("board", "timeline", "trail", "pens", "banner", "text")
BANNER_S: Final = 3.0
BANNER_MIN_FRAMES: Final = 90
EVENTS_PER_FRAME: Final = 256


class Scene:
    """The window's content for one session.

    Args:
        window: the pyglet window drawn into.
        session: the ``penwalk.view.session.Session`` shown.
        layout: where things go.
        floorplan: a pyglet image, or None for the grid.
        tone: plays on each stride warning (None: silent).
        stride: checks footprints already in the take when the scene is built.
    """

    def __init__(self, window: Any, session: Any, layout: Layout, *, floorplan: Any = None,
                 tone: TonePlayer | None = None, stride: StrideChecker | None = None) -> None:
        self.session, self.layout, self.tone = session, layout, tone
        self.batch = pyglet.graphics.Batch()
        self.groups = {name: pyglet.graphics.Group(order=i) for i, name in enumerate(GROUP_ORDER)}
        g = self.groups
        take = session.take
        self.marks = FootprintLayer(window, self.batch, g["board"], layout, take.scale)
        self.floor = FloorLayer(self.marks.floor_batch, self.marks.floor_group, layout, take.mapping, floorplan)
        self.timeline = TimelineLayer(self.batch, g["timeline"], layout)
        self.trail = TrailLayer(self.batch, g["trail"], layout)
        self.pens = PenLayer(self.batch, g["pens"], layout)
        self.hud = Hud(self.batch, g["banner"], g["text"], layout)
        self.warnings = 0
        self._banner_key: tuple[int, str, float] | None = None
        self._banner_until = 0.0
        self._banner_frames = 0
        self._events: deque[tuple[str, Any, tuple[Any, ...]]] = deque()
        self.lost: str | None = None
        self.hint = ""  # said after the status line (the footstep editing's, penwalk.view.editing)
        for fp in take.footprints:
            result = stride.check(take, fp) if stride is not None else None
            self.marks.add(fp, warning=result is not None)
            if result is not None and session.now - fp.end <= BANNER_S:
                self._show_banner(fp, result.stride_m, result.low_m, result.high_m)
            elif result is not None:
                self._hide_banner()

    # -- engine events ----------------------------------------------------------------------

    def on_footprint(self, fp: Footprint) -> None:
        """A footprint was committed: it appears at the next frame."""
        self._events.append(("add", fp, ()))

    def on_footprint_changed(self, fp: Footprint, change: str, before: int | None = None) -> None:
        """A footprint was undone or deleted (it disappears at the next frame), edited (drawn again) or inserted."""
        self._events.append(({"removed": "remove", "inserted": "add"}.get(change, "redraw"), fp, ()))

    def on_stride_warning(self, fp: Footprint, stride_m: float, low_m: float, high_m: float) -> None:
        """A footprint's stride is out of range: at the next frame, red footprint, banner, tone."""
        self._events.append(("warn", fp, (stride_m, low_m, high_m, float(self.session.now))))

    def on_disconnect(self, reason: str) -> None:
        """The device was lost: at the next frame, a lasting banner."""
        self._events.append(("lost", None, (str(reason),)))

    @property
    def pending_events(self) -> int:
        """Events noted and not yet applied."""
        return len(self._events)

    def apply_events(self, limit: int | None = EVENTS_PER_FRAME) -> int:
        """Apply noted events in order (at most ``limit``; None: all); returns how many."""
        n = 0
        while self._events and (limit is None or n < limit):
            kind, fp, args = self._events.popleft()
            n += 1
            if self.lost is not None and kind == "warn":
                continue  # the device-lost banner outranks stride warnings
            if kind == "add" and self.marks.shows(fp):
                pass  # shown already (a footstep edit showed the whole take)
            elif kind == "add" and fp.index < len(self.marks):  # inserted before shown ones (a footstep edit)
                self.marks.sync(list(self.session.take.footprints))
            elif kind == "add":
                self.marks.add(fp)
            elif kind == "remove":
                self.marks.remove(fp)
                if fp.index < len(self.marks):  # not the newest (a footstep edit): the later ones renumber
                    self.marks.sync(list(self.session.take.footprints))
                if self._banner_key == mark_key(fp):
                    self._hide_banner()
            elif kind == "redraw":
                self.marks.redraw(fp)
            elif kind == "lost":
                self.lost = args[0]
                self.hud.show_banner(f"Device lost ({self.lost}): everything recorded so far is saved")
                self._banner_key = None  # not a footprint's banner: stays until the window closes
            else:
                stride_m, low_m, high_m, now = args
                self.warnings += 1
                self.marks.set_warning(fp)
                self._show_banner(fp, stride_m, low_m, high_m, now)
                if self.tone is not None:
                    self.tone.play()
        return n

    def _show_banner(self, fp: Footprint, stride_m: float, low_m: float, high_m: float,
                     now: float | None = None) -> None:
        shown = self.marks.number_of(fp)  # the number on the board (a contact's, from 1)
        self.hud.show_banner(banner_text(shown if shown is not None else fp.index + 1, stride_m, low_m, high_m))
        self._banner_key = mark_key(fp)
        self._banner_until = max(float(self.session.now if now is None else now), fp.end) + BANNER_S
        self._banner_frames = BANNER_MIN_FRAMES

    def notify(self, text: str) -> None:
        """Show ``text`` on the banner until something else takes it (not a footprint's: it stays)."""
        self.hud.show_banner(text)
        self._banner_key = None

    def _hide_banner(self) -> None:
        self.hud.show_banner("")
        self._banner_key = None

    # -- frames -----------------------------------------------------------------------------

    def update(self, complete: bool = False) -> None:
        """Apply noted events (all of them if ``complete``) and read the session's latest state."""
        self.apply_events(None if complete else EVENTS_PER_FRAME)
        s = self.session
        now = float(s.now)
        self.trail.update(s.pens, now, bool(s.status.get("full_frame")))
        self.pens.update(s.pens)
        self.timeline.update(s.take, now, s.pens)
        status = format_status(s.status)
        self.hud.set_status(f"{status}   |   {self.hint}" if self.hint else status, bool(s.status.get("recording")))
        if self._banner_key is not None:
            self._banner_frames -= 1
            if now > self._banner_until and self._banner_frames <= 0:
                self._hide_banner()

    def draw(self) -> None:
        """Draw the frame: refresh the footprint texture, copy it in, then the one batch."""
        self.marks.flush()
        self.marks.blit()
        self.batch.draw()

    def relayout(self, layout: Layout) -> None:
        """Move everything to a new layout (window resized)."""
        self.layout = layout
        self.floor.relayout(layout)
        self.marks.relayout(layout)
        self.timeline.relayout(layout)
        self.trail.relayout(layout)
        self.pens.relayout(layout)
        self.hud.relayout(layout)

    def delete(self) -> None:
        """Free every shape and the footprint texture."""
        for layer in (self.floor, self.marks, self.timeline, self.trail, self.pens, self.hud):
            layer.delete()
