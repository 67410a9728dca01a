"""Footprints from pen samples: a ``Segmenter`` per take (docs/segmentation.md).

>>> import numpy as np
>>> from penwalk import SAMPLE_DTYPE, Kind, Take, ToolClass
>>> from penwalk.segment import Segmenter, SegmenterParams
>>> r = np.zeros(51, SAMPLE_DTYPE)
>>> r["t_ns"] = np.arange(51) * 10_000_000
>>> r["serial"], r["tool_class"], r["kind"], r["tilt_y"] = 0x1234, ToolClass.PEN, Kind.PEN, -30
>>> r["x"], r["y"], r["pressure"] = 15000, 12000, 500
>>> r["kind"][0], r["pressure"][0], r["pressure"][-1] = Kind.ENTER, 0, 0
>>> seg = Segmenter(Take.new("XD-0912-U"), SegmenterParams(left_serial=0x1234), t0_ns=0)
>>> seg.push_handlers(on_footprint=lambda fp: print("footprint", fp.index, fp.foot, fp.start, fp.end))
>>> seg.feed(r)
footprint 0 left 0.01 0.5
>>> print(seg.pens[0x1234].state, seg.take.footprints[0].heading_deg, seg.counts["touch_down"])
IN_RANGE 0.0 1

The ``Segmenter``: feet, commit order, undo, the travel fallback; one ``machine`` per pen.
"""

from __future__ import annotations

import bisect
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Final, Literal

import numpy as np

from .._native import load_source_twin
from ..errors import ParameterError
from ..take.binding import (
    DEFAULT_WALKING_DIRECTION,
    FEET_MODES,
    FeetMode,
    FirstStep,
    alternate_foot,
    choose_left,
    walking_direction,
)
from ..take.events import ENGINE_EVENTS, EventDispatcher
from ..take.footprints import Foot, Footprint, Take
from ..take.heading import travel_heading
from .states import IN_CONTACT, OUT_OF_RANGE, TRANSITIONS, PenState, State

if os.environ.get("PENWALK_PUREPYTHON") == "1":  # the pure build, even where the native one is installed
    load_source_twin(f"{__name__}.machine", os.path.join(os.path.dirname(__file__), "machine.py"))
from . import machine  # noqa: E402  (compiled by the native build: it shadows machine.py)

NATIVE: Final = machine.COMPILED
"""Whether the pen machines run compiled (``penwalk._native.NATIVE`` says the same of the reader)."""

__all__ = ["EVENT_COUNTERS", "NATIVE", "TOLERATED", "TRANSITIONS", "PenState", "Segmenter", "SegmenterParams",
           "State"]

#: Tolerated oddities, counted in ``Segmenter.counts`` (the first three are transitions).
TOLERATED: Final = (
    "implicit_enter",
    "reenter",
    "leave_in_contact",
    "exit_while_out",  # EXIT for a pen not in range: ignored
    "other_channel",  # a pen entered on another channel than last time: same pen
    "ignored_record",  # kind NONE / OTHER: nothing to segment
)

#: Other counters of ``Segmenter.counts``.
EVENT_COUNTERS: Final = (
    "short_contact",  # contacts dropped as noise (min_contact_s)
    "truncated",  # footprints closed or begun at a drop
    "dropped_samples",  # total n of note_dropped
    "undo",  # undo of a committed footprint
    "undo_held",  # undo of a held footprint
    "undo_button",  # upper side switch presses
    "swap",
    "heading_tilt",
    "heading_rotation",
    "heading_travel",
    "heading_default",
    "heading_corrected",  # a first footprint (of the take or after a pause) turned to its walking direction
    "binding_left_serial",
    "binding_elimination",
    "binding_replace",
    "binding_auto",
    "binding_finish",
    "binding_alternate",  # the alternate mode's first footprint bound by the walking-direction rule
    "feet_serial",  # --feet auto decided: two pens, feet by serial
    "feet_alternate",  # --feet auto decided: one pen or fingers, feet alternate
    "not_accepted",  # finished footprints the accept hook turned away (recording paused)
)

_OTHER_FOOT: Final[dict[str, Foot]] = {"left": "right", "right": "left"}

WALK_PAUSE_S: Final = 2.0
"""A foot that rested longer than this between two footprints paused: its next one has no direction
of travel yet (docs/segmentation.md section 6)."""


@dataclass(frozen=True)
class SegmenterParams:
    """Segmentation parameters (docs/segmentation.md; CLI options of README "Command line").

    Attributes:
        press_on: normalised pressure at which contact begins.
        press_off: normalised pressure below which contact ends (<= press_on).
        min_contact_s: contacts shorter than this are noise.
        slide_threshold_mm: distance from the anchor that starts a new footprint.
        tilt: "forward" (pen leans toward the toes) or "backward".
        min_tilt: tilt magnitude (device units) below which a sample has no direction.
        left_serial: serial of the left pen, or None to decide automatically.
        pressure_max: the tablet's raw pressure maximum.
        feet: "serial" (each pen is a foot), "alternate" (each new footprint takes the
            foot that is not down: one pen, or fingers) or "auto" (serial when the take
            has two pens, alternate otherwise); see ``penwalk.take.binding``.

    Raises:
        ParameterError: naming the parameter and the rule it breaks.
    """

    press_on: float = 0.08
    press_off: float = 0.04
    min_contact_s: float = 0.030
    slide_threshold_mm: float = 5.0
    tilt: Literal["forward", "backward"] = "forward"
    min_tilt: float = 10
    left_serial: int | None = None
    pressure_max: int = 1023
    feet: FeetMode = "serial"

    def __post_init__(self) -> None:
        if not 0.0 < self.press_on <= 1.0:
            raise ParameterError(f"press_on must be in (0, 1], not {self.press_on!r}")
        if not 0.0 < self.press_off <= self.press_on:
            raise ParameterError(
                f"press_off must be in (0, press_on={self.press_on}], not {self.press_off!r} (hysteresis)"
            )
        if not self.min_contact_s >= 0.0:
            raise ParameterError(f"min_contact_s must be >= 0 seconds, not {self.min_contact_s!r}")
        if not self.slide_threshold_mm > 0.0:
            raise ParameterError(f"slide_threshold_mm must be positive, not {self.slide_threshold_mm!r}")
        if self.tilt not in ("forward", "backward"):
            raise ParameterError(f"tilt must be 'forward' or 'backward', not {self.tilt!r}")
        if not self.min_tilt >= 0:
            raise ParameterError(f"min_tilt must be >= 0, not {self.min_tilt!r}")
        if self.left_serial is not None and not 0 <= self.left_serial <= 0xFFFFFFFF:
            raise ParameterError(f"left_serial must be a 32-bit tool serial, not {self.left_serial!r}")
        if not (isinstance(self.pressure_max, int) and self.pressure_max > 0):
            raise ParameterError(f"pressure_max must be a positive integer, not {self.pressure_max!r}")
        if self.feet not in FEET_MODES:
            raise ParameterError(f"feet must be one of {', '.join(FEET_MODES)}, not {self.feet!r}")
        if self.feet == "alternate" and self.left_serial is not None:
            raise ParameterError("left_serial (--left-serial) binds a pen to the left foot, but with "
                                 "feet='alternate' feet are not bound to pens",
                                 hint="drop --left-serial, or use --feet serial or --feet auto")

    def to_json(self) -> dict[str, Any]:
        """The parameters as the footprints JSON ``params`` object."""
        return {
            "press_on": self.press_on,
            "press_off": self.press_off,
            "min_contact_s": self.min_contact_s,
            "slide_threshold_mm": self.slide_threshold_mm,
            "tilt": self.tilt,
            "min_tilt": self.min_tilt,
            "left_serial": self.left_serial,
            "pressure_max": self.pressure_max,
            "feet": self.feet,
        }


class Segmenter(EventDispatcher):
    """Turns sample batches into footprints of a take (docs/segmentation.md).

    Args:
        take: the take to fill (its ``bindings`` are kept; ``params`` is updated).
        params: segmentation parameters.
        t0_ns: the take's t0; footprint times are seconds since it.

    Attributes:
        take: the take being filled.
        params: the parameters.
        counts: transition and event counters by name.
    """

    event_types = ENGINE_EVENTS

    def __init__(self, take: Take, params: SegmenterParams | None = None, t0_ns: int = 0) -> None:
        super().__init__()
        self.take = take
        self.params = params = params or SegmenterParams()
        self.t0_ns = int(t0_ns)
        self._counts_per_mm = float(take.tablet.get("counts_per_mm", 100))
        self.counts: dict[str, int] = dict.fromkeys((*TRANSITIONS, *TOLERATED, *EVENT_COUNTERS), 0)
        # Optional filter on finished footprints before they are committed (the session
        # turns away footprints that began while recording was paused).
        self.accept: Callable[[Footprint], bool] | None = None
        self._machines: dict[int, machine.PenMachine] = {}
        self._pending: list[machine.Piece] = []  # finished, in start order, not yet committed
        self._parked: dict[int, list[machine.Piece]] = {}  # finished pieces of a contact not yet long enough
        self._open: dict[int, machine.Piece] = {}  # the open piece of each pen in contact
        self._first: dict[int, machine.Piece] = {}  # first footprint of each pen waiting for the auto binding
        self._second: dict[int, machine.Piece] = {}  # and its second one (walking direction, rule 2)
        # Finished footprints without a heading of their own or a direction of travel yet (the first
        # of a foot, or its first after a pause): held until the foot's next footprint says it.
        self._awaiting: list[machine.Piece] = []
        self._swapped = False
        self._seq = 0
        # The feet mode in force: "serial", "alternate", or None while --feet auto does not
        # know yet whether the take has two pens (footprints are held meanwhile).
        self.feet_mode: Literal["serial", "alternate"] | None = None
        if params.feet == "serial" or (params.feet == "auto" and (params.left_serial is not None or take.bindings)):
            self.feet_mode = "serial"
        elif params.feet == "alternate":
            self.feet_mode = "alternate"
        self._alternate_bound = False  # alternate: the first footprint's foot checked by the walking-direction rule
        self._contact_foot: dict[int, Foot] = {}  # alternate: the foot of each pen's latest contact (slides keep it)
        take.params.update(params.to_json())
        if params.left_serial is not None:  # the override also wins over remembered bindings
            for serial in take.bindings:
                take.bindings[serial] = "left" if serial == params.left_serial else "right"

    # -- public API -------------------------------------------------------------------

    @property
    def pens(self) -> dict[int, PenState]:
        """Live state per serial (pens that left stay, as OUT_OF_RANGE)."""
        return {s: m.pen for s, m in self._machines.items()}

    def feed(self, batch: np.ndarray) -> None:
        """Process a batch of SAMPLE_DTYPE records (in time order), dispatching events.

        A batch of another layout (e.g. packed by a concatenate) is converted (``machine.feed``).
        """
        machine.feed(self, batch)

    def note_dropped(self, n: int, t_ns: int) -> None:
        """Samples were lost before the next batch: close open contacts as truncated.

        Args:
            n: how many samples the ring dropped.
            t_ns: when the loss was noticed (the footprints still end at their last
                contact sample: nothing is interpolated).
        """
        self.counts["dropped_samples"] += int(n)
        for m in self._machines.values():
            m.resync = m.state is not OUT_OF_RANGE
            if m.state is IN_CONTACT:
                m.end_contact(True, m.last_contact_ns)
                m.go("drop")

    def finish(self, t_ns: int) -> None:
        """End of take: close open contacts, bind waiting pens, commit everything held.

        Args:
            t_ns: time of the end of the take (sets ``take.duration`` if later).
        """
        for m in self._machines.values():
            if m.state is IN_CONTACT:
                m.end_contact(False, m.last_contact_ns)
                m.go("finish")
        self._bind_at_finish()
        self._direct_the_rest()
        self._commit()
        self.take.duration = max(self.take.duration, machine.seconds_since(int(t_ns), self.t0_ns))

    @property
    def holding(self) -> bool:
        """A finished footprint is held, not yet committed: ``undo`` removes it first."""
        return bool(self._pending)

    def undo(self) -> Footprint | None:
        """Remove the most recent footprint (held or committed); None if there is none."""
        if self._pending:
            piece = self._pending.pop()
            self._awaiting = [p for p in self._awaiting if p is not piece]
            for waiting in (self._first, self._second):
                if waiting.get(piece.serial) is piece:
                    del waiting[piece.serial]
            self.counts["undo_held"] += 1
            return piece.fp
        fp = self.take.remove_last()
        if fp is not None:
            self.counts["undo"] += 1
            self.dispatch_event("on_footprint_changed", fp, "removed")
        return fp

    def swap_feet(self) -> None:
        """Swap left and right: every binding, every footprint's foot, future automatic choices.

        Each committed footprint is relabelled in place and raises ``on_footprint_changed``
        (``"edited"``), so every view of the take redraws it.
        """
        self._swapped = not self._swapped
        bindings = self.take.bindings
        for serial, foot in bindings.items():
            bindings[serial] = _OTHER_FOOT[foot]
        for fp in self._all_footprints():
            fp.foot = bindings.get(fp.serial) or _OTHER_FOOT[fp.foot]
        for serial, foot in self._contact_foot.items():
            self._contact_foot[serial] = _OTHER_FOOT[foot]
        for m in self._machines.values():
            m.pen.foot = bindings.get(m.serial) if self.feet_mode == "serial" else self._contact_foot.get(m.serial)
        self.counts["swap"] += 1
        for fp in self.take.footprints:  # the committed ones: those a consumer was told of
            self.dispatch_event("on_footprint_changed", fp, "edited")

    # -- the segmenter's own work (cross-pen, in time order) ---------------------------

    def _machine(self, serial: int) -> machine.PenMachine:
        m = self._machines.get(serial)
        if m is None:
            m = self._machines[serial] = machine.PenMachine(serial, self.params, self._counts_per_mm, self.t0_ns,
                                                            self.counts, self)
            m.pen.foot = self.take.bindings.get(serial)
            if m.pen.foot is None and self.params.left_serial is not None:  # known before its first step
                m.pen.foot = self._oriented("left" if serial == self.params.left_serial else "right")
        return m

    # What the pen machines tell (machine.PenMachine), in record order.

    def _pen_entered(self, m: machine.PenMachine) -> None:
        self.dispatch_event("on_pen_enter", m.pen)

    def _pen_left(self, m: machine.PenMachine) -> None:
        self.dispatch_event("on_pen_leave", m.pen)

    def _contact_confirmed(self, m: machine.PenMachine) -> None:
        """The pen's contact has lasted min_contact_s: the pieces it slid off are footprints."""
        parked = self._parked.pop(m.serial, None)
        if parked:  # else nothing a commit depends on changed since _up's last one
            for piece in parked:
                self._to_history(piece)
            self._commit()

    def _down(self, m: machine.PenMachine, piece: machine.Piece) -> None:
        serial = m.serial
        if self.feet_mode == "serial":
            foot = self._foot_of(serial)
        else:
            foot = self._alternate_foot_of(serial, piece)
            m.pen.foot = foot
        self._seq += 1
        fp = m.open_footprint(piece, foot, self._seq)
        self._open[serial] = piece
        if self._handlers.get("on_foot_down"):  # no listener (a headless take): no call (so in _up, _commit)
            self.dispatch_event("on_foot_down", fp)

    def _up(self, m: machine.PenMachine, piece: machine.Piece) -> None:
        fp = piece.fp
        assert fp is not None
        serial = m.serial
        open_pieces = self._open
        if open_pieces.get(serial) is piece:
            del open_pieces[serial]
        m.close_piece(piece)
        own = piece.own_heading
        fp.heading_deg = own if own is not None else self._fallback_heading(fp)
        if self._handlers.get("on_foot_up"):
            self.dispatch_event("on_foot_up", fp)
        status = piece.status
        if status == "confirmed":
            self._to_history(piece)
        elif status == "pending":
            self._parked.setdefault(serial, []).append(piece)
        else:  # short: noise, with any earlier pieces of the same contact
            self._parked.pop(serial, None)
        self._commit()

    def _newest_first(self) -> Iterator[Footprint]:
        """Finished footprints (held, then committed), newest start first."""
        for piece in reversed(self._pending):
            assert piece.fp is not None
            yield piece.fp
        yield from reversed(self.take.footprints)

    def _same_foot(self, a: Footprint, b: Footprint) -> bool:
        """Whether two footprints are of one foot's walk: the same pen (serial feet), else the same foot."""
        return a.serial == b.serial if self.feet_mode == "serial" else a.foot == b.foot

    def _previous(self, fp: Footprint) -> tuple[Footprint | None, Footprint | None]:
        """The latest finished footprints before ``fp``: of its own foot's walk, and of another."""
        same = other = None
        for h in self._newest_first():
            if h is fp or h.start > fp.start:
                continue
            if self._same_foot(h, fp):
                same = same or h
            else:
                other = other or h
            if same is not None and other is not None:
                break
        return same, other

    def _fallback_heading(self, fp: Footprint) -> float:
        """Direction of travel (docs/segmentation.md section 6) for a footprint without a heading of its own."""
        same, other = self._previous(fp)
        for prev in (same, other):
            if prev is not None:
                heading = travel_heading((prev.x_mm, prev.y_mm), (fp.x_mm, fp.y_mm))
                if heading is not None:
                    self.counts["heading_travel"] += 1
                    return heading
        self.counts["heading_default"] += 1
        return same.heading_deg if same is not None else 0.0

    def _direct(self, piece: machine.Piece) -> None:
        """Section 6: correct held first footprints of this one's foot by the step to it; hold it if it is one."""
        fp = piece.fp
        assert fp is not None
        for first in list(self._awaiting):
            early = first.fp
            assert early is not None
            if early.start >= fp.start or not self._same_foot(early, fp):
                continue
            if fp.start - early.end > WALK_PAUSE_S:  # the foot paused after it: this step says nothing of it
                self._awaiting.remove(first)
                continue
            heading = travel_heading((early.x_mm, early.y_mm), (fp.x_mm, fp.y_mm))
            if heading is not None:  # else a step too short to tell: the foot's next one will
                early.heading_deg = heading
                self._awaiting.remove(first)
                self.counts["heading_corrected"] += 1
        if piece.own_heading is None:
            same, _ = self._previous(fp)
            if same is None or fp.start - same.end > WALK_PAUSE_S:
                self._awaiting.append(piece)

    def _direct_the_rest(self) -> None:
        """End of take: a first footprint no later step directed takes the nearest directed one's heading."""
        waiting, self._awaiting = self._awaiting, []
        directed = [p.fp for p in self._pending if p.fp is not None and all(p is not w for w in waiting)]
        directed += self.take.footprints
        for piece in waiting:
            fp = piece.fp
            assert fp is not None
            if directed:
                fp.heading_deg = min(directed, key=lambda h: abs(h.start - fp.start)).heading_deg
                self.counts["heading_corrected"] += 1

    def _to_history(self, piece: machine.Piece) -> None:
        pending = self._pending
        last = pending[-1] if pending else None
        if last is None or (last.start_ns, last.seq) <= (piece.start_ns, piece.seq):
            pending.append(piece)  # the usual case, where insort would put it too: at the end
        else:
            bisect.insort(pending, piece, key=lambda p: (p.start_ns, p.seq))
        self._direct(piece)
        if self.feet_mode is None:
            self._decide_feet(piece)
        if self.feet_mode == "serial":
            if piece.serial not in self.take.bindings:
                self._bind(piece)
        elif not self._alternate_bound:
            self._bind_alternate(final=False)

    # -- alternate feet (docs/segmentation.md section 8, penwalk.take.binding) ---------------

    def _alternate_foot_of(self, serial: int, piece: machine.Piece) -> Foot:
        """The foot of a new footprint in alternate mode (or while auto is undecided)."""
        if piece.slide and serial in self._contact_foot:
            return self._contact_foot[serial]
        down = {p.fp.foot for s, p in self._open.items() if s != serial and p.fp is not None}
        last = self._latest_foot()
        foot: Foot = alternate_foot(down, last) if last is not None or down else self._oriented("left")
        self._contact_foot[serial] = foot
        return foot

    def _latest_foot(self) -> Foot | None:
        """Foot of the footprint that began last (open, waiting or finished), or None."""
        latest: tuple[float, int, Foot] | None = None
        for p in (*self._open.values(), *(q for ps in self._parked.values() for q in ps), *self._pending):
            if p.fp is not None and (latest is None or (p.fp.start, p.seq) > latest[:2]):
                latest = (p.fp.start, p.seq, p.fp.foot)
        if self.take.footprints:
            fp = self.take.footprints[-1]
            if latest is None or fp.start > latest[0]:
                return fp.foot
        return latest[2] if latest is not None else None

    def _decide_feet(self, piece: machine.Piece | None) -> None:
        """``--feet auto``: decide serial or alternate once the held footprints tell (None: at finish)."""
        finished = self._pending  # nothing is committed while undecided
        serials = {p.serial for p in finished}
        if piece is None:
            mode: Literal["serial", "alternate"] = "serial" if len(serials) == 2 else "alternate"
        elif any(p.serial == piece.serial and p.contact != piece.contact for p in finished):
            # This tool stepped again: a pen.  Another tool seen in range makes two pens.
            mode = "serial" if any(s != piece.serial for s in self._machines) else "alternate"
        elif len(serials) >= 3:  # a third tool stepping: fingers (each touch is a tool), not two pens
            mode = "alternate"
        else:
            return
        self.feet_mode = mode
        self.counts[f"feet_{mode}"] += 1
        if mode == "serial":
            for m in self._machines.values():
                m.pen.foot = self.take.bindings.get(m.serial)
            for p in list(self._pending):  # what _to_history did not do while undecided, in start order
                if p.serial not in self.take.bindings:
                    self._bind(p)

    def _bind_alternate(self, *, final: bool) -> None:
        """Check the first footprint's guessed foot with the walking-direction rule; turn round if wrong."""
        pieces = [p for p in self._pending if p.fp is not None]  # held until this is done
        if not pieces:
            if final:
                self._alternate_bound = True
            return
        f1 = pieces[0]
        f2 = next((p for p in pieces if p.fp.foot != f1.fp.foot), None)  # type: ignore[union-attr]
        if f2 is None:
            if final:  # one foot only: nothing tells the guess wrong
                self._alternate_bound = True
                self.counts["binding_finish"] += 1
            return
        a = FirstStep(0, f1.fp.x_mm, f1.fp.y_mm, f1.own_heading)  # type: ignore[union-attr]
        b = FirstStep(1, f2.fp.x_mm, f2.fp.y_mm, f2.own_heading)  # type: ignore[union-attr]
        # Rule 2: travel between one foot's first two footprints, whichever foot steps again first
        # (pieces are in start order, so any later piece is the second of f1's foot or of f2's).
        second = None
        nxt = next((p for p in pieces if p is not f1 and p is not f2), None)
        if nxt is not None and nxt.fp is not None:
            second = (a if nxt.fp.foot == f1.fp.foot else b, (nxt.fp.x_mm, nxt.fp.y_mm))  # type: ignore[union-attr]
        heading = walking_direction(a, b, second)
        if heading is None:
            if not final:
                return
            heading = DEFAULT_WALKING_DIRECTION
        first_foot = self._oriented("left" if choose_left(a, b, heading) == 0 else "right")
        if first_foot != f1.fp.foot:  # type: ignore[union-attr]
            for fp in self._all_footprints():
                fp.foot = _OTHER_FOOT[fp.foot]
            for serial, foot in self._contact_foot.items():
                self._contact_foot[serial] = _OTHER_FOOT[foot]
            for m in self._machines.values():
                m.pen.foot = self._contact_foot.get(m.serial)
        self._alternate_bound = True
        self.counts["binding_alternate"] += 1

    def _all_footprints(self) -> list[Footprint]:
        pieces = [*self._pending, *self._open.values(), *(p for ps in self._parked.values() for p in ps)]
        return [*self.take.footprints, *(p.fp for p in pieces if p.fp is not None)]

    def _foot_of(self, serial: int) -> Foot:
        """The pen's foot, or a tentative one while it is unbound."""
        bound = self.take.bindings.get(serial)
        if bound is not None:
            return bound
        taken = set(self.take.bindings.values())
        if len(taken) == 1:
            return _OTHER_FOOT[next(iter(taken))]
        if self.params.left_serial is not None:
            return self._oriented("left" if serial == self.params.left_serial else "right")
        waiting = sorted((m.first_ns, s) for s, m in self._machines.items() if s not in self.take.bindings)
        return self._oriented("left" if not waiting or waiting[0][1] == serial else "right")

    def _oriented(self, foot: Foot) -> Foot:
        return _OTHER_FOOT[foot] if self._swapped else foot

    def _set_binding(self, serial: int, foot: Foot, counter: str) -> None:
        self.take.bindings[serial] = foot
        self.counts[counter] += 1
        if serial in self._machines:
            self._machines[serial].pen.foot = foot
        for fp in self._all_footprints():
            if fp.serial == serial:
                fp.foot = foot
        self._first.pop(serial, None)
        self._second.pop(serial, None)

    def _bind(self, piece: machine.Piece) -> None:
        """Bind the pen of a finished footprint, or let it wait (docs/segmentation.md section 8)."""
        serial = piece.serial
        if self._bind_by_rules(serial):
            return
        if serial not in self._first:
            self._first[serial] = piece
        elif serial not in self._second:
            self._second[serial] = piece
        self._bind_auto(final=False)

    def _bind_by_rules(self, serial: int) -> bool:
        """The left_serial, elimination and replacement rules; False if none applies."""
        if self.params.left_serial is not None:
            foot: Foot = "left" if serial == self.params.left_serial else "right"
            self._set_binding(serial, self._oriented(foot), "binding_left_serial")
            return True
        taken = set(self.take.bindings.values())
        if len(taken) == 1:
            self._set_binding(serial, _OTHER_FOOT[next(iter(taken))], "binding_elimination")
            return True
        if len(taken) == 2:
            self._set_binding(serial, self._least_recent_foot(serial), "binding_replace")
            return True
        return False

    def _least_recent_foot(self, newcomer: int) -> Foot:
        """The foot whose (other) pens stepped least recently; left if neither stepped."""
        latest: dict[str, float] = {"left": -math.inf, "right": -math.inf}
        for fp in self._newest_first():
            foot = self.take.bindings.get(fp.serial)
            if fp.serial != newcomer and foot is not None and latest[foot] == -math.inf:
                latest[foot] = fp.start
                if -math.inf not in latest.values():  # both found: the older footprints cannot change them
                    break
        return "left" if latest["left"] <= latest["right"] else "right"

    def _step(self, piece: machine.Piece) -> FirstStep:
        fp = piece.fp
        assert fp is not None
        return FirstStep(piece.serial, fp.x_mm, fp.y_mm, piece.own_heading)

    def _bind_auto(self, *, final: bool) -> None:
        """Apply the walking-direction rule once two unbound pens have a first footprint."""
        firsts = sorted(self._first.values(), key=lambda p: (p.start_ns, p.seq))
        if len(firsts) < 2:
            return
        a, b = firsts[0], firsts[1]
        seconds = sorted((p for s, p in self._second.items() if s in (a.serial, b.serial)), key=lambda p: p.end_ns)
        second = None
        if seconds:
            first_of = a if seconds[0].serial == a.serial else b
            fp2 = seconds[0].fp
            assert fp2 is not None
            second = (self._step(first_of), (fp2.x_mm, fp2.y_mm))
        heading = walking_direction(self._step(a), self._step(b), second)
        if heading is None:
            if not final:
                return
            heading = DEFAULT_WALKING_DIRECTION
        left = choose_left(self._step(a), self._step(b), heading)
        for p in (a, b):
            foot: Foot = "left" if p.serial == left else "right"
            self._set_binding(p.serial, self._oriented(foot), "binding_auto")
        for serial in list(self._first):  # a third pen that stepped while waiting
            self._bind_by_rules(serial)

    def _bind_at_finish(self) -> None:
        if self.feet_mode is None:
            self._decide_feet(None)
        if self.feet_mode == "alternate":
            if not self._alternate_bound:
                self._bind_alternate(final=True)
            return
        self._bind_auto(final=True)
        for serial in list(self._first):  # a pen that stepped alone
            if not self._bind_by_rules(serial):
                self._set_binding(serial, self._oriented("left"), "binding_finish")

    def _commit(self) -> None:
        """Commit held footprints in start order, as far as open contacts and bindings allow."""
        pending = self._pending
        if not pending or self.feet_mode is None or (self.feet_mode == "alternate" and not self._alternate_bound):
            return  # auto undecided, or the first footprint's foot not yet checked: held
        by_serial = self.feet_mode == "serial"
        # The earliest start of a footprint not finished yet (open, or waiting for its
        # contact to last min_contact_s): nothing that started later may go first.
        limit: int | None = None
        for p in self._open.values():
            if limit is None or p.start_ns < limit:
                limit = p.start_ns
        for ps in self._parked.values():
            if ps and (limit is None or ps[0].start_ns < limit):
                limit = ps[0].start_ns
        bindings = self.take.bindings
        awaiting = self._awaiting  # held until their direction is known (section 6)
        n = 0
        for piece in pending:
            if (by_serial and piece.serial not in bindings) or (limit is not None and piece.start_ns > limit):
                break
            if awaiting and any(piece is a for a in awaiting):
                break
            n += 1
        if not n:
            return
        if n == len(pending):
            done, self._pending = pending, []
        else:
            done, self._pending = pending[:n], pending[n:]
        accept, add, counts = self.accept, self.take.add, self.counts
        for piece in done:
            fp = piece.fp
            assert fp is not None
            if accept is not None and not accept(fp):
                counts["not_accepted"] += 1
                continue
            add(fp)
            if self._handlers.get("on_footprint"):
                self.dispatch_event("on_footprint", fp)
