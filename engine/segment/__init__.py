"""Footprint segmentation: one explicit state machine per pen serial (docs/segmentation.md section 2).

>>> import numpy as np
>>> from penwalk import SAMPLE_DTYPE, Kind, Take, ToolClass
>>> from penwalk.segment import Segmenter, SegmenterParams
>>> def pen(t_ms, x_mm, y_mm, pressure, kind=Kind.PEN):
...     r = np.zeros(1, SAMPLE_DTYPE)
...     r[["t_ns", "serial", "tool_id", "x", "y", "pressure", "tilt_y", "kind", "tool_class"]] = (
...         t_ms * 1_000_000, 0x1234, 0x852, x_mm * 100, y_mm * 100, pressure, -30, kind, ToolClass.PEN)
...     return r
>>> seg = Segmenter(Take.new("XD-0912-U"), SegmenterParams(left_serial=0x1234), t0_ns=0)
>>> seg.push_handlers(on_footprint=lambda fp: print("footprint", fp.index, fp.foot, fp.start, fp.end))
>>> seg.feed(np.concatenate([pen(0, 0, 0, 0, Kind.ENTER)] +
...          [pen(t, 150, 120, 500) for t in range(10, 500, 10)] + [pen(500, 150, 130, 0)]))
footprint 0 left 0.01 0.49
>>> print(seg.pens[0x1234].state, seg.take.footprints[0].heading_deg, seg.take.bindings)
IN_RANGE 0.0 {4660: 'left'}
>>> seg.counts["touch_down"], seg.counts["lift"]
(1, 1)

**Input**: NumPy batches of ``penwalk._dtypes.SAMPLE_DTYPE`` records in time order
(what the decoder produces).  ``feed`` may be called with batches of any size: the
result never depends on where the batches are cut (the replay of a take reproduces
the live take), because everything is defined as if samples were processed one at
a time in time order.

**States** of a pen, keyed by its serial (never by channel): ``OUT_OF_RANGE``,
``IN_RANGE`` and ``IN_CONTACT`` (:class:`State`).  Every change is one of the named
transitions of :data:`TRANSITIONS`; ``Segmenter.counts`` counts each by name, plus the
tolerated oddities of :data:`TOLERATED` and the counters of :data:`EVENT_COUNTERS`.
Tolerated: data before the pen's enter (``implicit_enter``: the enter was lost, e.g.
dropped), an enter while in range (``reenter``: the exit was lost; an open contact is
closed), an exit while in contact (``leave_in_contact``: the footprint ends at its
last contact sample), an exit of a pen not in range (``exit_while_out``), a pen that
comes back on the other channel (``other_channel``: the same pen, same foot).

Internally each pen's machine (``_PenMachine``) works on that pen's records of a batch
at once with NumPy (hysteresis by forward fill over its PEN, ENTER and EXIT records, the
slide and confirmation search of every contact span in one go, the medians, pressure
sums and tilt sums of the footprints the batch closed at once) and emits time-stamped actions;
the ``Segmenter`` replays the actions of all pens in record order for everything that
involves more than one pen (binding, commit order, undo, the travel-direction fallback).
Small batches (up to ``_ONE_BY_ONE`` records: what the live consumer drains per wake)
go record by record instead, a pen's PEN records
on Python scalars through the same transitions (``_PenMachine.feed_one``): NumPy's
per-call cost is larger than the whole work on one record.  Both routes apply the same
rules, each defined once in ``penwalk.segment.rules`` (hysteresis, minimum contact, the
slide predicate, unit tilt and the heading choice), and are held to the batch-invariance
rule above (tests/test_segment_live.py).

**Contact** (pens, erasers, airbrushes...): the tool's general pen records
(``Kind.PEN``) carry the pressure; ``p = raw / pressure_max``.  Contact begins at
``p >= press_on`` and ends at the first record with ``p < press_off``; in between it
keeps its previous state (hysteresis).  Airbrush fingerwheel records (``Kind.AIRBRUSH``)
update the live pen state only.  **Pucks** (4D mouse, 2D mouse, lens cursor) are in
contact while their left button is held; the 4D mouse reports buttons only in its
``MOUSE4D`` records, so its ``ROTATION`` records keep the last known state.

**Footprints**: a contact's samples are its contact records (for pucks every record
while the button is held).  ``start`` is the time of the first contact sample and
``end`` the time of the last one, in seconds since ``t0_ns``; a contact whose
``end - start`` is below ``min_contact_s`` is noise and dropped (counted
``short_contact``).  Slide rule: the footprint is anchored at its first sample; the
first later sample more than ``slide_threshold_mm`` from the anchor ends it (its
``end`` is that sample's time, so the pieces of a sliding contact touch) and begins a
new footprint of the same foot anchored there, with ``slide=True``.  Position is the
median of the footprint's samples, heading the circular mean tilt direction
(``penwalk.heading``; samples below ``min_tilt`` ignored; ``tilt="backward"`` adds 180
degrees), for a 4D mouse the mean rotation.  With neither, the heading is the
direction of travel from the previous footprint of the same pen (serial), else from
the latest footprint of another pen (steps shorter than 1 mm do not count), else the
heading of the pen's previous footprint, else 0.

**Left / right**: bindings serial -> foot live in ``take.bindings`` and are kept for
the whole take (a pen that leaves and re-enters, on either channel, keeps its foot;
a Segmenter given a Take with bindings keeps them).  A pen without a binding gets
one at its first footprint, by the first rule that applies: ``left_serial`` (that
serial is left, any other right; it also overrides bindings the Take came with);
elimination (one foot is bound to another pen: take the other foot); replacement
(both feet are bound to other pens: take the foot whose pen reported least
recently); otherwise wait until a second unbound pen has made a footprint and apply
``penwalk.binding`` ("left of the walking direction", defined there).  Footprints of
unbound pens are held, not committed, until the binding is known.  ``finish`` binds a
pen still waiting: by elimination, else (only one pen ever stepped) it is ``left``;
two pens without a walking direction are decided with heading 0.  ``swap_feet``
flips every binding, and the automatic choices still to come.

**Feet modes** (``SegmenterParams.feet``, ``--feet``): the above is ``serial``.  In
``alternate`` mode (one pen, or fingers: every touch is a tool of its own) bindings are
not used: each new footprint takes ``penwalk.binding.alternate_foot`` (the foot that is
not down, else the other foot than the latest footprint's), a slide piece keeps its
contact's foot, and the travel-direction fallback uses the previous footprint of the
same *foot*.  The first footprint's foot is a guess ("left") that the walking-direction
rule checks on the first footprints of either foot (own headings, else travel between
a foot's first two footprints, else heading 0 at ``finish``); a wrong guess turns every
foot round.  Footprints are held until then.  ``auto`` holds footprints until it knows
whether the take has two pens: a pen stepping again while another pen has been in
range means two pens (``serial``, the bindings then made as above over the held
footprints); a pen stepping again alone, or a third tool stepping, means ``alternate``;
at ``finish``, two tools that stepped are two pens.  A ``left_serial``, or a Take that
comes with bindings, makes ``auto`` ``serial``.

**Commit order**: footprints are committed (``take.add``, then ``on_footprint``) in
start-time order: a finished footprint waits while a contact that started earlier
(on another pen) is still open, or while its own pen is unbound.

**Events** (``penwalk.events``): ``on_pen_enter(pen)`` / ``on_pen_leave(pen)`` with the
live :class:`PenState`; ``on_foot_down(fp)`` at each touch-down (and slide) with a
provisional ``Footprint`` (``index`` -1, ``end == start``, anchor position, the first
sample's tilt heading, a tentative foot while unbound); ``on_foot_up(fp)`` with the same
object, completed, when that footprint ends; ``on_footprint(fp)`` when it is committed
(a short contact gets ``on_foot_up`` and no ``on_footprint``); ``on_footprint_removed(fp)``
on undo.  Handlers that raise do not stop the segmenter: the exception is kept and the
consumer raises it with ``raise_deferred()`` after the batch.

**Undo** (``undo()``, or a pen's upper side switch: each rising edge of
``Button.UPPER`` in its pen records) removes the most recent footprint: the latest held
one if any (it was never announced, so no event), else the last committed one
(``on_footprint_removed``).  A contact in progress is not touched.

**Drops**: ``note_dropped(n, t_ns)`` says the ring lost samples before the next batch;
every open contact is closed there with ``truncated=True`` (no interpolation), and a
contact found already pressed on the first record after the gap is truncated too.
"""

from __future__ import annotations

import bisect
import enum
import gc
import math
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Final, Literal

import numpy as np

from .._dtypes import SAMPLE_DTYPE, SAMPLE_FIELDS, Button, Kind, ToolClass
from ..binding import (
    DEFAULT_WALKING_DIRECTION,
    FEET_MODES,
    FeetMode,
    FirstStep,
    alternate_foot,
    choose_left,
    walking_direction,
)
from ..errors import ParameterError
from ..events import ENGINE_EVENTS, EventDispatcher
from ..footprints import Foot, Footprint, Take
from ..heading import travel_heading
from .rules import Rules


class State(enum.StrEnum):
    """The state of one pen (compares equal to its name)."""

    OUT_OF_RANGE = "OUT_OF_RANGE"
    IN_RANGE = "IN_RANGE"
    IN_CONTACT = "IN_CONTACT"


_OUT, _RANGE, _CONTACT = State.OUT_OF_RANGE, State.IN_RANGE, State.IN_CONTACT

#: Named transitions: name -> (states it may leave, state it enters).
TRANSITIONS: Final[dict[str, tuple[frozenset[State], State]]] = {
    "enter": (frozenset({_OUT}), _RANGE),  # ENTER record
    "implicit_enter": (frozenset({_OUT}), _RANGE),  # tolerated: data before its enter (lost enter)
    "reenter": (frozenset({_RANGE, _CONTACT}), _RANGE),  # tolerated: ENTER while in range (lost exit)
    "touch_down": (frozenset({_RANGE}), _CONTACT),  # p >= press_on, or a puck's left button
    "slide": (frozenset({_CONTACT}), _CONTACT),  # slide rule: new footprint, same contact
    "lift": (frozenset({_CONTACT}), _RANGE),  # p < press_off, or the button released
    "drop": (frozenset({_CONTACT}), _RANGE),  # samples were dropped: closed, truncated
    "finish": (frozenset({_CONTACT}), _RANGE),  # end of take
    "leave": (frozenset({_RANGE}), _OUT),  # EXIT record
    "leave_in_contact": (frozenset({_CONTACT}), _OUT),  # tolerated: EXIT while in contact
}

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
            has two pens, alternate otherwise); see ``penwalk.binding``.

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


@dataclass(slots=True)
class PenState:
    """Live state of one pen, for the window (updated with each batch).

    Attributes:
        serial: tool serial (the pen's identity).
        tool_id: tool id of the latest enter (tip and eraser differ).
        tool_class: ``ToolClass`` value.
        foot: "left", "right", or None while unbound.
        state: a :class:`State` (equal to its name string).
        x_mm: latest position, tablet mm.
        y_mm: latest position, tablet mm.
        pressure: latest normalised pressure, 0..1.
        tilt_x: latest tilt x, -64..63.
        tilt_y: latest tilt y, -64..63.
        distance: latest hover distance, 0..31 (larger = farther).
        buttons: latest ``Button`` bits.
        t: seconds since t0 of the latest record.
        reports: records seen for this pen.
        channel: dual-track channel of the latest enter (transport only).
    """

    serial: int = 0
    tool_id: int = 0
    tool_class: int = ToolClass.NONE
    foot: Foot | None = None
    state: State = State.OUT_OF_RANGE
    x_mm: float = 0.0
    y_mm: float = 0.0
    pressure: float = 0.0
    tilt_x: int = 0
    tilt_y: int = 0
    distance: int = 0
    buttons: int = 0
    t: float = 0.0
    reports: int = 0
    channel: int = -1


# -- internals ------------------------------------------------------------------------

# Action codes exchanged between the pen machines and the segmenter.
_A_ENTER, _A_LEAVE, _A_DOWN, _A_UP, _A_CONFIRM, _A_UNDO = range(6)

# Plain ints: enum attribute lookups cost a microsecond each on the live path.
_PEN, _AIRBRUSH, _ROTATION = int(Kind.PEN), int(Kind.AIRBRUSH), int(Kind.ROTATION)
_ENTER, _EXIT = int(Kind.ENTER), int(Kind.EXIT)
_UPPER, _LEFT = int(Button.UPPER), int(Button.LEFT)
# Field positions in a record's .item() tuple (SAMPLE_DTYPE order).
_F = {name: i for i, name in enumerate(SAMPLE_FIELDS)}
_FC, _FTID, _FTC = _F["channel"], _F["tool_id"], _F["tool_class"]
_PUCK_CLASSES: Final = frozenset(int(c) for c in ToolClass if c.is_puck)
_FT, _FS, _FX, _FY, _FP, _FTX, _FTY, _FB, _FK, _FD = (
    _F["t_ns"],
    _F["serial"],
    _F["x"],
    _F["y"],
    _F["pressure"],
    _F["tilt_x"],
    _F["tilt_y"],
    _F["buttons"],
    _F["kind"],
    _F["distance"],
)

# The struct module's codes of SAMPLE_DTYPE's field types (Python docs, struct: "Format Characters").
_STRUCT_CODE: Final = {"i8": "q", "u8": "Q", "i4": "i", "u4": "I", "i2": "h", "u2": "H", "i1": "b", "u1": "B"}


def _record_struct(dtype: np.dtype) -> struct.Struct:
    """A ``struct`` layout of one record of ``dtype`` (integer fields at their offsets, padding skipped)."""
    fields = dtype.fields
    assert fields is not None, "a structured dtype"
    layout, at = ["<"], 0
    for name in fields:
        field, offset = fields[name][:2]
        layout.append(f"{offset - at}x" if offset > at else "")
        layout.append(_STRUCT_CODE[field.str.lstrip("<>|=")])
        at = offset + field.itemsize
    layout.append(f"{dtype.itemsize - at}x" if dtype.itemsize > at else "")
    return struct.Struct("".join(layout))


_RECORD: Final = _record_struct(SAMPLE_DTYPE)  # one SAMPLE_DTYPE record's bytes


def record_tuples(batch: np.ndarray) -> list[tuple[Any, ...]]:
    """Each record's ``.item()`` tuple (Python ints, as ``batch.tolist()`` gives them).

    A live batch holds one or two records: there ``struct`` reads a record's bytes in one
    call, where NumPy's ``tolist`` goes field by field through its scalar machinery (about
    three times the CPU time with the cold caches a wake finds).  tests/test_segment_live.py
    holds the two equal.

    >>> record_tuples(np.zeros(1, SAMPLE_DTYPE))[0][:3]
    (0, 0, 0)
    """
    # The sources' batches carry SAMPLE_DTYPE itself (comparing equal dtypes costs more than a tolist).
    if batch.dtype is SAMPLE_DTYPE and batch.flags.c_contiguous:  # an ndarray is a buffer:
        if len(batch) == 1:
            return [_RECORD.unpack_from(batch)]  # type: ignore[arg-type]
        return list(_RECORD.iter_unpack(batch))  # type: ignore[arg-type]
    return batch.tolist()


# Batches up to this size go record by record (``_PenMachine.feed_one``: ~4 us a record
# warm); the vectorised path's cost per batch only pays from ~128 records on (both routes
# timed at batches of 48 to 192 on the bench's two inputs, 2026-12-17: equal at 128,
# record by record 1.4-2.3x faster at 48-96, vectorised 1.4x faster at 192).
_ONE_BY_ONE: Final = 128
_ONE = np.zeros(1, np.intp)  # the batch index of a one-record batch (read-only: shared)
_ONE.flags.writeable = False

_CONTROL_KIND = np.zeros(256, dtype=bool)
_CONTROL_KIND[[Kind.NONE, Kind.ENTER, Kind.EXIT, Kind.OTHER]] = True
_CONTACT_KIND = np.zeros(256, dtype=bool)  # a pen's records its contact depends on
_CONTACT_KIND[[Kind.PEN, Kind.ENTER, Kind.EXIT]] = True
_PUCK_CLASS = np.zeros(256, dtype=bool)
_PUCK_CLASS[[ToolClass.MOUSE4D, ToolClass.MOUSE2D, ToolClass.LENS]] = True
_BUTTON_KIND = np.zeros(256, dtype=bool)  # records that carry a puck's buttons
_BUTTON_KIND[[Kind.MOUSE4D, Kind.MOUSE, Kind.LENS]] = True


class _Piece:
    """One footprint while it is being built (samples kept raw until it closes)."""

    __slots__ = ("serial", "contact", "start_ns", "end_ns", "ax", "ay", "slide", "truncated", "first_heading",
                 "xs", "ys", "hx", "hy", "rot", "ps", "jump", "status", "fp", "own_heading", "seq",
                 "agg")  # fmt: skip

    def __init__(self, serial: int, contact: int, start_ns: int, ax: int, ay: int, slide: bool, truncated: bool):
        self.serial, self.contact, self.start_ns, self.end_ns = serial, contact, start_ns, start_ns
        self.ax, self.ay, self.slide, self.truncated = ax, ay, slide, truncated
        self.first_heading: float | None = None
        # Chunks of samples in order: arrays from batches, or lists that one-record batches
        # grow (``_PenMachine._take_one``); joined only when the piece closes.
        self.xs: list[np.ndarray | list[int]] = []
        self.ys: list[np.ndarray | list[int]] = []
        self.hx: list[np.ndarray | list[float]] = []  # unit tilt vectors x (pens; 0 below min_tilt) ...
        self.hy: list[np.ndarray | list[float]] = []  # ... and y
        self.rot: list[np.ndarray] = []  # rotation of ROTATION records (4D mouse)
        self.ps: list[np.ndarray | list[int]] = []  # raw pressure of the contact samples (pens)
        self.jump = False  # the lower side switch was held at touch-down (a jump landing)
        self.status = "open"  # then "confirmed" | "pending" (contact not yet long enough) | "short"
        self.fp: Footprint | None = None
        self.own_heading: float | None = None
        self.seq = 0
        # (median x, median y, (peak, sum, count) of the raw pressures or None, (sum x, sum y,
        # count) of the unit tilt vectors or None) when the batch route summed the piece up
        # with the others of its batch (_PenMachine._aggregate).
        self.agg: tuple[float, float, tuple[int, int, int] | None, tuple[float, float, int] | None] | None = None


def _joined(chunks: list[Any]) -> np.ndarray:
    """The samples of a piece's chunks (arrays and lists) as one array, in order."""
    return np.asarray(chunks[0]) if len(chunks) == 1 else np.concatenate(chunks)


_RECORD_BYTES = np.dtype((np.void, SAMPLE_DTYPE.itemsize))


def _select(batch: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``batch[index]``, moving SAMPLE_DTYPE records as opaque bytes.

    NumPy gathers a structured array field by field: 20 times slower.
    """
    if batch.dtype == SAMPLE_DTYPE:
        return batch.view(_RECORD_BYTES)[index].view(SAMPLE_DTYPE)
    return batch[index]


def _last_where(mask: np.ndarray) -> int:
    """Index of the last True of ``mask``, or -1."""
    hits = np.flatnonzero(mask)
    return int(hits[-1]) if len(hits) else -1


def _median(a: np.ndarray) -> float:
    """Median of a non-empty array (np.median's result, without its overhead on short arrays)."""
    a = np.sort(a)
    n = len(a)
    mid = n // 2
    return float(a[mid]) if n % 2 else (float(a[mid - 1]) + float(a[mid])) / 2.0


def _by_serial(serials: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """Each serial of a batch with its records' indices, in order of first appearance.

    A pass per serial (a batch holds two pens, or a few fingers): ``np.unique`` with
    ``return_index`` sorts the whole batch (12 ms for 65536 records) to find the same.
    """
    groups: list[tuple[int, np.ndarray]] = []
    seen = np.zeros(len(serials), dtype=bool)
    at = 0
    while True:
        mine = serials == serials[at]
        groups.append((int(serials[at]), np.flatnonzero(mine)))
        seen |= mine
        at = int(np.argmin(seen))  # the first record of a serial not seen yet
        if seen[at]:
            return groups
        if len(groups) >= 16:  # many tools in one batch (fingers): sort once instead
            unique, first_at = np.unique(serials[~seen], return_index=True)
            rest = np.flatnonzero(~seen)
            for serial in unique[np.argsort(first_at)].tolist():
                groups.append((serial, rest[serials[rest] == serial]))
            return groups


def _held(decisive: np.ndarray, value: np.ndarray, was: bool) -> np.ndarray:
    """Hysteresis: each record's state, where records that do not decide keep the last decided one.

    ``was``: the state before the first record.
    """
    if decisive.all():
        return value
    idx = np.where(decisive, np.arange(len(decisive)), -1)
    np.maximum.accumulate(idx, out=idx)
    return np.where(idx >= 0, value[np.maximum(idx, 0)], was)


def _spans(state: np.ndarray, was: bool) -> list[tuple[int, int, bool]]:
    """The runs of True of ``state`` as ``(start, end, new)`` (end exclusive).

    With ``was`` (in contact before the first record) the first span starts at 0 and is
    not new (it may be empty: the first record ends the contact).
    """
    prev = np.empty(len(state), dtype=bool)
    prev[0] = was
    prev[1:] = state[:-1]
    edges = np.flatnonzero(state != prev).tolist()  # alternately a span's start and its end
    if was:
        edges.insert(0, 0)
    if len(edges) % 2:  # the last span runs to the end
        edges.append(len(state))
    starts, ends = edges[0::2], edges[1::2]
    spans = list(zip(starts, ends, [True] * len(starts), strict=True))
    if was:
        spans[0] = (0, ends[0], False)
    return spans


def _first_per_span(hits: np.ndarray, at: np.ndarray, lens: np.ndarray, starts: np.ndarray) -> list[int]:
    """Per span of ``hits`` (spans laid end to end: ``at``, ``lens``), the batch index of its first True, or -1."""
    where = np.flatnonzero(hits)
    pos = np.searchsorted(where, at)
    first = where[np.minimum(pos, len(where) - 1)] if len(where) else np.full(len(at), -1)
    ok = (pos < len(where)) & (first < at + lens)
    return np.where(ok, first - at + starts, -1).tolist()


def _medians(values: np.ndarray, at: np.ndarray, lens: np.ndarray) -> list[float]:
    """``_median`` of each span of ``values`` (int32-range integers; spans laid end to end), with one sort."""
    span = np.repeat(np.arange(len(lens), dtype=np.int64), lens)
    key = np.sort((span << 34) + (values + (1 << 33)))  # by span, then by value
    ordered = key - (span << 34) - (1 << 33)
    mid = at + lens // 2
    upper = ordered[mid].astype(np.float64)
    lower = ordered[mid - 1 + (lens % 2)].astype(np.float64)  # odd: the middle one twice
    return np.where(lens % 2 == 1, upper, (lower + upper) / 2.0).tolist()


# NumPy's float sums (``np.add.reduce``, what ``Rules.own_heading`` sums a footprint's tilt
# vectors with) add a pairwise sum to the identity 0.0: below 8 values one running sum; up to
# ``_PAIRWISE_BLOCK`` values eight running sums over the values taken eight at a time,
# combined as ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)), then the last n % 8 added in
# order; longer arrays are split in two (numpy/_core/src/umath/loops_utils.h.src,
# ``pairwise_sum``).  ``_sums`` does the same additions in the same order for every span of a
# batch at once, the spans padded with 0.0: adding 0.0 changes at most the sign of a zero, and
# a zero's sign only reaches the result through zeros, where the identity 0.0 ends it.
# tests/test_segment_live.py holds it to np.add.reduce, bit for bit.
_PAIRWISE_BLOCK: Final = 128
_SUMS_AT_ONCE_FROM: Final = 48  # spans; below, a sum per span is cheaper than _sums' fixed ~40 us
_BLOCK_AT = np.arange(_PAIRWISE_BLOCK)
_REST_AT = np.arange(7)


def _sums(values: np.ndarray, at: np.ndarray, lens: np.ndarray) -> list[float]:
    """``np.add.reduce`` of each span of float64 ``values`` (spans laid end to end), to the bit, at once."""
    if len(lens) < _SUMS_AT_ONCE_FROM:  # a small batch: NumPy's own sum of each span costs less
        return [float(np.add.reduce(values[a : a + n])) for a, n in zip(at.tolist(), lens.tolist(), strict=True)]
    out = np.empty(len(lens))
    last = len(values) - 1
    block = lens <= _PAIRWISE_BLOCK
    if block.any():
        a, n = at[block], lens[block]
        whole = np.where(n >= 8, n - n % 8, 0)  # values summed eight at a time (none below 8)
        width = max(8, int(whole.max()))
        upto = _BLOCK_AT[:width]
        eights = np.where(upto < whole[:, None], values[np.minimum(a[:, None] + upto, last)], 0.0)
        eights = eights.reshape(len(a), width // 8, 8)
        r = eights[:, 0].copy()
        for i in range(1, width // 8):
            r += eights[:, i]
        total = ((r[:, 0] + r[:, 1]) + (r[:, 2] + r[:, 3])) + ((r[:, 4] + r[:, 5]) + (r[:, 6] + r[:, 7]))
        rest = np.where(_REST_AT < (n - whole)[:, None], values[np.minimum((a + whole)[:, None] + _REST_AT, last)],
                        0.0)  # fmt: skip
        for q in range(int((n - whole).max())):
            total += rest[:, q]
        out[block] = total
    for k in np.flatnonzero(~block).tolist():  # rare: one NumPy sum each
        out[k] = np.add.reduce(values[at[k] : at[k] + lens[k]])
    out += 0.0  # the identity the sums are added to (it turns a sum of -0.0 into 0.0, as NumPy's does)
    return out.tolist()


_HEADING_COUNTER: Final = {"tilt": "heading_tilt", "rotation": "heading_rotation"}  # Rules.own_heading's sources

_Emit = Callable[[int, int, "_PenMachine", Any], None]
_A = np.ndarray
_Rot = tuple[np.ndarray, np.ndarray]  # rotation values, mask of ROTATION records


class _PenMachine:
    """The state machine of one pen serial: pen-local work only (no other pen, no binding)."""

    def __init__(self, serial: int, cfg: Rules, counts: dict[str, int], t0_ns: int) -> None:
        self.serial = serial
        self.cfg = cfg
        self.counts = counts
        self.t0_ns = t0_ns
        self.pen = PenState(serial)
        self.is_puck = False
        self.channel: int | None = None
        self.contact_id = 0
        self.contact_start = 0
        self.confirmed = False
        # Pieces of the open contact ended (slid) before it was confirmed: the segmenter parks
        # them until the confirmation (_A_CONFIRM), which is only emitted then.
        self.parked = False
        self.last_contact_ns = 0
        self.piece: _Piece | None = None
        self.upper = False  # last state of the upper side switch (undo button)
        self.resync = False  # samples were dropped just before the next record
        self.last_ns = -(2**62)
        self.first_ns: int | None = None
        # The pieces whose samples a batch kept, with those samples' (x, y, pressure) chunks:
        # what ``_aggregate`` sums up for the pieces the batch closed.
        self._taken: list[_Piece] = []

    @property
    def state(self) -> State:
        return self.pen.state

    def go(self, name: str) -> None:
        """Take the named transition (an internal error if it is illegal from here)."""
        frm, to = TRANSITIONS[name]
        if self.pen.state not in frm:
            raise AssertionError(f"pen {self.serial:#x}: transition {name!r} from {self.pen.state}")
        self.pen.state = to
        self.counts[name] += 1

    # -- records ------------------------------------------------------------------------

    def feed(self, rec: np.ndarray, g: np.ndarray, emit: _Emit) -> None:
        """Process this pen's records of a batch (``g``: their indices in the batch)."""
        self._taken = []
        self._feed(rec, g, emit)
        self._aggregate(self._taken)
        self._taken = []

    def _feed(self, rec: np.ndarray, g: np.ndarray, emit: _Emit) -> None:
        self.pen.reports += len(rec)
        if self.first_ns is None:
            self.first_ns = int(rec["t_ns"][0])
        ctrl = _CONTROL_KIND[rec["kind"]]
        if not ctrl.any():  # the usual case: data records only
            self._data(rec, g, emit)
            self.last_ns = int(rec["t_ns"][-1])
            self.pen.t = (self.last_ns - self.t0_ns) / 1e9
            return
        if len(rec) > 1 and not self.is_puck and not _PUCK_CLASS[rec["tool_class"]].any():
            self._pens(rec, g, np.flatnonzero(ctrl).tolist(), emit)
        else:
            lo = 0
            for c in np.flatnonzero(ctrl).tolist():
                if c > lo:
                    self._data(rec[lo:c], g[lo:c], emit)
                self._control(rec[c].item(), int(g[c]), emit)
                lo = c + 1
            if lo < len(rec):
                self._data(rec[lo:], g[lo:], emit)
        self.last_ns = int(rec["t_ns"][-1])
        self.pen.t = (self.last_ns - self.t0_ns) / 1e9

    def _pens(self, rec: np.ndarray, g: np.ndarray, controls: list[int], emit: _Emit) -> None:
        """A pen's batch with control records (enter, exit ...) among its data, at once.

        What ``_data`` and ``_control`` do run by run, on the whole batch: an enter or an
        exit ends a contact, so over the PEN, ENTER and EXIT records hysteresis is one
        forward fill where those two decide "lifted" (``_held``), and every contact span
        of the batch is found, and searched for slides and its confirmation, in one go.
        The control records then run in record order between the spans.  The actions are
        the same, at the same records, in the same order per record (implicit enters,
        then undo presses, then the contact's), as run by run: the batch-invariance
        tests hold it.
        """
        kinds = rec["kind"]
        w = np.flatnonzero(_CONTACT_KIND[kinds])  # PEN, ENTER, EXIT: the records contact depends on
        wrec = rec if len(w) == len(rec) else _select(rec, w)
        wk, gw = wrec["kind"], g[w]
        pen_rec = wk == _PEN
        exits = wk == _EXIT
        # Undo presses: rising edges of the upper switch over PEN records; an exit releases it.
        up = _held(pen_rec | exits, ((wrec["buttons"] & _UPPER) != 0) & pen_rec, self.upper)
        rising = np.flatnonzero(up & ~np.concatenate(([self.upper], up[:-1])) & pen_rec)
        # Implicit enters: the first data record while out of range (the enter was lost).
        entries: list[int] = []
        out = self.state is _OUT
        lo = 0
        for c in [*controls, len(rec)]:
            if c > lo and out:
                entries.append(lo)
                out = False
            if c < len(rec):
                kind = int(kinds[c])
                out = (kind == _EXIT) or (out and kind != _ENTER)
            lo = c + 1
        # Their actions first (per record: the enter, then the press, as _data emits them).
        pressed = gw[rising].tolist()
        self.counts["undo_button"] += len(pressed)
        for i in sorted([*((int(g[k]), 0) for k in entries), *((p, 1) for p in pressed)]):
            emit(i[0], _A_ENTER if i[1] == 0 else _A_UNDO, self, None)
        if len(up):
            self.upper = bool(up[-1])
        # Contact over PEN records; ENTER and EXIT decide "lifted".
        decides, on = self.cfg.contact(wrec["pressure"])
        was = self.state is _CONTACT
        state = _held((decides & pen_rec) | ~pen_rec, on & pen_rec, was)
        resync = self.resync
        if pen_rec.any():
            self.resync = False
        spans = _spans(state, was) if len(state) and (was or state.any()) else []
        t = wrec["t_ns"]
        x = wrec["x"].astype(np.int64)
        y = wrec["y"].astype(np.int64)
        hx, hy = self.cfg.unit_tilt(wrec["tilt_x"], wrec["tilt_y"])
        ps = wrec["pressure"].astype(np.int64)
        buttons = wrec["buttons"]
        slides, confirms = self._firsts(t, x, y, spans) if spans else ([], [])
        # Each span's first record and the record that ends it, as Python scalars (one NumPy
        # call per field for the batch, not one per span).
        first = np.fromiter((s for s, _, _ in spans), np.intp, count=len(spans))
        down = zip(t[first].tolist(), x[first].tolist(), y[first].tolist(), hx[first].tolist(),
                   hy[first].tolist(), gw[first].tolist(), buttons[first].tolist(), strict=True)
        starts = list(down)
        last = np.fromiter((e for _, e, _ in spans), np.intp, count=len(spans))
        nw = len(state)
        lifted = (pen_rec[np.minimum(last, nw - 1)] & (last < nw)).tolist() if nw else []
        lift_g = gw[np.minimum(last, nw - 1)].tolist() if nw else []
        # Record order: spans (by their first record; a contact going on from the last
        # batch first), implicit enters (just before a span at the same record), controls.
        span_at = w[first].tolist()  # each span's first record, in the pen's records
        events = [(span_at[k] if new else -1, 1, k) for k, (_, _, new) in enumerate(spans)]
        events += [(k, 0, -1) for k in entries]
        events += [(c, 2, -1) for c in controls]
        events.sort()
        # The control records as .item() tuples, and their batch indices (one NumPy call each).
        at_controls = np.fromiter(controls, np.intp, count=len(controls))
        control_records = dict(zip(controls, _select(rec, at_controls).tolist(), strict=True))
        control_g = dict(zip(controls, g[at_controls].tolist(), strict=True))
        leave_at = -1
        for at, what, k in events:
            if what == 0:
                self._identify(rec[at].item())
                self.go("implicit_enter")
            elif what == 2:
                r = control_records[at]
                if r[_FK] == _EXIT and self.state is not _OUT:
                    leave_at = at
                self._control(r, control_g[at], emit)
            else:
                s, e, new = spans[k]
                if new:
                    t0, x0, y0, hx0, hy0, g0, b0 = starts[k]
                    self._touch_down_at(t0, x0, y0, self.cfg.sample_heading(hx0, hy0), g0, resync and s == 0, emit,
                                        b0)  # fmt: skip
                self._advance(t, x, y, hx, hy, None, ps, gw, s, e, emit, slides[k], confirms[k])
                if lifted[k]:  # else the enter or exit there ends it (_control), or the batch does
                    self._end_contact(lift_g[k], emit)
                    self.go("lift")
        # The live state: the latest record that carries each field, as run by run; an exit
        # after the latest PEN record leaves the pressure at 0.
        data = np.flatnonzero(~_CONTROL_KIND[kinds])
        if len(data):
            pens = np.flatnonzero(kinds == _PEN)
            # From the latest PEN record on: it carries every field _live looks back for.
            self._live(_select(rec, data[np.searchsorted(data, pens[-1]):] if len(pens) else data))
            if leave_at >= 0 and (not len(pens) or pens[-1] < leave_at):
                self.pen.pressure = 0.0

    def feed_one(self, batch: np.ndarray, i: int, r: tuple[Any, ...], emit: _Emit) -> None:
        """Process record ``i`` of ``batch`` as a one-record batch (``r``: its ``.item()`` tuple).

        The live case: each wake of the consumer drains a single report.

        A pen's PEN record while in range takes the same transitions as ``feed`` on
        Python scalars (a NumPy call per step costs more than the whole step on one
        record); anything else goes through ``feed``.  The batch-invariance tests feed
        walks whole and one record at a time and require identical results.
        """
        pen = self.pen
        if r[_FK] != _PEN or self.is_puck or pen.state is _OUT:
            self.feed(batch[i : i + 1], _ONE, emit)  # sliced only here: the fast path needs no array
            return
        pen.reports += 1
        self._live_item(r)
        self._pen_one(r, emit)
        self.last_ns = r[_FT]
        pen.t = (self.last_ns - self.t0_ns) / 1e9

    def _pen_one(self, r: tuple[Any, ...], emit: _Emit) -> None:
        """``_data`` for one PEN record of a pen in range (batch index 0)."""
        up = (r[_FB] & _UPPER) != 0
        if up and not self.upper:
            self.counts["undo_button"] += 1
            emit(0, _A_UNDO, self, None)
        self.upper = up
        cfg = self.cfg
        decides, on = cfg.contact(r[_FP])
        was = self.pen.state is _CONTACT
        state = on if decides else was  # hysteresis: a record in between keeps the state
        resync, self.resync = self.resync, False
        if not state:
            if was:
                self._end_contact(0, emit)
                self.go("lift")
            return
        t, x, y = r[_FT], r[_FX], r[_FY]
        hx, hy = cfg.unit_tilt(r[_FTX], r[_FTY])
        if not was:
            self._touch_down_at(t, x, y, cfg.sample_heading(hx, hy), 0, resync, emit, r[_FB])
        # _advance for one contact sample: confirmation, then the slide rule.
        confirm = not self.confirmed and t >= cfg.confirmed_from(self.contact_start)
        piece = self.piece
        assert piece is not None
        dx, dy = x - piece.ax, y - piece.ay
        if cfg.slid(dx, dy):
            if confirm:
                self._confirm(0, emit)
                confirm = False
            piece = self._slide(piece, t, x, y, cfg.sample_heading(hx, hy), 0, emit)
        if confirm:
            self._confirm(0, emit)
        self._take_one(piece, x, y, hx, hy, r[_FP])
        self.last_contact_ns = t

    @staticmethod
    def _take_one(piece: _Piece, x: int, y: int, hx: float, hy: float, pressure: int) -> None:
        """Keep one pen sample (``_take`` of a one-record batch): grow the last list chunk."""
        if piece.xs and piece.xs[-1].__class__ is list:
            piece.xs[-1].append(x)  # type: ignore[union-attr]
            piece.ys[-1].append(y)  # type: ignore[union-attr]
            piece.hx[-1].append(hx)  # type: ignore[union-attr]
            piece.hy[-1].append(hy)  # type: ignore[union-attr]
            piece.ps[-1].append(pressure)  # type: ignore[union-attr]
        else:
            piece.xs.append([x])
            piece.ys.append([y])
            piece.hx.append([hx])
            piece.hy.append([hy])
            piece.ps.append([pressure])

    def _identify(self, r: tuple[Any, ...]) -> None:
        """The tool of an enter (or of the first record after a lost one), from its ``.item()`` tuple."""
        channel = r[_FC]
        if self.channel is not None and channel != self.channel:
            self.counts["other_channel"] += 1
        self.channel = channel
        self.pen.channel = channel
        self.pen.tool_id = r[_FTID]
        self.pen.tool_class = r[_FTC]
        self.is_puck = r[_FTC] in _PUCK_CLASSES

    def _control(self, r: tuple[Any, ...], g: int, emit: _Emit) -> None:
        """An ENTER, EXIT or ignored record (``r``: its ``.item()`` tuple)."""
        kind = r[_FK]
        if kind in (_ENTER, _EXIT):  # a proximity change resyncs the pen: nothing truncated after it
            self.resync = False
        if kind == _ENTER:
            self._identify(r)
            if self.state is _OUT:
                self.go("enter")
                emit(g, _A_ENTER, self, None)
            else:
                if self.state is _CONTACT:
                    self._end_contact(g, emit)
                self.go("reenter")
        elif kind == _EXIT:
            if self.state is _OUT:
                self.counts["exit_while_out"] += 1
                return
            if self.state is _CONTACT:
                self._end_contact(g, emit)
                self.go("leave_in_contact")
            else:
                self.go("leave")
            self.upper = False
            self.pen.pressure = 0.0
            emit(g, _A_LEAVE, self, None)
        else:
            self.counts["ignored_record"] += 1

    def _data(self, rec: np.ndarray, g: np.ndarray, emit: _Emit) -> None:
        if self.state is _OUT:
            self._identify(rec[0].item())
            self.go("implicit_enter")
            emit(int(g[0]), _A_ENTER, self, None)
        self._live(rec)
        if self.is_puck:
            buttons = rec["buttons"]
            decisive = _BUTTON_KIND[rec["kind"]]
            value = (buttons & _LEFT) != 0
            rot_mask = rec["kind"] == _ROTATION
            self._contact(rec, g, decisive, value, rot_mask, emit)
            return
        carriers = rec["kind"] == _PEN
        if not carriers.all():
            rec, g = _select(rec, carriers), g[carriers]
            if len(rec) == 0:
                return
        up = (rec["buttons"] & _UPPER) != 0
        prev = np.empty_like(up)
        prev[0] = self.upper
        prev[1:] = up[:-1]
        rising = up & ~prev
        if rising.any():
            for i in np.flatnonzero(rising).tolist():
                self.counts["undo_button"] += 1
                emit(int(g[i]), _A_UNDO, self, None)
        self.upper = bool(up[-1])
        decisive, on = self.cfg.contact(rec["pressure"])
        self._contact(rec, g, decisive, on, None, emit)

    def _live(self, rec: np.ndarray) -> None:
        """Copy the latest record's fields into the live PenState (cheap: one record).

        A field the last record does not carry (a rotation record's buttons, an airbrush
        record's pressure) comes from the latest record that does, as if the records had
        come one at a time.
        """
        last = rec[-1].item()
        self._live_item(last)
        kind = last[_FK]
        if len(rec) == 1 or kind == _PEN:
            return
        kinds, pen = rec["kind"], self.pen
        if kind != _AIRBRUSH:
            i = _last_where((kinds == _PEN) | (kinds == _AIRBRUSH))
            if i >= 0:
                pen.tilt_x, pen.tilt_y = int(rec["tilt_x"][i]), int(rec["tilt_y"][i])
        i = _last_where(kinds == _PEN)
        if i >= 0:
            pen.pressure = int(rec["pressure"][i]) / self.cfg.pressure_max
        if kind == _ROTATION or kind == _AIRBRUSH:
            i = _last_where((kinds != _ROTATION) & (kinds != _AIRBRUSH))
            if i >= 0:
                pen.buttons = int(rec["buttons"][i])

    def _live_item(self, last: tuple[Any, ...]) -> None:
        """``_live`` from a record's ``.item()`` tuple."""
        pen, cpm = self.pen, self.cfg.counts_per_mm
        pen.x_mm = last[_FX] / cpm
        pen.y_mm = last[_FY] / cpm
        pen.distance = last[_FD]
        kind = last[_FK]
        if kind == _PEN or kind == _AIRBRUSH:
            pen.tilt_x = last[_FTX]
            pen.tilt_y = last[_FTY]
        if kind == _PEN:
            pen.pressure = last[_FP] / self.cfg.pressure_max
        if kind != _ROTATION and kind != _AIRBRUSH:  # those records carry no buttons
            pen.buttons = last[_FB]

    # -- contact ------------------------------------------------------------------------

    def _contact(
        self,
        rec: np.ndarray,
        g: np.ndarray,
        decisive: np.ndarray,
        value: np.ndarray,
        rot_mask: np.ndarray | None,
        emit: _Emit,
    ) -> None:
        """Run hysteresis, min-contact and the slide rule over one run of data records.

        Args:
            rec: the pen's contact-relevant records (pens: PEN records; pucks: all data).
            g: their indices in the batch (event order).
            decisive: records that decide the contact state (the others keep it).
            value: the state they decide (pressure over press_on, or left button).
            rot_mask: pucks: which records carry a rotation; None for pens (tilt).
            emit: where the actions go.
        """
        n = len(rec)
        was = self.state is _CONTACT
        state = _held(decisive, value, was)
        resync, self.resync = self.resync, False
        if not was and not state.any():
            return
        t = rec["t_ns"]
        x = rec["x"].astype(np.int64)
        y = rec["y"].astype(np.int64)
        hx: _A | None = None
        hy: _A | None = None
        rot: _Rot | None = None
        ps: _A | None = None  # pens: raw pressures (a copy, never a view of the batch)
        buttons: _A | None = None
        if rot_mask is None:
            tx, ty = rec["tilt_x"], rec["tilt_y"]
            hx, hy = self.cfg.unit_tilt(tx, ty)
            ps = rec["pressure"].astype(np.int64)
            buttons = rec["buttons"]
        else:
            rot = (rec["rotation"], rot_mask)
        spans = _spans(state, was)
        slides, confirms = self._firsts(t, x, y, spans)
        for (s, e, new), slide_at, confirm_at in zip(spans, slides, confirms, strict=True):
            if new:
                self._touch_down(t, x, y, hx, hy, g, s, resync and s == 0, emit,
                                 0 if buttons is None else int(buttons[s]))  # fmt: skip
            self._advance(t, x, y, hx, hy, rot, ps, g, s, e, emit, slide_at, confirm_at)
            if e < n:
                self._end_contact(int(g[e]), emit)
                self.go("lift")

    def _firsts(self, t: _A, x: _A, y: _A, spans: list[tuple[int, int, bool]]) -> tuple[list[int], list[int]]:
        """Per contact span, its first slid sample and its first confirmed one (-1: none), at once.

        Slid: beyond the slide threshold from the span's anchor; confirmed: at or after the
        contact's confirmation time.  The same rules as the record-by-record route
        (``Rules.slid``, ``Rules.confirmed_from``), on every span's samples in one go: a NumPy
        call costs more than a span's Python work.
        """
        cfg = self.cfg
        starts = np.fromiter((s for s, _, _ in spans), np.intp, count=len(spans))
        ends = np.fromiter((e for _, e, _ in spans), np.intp, count=len(spans))
        lens = ends - starts
        at = np.cumsum(lens) - lens  # where each span begins among the spans' samples
        idx = np.arange(int(lens.sum()), dtype=np.intp) + np.repeat(starts - at, lens)  # the samples, in batch
        ax, ay, t0 = x[starts], y[starts], t[starts]
        if not spans[0][2]:  # the contact goes on from an earlier batch: its open piece's anchor and start
            piece = self.piece
            assert piece is not None
            ax[0], ay[0], t0[0] = piece.ax, piece.ay, self.contact_start
        over = cfg.slid(x[idx] - np.repeat(ax, lens), y[idx] - np.repeat(ay, lens))
        due = t[idx] >= np.repeat(cfg.confirmed_from(t0), lens)
        if not spans[0][2] and self.confirmed:
            due[: lens[0]] = False
        return _first_per_span(over, at, lens, starts), _first_per_span(due, at, lens, starts)

    def _touch_down(
        self, t: _A, x: _A, y: _A, hx: _A | None, hy: _A | None, g: _A, s: int, truncated: bool, emit: _Emit,
        buttons: int = 0,
    ) -> None:
        heading = self._tilt_heading_one(hx, hy, s) if hx is not None and hy is not None else None
        self._touch_down_at(int(t[s]), int(x[s]), int(y[s]), heading, int(g[s]), truncated, emit, buttons)

    def _touch_down_at(
        self, t: int, x: int, y: int, heading: float | None, g: int, truncated: bool, emit: _Emit, buttons: int = 0
    ) -> None:
        """Open a contact and its first piece at one sample (both paths; ``buttons``: that sample's)."""
        self.contact_id += 1
        self.contact_start = t
        self.confirmed = False
        self.parked = False
        piece = _Piece(self.serial, self.contact_id, t, x, y, False, truncated)
        piece.first_heading = heading
        piece.jump = not self.is_puck and self.cfg.jump(buttons)
        if truncated:
            self.counts["truncated"] += 1
        self.piece = piece
        self.go("touch_down")
        emit(g, _A_DOWN, self, piece)

    def _slide(self, piece: _Piece, t: int, x: int, y: int, heading: float | None, g: int, emit: _Emit) -> _Piece:
        """End ``piece`` at this sample and begin the next piece of the contact there (both paths)."""
        piece.end_ns = t  # docs/segmentation.md section 4: "the footprint ends at that sample"
        piece.status = "confirmed" if self.confirmed else "pending"
        self.parked = self.parked or not self.confirmed
        emit(g, _A_UP, self, piece)
        self.go("slide")
        new = _Piece(self.serial, self.contact_id, t, x, y, True, False)
        new.first_heading = heading
        self.piece = new
        emit(g, _A_DOWN, self, new)
        return new

    def _advance(
        self, t: _A, x: _A, y: _A, hx: _A | None, hy: _A | None, rot: _Rot | None, ps: _A | None, g: _A, s: int,
        e: int, emit: _Emit, slide_at: int, confirm_at: int,
    ) -> None:
        """Contact samples s..e-1 of the open piece: confirmation and slides.

        ``slide_at`` and ``confirm_at`` (``_firsts``): the span's first sample beyond the slide
        threshold from the piece's anchor, and its first confirmed sample (-1: none).
        """
        if e <= s:  # the run opens with the record that ends the contact
            return
        cfg = self.cfg
        pfrom = s
        piece = self.piece
        assert piece is not None
        i = slide_at
        while i >= 0:
            if 0 <= confirm_at <= i:
                self._confirm(int(g[confirm_at]), emit)
                confirm_at = -1
            self._take(piece, hx, hy, rot, ps, x, y, pfrom, i)
            if i > pfrom:
                self._taken.append(piece)
            heading = self._tilt_heading_one(hx, hy, i) if hx is not None and hy is not None else None
            piece = self._slide(piece, int(t[i]), int(x[i]), int(y[i]), heading, int(g[i]), emit)
            pfrom = lo = i
            # The new piece is anchored at sample i: search on from the next one.
            over = np.flatnonzero(cfg.slid(x[lo + 1 : e] - piece.ax, y[lo + 1 : e] - piece.ay))
            i = lo + 1 + int(over[0]) if len(over) else -1
        if confirm_at >= 0:
            self._confirm(int(g[confirm_at]), emit)
        self._take(piece, hx, hy, rot, ps, x, y, pfrom, e)
        self._taken.append(piece)
        self.last_contact_ns = int(t[e - 1])

    def _aggregate(self, taken: list[_Piece]) -> None:
        """Median position and pressure sums of the pieces a batch closed, all at once.

        Only pieces whose samples are all in this batch (one chunk): a piece that began in
        an earlier batch is summed up from its chunks by ``close_piece``.  The results are
        the same to the bit (the same values, the same operations).
        """
        done = [p for p in taken if p.status != "open" and len(p.xs) == 1]
        if not done:
            return
        lens = np.fromiter((len(p.xs[0]) for p in done), np.intp, count=len(done))
        at = np.cumsum(lens) - lens
        xm = _medians(np.concatenate([p.xs[0] for p in done]), at, lens)
        ym = _medians(np.concatenate([p.ys[0] for p in done]), at, lens)
        n = lens.tolist()
        pens = [k for k, p in enumerate(done) if p.ps]  # pucks keep no pressure (nor tilt)
        pressure: list[tuple[int, int, int] | None] = [None] * len(done)
        tilt: list[tuple[float, float, int] | None] = [None] * len(done)
        if pens:
            raw = np.concatenate([done[k].ps[0] for k in pens])
            lens_pens = lens[pens]
            at_pens = np.cumsum(lens_pens) - lens_pens
            peaks, totals = np.maximum.reduceat(raw, at_pens).tolist(), np.add.reduceat(raw, at_pens).tolist()
            sum_x = _sums(np.concatenate([done[k].hx[0] for k in pens]), at_pens, lens_pens)
            sum_y = _sums(np.concatenate([done[k].hy[0] for k in pens]), at_pens, lens_pens)
            for j, k in enumerate(pens):
                pressure[k] = (peaks[j], totals[j], n[k])
                tilt[k] = (sum_x[j], sum_y[j], n[k])
        for k, piece in enumerate(done):
            piece.agg = (xm[k], ym[k], pressure[k], tilt[k])

    def _confirm(self, g: int, emit: _Emit) -> None:
        self.confirmed = True
        if self.parked:  # the segmenter holds pieces of this contact until now; else nothing to tell it
            emit(g, _A_CONFIRM, self, self.contact_id)

    @staticmethod
    def _take(piece: _Piece, hx: _A | None, hy: _A | None, rot: _Rot | None, ps: _A | None, x: _A, y: _A,
              a: int, b: int) -> None:  # fmt: skip
        """Keep samples a..b-1.

        ``x``, ``y``, ``hx``, ``hy``, ``ps`` are arrays computed from the batch, never views
        of it, and boolean indexing copies the rotations: nothing kept points into the
        caller's (reusable) batch buffer.
        """
        if b <= a:
            return
        piece.xs.append(x[a:b])
        piece.ys.append(y[a:b])
        if ps is not None:
            piece.ps.append(ps[a:b])
        if hx is not None and hy is not None:
            piece.hx.append(hx[a:b])
            piece.hy.append(hy[a:b])
        if rot is not None:
            values, mask = rot
            piece.rot.append(values[a:b][mask[a:b]])

    def _end_contact(self, g: int, emit: _Emit, *, truncated: bool = False) -> None:
        """Close the open contact at its last contact sample (the caller names the transition)."""
        piece = self.piece
        assert piece is not None
        piece.end_ns = self.last_contact_ns
        if truncated:
            piece.truncated = True
            self.counts["truncated"] += 1
        if self.confirmed:
            piece.status = "confirmed"
        else:
            piece.status = "short"
            self.counts["short_contact"] += 1
        self.piece = None
        emit(g, _A_UP, self, piece)

    def _tilt_heading_one(self, hx: np.ndarray, hy: np.ndarray, i: int) -> float | None:
        """Heading of one sample's unit tilt vector (the provisional heading at touch-down)."""
        return self.cfg.sample_heading(float(hx[i]), float(hy[i]))

    def close_piece(self, piece: _Piece) -> None:
        """Compute position and own heading of a closed piece from its raw samples."""
        cpm = self.cfg.counts_per_mm
        fp = piece.fp
        assert fp is not None
        agg = piece.agg
        if agg is not None:  # summed up with the other pieces of its batch (_aggregate)
            fp.x_mm, fp.y_mm = agg[0] / cpm, agg[1] / cpm
        elif not piece.xs:  # no sample kept (cannot happen for a real contact): the anchor
            fp.x_mm, fp.y_mm = piece.ax / cpm, piece.ay / cpm
        else:
            fp.x_mm = _median(_joined(piece.xs)) / cpm
            fp.y_mm = _median(_joined(piece.ys)) / cpm
        # The unit tilt vectors as one array in sample order, however the batches were cut:
        # the same sum to the bit on both routes (a single chunk as it is: NumPy's sum of a
        # list is the sum of the array it makes).
        if agg is not None and agg[3] is not None:  # the tilt sums of its batch (_aggregate: the same bits)
            piece.own_heading, source = self.cfg.tilt_heading(*agg[3]), "tilt"
        else:
            hx, hy = piece.hx, piece.hy
            ux = (hx[0] if len(hx) == 1 else np.concatenate(hx)) if hx else None
            uy = (hy[0] if len(hy) == 1 else np.concatenate(hy)) if hy else None
            rotations = np.concatenate(piece.rot) if piece.rot else None
            piece.own_heading, source = self.cfg.own_heading(ux, uy, rotations)
        if piece.own_heading is not None:
            self.counts[_HEADING_COUNTER[source]] += 1
        # Pens' contact pressures (pucks have none: None, the motion controls' neutral).
        if agg is not None:
            fp.pressure_peak, fp.pressure_mean = self.cfg.pressure_of(*agg[2]) if agg[2] else (None, None)
        else:
            fp.pressure_peak, fp.pressure_mean = self.cfg.pressure_stats(_joined(piece.ps) if piece.ps else None)
        piece.xs, piece.ys, piece.hx, piece.hy, piece.rot, piece.ps = [], [], [], [], [], []  # free the samples
        piece.agg = None


class Segmenter(EventDispatcher):
    """Turns sample batches into footprints of a take (see the module docstring).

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
        self._cfg = Rules.from_params(params, counts_per_mm=float(take.tablet.get("counts_per_mm", 100)))
        self.counts: dict[str, int] = dict.fromkeys((*TRANSITIONS, *TOLERATED, *EVENT_COUNTERS), 0)
        # Optional filter on finished footprints before they are committed (the session
        # turns away footprints that began while recording was paused).
        self.accept: Callable[[Footprint], bool] | None = None
        self._machines: dict[int, _PenMachine] = {}
        self._pending: list[_Piece] = []  # finished, in start order, not yet committed
        self._parked: dict[int, list[_Piece]] = {}  # finished pieces of a contact not yet long enough
        self._open: dict[int, _Piece] = {}  # the open piece of each pen in contact
        self._first: dict[int, _Piece] = {}  # first footprint of each pen waiting for the auto binding
        self._second: dict[int, _Piece] = {}  # and its second one (walking direction, rule 2)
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
        """Process a batch of SAMPLE_DTYPE records (in time order), dispatching events."""
        n = len(batch)
        if n == 0:
            return
        if n <= _ONE_BY_ONE:  # live sizes: record by record (the same results, wherever batches are cut)
            for i, r in enumerate(record_tuples(batch)):
                self._feed_record(batch, i, r)
            return
        # A large batch allocates a few objects per footprint (pieces, footprints, their
        # lists), which would run the cyclic collector's young generations hundreds of times
        # per replay and the full one over the whole take: nothing the segmenter makes is a
        # cycle, so collection waits for the end of the batch (gc.disable / gc.enable, as
        # the Python docs' gc module describes; the allocations still count, so the first
        # allocation after the batch collects once).
        collecting = gc.isenabled()
        if collecting:
            gc.disable()
        try:
            self._feed_batch(batch)
        finally:
            if collecting:
                gc.enable()

    def _feed_batch(self, batch: np.ndarray) -> None:
        """``feed`` of a batch larger than ``_ONE_BY_ONE``: each pen's records at once, then the actions in order."""
        actions: list[tuple[int, int, int, _PenMachine, Any]] = []

        def emit(g: int, code: int, machine: _PenMachine, payload: Any) -> None:
            actions.append((g, len(actions), code, machine, payload))

        serials = batch["serial"]
        first = serials[0]
        if (serials == first).all():
            self._machine(int(first)).feed(batch, np.arange(len(batch)), emit)
        else:
            # In order of first appearance: the machines (and so the order of what
            # note_dropped and finish close at one instant) are then created as if the
            # records came one at a time, wherever the batches are cut.
            for serial, g in _by_serial(serials):
                self._machine(serial).feed(_select(batch, g), g, emit)
        if len(actions) > 1:
            actions.sort()  # by record, then emission order (unique: nothing after it is compared)
        self._apply(actions)

    def _feed_record(self, batch: np.ndarray, i: int, r: tuple[Any, ...]) -> None:
        """Record ``i`` of ``batch`` as a batch of one (``r``: its ``.item()`` tuple): its actions, in order."""
        actions: list[tuple[int, int, int, _PenMachine, Any]] = []

        def emit(g: int, code: int, machine: _PenMachine, payload: Any) -> None:
            actions.append((g, len(actions), code, machine, payload))

        serial = r[_FS]
        machine = self._machines.get(serial)
        (machine or self._machine(serial)).feed_one(batch, i, r, emit)
        if actions:  # most records change nothing the segmenter dispatches
            self._apply(actions)

    def note_dropped(self, n: int, t_ns: int) -> None:
        """Samples were lost before the next batch: close open contacts as truncated.

        Args:
            n: how many samples the ring dropped.
            t_ns: when the loss was noticed (the footprints still end at their last
                contact sample: nothing is interpolated).
        """
        self.counts["dropped_samples"] += int(n)
        actions: list[tuple[int, int, int, _PenMachine, Any]] = []

        def emit(g: int, code: int, machine: _PenMachine, payload: Any) -> None:
            actions.append((g, len(actions), code, machine, payload))

        for m in self._machines.values():
            m.resync = m.state is not _OUT
            if m.state is _CONTACT:
                m._end_contact(0, emit, truncated=True)
                m.go("drop")
        self._apply(actions)

    def finish(self, t_ns: int) -> None:
        """End of take: close open contacts, bind waiting pens, commit everything held.

        Args:
            t_ns: time of the end of the take (sets ``take.duration`` if later).
        """
        actions: list[tuple[int, int, int, _PenMachine, Any]] = []

        def emit(g: int, code: int, machine: _PenMachine, payload: Any) -> None:
            actions.append((g, len(actions), code, machine, payload))

        for m in self._machines.values():
            if m.state is _CONTACT:
                m._end_contact(0, emit)
                m.go("finish")
        self._apply(actions)
        self._bind_at_finish()
        self._commit()
        self.take.duration = max(self.take.duration, self._seconds(int(t_ns)))

    def undo(self) -> Footprint | None:
        """Remove the most recent footprint (held or committed); None if there is none."""
        if self._pending:
            piece = self._pending.pop()
            for waiting in (self._first, self._second):
                if waiting.get(piece.serial) is piece:
                    del waiting[piece.serial]
            self.counts["undo_held"] += 1
            return piece.fp
        fp = self.take.remove_last()
        if fp is not None:
            self.counts["undo"] += 1
            self.dispatch_event("on_footprint_removed", fp)
        return fp

    def swap_feet(self) -> None:
        """Swap left and right: every binding, every footprint's foot, future automatic choices.

        Committed footprints are relabelled in place (no per-footprint event): the
        caller that asked for the swap refreshes its views.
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

    # -- the segmenter's own work (cross-pen, in time order) ---------------------------

    def _machine(self, serial: int) -> _PenMachine:
        m = self._machines.get(serial)
        if m is None:
            m = self._machines[serial] = _PenMachine(serial, self._cfg, self.counts, self.t0_ns)
            m.pen.foot = self.take.bindings.get(serial)
            if m.pen.foot is None and self.params.left_serial is not None:  # known before its first step
                m.pen.foot = self._oriented("left" if serial == self.params.left_serial else "right")
        return m

    def _apply(self, actions: list[tuple[int, int, int, _PenMachine, Any]]) -> None:
        for _g, _seq, code, m, payload in actions:
            if code == _A_DOWN:
                self._down(m, payload)
            elif code == _A_UP:
                self._up(m, payload)
            elif code == _A_CONFIRM:
                parked = self._parked.pop(m.serial, None)
                if parked:  # else nothing a commit depends on changed since _up's last one
                    for piece in parked:
                        self._to_history(piece)
                    self._commit()
            elif code == _A_ENTER:
                self.dispatch_event("on_pen_enter", m.pen)
            elif code == _A_LEAVE:
                self.dispatch_event("on_pen_leave", m.pen)
            elif code == _A_UNDO:
                self.undo()

    def _seconds(self, t_ns: int) -> float:
        return (t_ns - self.t0_ns) / 1e9

    def _down(self, m: _PenMachine, piece: _Piece) -> None:
        cpm = self._cfg.counts_per_mm
        if self.feet_mode == "serial":
            foot = self._foot_of(m.serial)
        else:
            foot = self._alternate_foot_of(m.serial, piece)
            m.pen.foot = foot
        start = self._seconds(piece.start_ns)
        piece.fp = Footprint(
            index=-1,
            foot=foot,
            start=start,
            end=start,
            x_mm=piece.ax / cpm,
            y_mm=piece.ay / cpm,
            heading_deg=piece.first_heading if piece.first_heading is not None else 0.0,
            serial=m.serial,
            slide=piece.slide,
            truncated=piece.truncated,
            jump=piece.jump,
        )
        self._seq += 1
        piece.seq = self._seq
        self._open[m.serial] = piece
        self.dispatch_event("on_foot_down", piece.fp)

    def _up(self, m: _PenMachine, piece: _Piece) -> None:
        fp = piece.fp
        assert fp is not None
        open_pieces = self._open
        if open_pieces.get(m.serial) is piece:
            del open_pieces[m.serial]
        fp.end = self._seconds(piece.end_ns)
        fp.truncated = piece.truncated
        m.close_piece(piece)
        fp.heading_deg = piece.own_heading if piece.own_heading is not None else self._fallback_heading(fp)
        self.dispatch_event("on_foot_up", fp)
        if piece.status == "confirmed":
            self._to_history(piece)
        elif piece.status == "pending":
            self._parked.setdefault(m.serial, []).append(piece)
        else:  # short: noise, with any earlier pieces of the same contact
            self._parked.pop(m.serial, None)
        self._commit()

    def _newest_first(self) -> Iterator[Footprint]:
        """Finished footprints (held, then committed), newest start first."""
        for piece in reversed(self._pending):
            assert piece.fp is not None
            yield piece.fp
        yield from reversed(self.take.footprints)

    def _fallback_heading(self, fp: Footprint) -> float:
        """Direction of travel (docs/segmentation.md section 6) for a footprint without a heading of its own."""
        same = other = None
        by_serial = self.feet_mode == "serial"  # else the same foot (alternate: a pen is no foot)
        for h in self._newest_first():
            if h.start > fp.start:
                continue
            if (h.serial == fp.serial) if by_serial else (h.foot == fp.foot):
                same = same or h
            else:
                other = other or h
            if same is not None and other is not None:
                break
        for prev in (same, other):
            if prev is not None:
                heading = travel_heading((prev.x_mm, prev.y_mm), (fp.x_mm, fp.y_mm))
                if heading is not None:
                    self.counts["heading_travel"] += 1
                    return heading
        self.counts["heading_default"] += 1
        return same.heading_deg if same is not None else 0.0

    def _to_history(self, piece: _Piece) -> None:
        pending = self._pending
        last = pending[-1] if pending else None
        if last is None or (last.start_ns, last.seq) <= (piece.start_ns, piece.seq):
            pending.append(piece)  # the usual case, where insort would put it too: at the end
        else:
            bisect.insort(pending, piece, key=lambda p: (p.start_ns, p.seq))
        if self.feet_mode is None:
            self._decide_feet(piece)
        if self.feet_mode == "serial":
            if piece.serial not in self.take.bindings:
                self._bind(piece)
        elif not self._alternate_bound:
            self._bind_alternate(final=False)

    # -- alternate feet (module docstring, penwalk.binding) ------------------------------

    def _alternate_foot_of(self, serial: int, piece: _Piece) -> Foot:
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

    def _decide_feet(self, piece: _Piece | None) -> None:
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

    def _bind(self, piece: _Piece) -> None:
        """Bind the pen of a finished footprint, or let it wait (module docstring)."""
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
        return "left" if latest["left"] <= latest["right"] else "right"

    def _step(self, piece: _Piece) -> FirstStep:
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
        n = 0
        for piece in pending:
            if (by_serial and piece.serial not in bindings) or (limit is not None and piece.start_ns > limit):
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
            self.dispatch_event("on_footprint", fp)


def segment_array(samples: np.ndarray, take: Take, params: SegmenterParams | None = None, t0_ns: int = 0) -> Take:
    """Segment a whole sample array into ``take`` in one go (feed + finish); returns it.

    >>> from penwalk import SAMPLE_DTYPE, Take
    >>> import numpy as np
    >>> len(segment_array(np.zeros(0, SAMPLE_DTYPE), Take.new()).footprints)
    0
    """
    seg = Segmenter(take, params, t0_ns)
    seg.feed(samples)
    last = int(samples["t_ns"][-1]) if len(samples) else t0_ns
    seg.finish(last)
    return take
