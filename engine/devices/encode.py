"""Packet builders for Intuos / Intuos2 reports: the exact inverse of the decoder.

>>> from penwalk.devices import encode
>>> encode.enter(0, tool_id=0x852, serial=0x12345678).hex(" ")
'02 c2 85 21 23 45 67 80 00 00'
>>> encode.pen(0, x=10160, y=8120, pressure=512, tilt_x=-20, tilt_y=35, distance=0).hex(" ")
'02 e0 27 b0 1f b8 80 16 63 00'
>>> encode.exit(1).hex(" ")
'02 81 00 00 00 00 00 00 00 00'

The bytes a hidraw ``read()`` gives, report-ID first (docs/protocol.md sections 3 and 4), the
exact inverse of ``ReferenceDecoder``; a value that does not fit its wire field raises ``ValueError``;
buttons use the decoder's bits (``penwalk.Button``); ``pen_many`` builds arrays with NumPy.
"""

from __future__ import annotations

from typing import Final

import numpy as np

REPORT_ID_BOOT_MOUSE: Final = 0x01
REPORT_ID_TOOL: Final = 0x02
REPORT_ID_CURRENT_TOOL: Final = 0x05
TOOL_REPORT_LENGTH: Final = 10

# d[1] bases (docs/protocol.md section 3): bit 7 always set, bit 6 = proximity, bit 5 = data packet,
# bits 4..1 = packet type, bit 0 = channel.
_ENTER: Final = 0xC2  # the "f" bit (bit 1) is set on real tablets (KTF ToolReportFlag)
_EXIT: Final = 0x80
_DATA: Final = 0xA0
_PROXIMITY: Final = 0x40
_TYPE_MOUSE4D: Final = 4 << 1
_TYPE_ROTATION: Final = 5 << 1
_TYPE_MOUSE2D: Final = 8 << 1  # 2D mouse and lens cursor share type 8 (4.7)
_TYPE_AIRBRUSH2: Final = 0xA << 1
_SWITCH_LOWER: Final = 0x02  # S1, kernel BTN_STYLUS (4.4)
_SWITCH_UPPER: Final = 0x04  # S2, kernel BTN_STYLUS2


def _check(name: str, value: int, lo: int, hi: int) -> int:
    value = int(value)
    if not lo <= value <= hi:
        raise ValueError(f"{name} {value} out of range {lo}..{hi}")
    return value


def _channel(channel: int) -> int:
    return _check("channel", channel, 0, 1)


def _common(channel: int, x: int, y: int, distance: int, proximity: bool, ptype: int) -> bytearray:
    """The fields every data packet shares (4.3); bytes 6..8 are left for the caller."""
    d = bytearray(TOOL_REPORT_LENGTH)
    d[0] = REPORT_ID_TOOL
    d[1] = _DATA | (_PROXIMITY if proximity else 0) | ptype | _channel(channel)
    x = _check("x", x, 0, 0xFFFF)
    y = _check("y", y, 0, 0xFFFF)
    d[2], d[3], d[4], d[5] = x >> 8, x & 0xFF, y >> 8, y & 0xFF
    d[9] = _check("distance", distance, 0, 31) << 3  # D4..D0 in bits 7..3; bits 2..0 zero on GD/XD
    return d


def _ten_bit(d: bytearray, name: str, value: int) -> None:
    """Store a 10-bit magnitude as d[6] = V9..V2, d[7] bits 7..6 = V1 V0 (4.4)."""
    value = _check(name, value, 0, 1023)
    d[6] = value >> 2
    d[7] = (d[7] & 0x3F) | ((value & 0x03) << 6)


def _tilt(d: bytearray, tilt_x: int, tilt_y: int) -> None:
    """Offset-binary tilt: TX6..TX1 in d[7] bits 5..0, TX0 in d[8] bit 7, TY in d[8] bits 6..0 (4.4)."""
    tx = _check("tilt_x", tilt_x, -64, 63) + 64
    ty = _check("tilt_y", tilt_y, -64, 63) + 64
    d[7] = (d[7] & 0xC0) | (tx >> 1)
    d[8] = ((tx & 1) << 7) | ty


def enter(channel: int, tool_id: int, serial: int) -> bytes:
    """Enter-proximity packet: tool id (up to 20 bits) and 32-bit serial (docs/protocol.md 4.1).

    Args:
        channel: dual-track channel 0 or 1.
        tool_id: tool id; Intuos1/2 ids are <= 0xFFF, bits 12..19 go to d[7]/d[8].
        serial: the tool's unsigned 32-bit serial number.
    """
    tool_id = _check("tool_id", tool_id, 0, 0xFFFFF)
    serial = _check("serial", serial, 0, 0xFFFFFFFF)
    return bytes(
        (
            REPORT_ID_TOOL,
            _ENTER | _channel(channel),
            (tool_id >> 4) & 0xFF,  # T11..T4
            ((tool_id & 0x0F) << 4) | (serial >> 28),  # T3..T0, S31..S28
            (serial >> 20) & 0xFF,
            (serial >> 12) & 0xFF,
            (serial >> 4) & 0xFF,
            ((serial & 0x0F) << 4) | ((tool_id >> 16) & 0x0F),  # S3..S0, T19..T16
            ((tool_id >> 12) & 0x0F) << 4,  # T15..T12
            0,
        )
    )


def feature5(channel: int, tool_id: int, serial: int) -> bytes:
    """A GET_FEATURE 5 reply (9 bytes): ``05`` then d[1..8] laid out like an enter packet (section 2)."""
    return bytes((REPORT_ID_CURRENT_TOOL,)) + enter(channel, tool_id, serial)[1:9]


def exit(channel: int) -> bytes:  # noqa: A001 - the packet's name in docs/protocol.md 4.2
    """Exit-proximity packet; only the channel bit carries information (docs/protocol.md 4.2)."""
    return bytes((REPORT_ID_TOOL, _EXIT | _channel(channel))) + bytes(8)


def pen(
    channel: int,
    x: int,
    y: int,
    pressure: int,
    tilt_x: int,
    tilt_y: int,
    distance: int,
    proximity: bool = True,
    lower: bool = False,
    upper: bool = False,
) -> bytes:
    """General pen packet, type 0..3 (docs/protocol.md 4.4); the side switches select the type.

    Args:
        channel: 0 or 1.
        x: 0..65535 counts (100 counts/mm).
        y: 0..65535 counts.
        pressure: 0..1023.
        tilt_x: -64..63, + = pen top leans right.
        tilt_y: -64..63, + = pen top leans toward the bottom edge, the user (kernel ABS_TILT_Y).
        distance: 0..31, larger = farther.
        proximity: the "ready" bit 6.
        lower: side switch 1 (BTN_STYLUS).
        upper: side switch 2 (BTN_STYLUS2).
    """
    d = _common(channel, x, y, distance, proximity, 0)
    d[1] |= (_SWITCH_LOWER if lower else 0) | (_SWITCH_UPPER if upper else 0)
    _ten_bit(d, "pressure", pressure)
    _tilt(d, tilt_x, tilt_y)
    return bytes(d)


def airbrush2(
    channel: int, x: int, y: int, wheel: int, tilt_x: int, tilt_y: int, distance: int, proximity: bool = True
) -> bytes:
    """Airbrush packet 2, type 0xA: fingerwheel 0..1023 and tilt; no pressure or switches (4.5)."""
    d = _common(channel, x, y, distance, proximity, _TYPE_AIRBRUSH2)
    _ten_bit(d, "wheel", wheel)
    _tilt(d, tilt_x, tilt_y)
    return bytes(d)


def mouse4d(channel: int, x: int, y: int, buttons: int, throttle: int, distance: int, proximity: bool = True) -> bytes:
    """4D mouse packet 1, type 4: buttons and thumbwheel (docs/protocol.md 4.6).

    Args:
        channel: 0 or 1.
        x: 0..65535 counts.
        y: 0..65535 counts.
        buttons: normalised mask LEFT, MIDDLE, RIGHT, EXTRA, SIDE (0..0x1F).
        throttle: -1023..1023; negative sets d[8] bit 3 ("rolled forwards").
        distance: 0..31.
        proximity: the "ready" bit 6.
    """
    d = _common(channel, x, y, distance, proximity, _TYPE_MOUSE4D)
    buttons = _check("buttons", buttons, 0, 0x1F)
    throttle = _check("throttle", throttle, -1023, 1023)
    _ten_bit(d, "throttle", abs(throttle))
    # d[8]: bits 0..2 left/middle/right, bit 3 throttle sign, bit 4 EXTRA, bit 5 SIDE.
    d[8] = (buttons & 0x07) | ((buttons & 0x18) << 1) | (0x08 if throttle < 0 else 0)
    return bytes(d)


def rotation(channel: int, x: int, y: int, rotation: int, distance: int, proximity: bool = True) -> bytes:
    """4D mouse packet 2, type 5: rotation -1023..1023, sign in d[7] bit 5 (docs/protocol.md 4.6).

    Rotation 0 is sent with the sign bit set (+0).
    """
    d = _common(channel, x, y, distance, proximity, _TYPE_ROTATION)
    value = _check("rotation", rotation, -1023, 1023)
    _ten_bit(d, "rotation", abs(value))
    if value >= 0:
        d[7] |= 0x20
    return bytes(d)


def mouse2d(channel: int, x: int, y: int, buttons: int, wheel: int, distance: int, proximity: bool = True) -> bytes:
    """2D mouse packet, type 8 (docs/protocol.md 4.7): d[8] bit 2..4 buttons, bits 0/1 wheel step.

    Args:
        channel: 0 or 1.
        x: 0..65535 counts.
        y: 0..65535 counts.
        buttons: LEFT, MIDDLE, RIGHT (0..7).
        wheel: relative step -1, 0 or +1.
        distance: 0..31.
        proximity: the "ready" bit 6.
    """
    d = _common(channel, x, y, distance, proximity, _TYPE_MOUSE2D)
    buttons = _check("buttons", buttons, 0, 0x07)
    wheel = _check("wheel", wheel, -1, 1)
    d[8] = (buttons << 2) | (0x01 if wheel > 0 else 0) | (0x02 if wheel < 0 else 0)
    return bytes(d)


def lens(channel: int, x: int, y: int, buttons: int, distance: int, proximity: bool = True) -> bytes:
    """Lens cursor packet, type 8 (docs/protocol.md 4.7): d[8] bits 0..4 = LEFT..SIDE."""
    d = _common(channel, x, y, distance, proximity, _TYPE_MOUSE2D)
    d[8] = _check("buttons", buttons, 0, 0x1F)
    return bytes(d)


def boot_mouse(buttons: int = 0, dx: int = 0, dy: int = 0, wheel: int = 0) -> bytes:
    """Boot-mouse report 1 (5 bytes), what the tablet sends before the mode switch (section 1)."""
    return bytes(
        (
            REPORT_ID_BOOT_MOUSE,
            _check("buttons", buttons, 0, 0x07),
            _check("dx", dx, -127, 127) & 0xFF,
            _check("dy", dy, -127, 127) & 0xFF,
            _check("wheel", wheel, -127, 127) & 0xFF,
        )
    )


def pen_many(
    channel: np.ndarray | int,
    x: np.ndarray,
    y: np.ndarray,
    pressure: np.ndarray,
    tilt_x: np.ndarray,
    tilt_y: np.ndarray,
    distance: np.ndarray,
    proximity: np.ndarray | bool = True,
    lower: np.ndarray | bool = False,
    upper: np.ndarray | bool = False,
) -> np.ndarray:
    """Many general pen packets at once; row i equals ``pen(...)`` of the i-th values.

    Scalars broadcast.  Same ranges as ``pen``; a value out of range raises ``ValueError``
    naming the field and the first offending index.

    Returns:
        ``uint8[N, 10]`` array of reports.
    """
    fields = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.int64) for a in (channel, x, y, pressure, tilt_x, tilt_y, distance)),
        np.asarray(proximity, dtype=bool),
        np.asarray(lower, dtype=bool),
        np.asarray(upper, dtype=bool),
    )
    ch, xs, ys, p, tx, ty, dist, prox, lo, up = (np.atleast_1d(f).ravel() for f in fields)
    limits = {"channel": (ch, 0, 1), "x": (xs, 0, 0xFFFF), "y": (ys, 0, 0xFFFF), "pressure": (p, 0, 1023),
              "tilt_x": (tx, -64, 63), "tilt_y": (ty, -64, 63), "distance": (dist, 0, 31)}  # fmt: skip
    for name, (arr, lo_lim, hi_lim) in limits.items():
        bad = np.flatnonzero((arr < lo_lim) | (arr > hi_lim))
        if bad.size:
            raise ValueError(f"{name} {int(arr[bad[0]])} out of range {lo_lim}..{hi_lim} at index {int(bad[0])}")
    txo, tyo = tx + 64, ty + 64
    out = np.empty((ch.size, TOOL_REPORT_LENGTH), np.uint8)
    out[:, 0] = REPORT_ID_TOOL
    switches = np.where(lo, _SWITCH_LOWER, 0) | np.where(up, _SWITCH_UPPER, 0)
    out[:, 1] = _DATA | np.where(prox, _PROXIMITY, 0) | switches | ch
    out[:, 2], out[:, 3] = xs >> 8, xs & 0xFF
    out[:, 4], out[:, 5] = ys >> 8, ys & 0xFF
    out[:, 6] = p >> 2
    out[:, 7] = ((p & 0x03) << 6) | (txo >> 1)
    out[:, 8] = ((txo & 1) << 7) | tyo
    out[:, 9] = dist << 3
    return out
