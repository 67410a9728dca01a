"""The board: floor and footprints, drawn once into a texture that each frame shows as one sprite.

>>> from penwalk.view.marks import mark_key
>>> from penwalk.take.footprints import Footprint
>>> mark_key(Footprint(3, "left", 1.25, 1.9, 100.0, 80.0, 10.0, serial=7))
(3, 'left', 1.25)

Why the board is a texture, its fresh and sealed batches, warnings' outlines and undo:
docs/window.md, "The board".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

from . import glsetup

glsetup.configure()

import pyglet  # noqa: E402 - pyglet's options must be set first (glsetup)
from pyglet import gl  # noqa: E402
from pyglet.math import Mat4  # noqa: E402

from ..take.contacts import ContactNumbers  # noqa: E402
from ..take.footprints import Footprint  # noqa: E402
from . import palette  # noqa: E402
from .footshape import sole_length_px  # noqa: E402
from .labels import LabelPlacer  # noqa: E402
from .layout import Layout, Rect  # noqa: E402
from .stamps import NumberStamps, SoleStamps  # noqa: E402

BULK: Final = 64
"""Footprints per batch: a flush redraws at most this many; a full redraw draws n / BULK batches."""

OUTLINE_PX: Final = 3.0
"""Width of a flagged footprint's red outline, window pixels."""

SLIDE_PATH_PX: Final = 2.5
"""Width of the line a sliding contact's later pieces draw from piece to piece, window pixels."""

MarkKey = tuple[int, str, float]


def mark_key(fp: Footprint) -> MarkKey:
    """How the layer recognises a footprint: (index, foot, start rounded to 1 us)."""
    return (fp.index, fp.foot, round(fp.start, 6))


@dataclass
class _Mark:
    fp: Footprint
    warning: bool
    sole: Any  # vertex lists (penwalk.view.stamps); a slide piece's: its stretch of the slide path
    number: Any  # None for a slide piece (its contact is numbered once) or a number with no free spot
    batch: Any  # the board batch holding them
    outline: Any = None  # the red rim under a flagged sole, or None
    contact: int = 0  # the contact's number shown (from 1; penwalk.take.contacts)
    path: bool = False  # a slide piece: ``sole`` is its stretch of the slide path
    spot: tuple[float, float] | None = None  # the window pixel its number is centred on (None: not shown)


class FootprintLayer:
    """The floor and the footprints (foot shapes at their heading, numbered, red-outlined if warned), cached.

    A sliding contact is one footprint: its first piece is the sole with the contact's
    number (``penwalk.take.contacts``, from 1), each later ``slide`` piece a stretch of the
    slide path from the piece before it, in the foot's colour, without a number.
    Numbers never overlap a sole or another number (``penwalk.view.labels``): each
    goes to the first free spot beside its sole, moves when a later sole covers it, and
    is left out where there is no room (zoom in and it returns).

    Args:
        window: the pyglet window (its projection is borrowed while drawing the texture).
        batch: the window's batch (the board itself is blitted before that batch draws).
        group: the board's group in that batch.
        layout: where the active area is.
        scale: the take's floor-plan scale (sets the drawn foot size).

    Attributes:
        floor_batch: the floor layer's batch (drawn first, only on full redraws), with ``floor_group``.
        redraws: full texture redraws so far (undo, resize); for tests and the benchmark.
        cached: show the board from its texture (True) or draw it whole every frame (False:
            the benchmark's comparison).
    """

    def __init__(self, window: Any, batch: Any, group: Any, layout: Layout, scale: float) -> None:
        self.window, self.batch, self.group, self.scale = window, batch, group, scale
        self.floor_batch = pyglet.graphics.Batch()
        self.floor_group = pyglet.graphics.Group(order=0)
        self._sealed: list[Any] = []  # full batches of older footprints, oldest first
        self._undrawn: list[Any] = []  # sealed since the last flush, not yet in the texture
        self._fresh = pyglet.graphics.Batch()
        self._fresh_count = 0
        self._dirty = False  # the fresh batch has something the texture lacks
        # A flagged sole keeps its foot's colour over a red rim (so left/right stays readable).
        self._outlines = SoleStamps(pyglet.graphics.Group(order=1))
        self._soles = SoleStamps(pyglet.graphics.Group(order=2))
        self._numbers = NumberStamps(pyglet.graphics.Group(order=3))
        self._paths = pyglet.graphics.Group(order=2)
        self._marks: dict[MarkKey, _Mark] = {}
        self._numbering = ContactNumbers()
        self._last_of_foot: dict[str, Footprint] = {}  # where a slide piece's path starts
        self._placer = LabelPlacer()
        self._full = True
        self._texture: Any = None
        self._fbo: Any = None
        self.redraws = 0
        self.cached = True
        self.layout = layout
        self._make_target(layout)

    def __len__(self) -> int:
        return len(self._marks)

    @staticmethod
    def board_rect(layout: Layout) -> Rect:
        """The active area snapped outward to whole pixels (so texels map 1:1 to pixels)."""
        a = layout.area
        x, y = math.floor(a.x), math.floor(a.y)
        return Rect(x, y, math.ceil(a.right) - x, math.ceil(a.top) - y)

    def _make_target(self, layout: Layout) -> None:
        if self._fbo is not None:
            self._fbo.delete()
        r = self.rect = self.board_rect(layout)
        fb_w, _ = self.window.get_framebuffer_size()
        ratio = fb_w / self.window.width  # 2 on a HiDPI display, 1 headless
        w, h = max(1, round(r.width * ratio)), max(1, round(r.height * ratio))
        self._texture = pyglet.image.Texture.create(w, h, min_filter=gl.GL_NEAREST, mag_filter=gl.GL_NEAREST)
        self._fbo = pyglet.image.Framebuffer()
        self._fbo.attach_texture(self._texture)
        # Where the texture lands, in framebuffer pixels (2 per window unit on a HiDPI display).
        self._dest = (round(r.x * ratio), round(r.y * ratio), round(r.x * ratio) + w, round(r.y * ratio) + h)
        self._full = True

    # -- changes ----------------------------------------------------------------------------

    def add(self, fp: Footprint, warning: bool = False) -> None:
        """Show a committed footprint (drawn at the next ``flush``)."""
        key = mark_key(fp)
        if key in self._marks:
            self.remove(fp)
        self._marks[key] = self._build(fp, warning, self._fresh)
        self._fresh_count += 1
        self._dirty = True
        if self._fresh_count >= BULK:
            self._seal()

    def _seal(self) -> None:
        if self._dirty:
            self._undrawn.append(self._fresh)
        self._sealed.append(self._fresh)
        self._fresh = pyglet.graphics.Batch()
        self._fresh_count = 0
        self._dirty = False

    def remove(self, fp: Footprint) -> bool:
        """Hide a footprint (undo); False if it was not shown."""
        mark = self._marks.pop(mark_key(fp), None)
        if mark is None:  # its key may be older than an edit that renumbered the take: the footprint itself
            key = next((k for k, m in self._marks.items() if m.fp is fp), None)
            mark = self._marks.pop(key) if key is not None else None
        if mark is None:
            return False
        self._delete_shapes(mark)
        self._renumber()
        self._full = True
        return True

    def _renumber(self) -> None:
        """Count the contacts shown again (after an undo: the next footprint's number follows the rest)."""
        self._numbering = ContactNumbers()
        self._last_of_foot = {}
        for mark in sorted(self._marks.values(), key=lambda m: m.fp.index):
            self._numbering.number(mark.fp)
            self._last_of_foot[mark.fp.foot] = mark.fp

    def sync(self, footprints: list[Footprint]) -> None:
        """Show exactly these footprints in their order (after a footstep edit: numbers and slide paths follow).

        Footprints shown with a red outline keep it.
        """
        warned = {id(m.fp) for m in self._marks.values() if m.warning}
        self._clear_marks()
        self._full = True
        for fp in footprints:
            self.add(fp, id(fp) in warned)

    def redraw(self, fp: Footprint) -> bool:
        """Draw a shown footprint again after it changed in place (feet swapped...); False if it is not shown.

        Every shown footprint is drawn again in order, so contact numbers and slide paths
        follow the change (a rare event: a swap or an edit, not a frame).
        """
        if not any(mark.fp is fp for mark in self._marks.values()):
            return False
        shown = sorted(self._marks.values(), key=lambda m: m.fp.index)
        for mark in shown:
            self._delete_shapes(mark)
        self._marks.clear()
        self._numbering = ContactNumbers()
        self._last_of_foot = {}
        self._full = True
        for mark in shown:
            self.add(mark.fp, mark.warning)
        return True

    @staticmethod
    def _delete_shapes(mark: _Mark) -> None:
        mark.sole.delete()
        if mark.number is not None:
            mark.number.delete()
        if mark.outline is not None:
            mark.outline.delete()
            mark.outline = None

    def set_warning(self, fp: Footprint, warning: bool = True) -> bool:
        """Give a footprint its red outline (or take it away); False if it is not shown."""
        mark = self._marks.get(mark_key(fp))
        if mark is None:
            return False
        if warning == mark.warning:
            return True
        mark.warning = warning
        if mark.path:  # a slide piece: the contact's sole carries the rim
            return True
        if warning:
            mark.outline = self._outline(mark.fp, mark.batch)
            if mark.batch is self._fresh:
                self._dirty = True  # drawn with its batch; the sole goes over the rim again
            elif not any(mark.batch is b for b in self._undrawn):
                self._full = True
        else:
            mark.outline.delete()
            mark.outline = None
            self._full = True  # the rim is in the texture: only a full redraw takes it away
        return True

    def shows(self, fp: Footprint) -> bool:
        """Whether this very footprint is shown (under its current key)."""
        mark = self._marks.get(mark_key(fp))
        return mark is not None and mark.fp is fp

    def label_of(self, fp: Footprint) -> tuple[int, tuple[float, float]] | None:
        """A shown footprint's number and the pixel it is centred on; None when it shows none."""
        mark = self._marks.get(mark_key(fp))
        return None if mark is None or mark.spot is None else (mark.contact, mark.spot)

    def number_size(self, number: int) -> tuple[float, float]:
        """The pixels a number's digits take (width, height)."""
        return self._numbers.size(number)

    def number_of(self, fp: Footprint) -> int | None:
        """The contact number a shown footprint is labelled with (from 1), or None if it is not shown."""
        mark = self._marks.get(mark_key(fp))
        return None if mark is None else mark.contact

    def is_warning(self, fp: Footprint) -> bool | None:
        """Whether a shown footprint has its red outline (None if not shown)."""
        mark = self._marks.get(mark_key(fp))
        return None if mark is None else mark.warning

    def _clear_marks(self) -> list[_Mark]:
        marks = list(self._marks.values())
        for mark in marks:
            self._delete_shapes(mark)
        self._marks.clear()
        self._numbering = ContactNumbers()
        self._last_of_foot = {}
        self._placer = LabelPlacer()
        self._sealed.clear()
        self._undrawn.clear()
        self._fresh = pyglet.graphics.Batch()
        self._fresh_count = 0
        self._dirty = False
        return marks

    def relayout(self, layout: Layout) -> None:
        """Rebuild every footprint's shapes and the texture for a new layout (on resize)."""
        self.layout = layout
        marks = self._clear_marks()
        self._make_target(layout)
        for mark in marks:
            self.add(mark.fp, mark.warning)
        self._full = True

    def delete(self) -> None:
        """Free the shapes and the texture."""
        self._clear_marks()
        if self._fbo is not None:
            self._fbo.delete()
            self._fbo = None

    # -- drawing ----------------------------------------------------------------------------

    def _build(self, fp: Footprint, warning: bool, batch: Any) -> _Mark:
        lay = self.layout
        x, y = lay.to_screen(fp.x_mm, fp.y_mm)
        contact = self._numbering.number(fp)
        before = self._last_of_foot.get(fp.foot)
        self._last_of_foot[fp.foot] = fp
        if fp.slide and before is not None:  # the same contact slides on: its path, not another sole
            bx, by = lay.to_screen(before.x_mm, before.y_mm)
            path = pyglet.shapes.Line(bx, by, x, y, thickness=SLIDE_PATH_PX, color=palette.foot_color(fp.foot),
                                      batch=batch, group=self._paths)
            return _Mark(fp, warning, path, None, batch, contact=contact, path=True)
        length = sole_length_px(self.scale, lay.px_per_mm)
        sole = self._soles.make(batch, fp.foot, x, y, fp.heading_deg, length, palette.foot_color(fp.foot))
        covered = self._placer.add_sole(x, y, fp.heading_deg, length)
        mark = _Mark(fp, warning, sole, None, batch, self._outline(fp, batch) if warning else None, contact)
        self._place_number(mark)
        for other in covered:  # numbers this sole lands on move to a free spot, or go
            self._place_number(other)
            self._full = True  # the texture holds them where they were
        return mark

    def _place_number(self, mark: _Mark) -> None:
        """Put a mark's number at the first free spot beside its sole (``penwalk.view.labels``), or none."""
        if mark.number is not None:
            mark.number.delete()
            mark.number = mark.spot = None
        lay, fp = self.layout, mark.fp
        x, y = lay.to_screen(fp.x_mm, fp.y_mm)
        length = sole_length_px(self.scale, lay.px_per_mm)
        spot = self._placer.place(x, y, fp.heading_deg, length, fp.foot, self._numbers.size(mark.contact), owner=mark)
        if spot is not None:
            mark.number = self._numbers.make(mark.batch, mark.contact, spot[0], spot[1], palette.NUMBER)
            mark.spot = spot

    def _outline(self, fp: Footprint, batch: Any) -> Any:
        """The red rim of a flagged footprint: its sole grown by ``OUTLINE_PX``, drawn under it."""
        lay = self.layout
        x, y = lay.to_screen(fp.x_mm, fp.y_mm)
        length = sole_length_px(self.scale, lay.px_per_mm)
        return self._outlines.make(batch, fp.foot, x, y, fp.heading_deg, length, palette.WARNING, grow_px=OUTLINE_PX)

    def draw_board(self) -> None:
        """Draw the floor and every footprint into the current framebuffer (a full redraw)."""
        self.floor_batch.draw()
        for batch in self._sealed:
            batch.draw()
        self._fresh.draw()

    def blit(self) -> None:
        """Put the board into the current framebuffer (after ``flush``, before the window's batch).

        An opaque copy of the texture; not ``cached``, the floor and every shape drawn there.
        Everything else the frame shows goes on top of the board.
        """
        if not self.cached:
            self.draw_board()
            return
        current = gl.GLint()
        gl.glGetIntegerv(gl.GL_DRAW_FRAMEBUFFER_BINDING, current)  # the window's, or a screenshot's
        gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, self._fbo.id)
        try:
            gl.glBlitFramebuffer(0, 0, self._texture.width, self._texture.height, *self._dest,
                                 gl.GL_COLOR_BUFFER_BIT, gl.GL_NEAREST)
        finally:
            gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, current.value)

    def flush(self) -> None:
        """Bring the texture up to date: draw new or recoloured footprints, or everything.

        Call with the window's GL context current, before the window's batch draws.
        """
        if not (self._full or self._undrawn or self._dirty):
            return
        r = self.rect
        saved = self.window.projection
        self._fbo.bind()
        try:
            gl.glViewport(0, 0, self._texture.width, self._texture.height)
            self.window.projection = Mat4.orthogonal_projection(r.x, r.right, r.y, r.top, -255, 255)
            if self._full:
                gl.glClearColor(*(c / 255 for c in palette.PAPER))
                gl.glClear(gl.GL_COLOR_BUFFER_BIT)
                self.draw_board()
                self.redraws += 1
            else:
                for batch in self._undrawn:
                    batch.draw()
                if self._dirty:
                    self._fresh.draw()
        finally:
            self._fbo.unbind()
            self.window.projection = saved
            fb_w, fb_h = self.window.get_framebuffer_size()
            gl.glViewport(0, 0, fb_w, fb_h)
        self._undrawn.clear()
        self._dirty = False
        self._full = False
