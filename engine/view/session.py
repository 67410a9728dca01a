"""What the window reads and calls: the ``Session`` protocol, and ``StaticSession``, fed by hand.

>>> from penwalk.take.footprints import Footprint
>>> from penwalk.view.session import StaticSession
>>> session = StaticSession()
>>> seen = []
>>> session.push_handlers(on_footprint=seen.append)
>>> fp = session.add_footprint(Footprint(0, "left", 0.0, 0.6, 140.0, 150.0, 0.0, serial=1))
>>> seen == [fp], session.now
(True, 0.6)
>>> session.set_pen(1, foot="left", x_mm=141.0, y_mm=120.0, state="IN_RANGE", distance=12)
>>> session.pens[1].distance
12
>>> session.toggle_recording(); session.status["recording"], session.calls
(True, ['toggle_recording'])

The ``Session`` protocol (what the window reads each frame, the ``status`` keys) and
``StaticSession``: docs/window.md, "The session the window reads".
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Protocol, runtime_checkable

from ..fullframe.samples import take_stem
from ..run.record import save_checked_take
from ..segment import PenState, State  # the engine's own live pen state; StaticSession keeps the same
from ..tablets import TabletSpec, tablet_by_model
from ..take.editor import TakeEditor
from ..take.edits import Edit
from ..take.events import ENGINE_EVENTS, EventDispatcher
from ..take.footprints import Foot, Footprint, Take
from ..take.stride import StrideChecker


@runtime_checkable
class PenView(Protocol):
    """The latest state of one pen, as the window reads it."""

    foot: str | None  # "left", "right", or None while unbound
    x_mm: float
    y_mm: float
    pressure: float  # 0..1, normalised
    tilt_x: int  # -64..63, + = leaning right (docs/protocol.md section 4.4)
    tilt_y: int  # -64..63, + = leaning toward the bottom edge, the user (penwalk.take.heading)
    distance: int  # 0..31, larger = higher above the surface
    state: str  # "OUT_OF_RANGE" | "IN_RANGE" | "IN_CONTACT"
    t: float  # seconds since t0 of this pen's latest sample


@runtime_checkable
class Session(Protocol):
    """A recording or replay as the window sees it (implemented by the engine)."""

    tablet: TabletSpec
    take: Take
    pens: dict[int, Any]  # serial -> PenView
    status: dict[str, Any]
    now: float  # seconds since t0 of the latest sample

    def push_handlers(self, *objects: object, **handlers: Any) -> None:
        """Subscribe ``on_footprint``, ``on_footprint_changed``, ``on_stride_warning``."""

    def remove_handlers(self, *objects: object, **handlers: Any) -> None:
        """Unsubscribe."""

    def toggle_recording(self) -> None:
        """Space: start or stop recording."""

    def toggle_full_frame(self) -> None:
        """F: full-frame mode on or off (docs/fullframe.md)."""

    def swap_feet(self) -> None:
        """S: swap the left/right binding of the two pens."""

    def undo(self) -> None:
        """Backspace: remove the last footprint (the engine dispatches on_footprint_changed).

        A footprint a footstep edit inserted is removed by a ``delete`` edit (docs/edits.md).
        """

    def edit(self, edit: Edit) -> str | None:
        """A footstep edit made in the window (docs/edits.md); returns why it was not applied, or None."""

    def undo_edit(self) -> bool:
        """Ctrl+Z: take the last footstep edit back; False when there is none."""

    def redo_edit(self) -> bool:
        """Ctrl+Shift+Z or Ctrl+Y: apply the last undone footstep edit again; False when there is none."""

    def save(self) -> None:
        """Ctrl+S: save the take now."""

    def request_quit(self) -> None:
        """Esc: finish the take and stop."""


def default_status(device: str) -> dict[str, Any]:
    """A status dict with every key present."""
    return {
        "device": device,
        "reports_per_s": {},
        "dropped": 0,
        "latency_p99_ms": None,
        "recording": False,
        "full_frame": False,
    }


class StaticSession(EventDispatcher):
    """A session fed by hand: footprints, pens and status are set by the caller.

    Args:
        take: the take to show (a new empty one for ``tablet`` when None).
        tablet: the tablet; by default the take's model.
        stride: when given, ``add_footprint`` checks each footprint and dispatches
            ``on_stride_warning`` as the engine does.
        save_path: where ``save()`` writes the take's footprints JSON (None: only recorded), and
            its footstep edits beside it (``TAKE.edits.json``).

    Attributes:
        calls: names of the control methods called, in order.
        quit_requested: ``request_quit()`` was called.
    """

    event_types = ENGINE_EVENTS

    def __init__(
        self,
        take: Take | None = None,
        *,
        tablet: TabletSpec | None = None,
        stride: StrideChecker | None = None,
        save_path: str | None = None,
    ) -> None:
        super().__init__()
        if take is None:
            take = Take.new(spec=tablet) if tablet is not None else Take.new()
        self.take = take
        self.tablet = tablet or tablet_by_model(str(take.tablet["model"]))
        self.stride = stride
        self.save_path = save_path
        self.pens: dict[int, PenState] = {}
        self.status: dict[str, Any] = default_status(self.tablet.model)
        self.now = max((f.end for f in take.footprints), default=0.0)
        self.calls: list[str] = []
        self.quit_requested = False
        stem = take_stem(save_path) if save_path is not None else None
        self.editor = TakeEditor(self.take, self.dispatch_event, stem=stem)

    # -- feeding ---------------------------------------------------------------------------

    def add_footprint(self, fp: Footprint) -> Footprint:
        """Commit a footprint: add it to the take, advance ``now``, dispatch the events."""
        self.take.add(fp)
        self.now = max(self.now, fp.end)
        self.dispatch_event("on_footprint", fp)
        if self.stride is not None:
            result = self.stride.check(self.take, fp)
            if result is not None:
                self.dispatch_event("on_stride_warning", fp, result.stride_m, result.low_m, result.high_m)
        self.raise_deferred()
        return fp

    def set_pen(self, serial: int, **fields: Any) -> None:
        """Create or update a pen's state (fields of ``PenState``)."""
        pen = self.pens.get(serial, PenState(serial=serial, state=State.IN_RANGE))
        self.pens[serial] = replace(pen, **fields)

    # -- controls (the window's keys) ------------------------------------------------------

    def toggle_recording(self) -> None:
        """Flip ``status['recording']``."""
        self.calls.append("toggle_recording")
        self.status["recording"] = not self.status.get("recording", False)

    def toggle_full_frame(self) -> None:
        """Flip ``status['full_frame']``."""
        self.calls.append("toggle_full_frame")
        self.status["full_frame"] = not self.status.get("full_frame", False)

    def swap_feet(self) -> None:
        """Swap the feet of the pens and of the take's bindings."""
        self.calls.append("swap_feet")
        other: dict[Foot, Foot] = {"left": "right", "right": "left"}
        for serial, pen in self.pens.items():
            if pen.foot is not None:
                self.pens[serial] = replace(pen, foot=other[pen.foot])
        self.take.bindings = {s: other[f] for s, f in self.take.bindings.items()}

    def undo(self) -> None:
        """Remove the last footprint and dispatch ``on_footprint_changed`` (``"removed"``); an edit's by the editor."""
        self.calls.append("undo")
        edit = self.editor.backspace()
        if edit is not None:
            self._editing("edit", self.editor.apply, edit)
            return
        fp = self.take.remove_last()
        if fp is not None:
            self.dispatch_event("on_footprint_changed", fp, "removed")
            self.raise_deferred()

    def edit(self, edit: Edit) -> str | None:
        """Apply a footstep edit to the take (``penwalk.take.editor``)."""
        return self._editing("edit", self.editor.apply, edit)

    def undo_edit(self) -> bool:
        """Take the last footstep edit back."""
        return self._editing("undo_edit", self.editor.undo)

    def redo_edit(self) -> bool:
        """Apply the last undone footstep edit again."""
        return self._editing("redo_edit", self.editor.redo)

    def _editing(self, name: str, operation: Any, *args: Any) -> Any:
        """Run one of the editor's operations as the window's control ``name`` (its events' errors raised after)."""
        self.calls.append(name)
        try:
            return operation(*args)
        finally:
            self.raise_deferred()

    def save(self) -> None:
        """Check the take and write it to ``save_path`` (when set), with its edits beside it."""
        self.calls.append("save")
        if self.save_path is not None:
            save_checked_take(self.take, self.save_path)
            self.editor.save()

    def request_quit(self) -> None:
        """Note that the user asked to quit."""
        self.calls.append("request_quit")
        self.quit_requested = True
