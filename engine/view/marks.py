"""The footprint layer: one sole shape and number per footprint, cached in a texture.

>>> from penwalk.view.marks import mark_key
>>> from penwalk.footprints import Footprint
>>> mark_key(Footprint(3, "left", 1.25, 1.9, 100.0, 80.0, 10.0, serial=7))
(3, 'left', 1.25)

Footprints only ever arrive, turn red, or go (undo), so the layer draws each new
footprint once into an offscreen texture (a pyglet ``Framebuffer``) and the frame
shows that texture as one sprite in the window's batch: the cost of a frame does
not grow with the number of footprints.  A new footprint is drawn on top of the
texture; a stride warning redraws just that footprint in red on top; an undo or a
resize redraws the texture from all the footprints' shapes, which the layer keeps
in its own batch.  Footprints are matched by ``mark_key`` (index, foot, start), so
an undo event may carry a copy of the footprint.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from . import glsetup

glsetup.configure()

import pyglet  # noqa: E402 - pyglet's options must be set first (glsetup)
from pyglet import gl  # noqa: E402

from ..footprints import Footprint  # noqa: E402
from . import palette  # noqa: E402
from .footshape import lateral_point, place_sole, sole_length_px  # noqa: E402
from .layout import Layout  # noqa: E402

MarkKey = tuple[int, str, float]


def mark_key(fp: Footprint) -> MarkKey:
    """How the layer recognises a footprint: (index, foot, start rounded to 1 us)."""
    return (fp.index, fp.foot, round(fp.start, 6))


@dataclass
class _Mark:
    fp: Footprint
    warning: bool
    sole: Any
    number: Any


class FootprintLayer:
    """Footprints as foot shapes at their heading, numbered, in the foot's colour (red if warned).

    Args:
        batch: the window's batch (gets one sprite: the cached texture).
        group: the footprints group.
        layout: where the active area is.
        scale: the take's floor-plan scale (sets the drawn foot size).
        framebuffer_size: the window's framebuffer size in pixels (texture size).
    """

    def __init__(self, batch: Any, group: Any, layout: Layout, scale: float,
                 framebuffer_size: tuple[int, int]) -> None:
        self.batch, self.group, self.scale = batch, group, scale
        self._store = pyglet.graphics.Batch()  # shapes already in the texture
        self._pending = pyglet.graphics.Batch()  # shapes to draw into it at the next flush
        self._sole_group = pyglet.graphics.Group(order=0)
        self._number_group = pyglet.graphics.Group(order=1)
        self._marks: dict[MarkKey, _Mark] = {}
        self._waiting: list[_Mark] = []
        self._full = True
        self._texture: Any = None
        self._fbo: Any = None
        self._sprite: Any = None
        self.layout = layout
        self.redraws = 0  # full texture rebuilds (undo, resize), for tests and the benchmark
        self._make_target(layout, framebuffer_size)

    def __len__(self) -> int:
        return len(self._marks)

    def _make_target(self, layout: Layout, fb: tuple[int, int]) -> None:
        if self._fbo is not None:
            self._fbo.delete()
        self._texture = pyglet.image.Texture.create(fb[0], fb[1], min_filter=gl.GL_NEAREST, mag_filter=gl.GL_NEAREST)
        self._fbo = pyglet.image.Framebuffer()
        self._fbo.attach_texture(self._texture)
        if self._sprite is None:
            self._sprite = pyglet.sprite.Sprite(self._texture, 0, 0, batch=self.batch, group=self.group)
        else:
            self._sprite.image = self._texture
        self._sprite.scale_x = layout.width / fb[0]
        self._sprite.scale_y = layout.height / fb[1]
        self._full = True

    # -- changes ----------------------------------------------------------------------------

    def add(self, fp: Footprint, warning: bool = False) -> None:
        """Show a committed footprint (drawn at the next ``flush``)."""
        key = mark_key(fp)
        if key in self._marks:
            self.remove(fp)
        mark = self._build(fp, warning, self._pending)
        self._marks[key] = mark
        self._waiting.append(mark)

    def remove(self, fp: Footprint) -> bool:
        """Hide a footprint (undo); False if it was not shown."""
        mark = self._marks.pop(mark_key(fp), None)
        if mark is None:
            return False
        if mark in self._waiting:
            self._waiting.remove(mark)
        mark.sole.delete()
        mark.number.delete()
        self._full = True
        return True

    def set_warning(self, fp: Footprint, warning: bool = True) -> bool:
        """Turn a footprint red (or back); False if it is not shown."""
        mark = self._marks.get(mark_key(fp))
        if mark is None:
            return False
        mark.warning = warning
        mark.sole.color = palette.WARNING if warning else palette.foot_color(mark.fp.foot)
        if mark not in self._waiting:  # overdraw it in its new colour; same shape, so it covers the old one
            mark.sole.batch = self._pending
            mark.number.batch = self._pending
            self._waiting.append(mark)
        return True

    def is_warning(self, fp: Footprint) -> bool | None:
        """Whether a shown footprint is drawn red (None if not shown)."""
        mark = self._marks.get(mark_key(fp))
        return None if mark is None else mark.warning

    def relayout(self, layout: Layout, framebuffer_size: tuple[int, int]) -> None:
        """Rebuild every shape and the texture for a new layout (on resize)."""
        self.layout = layout
        marks = list(self._marks.values())
        for mark in marks:
            mark.sole.delete()
            mark.number.delete()
        self._marks.clear()
        self._waiting.clear()
        self._make_target(layout, framebuffer_size)
        for mark in marks:
            self.add(mark.fp, mark.warning)
        self._full = True

    def delete(self) -> None:
        """Free the shapes, the sprite and the texture."""
        for mark in self._marks.values():
            mark.sole.delete()
            mark.number.delete()
        self._marks.clear()
        self._waiting.clear()
        if self._sprite is not None:
            self._sprite.delete()
            self._sprite = None
        if self._fbo is not None:
            self._fbo.delete()
            self._fbo = None

    # -- drawing ----------------------------------------------------------------------------

    def _build(self, fp: Footprint, warning: bool, batch: Any) -> _Mark:
        lay = self.layout
        x, y = lay.to_screen(fp.x_mm, fp.y_mm)
        length = sole_length_px(self.scale, lay.px_per_mm)
        color = palette.WARNING if warning else palette.foot_color(fp.foot)
        sole = pyglet.shapes.Polygon(*place_sole(fp.foot, x, y, fp.heading_deg, length), color=color,
                                     batch=batch, group=self._sole_group)
        nx, ny = lateral_point(fp.foot, x, y, fp.heading_deg, 0.22 * length + 7)
        number = pyglet.text.Label(str(fp.index), x=nx, y=ny, font_size=7, anchor_x="center", anchor_y="center",
                                   color=palette.NUMBER, batch=batch, group=self._number_group)
        return _Mark(fp, warning, sole, number)

    def flush(self) -> None:
        """Bring the texture up to date: draw waiting footprints, or everything after an undo/resize.

        Call with the window's GL context current, before the window's batch draws.
        """
        if not (self._full or self._waiting):
            return
        self._fbo.bind()
        gl.glViewport(0, 0, self._texture.width, self._texture.height)
        if self._full:
            gl.glClearColor(0.0, 0.0, 0.0, 0.0)
            gl.glClear(gl.GL_COLOR_BUFFER_BIT)
            self._store.draw()
            self.redraws += 1
        self._pending.draw()
        self._fbo.unbind()
        for mark in self._waiting:
            mark.sole.batch = self._store
            mark.number.batch = self._store
        self._waiting.clear()
        self._full = False
