"""Pure-Python reference decoder for Wacom Intuos / Intuos2 reports (docs/protocol.md).

>>> from penwalk.devices.decode import ReferenceDecoder
>>> dec = ReferenceDecoder()
>>> enter = dec.decode(bytes.fromhex("02c28521234567800000"), t_ns=0)
>>> hex(int(enter["serial"][0])), hex(int(enter["tool_id"][0]))
('0x12345678', '0x852')
>>> pen = dec.decode(bytes.fromhex("02e027b01fb880166300"), t_ns=5_000_000)
>>> [int(pen[f][0]) for f in ("x", "y", "pressure", "tilt_x", "tilt_y")]
[10160, 8120, 512, -20, 35]

The readable specification of the decoder: ``ext/`` produces bit-identical records
(``tests/test_decoder.py``).  One report in, zero to two ``SAMPLE_DTYPE`` records out, malformed
input counted per cause (``stats``); per-channel state: docs/protocol.md section 7.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Final

import numpy as np

from .._dtypes import DECODER_COUNTERS, SAMPLE_DTYPE, Button, Flag, Kind, ToolClass

REPORT_ID_BOOT_MOUSE: Final = 0x01
REPORT_ID_TOOL: Final = 0x02
REPORT_ID_CURRENT_TOOL: Final = 0x05  # feature report: GET_FEATURE 5 recovery reply
TOOL_REPORT_LENGTH: Final = 10
BOOT_MOUSE_REPORT_LENGTH: Final = 5
FEATURE5_LENGTH: Final = 9
TOUCH_PRESSURE: Final = 10  # kernel BTN_TOUCH threshold: pressure > 10

# docs/protocol.md section 5, exact matches first (the order matters: 0x09C has bit 3 set).
_EXACT_TOOL_CLASS: Final = {
    0x007: ToolClass.MOUSE2D,
    0x094: ToolClass.MOUSE4D,
    0x09C: ToolClass.MOUSE4D,
    0x096: ToolClass.LENS,
    0x812: ToolClass.PENCIL,
    0x012: ToolClass.PENCIL,
    0x832: ToolClass.BRUSH,
    0x032: ToolClass.BRUSH,
    0x912: ToolClass.AIRBRUSH,
    0xD12: ToolClass.AIRBRUSH,
    0x112: ToolClass.AIRBRUSH,
}
# Every other id in the docs/protocol.md table; anything else is flagged UNKNOWN_TOOL.
_KNOWN_PEN_IDS: Final = frozenset(
    {0x822, 0x82A, 0x852, 0x85A, 0x842, 0x84A, 0x022, 0x91A, 0xD1A, 0x0FA}
)


def classify_tool(tool_id: int) -> tuple[ToolClass, bool]:
    """Class of a tool id by the kernel's rule, and whether the id is a known one.

    Args:
        tool_id: the enter packet's tool id.

    Returns:
        ``(tool_class, known)``; unknown ids are pen or eraser by bit 3.
    """
    exact = _EXACT_TOOL_CLASS.get(tool_id)
    if exact is not None:
        return exact, True
    cls = ToolClass.ERASER if tool_id & 0x008 else ToolClass.PEN
    return cls, tool_id in _KNOWN_PEN_IDS


def parse_enter(d: bytes) -> tuple[int, int]:
    """Tool id and serial of an enter packet or GET_FEATURE 5 reply (docs/protocol.md 4.1)."""
    tool_id = (d[2] << 4) | (d[3] >> 4) | ((d[7] & 0x0F) << 16) | ((d[8] & 0xF0) << 8)
    serial = ((d[3] & 0x0F) << 28) | (d[4] << 20) | (d[5] << 12) | (d[6] << 4) | (d[7] >> 4)
    return tool_id, serial


class _Slot:
    """The tool currently on one dual-track channel."""

    __slots__ = ("serial", "tool_id", "tool_class", "tool_flags")

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.serial = 0
        self.tool_id = 0
        self.tool_class = ToolClass.NONE
        self.tool_flags = 0

    @property
    def occupied(self) -> bool:
        return self.tool_class != ToolClass.NONE


# A record as a plain tuple in SAMPLE_DTYPE field order (reserved bytes stay zero).
_Record = tuple[int, int, int, int, int, int, int, int, int, int, int, int, int, int, int, int, int]


class ReferenceDecoder:
    """Stateful decoder of one tablet's report stream (both channels).

    Attributes:
        stats: counters named by ``penwalk._dtypes.DECODER_COUNTERS``.
    """

    def __init__(self) -> None:
        self._slots = (_Slot(), _Slot())
        self._feature5_pending = 0  # bit c: channel c has an outstanding request
        self._feature5_wanted = 0  # bits not yet handed out by take_feature5_requests
        self._mode_lost = False
        self.stats: dict[str, int] = dict.fromkeys(DECODER_COUNTERS, 0)

    # -- public interface (mirrored by penwalk._intuos.Decoder) -------------------------

    def decode(self, report: bytes, t_ns: int) -> np.ndarray:
        """Decode one report.

        Args:
            report: the bytes ``read()`` returned, report-ID byte first.
            t_ns: timestamp to stamp on the records.

        Returns:
            A ``SAMPLE_DTYPE`` array of zero, one or two records.
        """
        return _to_array(self._decode(bytes(report), t_ns))

    def decode_many(self, reports: Iterable[bytes], times_ns: Iterable[int]) -> np.ndarray:
        """Decode a sequence of reports; the records of all of them, in order."""
        out: list[_Record] = []
        for report, t_ns in zip(reports, times_ns, strict=True):
            out.extend(self._decode(bytes(report), int(t_ns)))
        return _to_array(out)

    def feed_feature5(self, reply: bytes, t_ns: int) -> np.ndarray:
        """Apply a GET_FEATURE 5 reply (``05`` + 8 bytes laid out like an enter packet).

        The channel comes from the reply's own ``d[1] & 1`` (docs/protocol.md section 2).
        A reply of the wrong length or id, or with tool id 0, is counted and ignored.

        Returns:
            The recovered enter record (plus an implicit exit if a tool was replaced).
        """
        d = bytes(reply)
        if len(d) != FEATURE5_LENGTH or d[0] != REPORT_ID_CURRENT_TOOL:
            self.stats["err_length" if d[:1] == b"\x05" else "err_report_id"] += 1
            return _to_array([])
        # Reuse the enter parser: pad to a tool report's length so indices match.
        tool_id, _ = parse_enter(d + b"\x00")
        if tool_id == 0:
            # "No tool": the request of that channel is answered, so it is no longer
            # outstanding and the next data packet may ask again (docs/protocol.md section 2).
            self.stats["err_no_tool"] += 1
            self._feature5_pending &= ~(1 << (d[1] & 1))
            return _to_array([])
        out = self._enter(d + b"\x00", t_ns, Flag.FEATURE5)
        self.stats["samples"] += len(out)
        return _to_array(out)

    def take_feature5_requests(self) -> int:
        """Channels (bit mask) that newly need a GET_FEATURE 5 request; clears the mask."""
        wanted, self._feature5_wanted = self._feature5_wanted, 0
        return wanted

    def take_mode_lost(self) -> bool:
        """True once after a boot-mouse report showed the tablet left Wacom mode."""
        lost, self._mode_lost = self._mode_lost, False
        return lost

    # -- decoding ---------------------------------------------------------------------

    def _decode(self, d: bytes, t_ns: int) -> list[_Record]:
        stats = self.stats
        stats["reports"] += 1
        if not d:
            stats["err_length"] += 1
            return []
        report_id = d[0]
        if report_id == REPORT_ID_BOOT_MOUSE:
            if len(d) != BOOT_MOUSE_REPORT_LENGTH:
                stats["err_length"] += 1
                return []
            # The tablet is in (or fell back to) boot-mouse mode: forget both tools and
            # let the device layer redo the mode switch (docs/protocol.md section 7).
            stats["err_boot_mouse"] += 1
            self._mode_lost = True
            out = [self._exit_record(c, t_ns, Flag.IMPLICIT) for c in (0, 1) if self._slots[c].occupied]
            for slot in self._slots:
                slot.clear()
            # A reset also voids outstanding GET_FEATURE 5 requests: after the new mode
            # switch, data on a still-present tool must be able to ask again (section 2).
            self._feature5_pending = self._feature5_wanted = 0
            stats["samples"] += len(out)
            return out
        if report_id != REPORT_ID_TOOL:
            stats["err_report_id"] += 1
            return []
        if len(d) != TOOL_REPORT_LENGTH:
            stats["err_length"] += 1
            return []

        d1 = d[1]
        channel = d1 & 1
        if (d1 & 0xFC) == 0xC0:
            out = self._enter(d, t_ns, 0)
        elif (d1 & 0xFE) == 0x80:
            if not self._slots[channel].occupied:
                stats["ignored_exit"] += 1
                return []
            out = [self._exit_record(channel, t_ns, 0)]
            self._slots[channel].clear()
        elif (d1 & 0xFE) == 0x20:
            stats["ignored_in_range"] += 1
            return []
        elif (d1 & 0xA0) != 0xA0:
            stats["err_unknown_packet"] += 1
            return []
        else:
            slot = self._slots[channel]
            if not slot.occupied:
                stats["err_no_tool"] += 1
                bit = 1 << channel
                if not self._feature5_pending & bit:  # one outstanding request per channel
                    self._feature5_pending |= bit
                    self._feature5_wanted |= bit
                    stats["feature5_requests"] += 1
                return []
            out = [self._data_record(d, channel, slot, t_ns)]
        stats["samples"] += len(out)
        return out

    def _enter(self, d: bytes, t_ns: int, extra_flags: int) -> list[_Record]:
        channel = d[1] & 1
        slot = self._slots[channel]
        out: list[_Record] = []
        if slot.occupied:
            out.append(self._exit_record(channel, t_ns, Flag.IMPLICIT))
        tool_id, serial = parse_enter(d)
        tool_class, known = classify_tool(tool_id)
        tool_flags = 0
        if tool_id > 0xFFF:
            tool_flags |= Flag.ID_HIGH_BITS
        if not known:
            tool_flags |= Flag.UNKNOWN_TOOL
        slot.serial, slot.tool_id, slot.tool_class, slot.tool_flags = serial, tool_id, tool_class, tool_flags
        bit = 1 << channel
        self._feature5_pending &= ~bit
        self._feature5_wanted &= ~bit
        out.append(_record(t_ns, slot, channel, Kind.ENTER, proximity=1, flags=tool_flags | extra_flags))
        return out

    def _exit_record(self, channel: int, t_ns: int, extra_flags: int) -> _Record:
        slot = self._slots[channel]
        return _record(t_ns, slot, channel, Kind.EXIT, proximity=0, flags=slot.tool_flags | extra_flags)

    def _data_record(self, d: bytes, channel: int, slot: _Slot, t_ns: int) -> _Record:
        d1 = d[1]
        ptype = (d1 >> 1) & 0x0F
        x = (d[2] << 8) | d[3]
        y = (d[4] << 8) | d[5]
        distance = d[9] >> 3
        proximity = 1 if d1 & 0x40 else 0
        flags = slot.tool_flags
        pressure = tilt_x = tilt_y = wheel = rotation = buttons = 0
        ten_bit = (d[6] << 2) | (d[7] >> 6)  # pressure / wheel / throttle / rotation magnitude
        if ptype <= 3:  # general pen packet (docs/protocol.md 4.4)
            kind = Kind.PEN
            pressure = ten_bit
            tilt_x, tilt_y = _tilt(d)
            if d1 & 0x02:
                buttons |= Button.LOWER
            if d1 & 0x04:
                buttons |= Button.UPPER
            if pressure > TOUCH_PRESSURE:
                flags |= Flag.TOUCH
        elif ptype == 0x0A:  # airbrush packet 2 (4.5): no pressure, no switches
            kind = Kind.AIRBRUSH
            wheel = ten_bit
            tilt_x, tilt_y = _tilt(d)
        elif ptype == 4:  # 4D mouse packet 1 (4.6)
            kind = Kind.MOUSE4D
            b = d[8]
            buttons = (b & 0x07) | ((b >> 1) & 0x18)  # bits 0-2 direct; 4, 5 -> EXTRA, SIDE
            wheel = -ten_bit if b & 0x08 else ten_bit
        elif ptype == 5:  # 4D mouse packet 2 (4.6)
            kind = Kind.ROTATION
            rotation = ten_bit if d[7] & 0x20 else -ten_bit
        elif ptype == 8:  # 2D mouse or lens cursor (4.7), decided by the channel's tool
            b = d[8]
            if slot.tool_class == ToolClass.LENS:
                kind = Kind.LENS
                buttons = b & 0x1F
            else:
                kind = Kind.MOUSE
                buttons = (b >> 2) & 0x07
                wheel = (b & 0x01) - ((b >> 1) & 0x01)
        else:
            kind = Kind.OTHER
            self.stats["unused_type"] += 1
        return (
            t_ns, slot.serial, slot.tool_id, x, y, pressure, tilt_x, tilt_y, wheel, rotation,
            buttons, channel, kind, slot.tool_class, distance, proximity, flags,
        )  # fmt: skip


def _tilt(d: bytes) -> tuple[int, int]:
    """Offset-binary tilt of a pen or airbrush packet (docs/protocol.md 4.4)."""
    tilt_x = (((d[7] & 0x3F) << 1) | (d[8] >> 7)) - 64
    tilt_y = (d[8] & 0x7F) - 64
    return tilt_x, tilt_y


def _record(t_ns: int, slot: _Slot, channel: int, kind: Kind, *, proximity: int, flags: int) -> _Record:
    """A record that carries only the tool's identity (enter and exit)."""
    no_fields = (0, 0, 0, 0, 0, 0, 0, 0)  # x, y, pressure, tilt_x, tilt_y, wheel, rotation, buttons
    return (t_ns, slot.serial, slot.tool_id, *no_fields, channel, kind, slot.tool_class, 0, proximity, flags)


def _to_array(records: list[_Record]) -> np.ndarray:
    out = np.zeros(len(records), SAMPLE_DTYPE)
    for i, rec in enumerate(records):
        out[i] = rec
    return out
