"""Footstep editing in the window: select, move, turn, delete, insert and retime footprints; undo, redo.

>>> from penwalk.view.editing import pointed_heading
>>> pointed_heading(0.0, 10.0), pointed_heading(-10.0, 0.0)   # handle above: toes up; to the left: 90 deg
(0.0, 90.0)

``EditControls`` turns the window's mouse and keys into ``penwalk.take.edits.Edit``
operations and hands each to the session (``Session.edit``), which applies it to the
take with the code ``export`` and ``replay`` use (``penwalk.take.editor``); the take's
``on_footprint_changed`` event then tells the views.  While a drag
lasts only this overlay moves; the take is edited once, on release, so a live take's
consumer is not held up.  The controls: docs/edits.md, "In the window".
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Final

from . import glsetup

glsetup.configure()

import pyglet  # noqa: E402 - pyglet's options must be set first (glsetup)
from pyglet.window import key  # noqa: E402

from .._math import wrap_deg  # noqa: E402
from ..take.edits import Edit  # noqa: E402
from ..take.footprints import Footprint, Take  # noqa: E402
from ..take.stance import DEFAULT_SWING_S, MIN_STAND_S, closing_step  # noqa: E402
from . import palette  # noqa: E402
from .footshape import sole_length_px  # noqa: E402
from .layout import heading_vector  # noqa: E402
from .stamps import SoleStamps  # noqa: E402

HANDLE_REACH: Final = 0.9
"""The turning handle's knob sits this many sole lengths from the footprint's centre, toward the toes."""
HANDLE_PX: Final = 6.0
"""Radius of the turning handle's knob, pixels (a press within twice that takes it)."""
PICK_REACH: Final = 0.6
"""A press within this many sole lengths of a footprint's centre selects it (the nearest one)."""
TURN_STEP_DEG: Final = 15.0
"""R turns the selected footprint this much counterclockwise (Shift+R clockwise)."""
DOUBLE_CLICK_S: Final = 0.4
"""Two presses on the same spot within this many seconds are a double-click (an insert)."""
DOUBLE_CLICK_PX: Final = 5.0
DRAG_MIN_PX: Final = 2.0
"""A drag shorter than this (pixels) is a click: it selects and changes nothing."""


def pointed_heading(dx: float, dy: float) -> float:
    """The heading (degrees, ``penwalk.view.layout.heading_vector``'s convention) pointing along screen (dx, dy)."""
    return round(math.degrees(math.atan2(-dx, dy)), 3) + 0.0  # + 0.0: no "-0.0"


def next_step(take: Take, now: float) -> Footprint:
    """The footprint an insert adds by default: the closing step, or the other foot's next step.

    The closing step (``penwalk.take.stance.closing_step``) when the feet are apart; else
    the foot that did not step last, beside nothing, one swing after the last lift-off,
    facing the last footprint's way (a take without footprints: the left foot, now, heading 0).
    """
    closing = closing_step(take)
    if closing is not None:
        return closing
    last = max(take.footprints, key=lambda f: (f.start, f.index), default=None)
    foot = "left" if last is None or last.foot == "right" else "right"
    start = now if last is None else max(last.end, last.start) + DEFAULT_SWING_S
    heading = 0.0 if last is None else last.heading_deg
    x, y = (0.0, 0.0) if last is None else (last.x_mm, last.y_mm)
    return Footprint(index=len(take.footprints), foot=foot, start=start, end=start + MIN_STAND_S,  # type: ignore[arg-type]
                     x_mm=x, y_mm=y, heading_deg=heading, serial=0)


def insert_edit(fp: Footprint, x_mm: float | None = None, y_mm: float | None = None) -> Edit:
    """The ``insert`` operation adding ``fp`` (at ``x_mm``, ``y_mm`` when given)."""
    return Edit("insert", fp.foot, round(fp.start, 6), {
        "end": round(fp.end, 6), "x_mm": round(fp.x_mm if x_mm is None else x_mm, 3),
        "y_mm": round(fp.y_mm if y_mm is None else y_mm, 3), "heading_deg": round(fp.heading_deg, 3)})


@dataclass
class _Drag:
    kind: str  # "move" | "turn" | "retime"
    fp: Footprint
    x0: float
    y0: float
    x: float
    y: float


class EditControls:
    """The window's footstep editing: its mouse and key handling and the overlay of the selection.

    Args:
        window: the ``penwalk.view.window.PenwalkWindow`` (its session, layout and scene).
        batch: the batch the overlay is drawn in.
        group: its group (above the board and the timeline).

    Attributes:
        selected: the footprint selected (None: none).
        message: why the last operation was not applied ("" when it was).
    """

    def __init__(self, window: Any, batch: Any, group: Any) -> None:
        self.win, self.batch, self.group = window, batch, group
        self.selected: Footprint | None = None
        self.message = ""
        self._drag: _Drag | None = None
        self._last_press = (-math.inf, 0.0, 0.0)  # time, x, y of the last press on the free floor
        self._soles = SoleStamps(pyglet.graphics.Group(order=1, parent=group))
        self._sole: Any = None
        self._sole_pose: tuple[Any, ...] | None = None
        lines = pyglet.graphics.Group(order=2, parent=group)
        c = palette.SELECTED
        self._ring = pyglet.shapes.Arc(0, 0, 1, segments=48, thickness=2.0, color=c, batch=batch, group=lines)
        self._arm = pyglet.shapes.Line(0, 0, 1, 1, thickness=2.0, color=c, batch=batch, group=lines)
        self._knob = pyglet.shapes.Circle(0, 0, HANDLE_PX, color=c, batch=batch, group=lines)
        self._bar = pyglet.shapes.Box(0, 0, 1, 1, thickness=2.0, color=c, batch=batch, group=lines)
        self._shapes = (self._ring, self._arm, self._knob, self._bar)
        self._shown = True
        self._show(False)

    # -- what is where -------------------------------------------------------------------

    @property
    def take(self) -> Take:
        """The session's take."""
        return self.win.session.take

    def _sole_px(self) -> float:
        return sole_length_px(self.take.scale, self.win.layout().px_per_mm)

    def _still_there(self) -> Footprint | None:
        """The selection, unless it left the take (deleted, undone)."""
        fp, fps = self.selected, self.take.footprints
        if fp is not None and not (fp.index < len(fps) and fps[fp.index] is fp):
            self.selected = None
        return self.selected

    def pose(self, fp: Footprint) -> tuple[float, float, float, float, float]:
        """Where ``fp`` is shown now: (x_mm, y_mm, heading_deg, start, end), with the drag under way."""
        x, y, h, s, e = fp.x_mm, fp.y_mm, fp.heading_deg, fp.start, fp.end
        d = self._drag
        if d is None or d.fp is not fp or math.hypot(d.x - d.x0, d.y - d.y0) < DRAG_MIN_PX:
            return x, y, h, s, e
        lay = self.win.layout()
        cx, cy = lay.to_screen(x, y)
        if d.kind == "move":
            x, y = lay.to_tablet(cx + d.x - d.x0, cy + d.y - d.y0)
        elif d.kind == "turn":
            h = pointed_heading(d.x - cx, d.y - cy)
        else:
            dt = self.win.scene.timeline.axis(float(self.win.session.now)).seconds(d.x - d.x0)
            dt = self._within_neighbours(fp, dt)
            s, e = s + dt, e + dt
        return x, y, h, s, e

    def _within_neighbours(self, fp: Footprint, dt: float) -> float:
        """``dt`` limited so that ``fp`` retimed by it stays between its foot's steps before and after.

        A foot is down once at a time: the bar stops at its neighbours' bars (where the gap
        between them is too short for it, it is left as dragged, and the editor refuses it).
        """
        same = [f for f in self.take.footprints if f.foot == fp.foot and f is not fp]
        before = max((f.end for f in same if f.start < fp.start), default=-math.inf)
        after = min((f.start for f in same if f.start > fp.start), default=math.inf)
        lo, hi = before - fp.start, after - fp.end
        return min(max(dt, lo), hi) if lo <= hi else dt

    def handle_at(self, fp: Footprint) -> tuple[float, float]:
        """The window pixel of ``fp``'s turning handle."""
        x, y, h, _, _ = self.pose(fp)
        cx, cy = self.win.layout().to_screen(x, y)
        ux, uy = heading_vector(h)
        reach = HANDLE_REACH * self._sole_px()
        return cx + ux * reach, cy + uy * reach

    def footprint_at(self, px: float, py: float) -> Footprint | None:
        """The footprint whose centre is nearest window pixel (px, py), within ``PICK_REACH`` sole lengths."""
        lay = self.win.layout()
        reach = PICK_REACH * self._sole_px()
        best, best_d = None, reach
        for fp in self.take.footprints:
            x, y = lay.to_screen(fp.x_mm, fp.y_mm)
            d = math.hypot(x - px, y - py)
            if d <= best_d:
                best, best_d = fp, d
        return best

    # -- mouse ---------------------------------------------------------------------------

    def press(self, x: float, y: float) -> bool:
        """A left press: take the handle, select (and start dragging) a footprint or its bar, or insert."""
        lay = self.win.layout()
        self.message = ""  # what the last operation could not do is said until the next press
        fp = self._still_there()
        if fp is not None:
            hx, hy = self.handle_at(fp)
            if math.hypot(x - hx, y - hy) <= 2 * HANDLE_PX:
                self._drag = _Drag("turn", fp, x, y, x, y)
                return True
        if lay.timeline.contains(x, y):
            hit = self.win.scene.timeline.footprint_at(self.take, float(self.win.session.now), x, y)
            if hit is not None:
                self.select(hit)
                self._drag = _Drag("retime", hit, x, y, x, y)
            return hit is not None
        if not lay.area.contains(x, y):
            return False
        hit = self.footprint_at(x, y)
        if hit is not None:
            self.select(hit)
            self._drag = _Drag("move", hit, x, y, x, y)
            return True
        t, lx, ly = self._last_press
        self._last_press = (time.monotonic(), x, y)
        if time.monotonic() - t <= DOUBLE_CLICK_S and math.hypot(x - lx, y - ly) <= DOUBLE_CLICK_PX:
            self._last_press = (-math.inf, 0.0, 0.0)
            self.insert(*lay.to_tablet(x, y))
            return True
        self.select(None)
        return False  # the free floor: a drag from here pans the view

    def drag(self, x: float, y: float) -> bool:
        """The pointer moved with the button held: the overlay follows (the take is not touched yet)."""
        if self._drag is None:
            return False
        self._drag.x, self._drag.y = x, y
        return True

    def release(self) -> bool:
        """The button came up: the drag becomes one operation."""
        d = self._drag
        if d is None:
            return False
        x, y, h, s, e = self.pose(d.fp)
        self._drag = None
        fp = d.fp
        if (x, y, h, s, e) == (fp.x_mm, fp.y_mm, fp.heading_deg, fp.start, fp.end):
            return True  # a click: selected, nothing changed
        if d.kind == "move":
            self.submit(Edit("move", fp.foot, fp.start, {"x_mm": round(x, 3), "y_mm": round(y, 3)}))
        elif d.kind == "turn":
            self.submit(Edit("turn", fp.foot, fp.start, {"heading_deg": h}))
        else:
            shift = max(s, 0.0) - s  # never before the take's start
            self.submit(Edit("retime", fp.foot, fp.start, {"new_start": round(s + shift, 6),
                                                            "new_end": round(e + shift, 6)}))
        return True

    # -- keys ----------------------------------------------------------------------------

    def key(self, symbol: int, modifiers: int) -> bool:
        """Delete/Backspace, R, C, Ctrl+Z, Ctrl+Shift+Z and Ctrl+Y; False for a key it leaves to the window."""
        accel = modifiers & (key.MOD_ACCEL | key.MOD_CTRL)
        shift = modifiers & key.MOD_SHIFT
        s = self.win.session
        fp = self._still_there()
        if accel and (symbol == key.Y or (symbol == key.Z and shift)):
            self._said(s.redo_edit(), "nothing to redo")
        elif accel and symbol == key.Z:
            self._said(s.undo_edit(), "no footstep edit to undo")
        elif accel:
            return False
        elif symbol in (key.DELETE, key.BACKSPACE) and fp is not None:
            if self.submit(Edit("delete", fp.foot, fp.start)):
                self.selected = None
        elif symbol == key.R and fp is not None:
            turned = wrap_deg(fp.heading_deg + (-TURN_STEP_DEG if shift else TURN_STEP_DEG))
            self.submit(Edit("turn", fp.foot, fp.start, {"heading_deg": round(turned, 3)}))
        elif symbol == key.C:
            closing = closing_step(self.take)
            if closing is None:
                self.message = "the feet are together already: no closing step to add"
            else:
                self.insert(closing.x_mm, closing.y_mm, closing)
        else:
            return False
        return True

    def _said(self, done: bool, otherwise: str) -> None:
        self.message = "" if done else otherwise

    # -- operations ----------------------------------------------------------------------

    def select(self, fp: Footprint | None) -> None:
        """Select a footprint (None: none)."""
        self.selected = fp

    def insert(self, x_mm: float, y_mm: float, fp: Footprint | None = None) -> bool:
        """Insert ``fp`` (default ``next_step``) at (x_mm, y_mm) and select it."""
        fp = fp or next_step(self.take, float(self.win.session.now))
        edit = insert_edit(fp, x_mm, y_mm)
        if not self.submit(edit):
            return False
        self.selected = next((f for f in self.take.footprints if f.foot == edit.foot and f.start == edit.start), None)
        return True

    def submit(self, edit: Edit) -> bool:
        """Hand an operation to the session; False (and ``message`` says why) when it was not applied."""
        reason = self.win.session.edit(edit)
        self.message = reason or ""
        return reason is None

    # -- overlay -------------------------------------------------------------------------

    def _show(self, visible: bool) -> None:
        if visible == self._shown:
            return
        self._shown = visible
        for shape in self._shapes:
            shape.visible = visible
        if not visible and self._sole is not None:
            self._sole.delete()
            self._sole, self._sole_pose = None, None

    @property
    def hint(self) -> str:
        """What the status line says while a footprint is selected (or why an operation failed)."""
        if self.message:
            return self.message
        fp = self._still_there()
        if fp is None:
            return ""
        number = self.win.scene.marks.number_of(fp)
        return f"step {number if number is not None else fp.index + 1} selected (drag, R, Del, Ctrl+Z)"

    def update(self) -> None:
        """Place the overlay for this frame: the selection's sole, ring and handle, and its bar's outline."""
        fp = self._still_there()
        if fp is None:
            self._show(False)
            return
        lay = self.win.layout()
        x, y, h, s, e = self.pose(fp)
        cx, cy = lay.to_screen(x, y)
        length = self._sole_px()
        key_ = (fp.foot, cx, cy, h, length)
        if key_ != self._sole_pose:
            if self._sole is not None:
                self._sole.delete()
            self._sole = self._soles.make(self.batch, fp.foot, cx, cy, h, length, palette.foot_color(fp.foot))
            self._sole_pose = key_
        self._ring.position = (cx, cy)
        self._ring.radius = 0.62 * length
        hx, hy = self.handle_at(fp)
        self._arm.position = (cx, cy)
        self._arm.x2, self._arm.y2 = hx, hy
        self._knob.position = (hx, hy)
        timeline = self.win.scene.timeline
        row = timeline.rows[fp.foot]
        axis = timeline.axis(float(self.win.session.now))
        x0, x1 = max(axis.x(s), row.x), min(axis.x(e), row.right)
        self._show(True)
        self._bar.visible = x1 > x0
        if x1 > x0:
            self._bar.position = (x0 - 2, row.y - 2)
            self._bar.width, self._bar.height = x1 - x0 + 4, row.height + 4

    def delete(self) -> None:
        """Free the overlay's shapes."""
        self._show(False)
        if self._sole is not None:
            self._sole.delete()
            self._sole = None
        for shape in self._shapes:
            shape.delete()
