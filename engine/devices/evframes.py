"""Kernel input frames to penwalk samples: the one state machine of every evdev route.

>>> from penwalk.devices import evcodes as ec
>>> from penwalk.formats.evemu import AbsAxis, DeviceDescription
>>> from penwalk.devices.evframes import FrameDecoder
>>> touch = DeviceDescription("Touch screen", properties=frozenset({ec.INPUT_PROP_DIRECT}),
...     codes={ec.EV_KEY: frozenset({ec.BTN_TOUCH})},
...     absinfo={ec.ABS_MT_SLOT: AbsAxis(0, 9), ec.ABS_MT_TRACKING_ID: AbsAxis(-1, 65535),
...              ec.ABS_MT_POSITION_X: AbsAxis(0, 4095, resolution=10),
...              ec.ABS_MT_POSITION_Y: AbsAxis(0, 2303, resolution=10)})
>>> A, SYN = ec.EV_ABS, (0, ec.EV_SYN, ec.SYN_REPORT, 0)
>>> records = FrameDecoder(touch).feed([(0, A, ec.ABS_MT_TRACKING_ID, 7), (0, A, ec.ABS_MT_POSITION_X, 1500), SYN])
>>> [(int(r["kind"]), int(r["x"])) for r in records]   # ENTER, then a sample in 1/100 mm
[(1, 0), (3, 15000)]

Live evdev, evemu and libinput record replays feed it alike; its rules (state between
frames, units, pens, multi-touch, SYN_DROPPED) are docs/evdev.md.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Final

import numpy as np

from .._dtypes import SAMPLE_DTYPE, Button, Flag, Kind, ToolClass
from ..errors import PenwalkError
from ..formats.evemu import AbsAxis, DeviceDescription
from ..tablets import MAX_AREA_MM as TABLET_MAX_AREA_MM
from ..tablets import TabletSpec
from ..tablets.sizes import device_size_mm
from . import evcodes as ec

COUNTS_PER_MM: Final = 100
"""Sample x / y units: hundredths of a millimetre (the Intuos' own, so nothing downstream changes)."""

PRESSURE_MAX: Final = 1023
"""Sample pressure full scale (``SegmenterParams.pressure_max``'s default)."""

ASSUMED_WIDTH_MM: Final = 300.0
"""Width assumed for a device whose position axes report no resolution."""

MAX_AREA_MM: Final = TABLET_MAX_AREA_MM
"""The longest side a device's area may have (``_Scale``)."""

UNITS_FROM: Final = "millimetres from"
MEASURED_UNITS: Final = f"{UNITS_FROM} the axes' resolution"
"""How a take's ``tablet.source`` begins when the device's own resolution gave the millimetres."""

TILT_FULL_SCALE_DEG: Final = 64.0
"""The tilt at either end of a tilt axis without a usable resolution (libinput's WACOM_MAX_DEGREES)."""

MAX_OUTSIDE_MM: Final = 10_000
"""How far beyond its area a position is kept (``_Scale``): far more than any device strays."""

PEN_TOOLS: Final[dict[int, tuple[ToolClass, Kind]]] = {
    ec.BTN_TOOL_PEN: (ToolClass.PEN, Kind.PEN),
    ec.BTN_TOOL_RUBBER: (ToolClass.ERASER, Kind.PEN),
    ec.BTN_TOOL_BRUSH: (ToolClass.BRUSH, Kind.PEN),
    ec.BTN_TOOL_PENCIL: (ToolClass.PENCIL, Kind.PEN),
    ec.BTN_TOOL_AIRBRUSH: (ToolClass.AIRBRUSH, Kind.PEN),
    ec.BTN_TOOL_MOUSE: (ToolClass.MOUSE2D, Kind.MOUSE),
    ec.BTN_TOOL_LENS: (ToolClass.LENS, Kind.LENS),
}
"""Tablet tools: the class and record kind of each ``BTN_TOOL_*`` key."""

_PEN_BUTTONS: Final = ((ec.BTN_STYLUS, Button.LOWER), (ec.BTN_STYLUS2, Button.UPPER))
_PUCK_BUTTONS: Final = ((ec.BTN_LEFT, Button.LEFT), (ec.BTN_MIDDLE, Button.MIDDLE), (ec.BTN_RIGHT, Button.RIGHT),
                        (ec.BTN_EXTRA, Button.EXTRA), (ec.BTN_SIDE, Button.SIDE))  # fmt: skip
_MT_FIRST, _MT_LAST = ec.ABS_MT_TOUCH_MAJOR, ec.ABS_MT_DISTANCE  # per-slot axes
_I16 = 32767


class UnsupportedDeviceError(PenwalkError, ValueError):
    """An input device (or capture of one) that is not a pen tablet, touch screen or touchpad."""

    exit_status = 2
    hint = ("penwalk reads pen tablets, touch screens and touchpads (absolute positions with a pen tool, "
            "BTN_TOUCH or multi-touch): record one of those; `penwalk devices` lists them")


MAX_FINGERS: Final = 2
"""Touch contacts that may be feet at once: a contact that starts while this many are down is ignored."""

PROTOCOLS: Final = ("tablet", "mt-b", "mt-a", "single-touch")
"""How a device reports contacts (``device_protocol``)."""


def device_protocol(desc: DeviceDescription) -> tuple[str, str] | None:
    """``(kind, protocol)`` of a device penwalk can read, or None (``unsupported_reason`` says why).

    kind: ``"pen"``, ``"touchscreen"`` (INPUT_PROP_DIRECT, Documentation/input/event-codes.rst,
    "Device properties") or ``"touchpad"``.  protocol, the first that applies:

    * ``tablet``: a ``BTN_TOOL_*`` tablet tool (event-codes.rst, EV_KEY: "BTN_TOOL_<name>")
      with ABS_X/ABS_Y;
    * ``mt-b``: multi-touch slots (Documentation/input/multi-touch-protocol.rst, type B:
      ABS_MT_SLOT, ABS_MT_TRACKING_ID, ABS_MT_POSITION_X/Y);
    * ``mt-a``: multi-touch positions without slots (type A: contacts separated by SYN_MT_REPORT);
    * ``tablet`` again for a pen without tool keys: BTN_TOUCH and ABS_X/ABS_Y with a pressure
      axis, tilt or stylus buttons and no BTN_TOOL_FINGER (hid-generic tablets; udev's
      input_id builtin also calls a BTN_STYLUS device a tablet);
    * ``single-touch``: BTN_TOUCH or BTN_TOOL_FINGER with ABS_X/ABS_Y (touch screens and
      touchpads without multi-touch).
    """
    abs_codes = desc.codes.get(ec.EV_ABS, frozenset())
    keys = desc.codes.get(ec.EV_KEY, frozenset())
    xy = {ec.ABS_X, ec.ABS_Y} <= abs_codes
    place = "touchscreen" if ec.INPUT_PROP_DIRECT in desc.properties else "touchpad"
    if keys & PEN_TOOLS.keys() and xy:
        return "pen", "tablet"
    if {ec.ABS_MT_POSITION_X, ec.ABS_MT_POSITION_Y} <= abs_codes:
        if {ec.ABS_MT_SLOT, ec.ABS_MT_TRACKING_ID} <= abs_codes:
            return place, "mt-b"
        if ec.ABS_MT_SLOT not in abs_codes:
            return place, "mt-a"
    if xy and ec.BTN_TOUCH in keys and ec.BTN_TOOL_FINGER not in keys and (
            keys & {ec.BTN_STYLUS, ec.BTN_STYLUS2} or abs_codes & {ec.ABS_PRESSURE, ec.ABS_TILT_X}):
        return "pen", "tablet"
    if xy and keys & {ec.BTN_TOUCH, ec.BTN_TOOL_FINGER}:
        return place, "single-touch"
    return None


def device_kind(desc: DeviceDescription) -> str | None:
    """``"pen"``, ``"touchscreen"``, ``"touchpad"``, or None for a device penwalk cannot use."""
    found = device_protocol(desc)
    return found[0] if found is not None else None


def unsupported_reason(desc: DeviceDescription) -> str:
    """What a device ``device_protocol`` refuses lacks, in one line."""
    abs_codes = desc.codes.get(ec.EV_ABS, frozenset())
    keys = desc.codes.get(ec.EV_KEY, frozenset())
    if {ec.ABS_MT_POSITION_X, ec.ABS_MT_POSITION_Y} <= abs_codes:
        lack = "ABS_MT_TRACKING_ID beside its ABS_MT_SLOT (multi-touch protocol type B)"
    elif not abs_codes & {ec.ABS_X, ec.ABS_Y}:
        what = ("a mouse" if desc.codes.get(ec.EV_REL) else
                "a keyboard or button pad" if keys else "a device without positions")
        lack = f"no absolute position axes (ABS_X/ABS_Y or ABS_MT_POSITION_X/Y): {what}"
    elif not {ec.ABS_X, ec.ABS_Y} <= abs_codes:
        lack = "only one of ABS_X and ABS_Y"
    else:
        lack = ("absolute axes but no pen tool (BTN_TOOL_PEN ...), BTN_TOUCH or BTN_TOOL_FINGER: "
                "a joystick or a pad without a touch surface")
    return f"{desc.name!r} is not a pen tablet, touch screen or touchpad: it has {lack}"


class _Scale:
    """Device units of one position axis to hundredths of a millimetre, in exact integer arithmetic.

    The area is the axis's range, from its minimum, unless the range is longer than
    ``MAX_AREA_MM``: no tablet or screen is, and such a range (``-2**31 .. 2**31 - 1``,
    what virtual and generic devices declare for "any value") says nothing of the
    area.  The area is then ``MAX_AREA_MM`` long from the value nearest 0 in the range
    (where such devices' positions start).  A position beyond the area by more than
    ``MAX_OUTSIDE_MM`` is held there, so every sample fits its 32-bit field and every
    footprint a take's limits (``penwalk.formats.jsonfile.MAX_POSITION_MM``).
    """

    def __init__(self, desc: DeviceDescription, code: int, reference: int) -> None:
        axis = desc.absinfo[code]
        span = max(axis.maximum - axis.minimum, 1)
        self.assumed = False
        self.source = "the axes' resolution"  # MEASURED_UNITS
        size = device_size_mm(desc.vendor, desc.product) if axis.resolution <= 0 else None
        if axis.resolution > 0:  # units per mm (event-codes.rst, ABS_X/ABS_Y resolution)
            self.num, self.den = COUNTS_PER_MM, axis.resolution
        elif size is not None:  # the model's real size spans the axis's range
            extent_mm = size[0] if code == reference else size[1]
            self.num, self.den = round(COUNTS_PER_MM * extent_mm * 1000), span * 1000
            self.source = size[2]
        else:  # unknown: the reference (x) axis is ASSUMED_WIDTH_MM wide, units square
            ref = desc.absinfo[reference]
            self.num, self.den = round(COUNTS_PER_MM * ASSUMED_WIDTH_MM), max(ref.maximum - ref.minimum, 1)
            self.assumed = True
        limit = MAX_AREA_MM * COUNTS_PER_MM
        if span * self.num // self.den <= limit:
            self.minimum, self.counts = axis.minimum, max(span * self.num // self.den, 1)
        else:
            window = limit * self.den // self.num  # device units of MAX_AREA_MM
            self.minimum = max(axis.minimum, min(0, axis.maximum - window))
            self.counts = limit
        self._lo = -MAX_OUTSIDE_MM * COUNTS_PER_MM
        self._hi = self.counts + MAX_OUTSIDE_MM * COUNTS_PER_MM

    def __call__(self, value: int) -> int:
        return _clamp((value - self.minimum) * self.num // self.den, self._lo, self._hi)

    def describe(self) -> str:
        """How device units became millimetres, in one line (what ``replay``, ``decode`` and ``export`` note)."""
        per_mm = self.den / self.num * COUNTS_PER_MM
        if self.assumed:
            return (f"no resolution and an unknown model: device counts at an assumed {per_mm:g} per mm "
                    f"(the x axis taken as {ASSUMED_WIDTH_MM:g} mm wide); distances are not true millimetres")
        return f"{UNITS_FROM} {self.source} ({per_mm:g} device units per mm)"


class _Slot:
    __slots__ = ("values", "serial", "new", "ignored", "live")

    def __init__(self) -> None:
        self.values: dict[int, int] = {}
        self.serial: int | None = None  # the live contact's serial, None without a contact (or ignored)
        self.new = False  # its contact started in this frame
        self.ignored = False  # its contact started while MAX_FINGERS were down: no records, ever
        self.live = False  # a contact is there (fed or ignored)


class _Tilt:
    """A tilt axis to degrees as libinput reads it (``adjust_tilt`` in libinput's src/evdev-tablet.c).

    With a resolution (units per radian, event-codes.rst) and a range across 0, the
    value over the resolution; otherwise the range's midpoint is upright and its ends
    are ±64° ("Wacom supports physical [-64, 64] degrees, so map to that by default").
    So a 0..127 axis and a −64..63 one give the same degrees.
    """

    __slots__ = ("minimum", "span", "per_radian")

    def __init__(self, axis: AbsAxis | None) -> None:
        self.minimum = axis.minimum if axis is not None else 0
        self.span = max(axis.maximum - axis.minimum, 1) if axis is not None else 1
        centred = axis is not None and axis.resolution > 0 and axis.minimum < 0 < axis.maximum
        self.per_radian = float(axis.resolution) if centred and axis is not None else 0.0

    def __call__(self, value: int) -> int:
        if self.per_radian:
            degrees = math.degrees(value / self.per_radian)
        else:
            degrees = ((value - self.minimum) / self.span * 2.0 - 1.0) * TILT_FULL_SCALE_DEG
        return _clamp(round(degrees), -_I16, _I16)


class FrameDecoder:
    """Turns one device's events into sample records, a ``SYN_REPORT`` frame at a time.

    Args:
        desc: the device (from its evemu header or the open device).

    Attributes:
        kind: ``device_kind(desc)``.
        protocol: how it reports contacts (``device_protocol``).
        spec: the tablet geometry the take records (``tablet_spec``).
        units: how positions became millimetres, in words (for the summary).
        stats: counters: events, frames, records, syn_dropped, contacts, ignored_contacts.

    Raises:
        UnsupportedDeviceError: ``desc`` is not a pen tablet, touch screen or touchpad
            (the message says what it lacks).
    """

    def __init__(self, desc: DeviceDescription) -> None:
        found = device_protocol(desc)
        if found is None:
            raise UnsupportedDeviceError(unsupported_reason(desc))
        self.desc = desc
        self.kind, self.protocol = found
        self.pen = self.protocol == "tablet"
        mt = self.protocol in ("mt-a", "mt-b")
        xc, yc = (ec.ABS_MT_POSITION_X, ec.ABS_MT_POSITION_Y) if mt else (ec.ABS_X, ec.ABS_Y)
        self._xc, self._yc = xc, yc
        self._sx, self._sy = _Scale(desc, xc, xc), _Scale(desc, yc, xc)
        self.units = self._sx.describe()
        self.spec = tablet_spec(desc, self.kind, self._sx.counts, self._sy.counts, self.units)
        info = desc.absinfo
        self._pressure = ec.ABS_MT_PRESSURE if mt else ec.ABS_PRESSURE
        p = info.get(self._pressure)
        self._p_min, self._p_span = (p.minimum, max(p.maximum - p.minimum, 1)) if p is not None else (0, 0)
        self._tilt_x, self._tilt_y = _Tilt(info.get(ec.ABS_TILT_X)), _Tilt(info.get(ec.ABS_TILT_Y))
        self._has_misc = ec.ABS_MISC in info
        keys = desc.codes.get(ec.EV_KEY, frozenset())
        # A pen without tool keys (hid-generic) is the pen, in range from its first frame.
        self._implicit_tool = self.pen and not keys & PEN_TOOLS.keys()
        # Single touch: the kernel's touch state is BTN_TOUCH, else BTN_TOOL_FINGER (event-codes.rst).
        self._touch_key = ec.BTN_TOUCH if ec.BTN_TOUCH in keys else ec.BTN_TOOL_FINGER
        self.keys: dict[int, int] = {}
        # Every axis starts at the value nearest 0 in its range, until the device sends one.
        self.abs: dict[int, int] = {c: min(max(0, a.minimum), a.maximum) for c, a in info.items()}
        self.serial = 0  # the latest MSC_SERIAL (0: none sent)
        self.in_range: dict[int, int] = {}  # pen serial -> its BTN_TOOL_* code
        self.slots: dict[int, _Slot] = {}
        self.slot = 0
        self.dropping = False
        self.stats = {"events": 0, "frames": 0, "records": 0, "syn_dropped": 0, "contacts": 0,
                      "ignored_contacts": 0}  # fmt: skip
        self._frame_keys: dict[int, int] = {}
        self._frame_serial: int | None = None
        self._ended: list[tuple[int, int]] = []  # (serial, slot) of contacts lifted in this frame
        self._packet: dict[int, int] = {}  # type A: the contact packet being read
        self._packets: list[dict[int, int]] = []  # type A: this frame's contact packets
        self._mt_reports = 0  # type A: SYN_MT_REPORTs in this frame
        self._out: list[tuple[int, ...]] = []

    # -- events -------------------------------------------------------------------------

    def feed(self, events: Iterable[tuple[int, int, int, int]]) -> np.ndarray:
        """Feed ``(t_ns, type, code, value)`` events; the records of the frames they complete.

        A frame cut by the end of ``events`` is kept and completed by the next call.
        """
        out = self._out
        n = 0
        type_a = self.protocol == "mt-a"
        for t_ns, ev_type, code, value in events:
            n += 1
            if ev_type == ec.EV_SYN:
                if code == ec.SYN_REPORT:
                    if self.dropping:
                        self.dropping = False  # the kernel's rule: ignore up to and including this SYN_REPORT
                        self._clear_frame()
                    else:
                        self._frame(t_ns)
                elif code == ec.SYN_DROPPED:
                    self._dropped(t_ns)
                elif code == ec.SYN_MT_REPORT and type_a and not self.dropping:
                    self._mt_reports += 1
                    if self._packet:
                        self._packets.append(self._packet)
                        self._packet = {}
            elif self.dropping:
                continue
            elif ev_type == ec.EV_ABS:
                if code == ec.ABS_MT_SLOT:
                    self.slot = value
                elif _MT_FIRST <= code <= _MT_LAST:
                    if type_a:
                        self._packet[code] = value
                    else:
                        self._mt(code, value)
                else:
                    self.abs[code] = value
            elif ev_type == ec.EV_KEY:
                self.keys[code] = value
                self._frame_keys[code] = value
            elif ev_type == ec.EV_MSC and code == ec.MSC_SERIAL:
                self._frame_serial = value & 0xFFFFFFFF
        self.stats["events"] += n
        if not out:
            return np.zeros(0, SAMPLE_DTYPE)
        self._out = []
        self.stats["records"] += len(out)
        return np.array(out, SAMPLE_DTYPE)

    def _mt(self, code: int, value: int) -> None:
        """A type-B slot's event (multi-touch-protocol.rst: a tracking id >= 0 starts a contact, -1 ends it)."""
        slot = self.slots.get(self.slot)
        if slot is None:
            slot = self.slots[self.slot] = _Slot()
        if code == ec.ABS_MT_TRACKING_ID:
            if slot.live:  # -1 lifts; a new id in a busy slot ends the old contact too
                self._end(slot, self.slot)
            if value >= 0:
                slot.live = slot.new = True
        else:
            slot.values[code] = value  # kept across contacts: the kernel filters per slot

    def _end(self, slot: _Slot, index: int) -> None:
        if slot.serial is not None:
            self._ended.append((slot.serial, index))
        slot.serial = None
        slot.live = slot.new = slot.ignored = False

    def _clear_frame(self) -> None:
        self._frame_keys.clear()
        self._frame_serial = None
        self._ended.clear()
        self._packet = {}
        self._packets = []
        self._mt_reports = 0

    def _dropped(self, t_ns: int) -> None:
        """SYN_DROPPED: every tool leaves now; ignore events up to the next SYN_REPORT."""
        self.stats["syn_dropped"] += 1
        self.dropping = True
        self._clear_frame()
        # Exits made up here (Flag.IMPLICIT): nothing says when these contacts ended.
        for serial in list(self.in_range):
            self._out.append(_identity(t_ns, serial, 0, 0, Kind.EXIT, ToolClass.NONE, 0, Flag.IMPLICIT))
        self.in_range.clear()
        for index, slot in sorted(self.slots.items()):
            if slot.serial is not None:
                self._out.append(_identity(t_ns, slot.serial, 0, index, Kind.EXIT, ToolClass.NONE, 0, Flag.IMPLICIT))
            slot.serial = None
            slot.live = slot.new = slot.ignored = False

    # -- frames -------------------------------------------------------------------------

    def _frame(self, t_ns: int) -> None:
        self.stats["frames"] += 1
        if self.pen:
            self._pen_frame(t_ns)
        else:
            if self.protocol == "mt-a":
                self._match_packets()
            elif self.protocol == "single-touch":
                self._single_touch()
            self._touch_frame(t_ns)
        self._clear_frame()

    def _pen_frame(self, t_ns: int) -> None:
        out, keys = self._out, self.keys
        if self._frame_serial is not None:
            self.serial = self._frame_serial
        serial = self.serial
        active = None
        for code, value in self._frame_keys.items():
            if code in PEN_TOOLS:
                if value == 0:  # this frame's tool leaves (the other tool of a dual track stays)
                    tool = serial or code
                    if self.in_range.pop(tool, None) is not None:
                        out.append(_identity(t_ns, tool, self._tool_id(), 0, Kind.EXIT, PEN_TOOLS[code][0], 0))
                elif active is None:
                    active = code
        if active is None:
            active = next((c for c in PEN_TOOLS if keys.get(c)), None)
            if active is None:
                if not self._implicit_tool:
                    return
                active = ec.BTN_TOOL_PEN
        tool = serial or active
        tool_class, kind = PEN_TOOLS[active]
        tool_id = self._tool_id()
        if self.in_range.get(tool) != active:
            if tool in self.in_range:  # the same serial with another tool (the pen turned round)
                out.append(_identity(t_ns, tool, tool_id, 0, Kind.EXIT, tool_class, 0))
            self.in_range[tool] = active
            out.append(_identity(t_ns, tool, tool_id, 0, Kind.ENTER, tool_class, 1))
        a = self.abs
        touching = bool(keys.get(ec.BTN_TOUCH))
        flags = Flag.TOUCH if touching else 0
        if self._p_span:  # docs/segmentation.md section 3: the pressure thresholds decide
            pressure = _clamp((a[self._pressure] - self._p_min) * PRESSURE_MAX // self._p_span, 0, PRESSURE_MAX)
        else:  # no pressure axis: BTN_TOUCH is the contact (event-codes.rst, EV_KEY: BTN_TOUCH)
            pressure = PRESSURE_MAX if touching else 0
            flags |= Flag.CONTACT_BY_TOUCH
        buttons = 0
        for code, bit in _PEN_BUTTONS if kind == Kind.PEN else _PUCK_BUTTONS:
            if keys.get(code):
                buttons |= bit
        out.append((
            t_ns, tool, tool_id, self._sx(a[ec.ABS_X]), self._sy(a[ec.ABS_Y]), pressure,
            self._tilt_x(a[ec.ABS_TILT_X]) if ec.ABS_TILT_X in a else 0,
            self._tilt_y(a[ec.ABS_TILT_Y]) if ec.ABS_TILT_Y in a else 0,
            _clamp(a.get(ec.ABS_WHEEL, 0), -_I16, _I16), _clamp(a.get(ec.ABS_Z, 0), -_I16, _I16),
            buttons, 0, kind, tool_class, _clamp(a.get(ec.ABS_DISTANCE, 0), 0, 255), 1, flags,
        ))  # fmt: skip

    def _tool_id(self) -> int:
        return self.abs[ec.ABS_MISC] & 0xFFFFFFFF if self._has_misc else 0

    def _single_touch(self) -> None:
        """A touch screen or touchpad without multi-touch: one contact while its touch key is down."""
        slot = self.slots.get(0)
        if slot is None:
            slot = self.slots[0] = _Slot()
        touching = bool(self.keys.get(self._touch_key))
        if slot.live and not touching:
            self._end(slot, 0)
        elif touching and not slot.live:
            slot.live = slot.new = True
        if slot.live:
            a = self.abs
            slot.values = {self._xc: a[self._xc], self._yc: a[self._yc]}
            if self._pressure in a:
                slot.values[self._pressure] = a[self._pressure]

    def _match_packets(self) -> None:
        """Type A: this frame's contact packets matched to the live contacts by nearest position.

        multi-touch-protocol.rst, "Protocol Example A": every frame carries the raw data of
        all present contacts, a lifted contact is missing from the next frame, and the
        last one lifted leaves an empty frame (a lone SYN_MT_REPORT, or BTN_TOUCH 0 /
        ABS_PRESSURE with no packet).  A frame without a packet that says neither changes
        nothing.  A packet with ABS_MT_TRACKING_ID is matched by it; the others pair with
        the nearest live contact first, as the kernel's in-kernel tracking of anonymous
        contacts does (input_mt_assign_slots, "Finger Tracking"); the rest start contacts.
        """
        if self._packet:  # the last SYN_MT_REPORT may be omitted with BTN_TOUCH / ABS_PRESSURE
            self._packets.append(self._packet)
            self._packet = {}
        packets = self._packets
        lifted = self._mt_reports > 0 or self._frame_keys.get(ec.BTN_TOUCH) == 0 or (
            ec.BTN_TOUCH in self.keys and not self.keys[ec.BTN_TOUCH])
        if not packets and not lifted:
            return
        xc, yc = self._xc, self._yc
        live = {i: s for i, s in self.slots.items() if s.live}
        pairs: list[tuple[int, int, int]] = []  # (distance², slot, packet)
        for j, packet in enumerate(packets):
            pid = packet.get(ec.ABS_MT_TRACKING_ID)
            for i, slot in live.items():
                if pid is not None:
                    if slot.values.get(ec.ABS_MT_TRACKING_ID) == pid:
                        pairs.append((-1, i, j))
                    continue
                dx = packet.get(xc, 0) - slot.values.get(xc, 0)
                dy = packet.get(yc, 0) - slot.values.get(yc, 0)
                pairs.append((dx * dx + dy * dy, i, j))
        pairs.sort()
        matched: dict[int, int] = {}  # packet -> slot
        for _, i, j in pairs:
            if j not in matched and i not in matched.values():
                matched[j] = i
        kept = set(matched.values())
        for i, slot in live.items():
            if i not in kept:
                self._end(slot, i)
        for j, packet in enumerate(packets):
            index = matched.get(j)
            if index is None:  # a new contact, in the lowest free slot
                index = next(k for k in range(len(self.slots) + 1) if not self.slots.get(k, _FREE).live)
                slot = self.slots.setdefault(index, _Slot())
                slot.live = slot.new = True
            self.slots[index].values = packet

    def _touch_frame(self, t_ns: int) -> None:
        """Records of the frame's contacts: fingers are in contact while the kernel says so.

        docs/segmentation.md section 3: a finger's contact is its tracking id (type B), its
        packet (type A) or its touch key (single touch), never a pressure threshold; the
        records say so with ``Flag.CONTACT_BY_TOUCH``.  Pressure is data.  A contact that
        starts while ``MAX_FINGERS`` are down is ignored for its whole life (counted).
        """
        out = self._out
        for serial, index in self._ended:
            out.append(_identity(t_ns, serial, 0, index, Kind.EXIT, ToolClass.NONE, 0))
        feet = sum(1 for s in self.slots.values() if s.serial is not None)
        sx, sy, pcode, xc, yc = self._sx, self._sy, self._pressure, self._xc, self._yc
        for index in sorted(self.slots):
            slot = self.slots[index]
            if slot.new:
                slot.new = False
                if feet >= MAX_FINGERS:
                    slot.ignored = True
                    self.stats["ignored_contacts"] += 1
                else:
                    feet += 1
                    self.stats["contacts"] += 1
                    slot.serial = self.stats["contacts"]
                    out.append(_identity(t_ns, slot.serial, 0, index, Kind.ENTER, ToolClass.NONE, 1))
            if slot.serial is None:
                continue
            v = slot.values
            # multi-touch-protocol.rst, ABS_MT_DISTANCE: zero is touching, above zero hovering;
            # a tracked contact with a zero ABS_MT_TOUCH_MAJOR is not on the surface either.
            touching = v.get(ec.ABS_MT_TOUCH_MAJOR, 1) != 0 and v.get(ec.ABS_MT_DISTANCE, 0) <= 0
            if self._p_span:
                pressure = _clamp((v.get(pcode, self._p_min) - self._p_min) * PRESSURE_MAX // self._p_span,
                                  0, PRESSURE_MAX)
            else:
                pressure = PRESSURE_MAX if touching else 0
            flags = Flag.CONTACT_BY_TOUCH | (Flag.TOUCH if touching else 0)
            out.append((t_ns, slot.serial, 0, sx(v.get(xc, sx.minimum)), sy(v.get(yc, sy.minimum)), pressure,
                        0, 0, 0, 0, 0, index & 0xFF, Kind.PEN, ToolClass.NONE, 0, 1, flags))  # fmt: skip

    # -- resynchronisation --------------------------------------------------------------

    def resync_events(self, keys_down: Iterable[int], abs_values: dict[int, int]) -> list[tuple[int, int, int]]:
        """The ``(type, code, value)`` events that bring the kept state to the device's re-read state.

        The live source calls this after a SYN_DROPPED with the device's pressed keys and
        axis values, feeds the events (and a SYN_REPORT) like any others and writes them to
        the capture.  Per-slot multi-touch axes are left out (see the module docstring).

        Args:
            keys_down: the EV_KEY codes pressed now.
            abs_values: axis code -> its value now.
        """
        events: list[tuple[int, int, int]] = []
        down = set(keys_down)
        for code in sorted(self.desc.codes.get(ec.EV_KEY, ())):
            want = 1 if code in down else 0
            if self.keys.get(code, 0) != want:
                events.append((ec.EV_KEY, code, want))
        for code, value in sorted(abs_values.items()):
            if code == ec.ABS_MT_SLOT:
                if value != self.slot:
                    events.append((ec.EV_ABS, code, value))
            elif not _MT_FIRST <= code <= _MT_LAST and self.abs.get(code) != value:
                events.append((ec.EV_ABS, code, value))
        return events


_FREE: Final = _Slot()  # a slot without a contact (type A looks for one)


def _clamp(v: int, lo: int, hi: int) -> int:
    return lo if v < lo else hi if v > hi else v


def _identity(t_ns: int, serial: int, tool_id: int, channel: int, kind: Kind, tool_class: ToolClass,
              proximity: int, flags: int = 0) -> tuple[int, ...]:
    """An ENTER or EXIT record: the tool's identity only (as the Intuos decoder's)."""
    return (t_ns, serial, tool_id, 0, 0, 0, 0, 0, 0, 0, 0, channel & 0xFF, kind, tool_class, 0, proximity, flags)


def tablet_spec(desc: DeviceDescription, kind: str, x_counts: int, y_counts: int,
                units: str = MEASURED_UNITS) -> TabletSpec:
    """The geometry a take records for an evdev device (sample units: ``COUNTS_PER_MM``; ``source``: ``units``)."""
    distance = desc.absinfo.get(ec.ABS_DISTANCE)
    return TabletSpec(
        model=f"evdev {desc.vendor:04x}:{desc.product:04x}",
        name=desc.name,
        vendor_id=desc.vendor,
        product_id=desc.product,
        family=f"evdev-{kind}",
        report_id=0,
        report_length=0,
        counts_per_mm=COUNTS_PER_MM,
        x_max=x_counts,
        y_max=y_counts,
        pressure_max=PRESSURE_MAX,
        distance_max=min(distance.maximum, 255) if distance is not None else 0,
        dual_track=False,
        init_features=(),
        source=units,
    )
