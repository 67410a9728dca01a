r"""Read and write evemu-record captures: a kernel input device's description and events, as text.

>>> import io
>>> from penwalk.formats.evemu import AbsAxis, DeviceDescription, EvemuReader, EvemuWriter
>>> pen = DeviceDescription(name="Wacom Intuos Pen", bus=3, vendor=0x56A, product=0x27, version=0x110,
...     properties=frozenset({1}), codes={0: frozenset({0}), 1: frozenset({0x140, 0x14A}), 3: frozenset({0, 1, 0x1B})},
...     absinfo={0: AbsAxis(0, 15200, 4, 0, 100), 1: AbsAxis(0, 9500, 4, 0, 100), 0x1B: AbsAxis(-64, 63, 0, 0, 57)})
>>> buf = io.BytesIO()
>>> with EvemuWriter(buf, pen) as w:
...     w.write(5_000_000_000, 3, 0x1B, -3)
...     w.write(5_007_000_000, 0, 0, 0)
>>> buf.getvalue().decode().splitlines()[-1]
'E: 0.007000 0000 0000 0000\t# ------------ SYN_REPORT (0) ---------- +7ms'
>>> reader = EvemuReader(io.BytesIO(buf.getvalue()))
>>> reader.description.absinfo[0x1B].resolution, list(reader)
(57, [(0, 3, 27, -3), (7000000, 0, 0, 0)])

The format (header, event lines, what is refused) and the writer: docs/evdev.md, "The evemu capture format".
"""

from __future__ import annotations

import os
import re
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import IO, BinaryIO, Final, Self

from ..devices import evcodes as ec
from ..errors import CaptureFormatError
from .hidrecord import LineWriter

MAGIC: Final = b"# EVEMU 1.3"
"""First line evemu-record writes (1.3: the version with LED and switch states)."""

SUFFIX: Final = ".evemu"
"""What penwalk names an evemu capture (evemu itself has no fixed extension)."""

# Highest code of each event type (input-event-codes.h *_MAX): the length of its B: bitmask.
_TYPE_MAX: Final = {ec.EV_SYN: 0x0F, ec.EV_KEY: ec.KEY_MAX, ec.EV_REL: 0x0F, ec.EV_ABS: ec.ABS_MAX,
                    ec.EV_MSC: 0x07, ec.EV_SW: 0x10, ec.EV_LED: 0x0F}  # fmt: skip

S32_MIN: Final = -(2**31)
S32_MAX: Final = 2**31 - 1
"""An event's value and absinfo's fields are ``__s32`` (linux/input.h: struct input_event, input_absinfo)."""
MAX_TIME_NS: Final = 2**63 - 1
"""Times are int64 nanoseconds from the first event (a sample's ``t_ns``)."""

_EVENT: Final = re.compile(
    rb"E:[ \t]+(\d{1,10})\.(\d{6})[ \t]+([0-9A-Fa-f]{1,4})[ \t]+([0-9A-Fa-f]{1,4})[ \t]+([-+]?\d{1,10})"
    rb"(?:[ \t]+#[^\n]*|[ \t]*)\r?\n?"
)
_HEX_BYTE: Final = re.compile(rb"[0-9A-Fa-f]{2}")


@dataclass(frozen=True)
class AbsAxis:
    """One absolute axis (``struct input_absinfo`` without its current value).

    Attributes:
        minimum: smallest value.
        maximum: largest value.
        fuzz: noise filter width.
        flat: dead zone.
        resolution: units per millimetre (x, y, pressure-less axes), or units per
            radian for rotation and tilt axes (Documentation/input/event-codes.rst);
            0 when the device does not say.
    """

    minimum: int
    maximum: int
    fuzz: int = 0
    flat: int = 0
    resolution: int = 0


@dataclass(frozen=True)
class DeviceDescription:
    """What an input device says about itself: identity, properties, event codes, axes.

    Built from an evemu header or from an open device (``penwalk.sources.evdev``).

    Attributes:
        name: the device's name.
        bus: bus type (3 = USB).
        vendor: vendor id.
        product: product id.
        version: version number.
        properties: ``INPUT_PROP_*`` bits set.
        codes: event type -> the codes it supports.
        absinfo: absolute axis code -> its range and resolution.
    """

    name: str
    bus: int = 0
    vendor: int = 0
    product: int = 0
    version: int = 0
    properties: frozenset[int] = frozenset()
    codes: dict[int, frozenset[int]] = field(default_factory=dict)
    absinfo: dict[int, AbsAxis] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.absinfo:  # an axis with absinfo is an EV_ABS code of the device
            codes = dict(self.codes)
            codes[ec.EV_ABS] = codes.get(ec.EV_ABS, frozenset()) | frozenset(self.absinfo)
            object.__setattr__(self, "codes", codes)


def looks_like_evemu(head: bytes) -> bool:
    """Whether the start of a file is an evemu capture (told by content, not by name).

    evemu-record opens with ``# EVEMU``; a header without it is still evemu when it has
    ``B:`` or ``A:`` lines or a four-field ``I:`` line (hid-recorder's ``I:`` has three
    and its header an ``R:`` descriptor).
    """
    if head.startswith(b"# EVEMU"):
        return True
    for raw in head.split(b"\n"):
        line = raw.strip()
        if not line or line.startswith(b"#"):
            continue
        if line.startswith((b"R:", b"D:")):
            return False
        if line.startswith((b"B:", b"A:")):
            return True
        if line.startswith(b"I:"):
            return len(line[2:].split()) == 4
        if line.startswith(b"E:"):  # events only, the description apart (hid-recorder's header comes first)
            return True
    return False


def _fail(path: str, lineno: int, reason: str) -> CaptureFormatError:
    return CaptureFormatError(path, lineno, reason)


class EventFileReader:
    """A text capture of kernel events, read from a path or an open binary file.

    What the evemu and libinput record readers share: the file, its name for messages,
    closing, the context manager.
    """

    def __init__(self, source: str | os.PathLike[str] | BinaryIO) -> None:
        if hasattr(source, "read"):
            self._file: BinaryIO = source  # type: ignore[assignment]
            self._owns = False
            self.path = str(getattr(source, "name", "<stream>"))
        else:
            self._file = open(source, "rb")  # noqa: SIM115 - closed by close()
            self._owns = True
            self.path = os.fspath(source)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the file if this reader opened it."""
        if self._owns and not self._file.closed:
            self._file.close()

    def __iter__(self) -> Iterator[tuple[int, int, int, int]]:
        return self.iter_events()

    def iter_events(self) -> Iterator[tuple[int, int, int, int]]:
        """``(t_ns, type, code, value)`` events, times relative to the first event."""
        raise NotImplementedError


class EvemuReader(EventFileReader):
    """Streams an evemu capture: the description on open, then ``(t_ns, type, code, value)`` events.

    Args:
        source: a path or an open binary file (left open).
        description: the device's description in a file of its own (``evemu-describe``'s
            output, or any capture whose header describes the device), for an events
            file without one (older evemu wrote them apart; ``--description FILE``).

    Attributes:
        description: the device described by the header.
        path: the file's name, for error messages.

    Raises:
        CaptureFormatError: a malformed header (on open) or event line (while iterating);
            an events file without a description says so.
    """

    def __init__(self, source: str | os.PathLike[str] | BinaryIO,
                 description: str | os.PathLike[str] | None = None) -> None:
        super().__init__(source)
        try:
            if description is None:
                self.description, self._pending, self._lineno = self._read_header()
            else:
                with EvemuReader(description) as described:
                    self.description = described.description
                self._pending, self._lineno = None, 0
        except BaseException:
            self.close()
            raise
        self.events = 0

    def _read_header(self) -> tuple[DeviceDescription, bytes | None, int]:
        path = self.path
        name: str | None = None
        ids: tuple[int, int, int, int] | None = None
        props = bytearray()
        masks: dict[int, bytearray] = {}
        absinfo: dict[int, AbsAxis] = {}
        bits_line: dict[int, int] = {}  # event type -> its first B: line
        lineno = 0
        first_event: bytes | None = None
        for raw in self._file:
            lineno += 1
            line = raw.rstrip(b"\r\n")
            text = line.strip()
            if not text or text.startswith(b"#"):
                continue
            tag, _, body = text.partition(b":")
            if tag == b"E":
                first_event = raw
                break
            if tag == b"N":
                name = body.strip().decode("utf-8", "replace")
            elif tag == b"I":
                fields = body.split()
                if len(fields) != 4 or not all(re.fullmatch(rb"[0-9A-Fa-f]{1,8}", f) for f in fields):
                    raise _fail(path, lineno, "I: needs bus, vendor, product and version in hex")
                bus, vendor, product, version = (int(f, 16) for f in fields)
                ids = (bus, vendor, product, version)
            elif tag == b"P":
                props += _hex_bytes(body, path, lineno, "P:")
            elif tag == b"B":
                fields = body.split()
                if not fields:
                    raise _fail(path, lineno, "B: needs an event type and bitmask bytes")
                ev_type = _hex_bytes(fields[0], path, lineno, "B: type")[0]
                bits_line.setdefault(ev_type, lineno)
                masks.setdefault(ev_type, bytearray()).extend(_hex_bytes(b" ".join(fields[1:]), path, lineno, "B:"))
            elif tag == b"A":
                fields = body.split()
                if len(fields) not in (5, 6):
                    raise _fail(path, lineno, "A: needs code, min, max, fuzz, flat and resolution")
                try:
                    code = int(fields[0], 16)
                    values = [int(f) for f in fields[1:]]
                except ValueError:
                    raise _fail(path, lineno, "A: code must be hex and min max fuzz flat resolution decimal") from None
                if code > ec.ABS_MAX:
                    raise _fail(path, lineno, f"A: axis code {code:#x} is beyond ABS_MAX")
                if not all(S32_MIN <= v <= S32_MAX for v in values):
                    raise _fail(path, lineno, "A: min max fuzz flat resolution must be 32-bit signed integers "
                                "(struct input_absinfo)")  # fmt: skip
                absinfo[code] = AbsAxis(*values)
            elif tag in (b"L", b"S"):
                continue  # LED / switch states: nothing penwalk reads
            else:
                raise _fail(path, lineno, f"unknown line {text[:20]!r} (expected #, N:, I:, P:, B:, A:, L:, S: or E:)")
        if name is None and ids is None and first_event is not None:
            raise CaptureFormatError(path, lineno, "events only (E: lines): the device's description is not in "
                                     "this file", hint="give it with --description FILE (evemu-describe's "
                                     "output), or prepend it to the events")  # fmt: skip
        if name is None or ids is None:
            raise _fail(path, 0, "not an evemu capture: no N: name and I: id lines")
        codes = {t: frozenset(_bits(mask)) for t, mask in masks.items()}
        # evemu writes an A: line for every axis its B: bits declare (evemu_write: absinfo of each
        # EV_ABS code the device has): an axis without one has no range, so no unit.
        missing = sorted(codes.get(ec.EV_ABS, frozenset()) - absinfo.keys())
        if missing:
            raise _fail(path, bits_line[ec.EV_ABS], f"B: declares axis {ec.code_name(ec.EV_ABS, missing[0])} "
                        f"({missing[0]:#04x}) but no A: line gives its range")  # fmt: skip
        desc = DeviceDescription(name, *ids, properties=frozenset(_bits(props)), codes=codes, absinfo=absinfo)
        return desc, first_event, lineno

    def iter_events(self) -> Iterator[tuple[int, int, int, int]]:
        """Yield ``(t_ns, type, code, value)`` line by line, times relative to the first event.

        Raises:
            CaptureFormatError: naming the line that is not an event, comment or blank.
        """
        path = self.path
        lineno = self._lineno
        pending = self._pending
        self._pending = None
        t0: int | None = None
        last = 0
        match = _EVENT.fullmatch
        lines = self._file if pending is None else _chain(pending, self._file)
        for raw in lines:
            if pending is None:
                lineno += 1
            pending = None
            m = match(raw)
            if m is None:
                text = raw.strip()
                if not text or text.startswith(b"#"):
                    continue
                raise _fail(path, lineno, _diagnose(text))
            sec, usec, ev_type, code, value = m.groups()
            t = int(sec) * 1_000_000_000 + int(usec) * 1000
            if t0 is None:
                t0 = t
            rel = t - t0
            if rel < last:
                raise _fail(path, lineno, f"time {sec.decode()}.{usec.decode()} is before the previous event's")
            if rel > MAX_TIME_NS:
                raise _fail(path, lineno, f"time {sec.decode()}.{usec.decode()} is more than "
                            f"{MAX_TIME_NS // 10**9} s after the first event's")  # fmt: skip
            number = int(value)
            if not S32_MIN <= number <= S32_MAX:
                raise _fail(path, lineno, f"value {number} is not a 32-bit signed integer (struct input_event)")
            last = rel
            self.events += 1
            yield rel, int(ev_type, 16), int(code, 16), number


def _chain(first: bytes, rest: IO[bytes]) -> Iterator[bytes]:
    yield first
    yield from rest


def _diagnose(text: bytes) -> str:
    """Why a line is not a valid ``E:`` line (for the error message)."""
    if not text.startswith(b"E:"):
        return f"unexpected {text[:20]!r} after the first event (expected E: lines or # comments)"
    fields = text[2:].split(b"#")[0].split()
    if len(fields) != 4:
        return f"an E: line needs sec.usec, type, code and value; got {len(fields)} fields"
    if not re.fullmatch(rb"\d{1,10}\.\d{6}", fields[0]):
        return f"bad time {fields[0][:20]!r} (expected seconds.microseconds, six digits)"
    for label, f in (("type", fields[1]), ("code", fields[2])):
        if not re.fullmatch(rb"[0-9A-Fa-f]{1,4}", f):
            return f"bad event {label} {f[:20]!r} (expected hex)"
    return f"bad value {fields[3][:20]!r} (expected a decimal integer)"


def _hex_bytes(body: bytes, path: str, lineno: int, what: str) -> bytes:
    fields = body.split()
    if not all(_HEX_BYTE.fullmatch(f) for f in fields):
        raise _fail(path, lineno, f"{what} bytes must be two hex digits each")
    return bytes(int(f, 16) for f in fields)


def _bits(mask: bytes | bytearray) -> Iterator[int]:
    """Set bit numbers of a little-endian byte mask (the kernel's bitmask layout)."""
    for i, byte in enumerate(mask):
        for j in range(8):
            if byte >> j & 1:
                yield i * 8 + j


def _mask(bits: frozenset[int], nbytes: int) -> bytes:
    out = bytearray(nbytes)
    for b in bits:
        if b < nbytes * 8:
            out[b // 8] |= 1 << (b % 8)
    return bytes(out)


def event_comment(ev_type: int, code: int, value: int, since_syn_ms: int) -> str:
    """The comment evemu-record puts after an event line."""
    if ev_type == ec.EV_SYN and code == ec.SYN_REPORT:
        return f"------------ SYN_REPORT (0) ---------- +{since_syn_ms}ms"
    return f"{ec.type_name(ev_type)} / {ec.code_name(ev_type, code)}  {value}"


class EvemuWriter(LineWriter):
    """Write an evemu capture incrementally, as evemu-record does.

    The file, its flush policy, comments and closing are ``penwalk.formats.hidrecord.LineWriter``'s.

    Args:
        target: a path (created or truncated) or an open binary file (left open).
        description: the device, written as the header.
        flush_interval_s: the longest time written events may wait in the buffer.
        clock: monotonic seconds, for the flush policy (tests inject their own).

    Attributes:
        clamped: events whose time was before the previous one's, written at the previous time.
    """

    _format = "evemu"  # for messages

    def __init__(self, target: str | os.PathLike[str] | IO[bytes], description: DeviceDescription, *,
                 flush_interval_s: float = 1.0, clock: Callable[[], float] = time.monotonic) -> None:
        if "\n" in description.name or "\r" in description.name:
            raise ValueError(f"device name must be one line, got {description.name!r}")
        super().__init__(target, flush_interval_s=flush_interval_s, clock=clock)
        self._last_syn_us = 0
        self._write_header(header_text(description).encode("utf-8"))

    def write(self, t_ns: int, ev_type: int, code: int, value: int) -> None:
        """Append one event stamped ``t_ns`` (any clock; the first event becomes 0.000000).

        Raises:
            ValueError: the writer is closed.
        """
        self._check_open()
        us = self._relative_ns(t_ns) // 1000
        since = (us - self._last_syn_us) // 1000
        if ev_type == ec.EV_SYN and code == ec.SYN_REPORT:
            self._last_syn_us = us
        self._file.write(b"E: %d.%06d %04x %04x %04d\t# %s\n" % (
            us // 1_000_000, us % 1_000_000, ev_type, code, value,
            event_comment(ev_type, code, value, since).encode()))  # fmt: skip
        self.flush_if_due()


def header_text(desc: DeviceDescription) -> str:
    """The header evemu-record writes for a device (``#`` lines, N:, I:, P:, B:, A:)."""
    lines = [
        MAGIC.decode(),
        f'# Input device name: "{desc.name}"',
        f"# Input device ID: bus {desc.bus:#x} vendor {desc.vendor:#x} product {desc.product:#x} "
        f"version {desc.version:#x}",
        f"N: {desc.name}",
        f"I: {desc.bus:04x} {desc.vendor:04x} {desc.product:04x} {desc.version:04x}",
        "P: " + " ".join(f"{b:02x}" for b in _mask(desc.properties, 8)),
    ]
    types = sorted(set(desc.codes) | {ec.EV_SYN})
    for ev_type in types:
        codes = desc.codes.get(ev_type, frozenset())
        top = _TYPE_MAX.get(ev_type, max(codes, default=0))
        nbytes = max(8, -(-(top + 1) // 64) * 8)
        mask = _mask(codes, nbytes)
        for i in range(0, nbytes, 8):
            lines.append(f"B: {ev_type:02x} " + " ".join(f"{b:02x}" for b in mask[i : i + 8]))
    for code, a in sorted(desc.absinfo.items()):
        lines.append(f"A: {code:02x} {a.minimum} {a.maximum} {a.fuzz} {a.flat} {a.resolution}")
    lines += ["################################", "#      Waiting for events      #",
              "################################", ""]  # fmt: skip
    return "\n".join(lines)
