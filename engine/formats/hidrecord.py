r"""Read and write captures in the hid-recorder text format (docs/protocol.md section 8).

>>> import io
>>> from penwalk.formats.hidrecord import CaptureReader, CaptureWriter
>>> buf = io.BytesIO()
>>> with CaptureWriter(buf, b"\x05\x01", "Tablet XD-0912-U", bus=3, vendor_id=0x56A, product_id=0x43) as w:
...     w.write(1_000_000_000, bytes.fromhex("02c28521234567800000"))
...     w.write(1_005_000_000, bytes.fromhex("02e027b01fb880166300"))
>>> reader = CaptureReader(io.BytesIO(buf.getvalue()))
>>> reader.header.name, [(t, report.hex()[:4]) for t, report in reader]
('Tablet XD-0912-U', [(0, '02c2'), (5000000, '02e0')])

Streams both ways (``iter_event_arrays`` parses fixed-size blocks, natively when built);
the header, the event-line grammar shared with ext/hidrecord.c and every error a
malformed line raises are docs/protocol.md section 8.
"""

from __future__ import annotations

import binascii
import contextlib
import os
import re
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, BinaryIO, Final, Self, cast

import numpy as np

from .. import _native
from ..errors import CaptureFormatError, ParameterError
from .input_files import input_error, open_input

MAX_REPORT: Final = 64  # bytes per row of the array API (ext/hidrecord.h PW_HIDRECORD_MAX_REPORT)
MAX_SECONDS: Final = 9_000_000_000  # keeps seconds * 1e9 inside int64 (as ext/hidrecord.c)
MAX_DESCRIPTOR: Final = 4096  # HID_MAX_DESCRIPTOR_SIZE, include/uapi/linux/hid.h
_SPACE: Final = b" \t"

# The fast path for a well-formed event line; anything it rejects goes to _diagnose_event,
# a line-by-line port of ext/hidrecord.c parse_event, so both parsers give the same reason.
# Digit counts are bounded so int() never sees more than 10 digits, and the bytes to 64 (the
# most a line may hold) so a huge line costs no backtracking state per byte: longer lines go to
# _diagnose_event, which says why they are wrong.
_EVENT_RE: Final = re.compile(
    rb"E:[ \t]+0*([0-9]{1,10})\.([0-9]{6})[ \t]+0*([0-9]{1,3})((?:[ \t]+[0-9A-Fa-f]{2}){0,64})[ \t]*"
)
_SPACES: Final = re.compile(rb"[ \t]*")  # skips a run of blanks at C speed (a line may hold millions)


@dataclass(frozen=True)
class CaptureHeader:
    """The device a capture was recorded from.

    Attributes:
        descriptor: the report descriptor bytes (``R:``).
        name: HID name (``N:``), e.g. ``"Tablet XD-0912-U"``.
        bus: bus type (``I:``; 3 = USB).
        vendor_id: USB vendor id.
        product_id: USB product id.
        phys: physical path (``P:``) or None when the capture has none.
        device: device index (``D:``), 0 when absent.
    """

    descriptor: bytes
    name: str
    bus: int
    vendor_id: int
    product_id: int
    phys: str | None = None
    device: int = 0


class _LineError(Exception):
    """A malformed line; the caller adds path and line number."""


def _diagnose_event(text: bytes) -> str | None:
    """Why ``text`` (one ``E:`` line without newline / CR) is malformed, or None if it is fine.

    Mirrors ext/hidrecord.c ``parse_event`` check for check so the native and the
    pure-Python parsers report the same reason for the same line.
    """
    end = len(text)
    p = 2
    if p >= end or text[p] not in _SPACE:
        return "expected a space after 'E:'"
    p = _SPACES.match(text, p).end()  # type: ignore[union-attr]  # [ \t]* always matches
    sec, digits = 0, p
    while p < end and 48 <= text[p] <= 57:
        sec = sec * 10 + text[p] - 48
        if sec > MAX_SECONDS:
            return "timestamp seconds too large"
        p += 1
    if p == digits or p >= end or text[p] != 0x2E:
        return "bad timestamp (expected <sec>.<usec>)"
    p += 1
    for _ in range(6):
        if p >= end or not 48 <= text[p] <= 57:
            return "bad timestamp (usec must be 6 digits)"
        p += 1
    if p < end and text[p] not in _SPACE:
        return "bad timestamp (usec must be 6 digits)"
    p = _SPACES.match(text, p).end()  # type: ignore[union-attr]
    n, digits = 0, p
    while p < end and 48 <= text[p] <= 57:
        n = n * 10 + text[p] - 48
        if n > 100000:
            break
        p += 1
    if p == digits or (p < end and text[p] not in _SPACE):
        return "bad report length (expected a decimal number)"
    if n > MAX_REPORT:
        return f"report length {n} exceeds {MAX_REPORT} bytes"
    count = 0
    hexdigits = b"0123456789abcdefABCDEF"
    while True:
        p = _SPACES.match(text, p).end()  # type: ignore[union-attr]
        if p >= end:
            break
        if end - p < 2 or (end - p > 2 and text[p + 2] not in _SPACE):
            return f"byte {count + 1} is not two hex digits"
        if text[p] not in hexdigits or text[p + 1] not in hexdigits:
            return f"byte {count + 1} is not two hex digits"
        if count >= n:
            return f"more bytes than the length {n}"
        count += 1
        p += 2
    if count != n:
        return f"fewer bytes than the length {n}" if count < n else f"more bytes than the length {n}"
    return None


def _parse_event(text: bytes) -> tuple[int, bytes]:
    """``(time_ns as written, report)`` of one ``E:`` line (no newline, no CR).

    Raises:
        _LineError: the line is malformed.
    """
    m = _EVENT_RE.fullmatch(text)
    if m is not None:
        sec = int(m[1])
        n = int(m[3])
        data = bytes.fromhex(m[4].decode("ascii"))  # fromhex skips the spaces / tabs
        if sec <= MAX_SECONDS and n <= MAX_REPORT and len(data) == n:
            return (sec * 1_000_000 + int(m[2])) * 1000, data
    raise _LineError(_diagnose_event(text) or "malformed event line")


def _strip_eol(line: bytes) -> bytes:
    """The line without its newline and one CR before it (as ext/hidrecord.c)."""
    if line.endswith(b"\n"):
        line = line[:-1]
    if line.endswith(b"\r"):
        line = line[:-1]
    return line


def _is_skipped(text: bytes) -> bool:
    """A comment (``#`` after optional spaces / tabs) or a blank line (spaces and tabs only)."""
    rest = text.lstrip(_SPACE)
    return not rest or rest[:1] == b"#"


def parse_hidrecord_events(
    chunk: bytes | bytearray | memoryview | str, first_line: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, tuple[int, str] | None]:
    """Parse the complete ``E:`` / ``#`` / blank lines at the start of ``chunk``.

    Pure-Python twin of ``penwalk._intuos.parse_hidrecord_events`` (ext/hidrecord.c).
    Stops before the first line that is neither (a header or ``D:`` line, left to the
    caller), before a final line without newline, or at a malformed event line.
    Times must not decrease within the chunk.

    Args:
        chunk: bytes of the capture (or ASCII text), starting at the beginning of a line.
        first_line: the 1-based line number of the chunk's first line.

    Returns:
        ``(times_ns, reports, lengths, consumed, error)``: times as written in the
        file (``int64[N]``, ns), ``uint8[N, 64]`` reports zero-filled past their
        length, ``uint16[N]`` lengths, the number of bytes of complete lines
        consumed, and ``(line, reason)`` for a malformed line (``consumed`` then
        stops before it) or None.
    """
    chunk = chunk.encode("utf-8") if isinstance(chunk, str) else bytes(chunk)
    times: list[int] = []
    rows: list[bytes] = []
    lengths: list[int] = []
    pos = consumed = 0
    line = first_line
    error: tuple[int, str] | None = None
    last_t = -(1 << 63)
    size = len(chunk)
    while pos < size:
        nl = chunk.find(b"\n", pos)
        if nl < 0:
            break  # partial line: the caller brings the rest with the next block
        text = _strip_eol(chunk[pos : nl + 1])
        if _is_skipped(text):
            pass
        elif text[:2] == b"E:":
            try:
                t_ns, data = _parse_event(text)
            except _LineError as exc:
                error = (line, str(exc))
                break
            if t_ns < last_t:
                error = (line, "time goes backwards")
                break
            last_t = t_ns
            times.append(t_ns)
            rows.append(data.ljust(MAX_REPORT, b"\0"))
            lengths.append(len(data))
        else:
            break
        pos = nl + 1
        line += 1
        consumed = pos
    reports = np.frombuffer(b"".join(rows), np.uint8).reshape(len(rows), MAX_REPORT).copy()
    return np.array(times, np.int64), reports, np.array(lengths, np.uint16), consumed, error


_native_parse_hidrecord_events: Callable[..., tuple] | None = None
if os.environ.get("PENWALK_PUREPYTHON") != "1":  # the same switch as penwalk.Decoder
    try:  # the extension's block parser (ext/hidrecord.c), same contract
        from .._intuos import parse_hidrecord_events as _native_parse_hidrecord_events  # type: ignore[no-redef]
    except (ImportError, AttributeError):  # not built, or built without the parser
        pass

_parse_block: Callable[..., tuple] = _native_parse_hidrecord_events or parse_hidrecord_events


class CaptureReader:
    """A hid-recorder capture opened for streaming reads.

    The header is parsed on open; events are read lazily, from the file, each time
    one of the iterators runs (so a capture can be iterated more than once).

    A capture may hold several devices (hid-recorder given several hidraw nodes writes
    ``D: <index>`` before each device's header and before the events of a device that
    differ from the previous event's).  The reader reads one of them: ``device_index``,
    else the only device, else the first one whose USB ids ``penwalk.tablets`` knows
    (else the first one); the other devices' lines are skipped unparsed.

    Args:
        source: a path, or a binary file object positioned at the start of the capture.
        allow_truncated_tail: drop a last line that lacks its newline instead of raising.
        device_index: the ``D:`` index of the device to read (None: chosen as above).

    Attributes:
        path: the file's name, for error messages.
        header: the parsed ``CaptureHeader`` of the device read.
        devices: every device's header by ``D:`` index, in file order.
        truncated_tail: set once an iterator has dropped a truncated last line.

    Raises:
        CaptureFormatError: a malformed header line, or no complete header.
        InputFileError: the file cannot be opened or read (missing, not a regular
            file, unreadable, an I/O error).
        ParameterError: ``device_index`` names no device of the capture.
    """

    def __init__(self, source: str | os.PathLike[str] | BinaryIO, *, allow_truncated_tail: bool = False,
                 device_index: int | None = None) -> None:
        if hasattr(source, "read"):
            self._file: BinaryIO = source  # type: ignore[assignment]
            self._owns = False
            self.path = str(getattr(source, "name", "<stream>"))
        else:
            self._file = open_input(source, "capture")
            self._owns = True
            self.path = str(source)
        self.allow_truncated_tail = allow_truncated_tail
        self.truncated_tail = False
        self._start = self._file.tell()
        try:
            self.devices, self._first_device, self._events_offset, self._events_line = self._read_header()
            self.header = self.devices[self._choose_device(device_index)]
        except BaseException:
            self.close()
            raise

    @property
    def ignored_devices(self) -> list[CaptureHeader]:
        """The capture's other devices, whose lines are skipped."""
        return [h for i, h in self.devices.items() if i != self.header.device]

    def _choose_device(self, device_index: int | None) -> int:
        if device_index is not None:
            if device_index not in self.devices:
                raise ParameterError(
                    f"{self.path}: no device {device_index} in the capture "
                    f"(it holds {', '.join(f'D: {i}' for i in self.devices)})",
                    hint="choose one of the capture's devices with --device-index N")
            return device_index
        if len(self.devices) == 1:
            return next(iter(self.devices))
        from ..tablets import find_tablet

        known = [i for i, h in self.devices.items() if find_tablet(h.vendor_id, h.product_id) is not None]
        return known[0] if known else next(iter(self.devices))

    # -- context manager and iteration ------------------------------------------------

    def __enter__(self) -> CaptureReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the file (if this reader opened it)."""
        if self._owns and not self._file.closed:
            self._file.close()

    def __iter__(self) -> Iterator[tuple[int, bytes]]:
        return self.iter_events()

    def _read(self, size: int = -1) -> bytes:
        try:
            return self._file.read(size)
        except OSError as exc:
            raise input_error(self.path, exc, "capture") from None

    def _readline(self) -> bytes:
        try:
            return self._file.readline()
        except OSError as exc:
            raise input_error(self.path, exc, "capture") from None

    def _seek_events(self) -> None:
        try:
            self._file.seek(self._events_offset)
        except OSError as exc:
            raise input_error(self.path, exc, "capture") from None

    def iter_events(self) -> Iterator[tuple[int, bytes]]:
        """Yield ``(t_ns, report)`` for every ``E:`` line, t_ns counted from the first report.

        Raises:
            CaptureFormatError: at the first malformed line.
            InputFileError: a read failed.
        """
        self._seek_events()
        lineno = self._events_line - 1
        selected = self.header.device
        current = self._first_device
        t_first: int | None = None
        last_t = -(1 << 63)
        while raw := self._readline():
            lineno += 1
            if not raw.endswith(b"\n"):
                self._truncated(raw, lineno)
                return
            text = _strip_eol(raw)
            if text[:2] == b"D:":
                current = self._device_line(text, lineno)
            elif current != selected:
                continue  # another device's line: skipped unparsed
            elif text[:2] == b"E:":
                try:
                    t_ns, data = _parse_event(text)
                except _LineError as exc:
                    raise CaptureFormatError(self.path, lineno, str(exc)) from None
                if t_ns < last_t:
                    raise CaptureFormatError(self.path, lineno, "time goes backwards")
                last_t = t_ns
                if t_first is None:
                    t_first = t_ns
                yield t_ns - t_first, data
            elif not _is_skipped(text):
                self._event_phase_line(text, lineno)

    def iter_event_arrays(self, chunk_reports: int = 65536) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Yield the events as arrays of at most ``chunk_reports`` rows.

        Linear in the file's size whatever its line lengths: a line longer than a block
        is collected piece by piece and parsed once, when its newline arrives, and the
        lines between two ``D:`` lines are handed to the block parser as one slice.

        Args:
            chunk_reports: the most rows per yielded chunk.

        Yields:
            ``(times_ns int64[N], reports uint8[N, 64], lengths uint16[N])``, times
            counted from the first report, reports zero-filled past their length.

        Raises:
            CaptureFormatError: at the first malformed line.
            InputFileError: a read failed.
        """
        if chunk_reports < 1:
            raise ValueError(f"chunk_reports must be at least 1, not {chunk_reports}")
        self._seek_events()
        block = max(4096, min(chunk_reports * 48, 1 << 24))  # a 10-byte E: line is ~45 bytes
        state = _EventState(offset=self._events_offset, current=self._first_device)
        pending: list[bytes] = []  # the pieces of a line whose newline has not been read yet
        while True:
            data = self._read(block)
            if not data:
                rest = b"".join(pending)
                if rest and not self.allow_truncated_tail and rest.strip(b" \t\r"):
                    self._truncated(rest, self._line_at(state.offset))  # raises
                self._truncated(rest, 0)
                return
            if pending and b"\n" not in data:
                pending.append(data)  # still inside one long line
                continue
            if pending:
                data = b"".join([*pending, data])
                pending = []
            cut = data.rfind(b"\n") + 1
            if cut < len(data):
                pending.append(data[cut:])  # the block's complete lines end at cut: no copy of them
            for times, reports, lengths in self._complete_lines(data, cut, state):
                for i in range(0, len(times), chunk_reports):
                    yield times[i : i + chunk_reports], reports[i : i + chunk_reports], lengths[i : i + chunk_reports]
            state.offset += cut  # where the next block's data (the cut-off line first) starts

    def _complete_lines(self, buf: bytes, size: int,
                        state: _EventState) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The selected device's events of ``buf[:size]`` (complete lines); advances ``state``."""
        selected = self.header.device
        pos = 0
        view = memoryview(buf)[:size]  # the block parser reads slices of it without copying them

        def line_at(at: int) -> int:
            return self._line_at(state.offset + at)

        while pos < size:
            if state.current != selected:  # another device's lines: skipped unparsed
                stop = _next_device_line(buf, pos, size)
                if stop < 0:
                    return
            else:
                # The block parser stops by itself before a line that is not an event, a
                # comment or blank (a D: line), so the selected device's lines need no search.
                # Its line numbers count from the slice (first_line 1): made absolute on error.
                times, reports, lengths, consumed, error = _parse_block(view[pos:], 1)
                stop = pos + consumed
                if len(times):
                    if times[0] < state.last_t:
                        raise CaptureFormatError(self.path, line_at(pos) + _first_event_offset(buf[pos:stop]),
                                                 "time goes backwards")
                    if state.t_first is None:
                        state.t_first = int(times[0])
                    state.last_t = int(times[-1])
                    times -= state.t_first  # the parser's own array: no copy
                    yield times, reports, lengths
                if error is not None:
                    raise CaptureFormatError(self.path, line_at(pos) + int(error[0]) - 1, str(error[1]))
                if stop == size:
                    return
                if not buf.startswith(b"D:", stop):  # a line the block parser leaves to us: never valid here
                    self._event_phase_line(_strip_eol(buf[stop : buf.find(b"\n", stop) + 1]), line_at(stop))
            nl = buf.find(b"\n", stop)
            try:
                state.current = self._device_line(_strip_eol(buf[stop : nl + 1]), 0)
            except CaptureFormatError as exc:  # now its line number is worth counting
                raise CaptureFormatError(self.path, line_at(stop), exc.reason) from None
            pos = nl + 1

    def _line_at(self, offset: int) -> int:
        """The number of the line starting at file offset ``offset`` (at or after the first event).

        Counted from the file when a message needs it: the block reader keeps no running
        count, which would cost a pass over every block for an error that rarely comes.
        """
        here = self._file.tell()
        self._seek_events()
        line, remaining = self._events_line, offset - self._events_offset
        while remaining > 0:
            data = self._read(min(remaining, 1 << 20))
            if not data:
                break
            line += data.count(b"\n")
            remaining -= len(data)
        self._file.seek(here)
        return line

    # -- parsing helpers --------------------------------------------------------------

    def _truncated(self, raw: bytes, lineno: int) -> None:
        """Handle a last line without newline: blank is fine, anything else is truncated."""
        if not raw.strip(b" \t\r"):
            return
        if not self.allow_truncated_tail:
            raise CaptureFormatError(self.path, lineno, "truncated last line (no newline at end of file)")
        self.truncated_tail = True

    def _device_line(self, text: bytes, lineno: int) -> int:
        """The device a ``D:`` line after the first event switches to."""
        device = _parse_device(text, self.path, lineno)
        if device not in self.devices:
            raise CaptureFormatError(
                self.path, lineno,
                f"D: {device} names no device of the header (it has {', '.join(map(str, self.devices))})")
        return device

    def _event_phase_line(self, text: bytes, lineno: int) -> None:
        """A line after the first event that is neither an event, a ``D:`` line, a comment nor blank."""
        prefix = text[:2]
        if prefix in (b"R:", b"N:", b"P:", b"I:"):
            raise CaptureFormatError(self.path, lineno, f"header line {prefix.decode()} after the first event")
        raise CaptureFormatError(self.path, lineno, f"unknown line prefix {_show(text[:3])}")

    def _read_header(self) -> tuple[dict[int, CaptureHeader], int, int, int]:
        """``(headers by device, the device of the first event, events offset, events line)``."""
        path = self.path
        fields: dict[int, dict[str, object]] = {}
        device: int | None = None
        device_line = lineno = 0
        while True:
            offset = self._file.tell()
            raw = self._readline()
            if not raw:
                break
            lineno += 1
            if not raw.endswith(b"\n"):
                if not raw.strip(b" \t\r"):
                    break
                raise CaptureFormatError(path, lineno, "truncated last line (no newline at end of file)")
            text = _strip_eol(raw)
            if _is_skipped(text):
                continue
            prefix = text[:2]
            if prefix == b"E:":
                headers = _make_headers(fields, path, lineno)
                if (device or 0) not in headers:  # a D: switching to a device that has no header
                    raise CaptureFormatError(path, device_line, f"D: {device} names no device of the header "
                                                                f"(it has {', '.join(map(str, headers))})")
                return headers, device or 0, offset, lineno
            if prefix == b"D:":
                device, device_line = _parse_device(text, path, lineno), lineno
                continue
            key = prefix.decode("ascii", "replace")
            if key not in ("R:", "N:", "P:", "I:"):
                if lineno == 1 and text.lstrip(_SPACE)[:1] in (b"{", b"["):
                    raise CaptureFormatError(
                        path, lineno, "this is a JSON file (a footprints JSON?), not a hid-recorder capture",
                        hint=f"export a footprints JSON with `penwalk export {path}`; replay reads captures, and "
                        'a pointer log from its header line {"format":"penwalk.pointer",...} (docs/web.md)')
                raise CaptureFormatError(path, lineno, f"unknown line prefix {_show(text[:3])}")
            own = fields.setdefault(device or 0, {})
            if key in own:
                raise CaptureFormatError(path, lineno, f"second {key} line in the header")
            if text[2:3] not in (b" ", b""):
                raise CaptureFormatError(path, lineno, f"expected a space after {key!r}")
            body = text[3:]
            if key == "R:":
                own[key] = _parse_descriptor(body, path, lineno)
            elif key == "I:":
                own[key] = _parse_ids(body, path, lineno)
            else:
                own[key] = body.decode("utf-8", "replace")
        if lineno == 0:
            raise CaptureFormatError(path, 0, "empty file: not a hid-recorder capture")
        end = self._file.tell()
        return _make_headers(fields, path, 0), device or 0, end, lineno + 1


@dataclass
class _EventState:
    """Where ``iter_event_arrays`` is: file offset of the block's start, current device, times so far."""

    offset: int
    current: int
    t_first: int | None = None
    last_t: int = -(1 << 63)




def _next_device_line(buf: bytes, pos: int, end: int) -> int:
    """Where the first ``D:`` line of ``buf[pos:end]`` (``pos`` a line's start) begins, or -1.

    A substring search (a newline, then ``D:``) runs in C over the block; a regular
    expression anchored at line starts (``^D:`` with MULTILINE) is tried at every byte
    and cost most of a replay's time (see ``_PAUSE_LINE``).
    """
    if buf.startswith(b"D:", pos):
        return pos
    found = buf.find(b"\nD:", pos, end)
    return found + 1 if found >= 0 else -1


def _first_event_offset(buf: bytes) -> int:
    """How many lines of ``buf`` precede its first ``E:`` line."""
    pos = 0 if buf.startswith(b"E:") else buf.find(b"\nE:") + 1
    return buf.count(b"\n", 0, pos)


def _show(prefix: bytes) -> str:
    return repr(prefix.decode("utf-8", "replace"))


# Decimal fields are checked for length before int(): Python refuses to convert more
# than sys.get_int_max_str_digits() (4300) digits, and no valid value comes close.
_MAX_DEVICE_DIGITS: Final = 6


def _parse_device(text: bytes, path: str, lineno: int) -> int:
    body = text[2:].strip(_SPACE)
    if not body.isdigit():
        raise CaptureFormatError(path, lineno, f"D: expects a decimal device index, not {_show(body[:20])}")
    if len(body) > _MAX_DEVICE_DIGITS:
        raise CaptureFormatError(path, lineno, f"D: device index of {len(body)} digits is too large")
    return int(body)


def _parse_descriptor(body: bytes, path: str, lineno: int) -> bytes:
    tokens = body.split()
    if not tokens or not tokens[0].isdigit():
        raise CaptureFormatError(path, lineno, "R: expects '<length> <bytes>'")
    if len(tokens[0]) > len(str(MAX_DESCRIPTOR)):
        raise CaptureFormatError(path, lineno, f"R: a length of {len(tokens[0])} digits exceeds {MAX_DESCRIPTOR}")
    n = int(tokens[0])
    if n > MAX_DESCRIPTOR:
        raise CaptureFormatError(path, lineno, f"R: descriptor length {n} exceeds {MAX_DESCRIPTOR}")
    hexbytes = tokens[1:]
    for i, tok in enumerate(hexbytes):
        if len(tok) != 2 or not all(c in b"0123456789abcdefABCDEF" for c in tok):
            raise CaptureFormatError(path, lineno, f"R: byte {i + 1} is not two hex digits")
    if len(hexbytes) != n:
        raise CaptureFormatError(path, lineno, f"R: length {n} but {len(hexbytes)} bytes follow")
    return bytes.fromhex(b"".join(hexbytes).decode("ascii"))


def _parse_ids(body: bytes, path: str, lineno: int) -> tuple[int, int, int]:
    tokens = body.split()
    try:
        if len(tokens) != 3:
            raise ValueError
        bus, vid, pid = (int(t, 16) for t in tokens)
    except ValueError:
        raise CaptureFormatError(path, lineno, "I: expects '<bus> <vendor> <product>' in hex") from None
    if not (0 <= vid <= 0xFFFF and 0 <= pid <= 0xFFFF and bus >= 0):
        raise CaptureFormatError(path, lineno, "I: vendor and product must be 16-bit hex")
    return bus, vid, pid


def _make_headers(fields: dict[int, dict[str, object]], path: str, lineno: int) -> dict[int, CaptureHeader]:
    """Every device's header; each must have its ``R:``, ``N:`` and ``I:`` lines."""
    if not fields:
        fields = {0: {}}
    headers = {}
    for device, own in fields.items():
        missing = [k for k in ("R:", "N:", "I:") if k not in own]
        if missing:
            where = "before the first event" if lineno else "in the file"
            of = f" of device D: {device}" if len(fields) > 1 else ""
            raise CaptureFormatError(path, lineno, f"missing header{of}: no {', '.join(missing)} line {where}")
        # The header lines' parsers fill ``own``: R: bytes, N: str, I: (bus, vendor, product).
        bus, vid, pid = cast("tuple[int, int, int]", own["I:"])
        phys = own.get("P:")
        headers[device] = CaptureHeader(
            descriptor=cast(bytes, own["R:"]),
            name=cast(str, own["N:"]),
            bus=bus,
            vendor_id=vid,
            product_id=pid,
            phys=phys if isinstance(phys, str) else None,
            device=device,
        )
    return headers


def read_header(path: str | os.PathLike[str], device_index: int | None = None) -> CaptureHeader:
    """The header of a capture's device (chosen as ``CaptureReader`` does), reading no further than its first event."""
    with CaptureReader(path, device_index=device_index) as reader:
        return reader.header


PAUSE_COMMENT: Final = "penwalk: paused at"
RESUME_COMMENT: Final = "penwalk: resumed at"
# No "^" anchor: a pattern that opens with a literal is searched for at memchr speed, one
# anchored at line starts is tried at every byte (0.7 s on a 80 MB capture); the line start
# is checked on each match instead.
_PAUSE_LINE = re.compile(rb"# penwalk: (paused|resumed) at (\d+(?:\.\d+)?)")
_PAUSE_SCAN_BLOCK: Final = 1 << 20


def pause_comment(paused: bool, t_s: float) -> str:
    """The comment a recorder writes when recording is paused or resumed at ``t_s`` seconds."""
    return f"{PAUSE_COMMENT if paused else RESUME_COMMENT} {t_s:.6f}"


def read_pause_spans(path: str | os.PathLike[str]) -> list[list[float | None]]:
    """The paused spans ``[start, end]`` (seconds; end None if never resumed) marked in a capture.

    ``penwalk record`` writes ``# penwalk: paused at T`` / ``# penwalk: resumed at T`` comment
    lines when space pauses and resumes recording; every hid-recorder reader skips them.
    A replay applies the spans, so it reproduces the take's footprints.  The scan is one
    unanchored regular expression (``_PAUSE_LINE``) over blocks of whole lines (``_PAUSE_SCAN_BLOCK``): no line-by-line
    Python pass, and no more of the file in memory than a block (a mapping of the whole
    file would count it all in the replay's peak resident memory).
    """
    spans: list[list[float | None]] = []
    with open_input(path, "capture") as f:
        carry = b""  # a line cut off at the end of the previous block
        while True:
            try:
                block = f.read(_PAUSE_SCAN_BLOCK)
            except OSError as exc:
                raise input_error(path, exc, "capture") from None
            data = carry + block if carry else block
            cut = data.rfind(b"\n") + 1 if block else len(data)  # at the end, the last line too
            for match in _PAUSE_LINE.finditer(data, 0, cut):
                if match.start() and data[match.start() - 1] != 0x0A:  # not at a line's start
                    continue
                t = float(match.group(2))
                if match.group(1) == b"paused":
                    if not spans or spans[-1][1] is not None:
                        spans.append([t, None])
                elif spans and spans[-1][1] is None:
                    spans[-1][1] = t
            if not block:
                return spans
            carry = data[cut:]


def never_back(rel_ns: int, last_rel_ns: int) -> tuple[int, bool]:
    """A time relative to the first, held at the previous one if it went back; and whether it did.

    A clock step back must not make the capture unreadable (times never decrease in a
    capture): such a time is written as the previous one and counted (``clamped``).
    ext/hidrecord.c ``pw_hidrecord_format_raw`` applies the same rule.
    """
    return (last_rel_ns, True) if rel_ns < last_rel_ns else (rel_ns, False)


def event_line(rel_ns: int, report: bytes) -> bytes:
    """The ``E:`` line of ``report`` at ``rel_ns`` after the capture's first report, as the C hid-recorder writes it.

    Seconds unpadded, microseconds truncated, lowercase hex bytes.  ext/hidrecord.c
    ``pw_hidrecord_format_raw`` writes the same bytes (tests/test_capture_tee_batch.py
    checks them against this).
    """
    us = rel_ns // 1000
    return b"E: %d.%06d %d %s\n" % (us // 1_000_000, us % 1_000_000, len(report), binascii.hexlify(report, b" "))


def format_raw_reports(raw: np.ndarray, n: int, t0_ns: int, last_rel_ns: int) -> tuple[bytes, int, int]:
    """The ``E:`` lines of the first ``n`` raw-report records, one by one: ``event_line`` after ``never_back``.

    Pure-Python twin of ``penwalk._intuos.format_raw_reports`` (ext/hidrecord.c), which
    ``penwalk._native.format_raw_reports`` calls when the extension is built.

    Args:
        raw: records with ``t_ns`` (int64), ``len`` and ``data`` fields (``RAW_DTYPE``).
        n: how many of them, from the first.
        t0_ns: the capture's first report's time; lines are relative to it.
        last_rel_ns: the previous line's relative time (0 before the first).

    Returns:
        ``(lines, last_rel_ns, clamped)``: the text, the last line's relative time, and
        how many times went back (written as the previous time).

    Raises:
        ValueError: a record's ``len`` exceeds its ``data`` field.
    """
    raw = raw[:n]
    width = raw.dtype["data"].shape[0] if raw.dtype["data"].shape else 1
    lines = []
    clamped = 0
    for t_ns, length, data in zip(raw["t_ns"].tolist(), raw["len"].tolist(), raw["data"], strict=True):
        if length > min(width, MAX_REPORT):
            raise ValueError(f"a report longer than {min(width, MAX_REPORT)} bytes")
        last_rel_ns, back = never_back(t_ns - t0_ns, last_rel_ns)
        clamped += back
        lines.append(event_line(last_rel_ns, data[:length].tobytes()))
    return b"".join(lines), last_rel_ns, clamped


class LineWriter:
    """What every capture writer shares: a line file that grows as the take goes, never lost.

    Cheap per line: one formatted line into a buffered file.  The buffer goes to the OS
    at least once per ``flush_interval_s`` (checked on each write and by
    ``flush_if_due``), so a crash of the process loses at most that much; ``close`` also
    fsyncs (a file this writer opened), so the capture survives a power loss once the
    take is closed.  Times are written relative to the first one and never go back (a
    clock step back is written as the previous time and counted in ``clamped``), so the
    capture stays valid.  ``CaptureWriter`` (hid-recorder) and
    ``penwalk.formats.evemu.EvemuWriter`` are the formats.

    Args:
        target: a path (created or truncated) or an open binary file (left open).
        flush_interval_s: the longest time written lines may wait in the buffer.
        clock: monotonic seconds, for the flush policy (tests inject their own).
    """

    _format = "capture"  # for messages

    def __init__(self, target: str | os.PathLike[str] | IO[bytes], *, flush_interval_s: float = 1.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if hasattr(target, "write"):
            self._file: IO[bytes] = target  # type: ignore[assignment]
            self._owns = False
            self.path = str(getattr(target, "name", "<stream>"))
        else:
            Path(target).parent.mkdir(parents=True, exist_ok=True)  # type: ignore[arg-type]
            self._file = open(target, "wb")  # noqa: SIM115 - closed by close()
            self._owns = True
            self.path = os.fspath(target)  # type: ignore[arg-type]
        self._clock = clock
        self.flush_interval_s = flush_interval_s
        self.clamped = 0
        self._t0: int | None = None
        self._last_rel = 0
        self._last_flush = clock()
        self._closed = False
        self._held: Callable[[], None] | None = None

    def hold(self, collect: Callable[[], None]) -> None:
        """Lines are formatted and held elsewhere: ``collect()`` appends what is held (a ``CaptureTee``'s).

        Called before a comment or a line is written here, at every flush and at close,
        so the file keeps the order of the take, and held lines reach the OS no later
        than this writer's own would.
        """
        self._held = collect

    def _collect_held(self) -> None:
        if self._held is not None:
            self._held()

    def _write_header(self, data: bytes) -> None:
        """Write and flush the header; on failure (a full disk) close a file of our own first."""
        try:
            self._file.write(data)
            self.flush()
        except BaseException:
            if self._owns:  # the header could not be written: do not leak the file
                self._closed = True
                with contextlib.suppress(OSError):  # closing flushes the same bytes again; the first error tells
                    self._file.close()
            raise

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"{self._format} writer for {self.path} is closed")

    def _relative_ns(self, t_ns: int) -> int:
        """``t_ns`` from the first time written, never before the previous one."""
        if self._t0 is None:
            self._t0 = t_ns
        rel, back = never_back(t_ns - self._t0, self._last_rel)
        self.clamped += back
        self._last_rel = rel
        return rel

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def comment(self, text: str) -> None:
        """Write ``# text`` lines (every reader of these formats skips them)."""
        self._check_open()
        self._collect_held()
        for line in text.splitlines() or [""]:
            self._file.write(b"# " + line.encode("utf-8") + b"\n")

    def flush_if_due(self) -> bool:
        """Flush if the last flush is ``flush_interval_s`` or more ago; True if it flushed."""
        if self._clock() - self._last_flush >= self.flush_interval_s:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Hand everything written so far to the operating system."""
        self._collect_held()
        self._file.flush()
        self._last_flush = self._clock()

    def close(self) -> None:
        """Flush, fsync (when this writer opened the file) and close; idempotent."""
        if self._closed:
            return
        try:
            self._collect_held()  # while still open: the held lines are the take's last
        finally:
            self._closed = True
            try:
                self.flush()
                if self._owns:
                    os.fsync(self._file.fileno())
            finally:
                if self._owns:
                    self._file.close()  # also when the flush or the fsync failed (a full disk): no leaked file


class CaptureWriter(LineWriter):
    """Write a capture incrementally, as the C hid-recorder does.

    The file, its flush policy, comments and closing are ``LineWriter``'s.

    Args:
        target: a path (created or truncated) or an open binary file (left open).
        descriptor: the report descriptor bytes.
        name: HID name (one line).
        bus: bus type (3 = USB).
        vendor_id: USB vendor id.
        product_id: USB product id.
        phys: physical path, or None to omit the ``P:`` line.
        flush_interval_s: the longest time written reports may wait in the buffer.
        clock: monotonic seconds, for the flush policy (tests inject their own).

    Attributes:
        reports_written: ``E:`` lines written.
        clamped: reports whose time was before the previous one's and was written
            as the previous time, so the capture stays valid.
    """

    def __init__(
        self,
        target: str | os.PathLike[str] | IO[bytes],
        descriptor: bytes,
        name: str,
        bus: int,
        vendor_id: int,
        product_id: int,
        phys: str | None = None,
        *,
        flush_interval_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        for label, text in (("name", name), ("phys", phys or "")):
            if "\n" in text or "\r" in text:
                raise ValueError(f"capture {label} must be one line, got {text!r}")
        if len(descriptor) > MAX_DESCRIPTOR:
            raise ValueError(f"descriptor of {len(descriptor)} bytes exceeds {MAX_DESCRIPTOR}")
        if bus < 0:
            raise ValueError(f"capture bus must be >= 0, not {bus}")
        for label, value in (("vendor_id", vendor_id), ("product_id", product_id)):
            if not 0 <= value <= 0xFFFF:
                raise ValueError(f"capture {label} must be 16-bit (0..0xFFFF), not {value:#x}")
        super().__init__(target, flush_interval_s=flush_interval_s, clock=clock)
        self.reports_written = 0
        # Header order of the C hid-recorder (docs/protocol.md section 8; the PenPartner fixture).
        lines = [b"D: 0", b"R: %d %s" % (len(descriptor), binascii.hexlify(bytes(descriptor), b" "))]
        lines.append(b"N: " + name.encode("utf-8"))
        if phys is not None:
            lines.append(b"P: " + phys.encode("utf-8"))
        lines += [b"I: %x %04x %04x" % (bus, vendor_id, product_id), b"D: 0", b""]
        self._write_header(b"\n".join(lines))

    def write(self, t_ns: int, report: bytes) -> None:
        """Append one report stamped ``t_ns`` (any clock; the first report becomes 0.000000).

        Raises:
            ValueError: the report is longer than 64 bytes, or the writer is closed.
        """
        self._check_open()
        self._collect_held()
        n = len(report)
        if n > MAX_REPORT:
            raise ValueError(f"report of {n} bytes exceeds {MAX_REPORT}")
        self._file.write(event_line(self._relative_ns(t_ns), report))
        self.reports_written += 1
        self.flush_if_due()

    def write_raw(self, raw: np.ndarray, n: int) -> None:
        """Append the first ``n`` raw-report records (a ``CaptureTee``'s drained batch) in one write.

        The same lines ``write`` would append one record at a time (times relative to the
        first report, a time that goes back clamped and counted, the flush policy checked
        once after them), formatted in one call (``penwalk._native.format_raw_reports``).

        Args:
            raw: ``RAW_DTYPE`` records (``t_ns``, ``len``, ``data``), a C-contiguous array.
            n: how many of them, from the first.

        Raises:
            ValueError: a record's length exceeds its data, or the writer is closed.
        """
        self._check_open()
        if not n:
            return
        self._collect_held()
        if self._t0 is None:
            self._t0 = int(raw["t_ns"][0])
        text, self._last_rel, clamped = _native.format_raw_reports(raw, n, self._t0, self._last_rel)
        self.clamped += clamped
        self._file.write(text)
        self.reports_written += n
        self.flush_if_due()

    def held_lines_state(self) -> tuple[int | None, int]:
        """``(first report's t_ns or None, last line's relative time)``: where lines formatted elsewhere go on from."""
        return self._t0, self._last_rel

    def append_lines(self, text: bytes, n: int, t0_ns: int | None, last_rel_ns: int, clamped: int) -> None:
        """Append ``n`` ``E:`` lines formatted elsewhere by ``write_raw``'s rules (a ``CaptureTee``'s held lines).

        ``t0_ns`` and ``last_rel_ns`` are the formatter's state after them (it went on from
        ``held_lines_state``), ``clamped`` how many of them went back in time.  No flush
        here: the caller decides when (``hold``).

        Raises:
            ValueError: the writer is closed.
        """
        self._check_open()
        if not n:
            return
        if self._t0 is None:
            self._t0 = t0_ns
        self._last_rel = last_rel_ns
        self.clamped += clamped
        self._file.write(text)
        self.reports_written += n
