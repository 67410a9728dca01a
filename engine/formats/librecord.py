r"""Read and write ``libinput record`` captures: the YAML libinput's bug reports ask for.

>>> import io
>>> from penwalk.formats.evemu import AbsAxis, DeviceDescription
>>> from penwalk.formats.librecord import LibinputRecordReader, LibinputRecordWriter, looks_like_libinput_record
>>> touch = DeviceDescription("Touch", bus=0x18, vendor=0x3EB, product=0x8A1C, properties=frozenset({1}),
...     codes={1: frozenset({0x14A})}, absinfo={0x35: AbsAxis(0, 4095, 0, 0, 10), 0x36: AbsAxis(0, 2303, 0, 0, 10),
...     0x2F: AbsAxis(0, 9), 0x39: AbsAxis(-1, 65535)})
>>> buf = io.BytesIO()
>>> with LibinputRecordWriter(buf, touch) as w:
...     w.write(7_000_000_000, 3, 0x39, 12)
...     w.write(7_000_000_000, 0, 0, 0)
...     w.write(7_011_149_000, 0, 0, 0)
>>> reader = LibinputRecordReader(io.BytesIO(buf.getvalue()))
>>> looks_like_libinput_record(buf.getvalue()), reader.description.absinfo[0x35].resolution, list(reader)
(True, 10, [(0, 3, 57, 12), (0, 0, 0, 0), (11149000, 0, 0, 0)])

The format and how it is read: docs/evdev.md, "The libinput record capture format".
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator
from typing import IO, BinaryIO, Final

from ..devices import evcodes as ec
from ..errors import CaptureFormatError, ParameterError
from .evemu import MAX_TIME_NS, S32_MAX, S32_MIN, AbsAxis, DeviceDescription, EventFileReader, event_comment
from .hidrecord import LineWriter

SUFFIX: Final = ".yml"
"""What penwalk names a copy of a libinput record capture (libinput's own examples use .yml)."""

FILE_VERSION: Final = 1
"""``version:`` of the files libinput record writes (and this module reads)."""

_LIST: Final = re.compile(rb"\[([^\]]*)\]")
_KEYED_LIST: Final = re.compile(rb"(-?\d+)\s*:\s*\[([^\]]*)\]")
_EVENT: Final = re.compile(rb"-\s*\[\s*(\d+)\s*,\s*(\d+)\s*,\s*(\d+)\s*,\s*(\d+)\s*,\s*(-?\d+)\s*\]")


def looks_like_libinput_record(head: bytes) -> bool:
    """Whether the start of a file is a libinput record capture: ``version:`` and a ``devices:`` list."""
    lines = [line.strip() for line in head.split(b"\n")]
    content = [line for line in lines if line and not line.startswith(b"#")]
    return bool(content) and content[0].startswith(b"version:") and any(
        line.startswith((b"devices:", b"ndevices:")) for line in content[:50])


def _ints(body: bytes, path: str, lineno: int, what: str) -> list[int]:
    fields = [f.strip() for f in body.split(b",") if f.strip()]
    try:
        values = [int(f) for f in fields]
    except ValueError:
        raise CaptureFormatError(path, lineno, f"{what} must be a list of decimal integers") from None
    if not all(S32_MIN <= v <= S32_MAX for v in values):
        raise CaptureFormatError(path, lineno, f"{what} holds a value beyond 32 bits")
    return values


class _Device:
    """One ``devices:`` entry's description, as it is read."""

    def __init__(self, lineno: int) -> None:
        self.lineno = lineno
        self.name: str | None = None
        self.ids: list[int] | None = None
        self.codes: dict[int, frozenset[int]] = {}
        self.absinfo: dict[int, AbsAxis] = {}
        self.properties: frozenset[int] = frozenset()

    def description(self, path: str) -> DeviceDescription:
        if self.name is None or self.ids is None or len(self.ids) != 4:
            raise CaptureFormatError(path, self.lineno, "a device needs evdev name: and id: [bus, vendor, product, "
                                     "version]")  # fmt: skip
        missing = sorted(self.codes.get(ec.EV_ABS, frozenset()) - self.absinfo.keys())
        if missing:
            raise CaptureFormatError(path, self.lineno, f"codes declare axis {ec.code_name(ec.EV_ABS, missing[0])} "
                                     "but absinfo gives no range for it")  # fmt: skip
        bus, vendor, product, version = self.ids
        return DeviceDescription(self.name, bus, vendor, product, version, properties=self.properties,
                                 codes=self.codes, absinfo=self.absinfo)  # fmt: skip


class LibinputRecordReader(EventFileReader):
    """Streams one device of a libinput record capture: its description on open, then its events.

    Args:
        source: a path or an open binary file (left open).
        device_index: the device to read (0-based), or None: the first one ``usable`` accepts
            (the first device when ``usable`` is None).
        usable: ``usable(description)`` is True for a device the caller can read.

    Attributes:
        description: the chosen device's description.
        device_index: its index.
        devices: the descriptions of the devices before it and of it (file order).
        path: the file's name, for error messages.

    Raises:
        CaptureFormatError: a malformed line (on open for the devices, then while iterating).
        ParameterError: ``device_index`` names no device of the file.
    """

    def __init__(self, source: str | os.PathLike[str] | BinaryIO, device_index: int | None = None,
                 usable: Callable[[DeviceDescription], bool] | None = None) -> None:
        super().__init__(source)
        self._lineno = 0
        self._lines = iter(self._file)
        self.devices: list[DeviceDescription] = []
        self.events = 0
        try:
            self.description, self.device_index = self._choose(device_index, usable)
        except BaseException:
            self.close()
            raise

    def _next(self) -> bytes | None:
        for raw in self._lines:
            self._lineno += 1
            text = raw.split(b"#", 1)[0].strip() if not raw.lstrip().startswith(b"#") else b""
            if text:
                return text
        return None

    def _choose(self, index: int | None, usable: Callable[[DeviceDescription], bool] | None
                ) -> tuple[DeviceDescription, int]:
        """Read devices up to the chosen one, skipping the events of those before it."""
        line = self._next()
        if line is None or not line.startswith(b"version:"):
            raise CaptureFormatError(self.path, self._lineno, "not a libinput record capture: no version: line")
        version = line.partition(b":")[2].strip()
        if version != str(FILE_VERSION).encode():
            raise CaptureFormatError(self.path, self._lineno, f"libinput record file version {version[:10]!r}; "
                                     f"penwalk reads version {FILE_VERSION}")  # fmt: skip
        while line is not None and line != b"devices:":
            line = self._next()
        if line is None:
            raise CaptureFormatError(self.path, self._lineno, "no devices: list")
        n = 0
        line = self._next()
        while line is not None:
            if not line.startswith(b"- node:") and not line.startswith(b"- evdev:"):
                raise CaptureFormatError(self.path, self._lineno, f"expected a device (- node: ...), got {line[:20]!r}")
            desc, line = self._device(line)
            self.devices.append(desc)
            if (index == n) or (index is None and (usable is None or usable(desc))):
                self._pending = line
                return desc, n
            while line is not None and not line.startswith(b"- node:"):  # its events: not ours
                line = self._next()
            n += 1
        if index is not None:
            raise ParameterError(f"--device-index {index}: {self.path} holds {n} device(s) (0..{n - 1})",
                                 hint="choose one of its devices")
        if not self.devices:
            raise CaptureFormatError(self.path, self._lineno, "the devices: list is empty")
        return self.devices[0], 0  # none usable: the first, whose decoder says what it lacks

    def _device(self, line: bytes | None) -> tuple[DeviceDescription, bytes | None]:
        """One device's description; returns it and the line that follows (``events:`` or the next device)."""
        dev = _Device(self._lineno)
        section = b""
        while line is not None:
            if line.startswith(b"- node:") and section:
                break
            key, _, rest = line.lstrip(b"- ").partition(b":")
            rest = rest.strip()
            if key == b"events" and not rest:
                return dev.description(self.path), self._next()
            if key in (b"codes", b"absinfo") and not rest:
                section = key
            elif key == b"name" and rest:
                dev.name = rest.strip(b'"').decode("utf-8", "replace")
                section = b"evdev"
            elif key == b"id" and (m := _LIST.fullmatch(rest)):
                dev.ids = _ints(m.group(1), self.path, self._lineno, "id")
                section = b"evdev"
            elif key == b"properties" and (m := _LIST.fullmatch(rest)):
                dev.properties = frozenset(_ints(m.group(1), self.path, self._lineno, "properties"))
                section = b"evdev"
            elif section in (b"codes", b"absinfo") and (m := _KEYED_LIST.fullmatch(line)):
                number, values = int(m.group(1)), _ints(m.group(2), self.path, self._lineno, section.decode())
                if section == b"codes":
                    dev.codes[number] = frozenset(values)
                elif len(values) == 5:
                    dev.absinfo[number] = AbsAxis(*values)
                else:
                    raise CaptureFormatError(self.path, self._lineno, "absinfo needs [min, max, fuzz, flat, "
                                             "resolution]")  # fmt: skip
            else:
                section = key if not rest else b"other"  # node, evdev, hid, udev, quirks: read past
            line = self._next()
        return dev.description(self.path), line

    def iter_events(self) -> Iterator[tuple[int, int, int, int]]:
        """Yield the chosen device's ``(t_ns, type, code, value)``, times relative to its first event.

        Raises:
            CaptureFormatError: naming a malformed event line or a time that goes back.
        """
        line, self._pending = self._pending, None
        t0: int | None = None
        last = 0
        while line is not None and not line.startswith(b"- node:"):
            m = _EVENT.fullmatch(line)
            if m is None:
                if line.startswith(b"- [") or line.startswith(b"["):
                    raise CaptureFormatError(self.path, self._lineno, "an event needs [sec, usec, type, code, value]")
                line = self._next()  # - evdev:, - libinput: and their fields
                continue
            sec, usec, ev_type, code, value = (int(g) for g in m.groups())
            if usec > 999_999 or not S32_MIN <= value <= S32_MAX:
                raise CaptureFormatError(self.path, self._lineno, "bad usec or a value beyond 32 bits")
            t = sec * 1_000_000_000 + usec * 1000
            t0 = t if t0 is None else t0
            rel = t - t0
            if rel < last:
                raise CaptureFormatError(self.path, self._lineno, "time is before the previous event's")
            if rel > MAX_TIME_NS:
                raise CaptureFormatError(self.path, self._lineno, "time too far after the first event's")
            last = rel
            self.events += 1
            yield rel, ev_type, code, value
            line = self._next()


class LibinputRecordWriter(LineWriter):
    """Write one device's libinput record capture incrementally (times from its first event).

    The file, flush policy and closing are ``penwalk.formats.hidrecord.LineWriter``'s.  Each
    ``SYN_REPORT`` closes a ``- evdev:`` frame, as libinput record writes them.

    Args:
        target: a path (created or truncated) or an open binary file (left open).
        description: the device.
        flush_interval_s: the longest time written events may wait in the buffer.
    """

    _format = "libinput record"

    def __init__(self, target: str | os.PathLike[str] | IO[bytes], description: DeviceDescription, *,
                 flush_interval_s: float = 1.0) -> None:
        if "\n" in description.name or '"' in description.name:
            raise ValueError(f"device name must be one line without quotes, got {description.name!r}")
        super().__init__(target, flush_interval_s=flush_interval_s)
        self._frame_open = False
        self._last_syn_us = 0
        self._write_header(header_text(description).encode("utf-8"))

    def write(self, t_ns: int, ev_type: int, code: int, value: int) -> None:
        """Append one event stamped ``t_ns`` (any clock; the first event becomes 0, 0)."""
        self._check_open()
        us = self._relative_ns(t_ns) // 1000
        lines = b""
        if not self._frame_open:
            lines += b"  - evdev:\n"
            self._frame_open = True
        since = (us - self._last_syn_us) // 1000
        if ev_type == ec.EV_SYN and code == ec.SYN_REPORT:
            self._frame_open = False
            self._last_syn_us = us
        lines += b"    - [%3d, %6d, %3d, %3d, %6d] # %s\n" % (
            us // 1_000_000, us % 1_000_000, ev_type, code, value, event_comment(ev_type, code, value, since).encode())
        self._file.write(lines)
        self.flush_if_due()


def header_text(desc: DeviceDescription) -> str:
    """The YAML libinput record writes before a device's events (one device)."""
    lines = [f"version: {FILE_VERSION}", "ndevices: 1", "libinput:", '  version: "penwalk"', "system:",
             '  kernel: "unknown"', "devices:", "- node: /dev/input/event0", "  evdev:",
             f"    # Name: {desc.name}", f'    name: "{desc.name}"',
             f"    id: [{desc.bus}, {desc.vendor}, {desc.product}, {desc.version}]", "    codes:"]  # fmt: skip
    for ev_type in sorted(set(desc.codes) | {ec.EV_SYN}):
        codes = sorted(desc.codes.get(ev_type, frozenset()) | ({ec.SYN_REPORT} if ev_type == ec.EV_SYN else set()))
        lines.append(f"      {ev_type}: [{', '.join(map(str, codes))}] # {ec.type_name(ev_type)}")
    lines.append("    absinfo:")
    for code, a in sorted(desc.absinfo.items()):
        lines.append(f"      {code}: [{a.minimum}, {a.maximum}, {a.fuzz}, {a.flat}, {a.resolution}]")
    lines += [f"    properties: [{', '.join(map(str, sorted(desc.properties)))}]", "  events:", ""]
    return "\n".join(lines)
