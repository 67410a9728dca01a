"""The state machine of one pen, fed one record at a time (docs/segmentation.md sections 2-7).

>>> import numpy as np
>>> from penwalk import SAMPLE_DTYPE, Kind, Take, ToolClass
>>> from penwalk.segment import Segmenter
>>> records = np.zeros(3, SAMPLE_DTYPE)
>>> records["serial"], records["tool_class"], records["x"], records["y"] = 7, ToolClass.PEN, 1500, 1200
>>> records["kind"] = Kind.ENTER, Kind.PEN, Kind.PEN
>>> records["t_ns"], records["pressure"] = (0, 10_000_000, 50_000_000), (0, 500, 500)
>>> seg = Segmenter(Take.new())
>>> seg.feed(records)
>>> machine = seg._machines[7]
>>> machine.state, machine.piece.start_ns, len(machine.piece.xs)
(<State.IN_CONTACT: 'IN_CONTACT'>, 10000000, 2)

Plain Python: the native build compiles it with Cython, typed by ``machine.pxd`` beside it (pure
Python mode); what concerns more than one pen is the ``Segmenter``'s.
"""

from __future__ import annotations

import collections
import math
from typing import Any

import numpy as np

from .._dtypes import SAMPLE_DTYPE, SAMPLE_FIELDS, Button, Flag, Kind, ToolClass
from ..take.footprints import Foot, Footprint
from ..take.heading import heading_of_resultant, rotation_heading
from .states import IN_CONTACT, OUT_OF_RANGE, TRANSITIONS, PenState

# Plain ints (C ints in the native build): an IntEnum's comparison costs a microsecond.
_NONE, _ENTER, _EXIT, _OTHER = int(Kind.NONE), int(Kind.ENTER), int(Kind.EXIT), int(Kind.OTHER)
_PEN, _AIRBRUSH, _ROTATION = int(Kind.PEN), int(Kind.AIRBRUSH), int(Kind.ROTATION)
_MOUSE4D, _MOUSE, _LENS = int(Kind.MOUSE4D), int(Kind.MOUSE), int(Kind.LENS)  # a puck's button records
_UPPER, _LOWER, _LEFT = int(Button.UPPER), int(Button.LOWER), int(Button.LEFT)
_TOUCH, _BY_TOUCH, _IMPLICIT = int(Flag.TOUCH), int(Flag.CONTACT_BY_TOUCH), int(Flag.IMPLICIT)
_PUCK_CLASSES = frozenset(int(c) for c in ToolClass if c.is_puck)
# A zero tilt vector has no direction whatever min_tilt is (penwalk.take.heading.unit_tilt).
_TILT_FLOOR_MIN = 1e-12

# Compiled, ``feed`` reads the batch in place as ``Sample`` structs; run as Python, it reads
# named tuples of Python ints (NumPy scalars would cost more and overflow int32 products).
COMPILED = not __file__.endswith(".py")
_NDARRAY = np.ndarray
_SAMPLE_DTYPE = SAMPLE_DTYPE  # a C global in the native build (machine.pxd)
_Record = collections.namedtuple("_Record", SAMPLE_FIELDS)  # type: ignore[misc]


def feed(segmenter: Any, batch: Any) -> int:
    """Run each record of ``batch``, in order, through its pen's machine.

    ``batch``: ``SAMPLE_DTYPE`` records, or records of a layout that converts to it (``_samples``).
    Returns the last record's ``t_ns`` (0 for an empty batch): the live consumer's clock,
    read here where the records are typed already (no second look into the batch).
    """
    if COMPILED:  # the records where they are (``_records_in_place``, C in machine.pxd): no copy
        records = _records_in_place(batch, _NDARRAY, _SAMPLE_DTYPE)  # type: ignore[name-defined]  # noqa: F821
        if not records:
            batch = _samples(batch)
            records = _records_in_place(batch, _NDARRAY, _SAMPLE_DTYPE)  # type: ignore[name-defined]  # noqa: F821
            if not records:
                raise ValueError(f"feed reads a 1-d array of SAMPLE_DTYPE records, got {batch.ndim} dimensions")
    else:
        rows: list[Any] = list(map(_Record._make, _samples(batch).tolist()))
    machines = segmenter._machines
    touched = []
    machine = None
    serial = -1
    t_last = 0
    try:
        for i in range(len(batch)):
            r = records[i] if COMPILED else rows[i]
            t_last = r.t_ns
            if machine is None or r.serial != serial:
                serial = r.serial
                machine = machines.get(serial)
                if machine is None:
                    machine = segmenter._machine(serial)
            if not machine.touched:
                machine.touched = True
                touched.append(machine)
            machine.record(r)
    finally:  # the live state of every pen the batch reached, even if a record raised
        for machine in touched:
            machine.touched = False
            machine.publish()
    return t_last


def _samples(batch: Any) -> Any:
    """``batch`` as one contiguous run of ``SAMPLE_DTYPE`` records: itself, or a copy.

    A copy of another layout (e.g. packed by a concatenate, or rebuilt equal) or of a strided view.
    """
    if batch.dtype is not SAMPLE_DTYPE:
        batch = batch.astype(SAMPLE_DTYPE)
    return np.ascontiguousarray(batch)


def seconds_since(t_ns: int, t0_ns: int) -> float:
    """A record time as seconds since the take's t0: footprint, pen and take times (the segmenter's too)."""
    return (t_ns - t0_ns) / 1e9


class Piece:
    """One footprint while it is being built (its samples kept until it closes)."""

    def __init__(self, serial: int, contact: int, start_ns: int, ax: int, ay: int, slide: bool,
                 truncated: bool) -> None:
        self.serial = serial
        self.contact = contact  # the pen's contact it belongs to (slide pieces share one)
        self.start_ns = start_ns
        self.end_ns = start_ns
        self.ax = ax  # the anchor (section 4): where the piece began, counts
        self.ay = ay
        self.slide = slide
        self.truncated = truncated
        self.jump = False  # the lower side switch was held at touch-down (a jump landing)
        self.first_heading: float | None = None  # the first sample's tilt heading (provisional)
        self.xs: list[int] = []  # the samples' positions, for the median (section 5)
        self.ys: list[int] = []
        self.tilt_x = 0.0  # the sum of the samples' unit tilt vectors (section 6), and their count
        self.tilt_y = 0.0
        self.tilts = 0
        self.rotations: list[int] = []  # a 4D mouse's rotation records (section 7)
        self.pressure_peak = 0  # raw pressures of a pen's samples: peak, sum, count
        self.pressure_sum = 0
        self.pressures = 0
        self.status = "open"  # then "confirmed" | "pending" (contact not yet long enough) | "short"
        self.fp: Any = None  # its Footprint (``PenMachine.open_footprint``, on the segmenter's foot)
        self.own_heading: float | None = None
        self.seq = 0  # the segmenter's order of touch-downs


class PenMachine:
    """The states of one pen serial and its open footprint (pen-local: no other pen, no feet)."""

    def __init__(self, serial: int, params: Any, counts_per_mm: float, t0_ns: int, counts: dict[str, int],
                 segmenter: Any) -> None:
        self.serial = serial
        self.segmenter = segmenter
        self.counts = counts
        self.t0_ns = t0_ns
        self.pen = PenState(serial)
        self.shown = Shown()  # what ``publish`` copied into ``pen`` last: PenState's zeros so far
        self.state = OUT_OF_RANGE
        # The parameters in the units of the records (SegmenterParams: docs/segmentation.md).
        self.press_on = params.press_on
        self.press_off = params.press_off
        self.pressure_max = float(params.pressure_max)
        self.min_contact_ns = round(params.min_contact_s * 1e9)
        self.slide2 = (params.slide_threshold_mm * counts_per_mm) ** 2
        self.tilt_floor = max(params.min_tilt, _TILT_FLOOR_MIN)
        self.backward = params.tilt == "backward"
        self.counts_per_mm = counts_per_mm
        self.headings: dict[tuple[float, float], float | None] = {}  # sample_heading's, by unit tilt vector
        self.is_puck = False
        self.channel = -1  # of the latest enter; -1: none yet
        self.contact_id = 0
        self.contact_start = 0
        self.confirmed = False  # the open contact has lasted min_contact_s
        # Pieces of the open contact that ended (slid) before it was confirmed: the segmenter
        # holds them until the confirmation.
        self.parked = False
        self.last_contact_ns = 0
        self.piece: Piece | None = None
        self.upper = False  # the upper side switch (undo) at the previous PEN record
        self.resync = False  # samples were dropped just before the next record
        self.first_ns = 0
        self.last_ns = 0
        # The latest record's fields, copied into ``pen`` by ``publish`` (after each batch).
        self.reports = 0
        self.x = 0
        self.y = 0
        self.pressure = 0
        self.tilt_x_now = 0
        self.tilt_y_now = 0
        self.distance = 0
        self.buttons = 0
        self.touched = False  # fed in the current batch

    # -- one record ---------------------------------------------------------------------

    def record(self, r: Any) -> None:
        """One record of this pen (a ``SAMPLE_DTYPE`` record's fields)."""
        if self.reports == 0:
            self.first_ns = r.t_ns
        self.reports += 1
        self.last_ns = r.t_ns
        kind = r.kind
        if kind == _ENTER:
            self.enter(r)
        elif kind == _EXIT:
            self.exit(r.t_ns, r.flags)
        elif kind == _NONE or kind == _OTHER:
            self.counts["ignored_record"] += 1
        else:
            self.data(r)

    def enter(self, r: Any) -> None:
        """An ENTER record: in range (an enter while in range means its exit was lost)."""
        self.resync = False  # a proximity change resyncs the pen: nothing truncated after it
        self.identify(r)
        if self.state is OUT_OF_RANGE:
            self.go("enter")
            self.publish()
            self.segmenter._pen_entered(self)
            return
        if self.state is IN_CONTACT:  # its exit was lost: it ends at its last contact sample
            self.end_contact(False, self.last_contact_ns)
        self.go("reenter")

    def exit(self, t_ns: int, flags: int) -> None:
        """An EXIT record: out of range; an open contact ends (section 3).

        At the exit's time, the record that ends it; an exit the reader made up
        (``Flag.IMPLICIT``: samples were lost, the channel was taken) says nothing of when
        the contact ended, so it ends at its last contact sample.
        """
        self.resync = False
        if self.state is OUT_OF_RANGE:
            self.counts["exit_while_out"] += 1
            return
        if self.state is IN_CONTACT:
            self.end_contact(False, self.last_contact_ns if flags & _IMPLICIT else t_ns)
            self.go("leave_in_contact")
        else:
            self.go("leave")
        self.upper = False
        self.pressure = 0
        self.publish()
        self.segmenter._pen_left(self)

    def data(self, r: Any) -> None:
        """A data record: the live state, then contact (pens: PEN records; pucks: every one)."""
        kind = r.kind
        self.x = r.x
        self.y = r.y
        self.distance = r.distance
        if kind == _PEN or kind == _AIRBRUSH:
            self.tilt_x_now = r.tilt_x
            self.tilt_y_now = r.tilt_y
        if kind == _PEN:
            self.pressure = r.pressure
        if kind != _ROTATION and kind != _AIRBRUSH:  # those records carry no buttons
            self.buttons = r.buttons
        if self.state is OUT_OF_RANGE:  # data before its enter: the enter was lost
            self.identify(r)
            self.go("implicit_enter")
            self.publish()
            self.segmenter._pen_entered(self)
        if self.is_puck:  # section 7: down while the left button is held
            button_record = kind == _MOUSE4D or kind == _MOUSE or kind == _LENS
            self.contact(r, button_record, (r.buttons & _LEFT) != 0)
        elif kind == _PEN:
            upper = (r.buttons & _UPPER) != 0
            if upper and not self.upper:  # section 9: each press of the upper switch undoes
                self.counts["undo_button"] += 1
                self.segmenter.undo()
            self.upper = upper
            if r.flags & _BY_TOUCH:  # section 3: the kernel's touch state is the contact (fingers)
                self.contact(r, True, (r.flags & _TOUCH) != 0)
                return
            # Section 3, hysteresis: p >= press_on decides "in contact", p < press_off "lifted".
            p = r.pressure / self.pressure_max
            on = p >= self.press_on
            self.contact(r, on or p < self.press_off, on)

    def contact(self, r: Any, decides: bool, on: bool) -> None:
        """A record the contact depends on; ``decides``: it sets the contact to ``on`` (else keeps it)."""
        was = self.state is IN_CONTACT
        now = on if decides else was
        truncated = self.resync  # the first record after dropped samples, found pressed
        self.resync = False
        if not now:
            if was:
                self.end_contact(False, r.t_ns)
                self.go("lift")
            return
        if not was:
            self.touch_down(r, truncated)
        t = r.t_ns
        # Section 3: the contact is a footprint from min_contact_s on.
        confirm = not self.confirmed and t >= self.contact_start + self.min_contact_ns
        piece = self.piece
        assert piece is not None  # in contact: a footprint is open
        dx = r.x - piece.ax
        dy = r.y - piece.ay
        if dx * dx + dy * dy > self.slide2:  # section 4, the slide rule
            if confirm:
                self.confirm()
                confirm = False
            piece = self.slide(r)
        if confirm:
            self.confirm()
        self.keep(piece, r)
        self.last_contact_ns = t

    # -- transitions --------------------------------------------------------------------

    def go(self, name: str) -> None:
        """Take the named transition (an internal error if it is illegal from here)."""
        frm, to = TRANSITIONS[name]
        if self.state not in frm:
            raise AssertionError(f"pen {self.serial:#x}: transition {name!r} from {self.state}")
        self.state = to
        self.pen.state = to
        self.counts[name] += 1

    def identify(self, r: Any) -> None:
        """The tool of an enter (or of the first record after a lost one)."""
        if self.channel >= 0 and r.channel != self.channel:
            self.counts["other_channel"] += 1
        self.channel = r.channel
        self.pen.channel = r.channel
        self.pen.tool_id = r.tool_id
        self.pen.tool_class = r.tool_class
        self.is_puck = r.tool_class in _PUCK_CLASSES

    def touch_down(self, r: Any, truncated: bool) -> None:
        """Open a contact and its first footprint at this sample."""
        self.contact_id += 1
        self.contact_start = r.t_ns
        self.confirmed = False
        self.parked = False
        piece = Piece(self.serial, self.contact_id, r.t_ns, r.x, r.y, False, truncated)
        if not self.is_puck:
            piece.first_heading = self.sample_heading(r)
            piece.jump = (r.buttons & _LOWER) != 0
        if truncated:
            self.counts["truncated"] += 1
        self.piece = piece
        self.go("touch_down")
        self.segmenter._down(self, piece)

    def slide(self, r: Any) -> Piece:
        """End the open footprint at this sample and begin the next one of the contact here."""
        piece = self.piece
        assert piece is not None
        piece.end_ns = r.t_ns  # section 4: "the footprint ends at that sample"
        piece.status = "confirmed" if self.confirmed else "pending"
        self.parked = self.parked or not self.confirmed
        self.segmenter._up(self, piece)
        self.go("slide")
        new = Piece(self.serial, self.contact_id, r.t_ns, r.x, r.y, True, False)
        if not self.is_puck:
            new.first_heading = self.sample_heading(r)
        self.piece = new
        self.segmenter._down(self, new)
        return new

    def confirm(self) -> None:
        """The open contact has lasted min_contact_s: its footprints are kept."""
        self.confirmed = True
        if self.parked:  # the segmenter holds pieces of this contact until now
            self.segmenter._contact_confirmed(self)

    def end_contact(self, truncated: bool, end_ns: int) -> None:
        """Close the open contact at ``end_ns`` (the caller names the transition).

        Section 3: a contact the kernel (or the tablet) ends lasts until the record that
        ends it, however few records lie between (a finger held still sends none); one
        nothing ended (samples dropped, the take over, a lost exit) ends at its last
        contact sample.
        """
        piece = self.piece
        assert piece is not None
        piece.end_ns = end_ns
        if not self.confirmed and end_ns >= self.contact_start + self.min_contact_ns:
            self.confirm()
        if truncated:
            piece.truncated = True
            self.counts["truncated"] += 1
        if self.confirmed:
            piece.status = "confirmed"
        else:
            piece.status = "short"
            self.counts["short_contact"] += 1
        self.piece = None
        self.segmenter._up(self, piece)

    # -- samples ------------------------------------------------------------------------

    def keep(self, piece: Piece, r: Any) -> None:
        """Add a contact sample to the open footprint."""
        piece.xs.append(r.x)
        piece.ys.append(r.y)
        if self.is_puck:
            if r.kind == _ROTATION:
                piece.rotations.append(r.rotation)
            return
        ux, uy = self.unit_tilt(r.tilt_x, r.tilt_y)
        piece.tilt_x += ux
        piece.tilt_y += uy
        piece.tilts += 1
        if r.pressure > piece.pressure_peak or piece.pressures == 0:
            piece.pressure_peak = r.pressure
        piece.pressure_sum += r.pressure
        piece.pressures += 1

    def unit_tilt(self, tilt_x: int, tilt_y: int) -> tuple[float, float]:
        """A sample's unit tilt direction (section 6); (0, 0) below min_tilt, nearly upright."""
        fx = float(tilt_x)
        fy = float(tilt_y)
        magnitude = math.sqrt(fx * fx + fy * fy)
        scale = 1.0 / magnitude if magnitude >= self.tilt_floor else 0.0
        return fx * scale, fy * scale

    def sample_heading(self, r: Any) -> float | None:
        """The heading of one sample's tilt (a footprint's provisional heading at its first sample).

        Memoised: tilts are small integers, so a take has a few hundred distinct vectors.
        """
        ux, uy = self.unit_tilt(r.tilt_x, r.tilt_y)
        key = (ux, uy)
        if key in self.headings:
            return self.headings[key]
        heading = heading_of_resultant(ux, uy, 1, backward=self.backward)
        self.headings[key] = heading
        return heading

    def open_footprint(self, piece: Piece, foot: Foot, seq: int) -> Footprint:
        """``piece``'s Footprint as it begins, on ``foot``, the ``seq``-th touch-down (the segmenter's); returns it.

        Here, not in the segmenter: the piece's fields are C fields in the native build (a
        Python caller would box each one).
        """
        start = seconds_since(piece.start_ns, self.t0_ns)
        fp = Footprint(index=-1, foot=foot, start=start, end=start, x_mm=piece.ax / self.counts_per_mm,
                       y_mm=piece.ay / self.counts_per_mm,
                       heading_deg=piece.first_heading if piece.first_heading is not None else 0.0,
                       serial=self.serial, slide=piece.slide, truncated=piece.truncated, jump=piece.jump)
        piece.fp = fp
        piece.seq = seq
        return fp

    def close_piece(self, piece: Piece) -> None:
        """End, position (section 5), own heading (sections 6, 7) and pressures of a closed footprint."""
        cpm = self.counts_per_mm
        fp = piece.fp
        fp.end = seconds_since(piece.end_ns, self.t0_ns)
        fp.truncated = piece.truncated
        if piece.xs:
            fp.x_mm = _median(piece.xs) / cpm
            fp.y_mm = _median(piece.ys) / cpm
        else:  # no sample kept (cannot happen for a real contact): the anchor
            fp.x_mm = piece.ax / cpm
            fp.y_mm = piece.ay / cpm
        piece.own_heading = None
        if piece.tilts:
            piece.own_heading = heading_of_resultant(piece.tilt_x, piece.tilt_y, piece.tilts,
                                                     backward=self.backward)
            if piece.own_heading is not None:
                self.counts["heading_tilt"] += 1
        elif piece.rotations:
            piece.own_heading = rotation_heading(np.array(piece.rotations))
            if piece.own_heading is not None:
                self.counts["heading_rotation"] += 1
        if piece.pressures:  # a motion control (docs/keyframes.md); pucks have no pressure
            fp.pressure_peak = piece.pressure_peak / self.pressure_max
            fp.pressure_mean = piece.pressure_sum / piece.pressures / self.pressure_max
        else:
            fp.pressure_peak = None
            fp.pressure_mean = None
        piece.xs = []  # free the samples
        piece.ys = []
        piece.rotations = []

    def publish(self) -> None:
        """Copy the latest record's fields into the live ``PenState`` (for the window).

        Only those that changed since the last copy (``shown``): a live wake then sets the
        pen's clock and count and what moved, not nine attributes and four new floats.
        """
        pen = self.pen
        shown = self.shown
        if self.x != shown.x or self.y != shown.y:
            shown.x, shown.y = self.x, self.y
            pen.x_mm = self.x / self.counts_per_mm
            pen.y_mm = self.y / self.counts_per_mm
        if self.pressure != shown.pressure:
            shown.pressure = self.pressure
            pen.pressure = self.pressure / self.pressure_max
        if self.tilt_x_now != shown.tilt_x or self.tilt_y_now != shown.tilt_y:
            shown.tilt_x, shown.tilt_y = self.tilt_x_now, self.tilt_y_now
            pen.tilt_x = self.tilt_x_now
            pen.tilt_y = self.tilt_y_now
        if self.distance != shown.distance or self.buttons != shown.buttons:
            shown.distance, shown.buttons = self.distance, self.buttons
            pen.distance = self.distance
            pen.buttons = self.buttons
        pen.reports = self.reports
        pen.t = seconds_since(self.last_ns, self.t0_ns)


class Shown:
    """The record fields a ``PenMachine`` last copied into its ``PenState`` (``publish``); a new state's zeros."""

    def __init__(self) -> None:
        self.x = 0
        self.y = 0
        self.pressure = 0
        self.tilt_x = 0
        self.tilt_y = 0
        self.distance = 0
        self.buttons = 0


def _median(values: list[int]) -> float:
    """The median of a non-empty list (with an even count, the mean of the two middle values)."""
    ordered = sorted(values)
    n = len(ordered)
    mid = n // 2
    if n % 2:
        return float(ordered[mid])
    return (ordered[mid - 1] + ordered[mid]) / 2.0

