"""Capture formats: which one a file is (told by its content), and how to replay it.

>>> from importlib import resources
>>> from penwalk.sources.formats import CAPTURE_FORMATS, capture_format
>>> [f.name for f in CAPTURE_FORMATS]
['pointer-log', 'evemu', 'libinput-record', 'hid-recorder']
>>> capture_format(resources.files("penwalk.data") / "demo.hid").name
'hid-recorder'
>>> touch = open_capture(resources.files("penwalk.data") / "touch-walk.evemu")
>>> touch.format.name, touch.format.suffix, touch.spec.family, touch.paused
('evemu', '.evemu', 'evdev-touchscreen', [])

``open_capture`` is the one way into a capture for every caller; how formats are told apart
and what opening checks (the longest take included): docs/architecture.md, "Where to change what".
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Final, cast

import numpy as np

from ..devices.evframes import MEASURED_UNITS
from ..errors import CaptureFormatError, ParameterError, UnsupportedTabletError
from ..formats.evemu import SUFFIX as EVEMU_SUFFIX
from ..formats.evemu import EvemuReader, looks_like_evemu
from ..formats.hidrecord import CaptureHeader, CaptureReader, read_pause_spans
from ..formats.input_files import input_error, open_input
from ..formats.jsonfile import shown_value
from ..tablets import EVDEV_HINT, TabletSpec, find_tablet, tablet_for_capture
from ..take.binding import FEET_MODES, FeetMode
from .evemu import EvemuReplaySource, evemu_spec, iter_evemu_samples
from .replay import CaptureReplaySource

SNIFF_BYTES: Final = 65536  # enough for any header (evemu's B: lines are the longest)
SPAN_BYTES: Final = 1 << 20  # the head and the tail read for a capture's first and last event times
# An event line's time, hid-recorder's and evemu's alike: ``E: <sec>.<usec> ...``.
_EVENT_TIME: Final = re.compile(rb"E:[ \t]+0*([0-9]{1,10})\.([0-9]{6})(?:[ \t]|\r?$)")

Path = str | os.PathLike[str]


@dataclass(frozen=True)
class CaptureFormat:
    """One capture format.

    Attributes:
        name: the format's name.
        suffix: what a take's copy of such a capture is called (``TAKE<suffix>``).
        sniff: ``sniff(first bytes)`` is True for a file of this format.
        spec: ``spec(path, tablet, device_index, note)``: the tablet geometry of the capture's
            device and the index of that device (None where the format has one device).
        source: ``source(path, speed=..., device_index=...)``: a replay source
            (``penwalk.sources.Source``) that drops a cut-off last line.
        samples: ``samples(path, device_index)``: the decoded samples, streamed (a pass over
            the capture without a take).
        pause_spans: ``pause_spans(path)``: spans ``penwalk record`` marked as paused.
        span: ``span(path)``: seconds from the first event to the last, read from the head
            and the tail of the file (0 when they hold none: the reader then says what is wrong).
        feet: ``feet(path)``: the feet mode the capture's take needs (``"alternate"`` for a
            browser take, whose every touch is a tool of its own), or None: the user's choice.
    """

    name: str
    suffix: str
    sniff: Callable[[bytes], bool]
    spec: Callable[[Path, str | None, int | None, Callable[[str], None] | None], tuple[TabletSpec, int | None]]
    source: Callable[..., Any]
    samples: Callable[[Path, int | None], Iterator[np.ndarray]]
    pause_spans: Callable[[Path], list[list[float | None]]]
    span: Callable[[Path], float]
    feet: Callable[[Path], str | None] = lambda path: None


def describe(header: CaptureHeader) -> str:
    """``D: 1 (056a:0043 'Tablet XD-0912-U')``."""
    return f"D: {header.device} ({header.vendor_id:04x}:{header.product_id:04x} {header.name!r})"


def _hid_spec(path: Path, tablet: str | None, device_index: int | None,
              note: Callable[[str], None] | None) -> tuple[TabletSpec, int | None]:
    """The tablet of a hid-recorder capture's device (refused when unknown, unless ``tablet`` forces one).

    Of a capture holding several devices (hid-recorder given several hidraw nodes:
    ``D: 0`` ... ``D: 1``) the one that is a supported tablet is read, unless
    ``device_index`` chooses; ``note`` is told which devices were ignored.
    """
    where = os.fspath(path)
    with CaptureReader(path, device_index=device_index) as reader:
        header, ignored = reader.header, reader.ignored_devices
    if ignored:
        if note is not None:
            note(f"{where} holds {len(ignored) + 1} devices; reading {describe(header)}, ignoring "
                 f"{', '.join(describe(h) for h in ignored)} (choose with --device-index N)")
        known = [h for h in ignored if find_tablet(h.vendor_id, h.product_id) is not None]
        if tablet is None and find_tablet(header.vendor_id, header.product_id) is None and known:
            raise UnsupportedTabletError(
                f"{where}: device {describe(header)} is not a tablet penwalk reads; {describe(known[0])} is",
                hint=f"read it with --device-index {known[0].device}, or force a model with --tablet MODEL")
        if tablet is None and find_tablet(header.vendor_id, header.product_id) is None:
            raise UnsupportedTabletError(
                f"{where}: none of its devices is a tablet penwalk reads from hidraw captures "
                f"({', '.join(describe(h) for h in [header, *ignored])})",
                hint=f"choose a device with --device-index N and force its model with --tablet MODEL; {EVDEV_HINT}")
    return tablet_for_capture(header, where, tablet), header.device


def _hid_source(path: Path, *, speed: str | float = "max", device_index: int | None = None) -> CaptureReplaySource:
    return CaptureReplaySource(path, speed=speed, device_index=device_index, allow_truncated_tail=True)


def _evemu_spec(path: Path, tablet: str | None, device_index: int | None, note: Callable[[str], None] | None,
                reader: Callable[[Any], Any] = EvemuReader) -> tuple[TabletSpec, int | None]:
    """An evemu capture's device: its axes say its geometry (``--tablet``/``--device-index`` do not apply)."""
    if tablet is not None or device_index is not None:
        option = "--tablet" if tablet is not None else "--device-index"
        raise ParameterError(f"{option} applies to hid-recorder captures; {os.fspath(path)} is an evemu capture",
                             hint="an evemu capture names its device and axes itself: leave the option out")
    spec = evemu_spec(path, reader)
    if note is not None and not spec.source.startswith(MEASURED_UNITS):  # say how positions became mm
        note(f"{os.fspath(path)}: {spec.source}")
    return spec, None


def _evemu_samples(path: Path, device_index: int | None = None) -> Iterator[np.ndarray]:
    return iter_evemu_samples(path)


def _evemu_source(path: Path, *, speed: str | float = "max", device_index: int | None = None) -> EvemuReplaySource:
    return EvemuReplaySource(path, speed=speed)


def _librecord_reader(device_index: int | None) -> Callable[[Any], Any]:
    """A libinput record reader of the chosen device (default: the first penwalk can read)."""
    from ..devices.evframes import device_kind
    from ..formats.librecord import LibinputRecordReader

    return lambda path: LibinputRecordReader(path, device_index, lambda desc: device_kind(desc) is not None)


def _librecord_spec(path: Path, tablet: str | None, device_index: int | None,
                    note: Callable[[str], None] | None) -> tuple[TabletSpec, int | None]:
    """A libinput record capture's device: its evdev description says its geometry (``--tablet`` does not apply)."""
    if tablet is not None:
        raise ParameterError(f"--tablet applies to hid-recorder captures; {os.fspath(path)} is a libinput record "
                             "capture", hint="it names its devices and axes itself: leave the option out")
    with _librecord_reader(device_index)(path) as reader:
        chosen, devices = reader.device_index, list(reader.devices)
    if note is not None and (len(devices) > 1 or chosen > 0):
        note(f"{os.fspath(path)}: reading device {chosen} ({devices[chosen].name!r}) of its devices "
             "(choose with --device-index N)")
    spec = evemu_spec(path, _librecord_reader(device_index))
    if note is not None and not spec.source.startswith(MEASURED_UNITS):
        note(f"{os.fspath(path)}: {spec.source}")
    return spec, chosen


def _librecord_source(path: Path, *, speed: str | float = "max", device_index: int | None = None) -> Any:
    return EvemuReplaySource(path, speed=speed, reader=_librecord_reader(device_index))


def _librecord_samples(path: Path, device_index: int | None = None) -> Iterator[np.ndarray]:
    return iter_evemu_samples(path, reader=_librecord_reader(device_index))


def _librecord_sniff(head: bytes) -> bool:
    from ..formats.librecord import looks_like_libinput_record

    return looks_like_libinput_record(head)


def _hid_samples(path: Path, device_index: int | None = None) -> Iterator[np.ndarray]:
    from .. import _native

    decoder = _native.make_decoder()
    with CaptureReader(path, device_index=device_index) as reader:
        for times, reports, lengths in reader.iter_event_arrays():
            yield decoder.decode_many([row[:n].tobytes() for row, n in zip(reports, lengths, strict=True)],
                                      times.tolist())  # fmt: skip


def _pointer_sniff(head: bytes) -> bool:
    from ..formats.pointerlog import FORMAT

    text = head[:256].lstrip().decode("utf-8", "replace")
    return text.startswith("{") and f'"format":"{FORMAT}"' in text.replace(" ", "")


def _pointer_header(path: Path) -> dict[str, Any]:
    from ..formats.pointerlog import LINE_HINT, read_pointer_log_header

    header = read_pointer_log_header(path)
    feet = header.get("feet", "alternate")  # a browser take binds feet its own way
    if feet not in FEET_MODES:
        raise CaptureFormatError(os.fspath(path), 1, f"header: feet must be one of {', '.join(FEET_MODES)}, "
                                 f"not {shown_value(feet)}", hint=LINE_HINT)  # fmt: skip
    return header


def _pointer_spec(path: Path, tablet: str | None, device_index: int | None,
                  note: Callable[[str], None] | None) -> tuple[TabletSpec, int | None]:
    """A browser take's virtual tablet (``--tablet``/``--device-index`` do not apply)."""
    from .web import pointer_log_spec

    if tablet is not None or device_index is not None:
        option = "--tablet" if tablet is not None else "--device-index"
        raise ParameterError(f"{option} applies to hid-recorder captures; {os.fspath(path)} is a browser take",
                             hint="a pointer log carries its page's geometry: leave the option out")
    return pointer_log_spec(_pointer_header(path)), None


def _pointer_source(path: Path, *, speed: str | float = "max", device_index: int | None = None) -> Any:
    from .web import PointerLogReplaySource

    return PointerLogReplaySource(path, speed=speed)


def _pointer_samples(path: Path, device_index: int | None = None) -> Iterator[np.ndarray]:
    from .web import iter_pointer_log_samples

    return iter_pointer_log_samples(path)


def _head_and_tail_lines(path: Path) -> tuple[list[bytes], list[bytes]]:
    """The whole lines in the first and in the last ``SPAN_BYTES`` of a file (one list if it is that short)."""
    with open_input(path, "capture") as f:
        try:
            head = f.read(SPAN_BYTES)
            size = os.fstat(f.fileno()).st_size
            if size <= SPAN_BYTES:
                lines = head.split(b"\n")[:-1]  # what follows the last newline is no whole line
                return lines, lines
            f.seek(size - SPAN_BYTES)
            tail = f.read(SPAN_BYTES)
        except OSError as exc:
            raise input_error(path, exc, "capture") from None
    return head.split(b"\n")[:-1], tail.split(b"\n")[1:-1]  # the tail's first piece is a line's end


def _event_span(path: Path) -> float:
    """hid-recorder and evemu: the time of the last ``E:`` line less the first's (times never go back)."""

    def seconds(lines: list[bytes]) -> float | None:
        for line in lines:
            m = _EVENT_TIME.match(line)
            if m is not None:
                return int(m[1]) + int(m[2]) / 1e6
        return None

    head, tail = _head_and_tail_lines(path)
    first, last = seconds(head), seconds(tail[::-1])
    return 0.0 if first is None or last is None else max(0.0, last - first)


def _pointer_span(path: Path) -> float:
    """A pointer log: the ``at`` (arrival, ns) of its last line less its first entry's."""

    def at(lines: list[bytes]) -> int | None:
        for line in lines:
            try:
                entry = json.loads(line)
            except (ValueError, RecursionError):
                continue
            value = entry.get("at") if isinstance(entry, dict) else None
            if isinstance(value, int) and not isinstance(value, bool):
                return value
        return None

    head, tail = _head_and_tail_lines(path)
    first, last = at(head[1:]), at(tail[::-1])  # the head's first line is the header
    return 0.0 if first is None or last is None else max(0.0, (last - first) / 1e9)


_LIBRECORD_EVENT = re.compile(rb"^\s*- \[\s*(\d+),\s*(\d+),")  # [sec, usec, type, code, value]


def _librecord_span(path: Path) -> float:
    """A libinput record capture: its last event's time less its first's (each device's times start at 0).

    Several devices in one file each count from their own first event, so the span is read
    as the largest time in the tail: never more than the longest device's take.
    """

    def seconds(lines: list[bytes]) -> list[float]:
        return [int(m[1]) + int(m[2]) / 1e6 for line in lines if (m := _LIBRECORD_EVENT.match(line)) is not None]

    _head, tail = _head_and_tail_lines(path)
    times = seconds(tail)
    return max(times, default=0.0)


def _no_pause_spans(path: Path) -> list[list[float | None]]:
    """A browser take's pauses are actions in the log, applied by its replay source where they happened."""
    return []


CAPTURE_FORMATS: Final[tuple[CaptureFormat, ...]] = (
    CaptureFormat("pointer-log", ".pointer.jsonl", _pointer_sniff, _pointer_spec, _pointer_source, _pointer_samples,
                  _no_pause_spans, _pointer_span,
                  feet=lambda path: str(_pointer_header(path).get("feet", "alternate"))),
    CaptureFormat("evemu", EVEMU_SUFFIX, looks_like_evemu, _evemu_spec, _evemu_source, _evemu_samples,
                  read_pause_spans, _event_span),
    CaptureFormat("libinput-record", ".yml", _librecord_sniff, _librecord_spec, _librecord_source,
                  _librecord_samples, _no_pause_spans, _librecord_span),
    CaptureFormat("hid-recorder", ".hid", lambda head: True, _hid_spec, _hid_source, _hid_samples,
                  read_pause_spans, _event_span),
)  # fmt: skip


def capture_format(path: Path) -> CaptureFormat:
    """The format of a capture file, from its first bytes.

    Raises:
        InputFileError: the file is missing, not a regular file, or cannot be read.
    """
    with open_input(path, "capture") as f:  # a FIFO or a directory is refused without reading
        try:
            head = f.read(SNIFF_BYTES)
        except OSError as exc:
            raise input_error(path, exc, "capture") from None
    for fmt in CAPTURE_FORMATS:
        if fmt.sniff(head):
            return fmt
    raise AssertionError("the last format accepts every file")


@dataclass(frozen=True)
class OpenedCapture:
    """A capture ready to replay: its format, tablet, device and paused spans (``open_capture``)."""

    path: Path
    format: CaptureFormat
    spec: TabletSpec
    device_index: int | None
    paused: list[list[float | None]]
    feet: str | None = None

    def feet_for(self, asked: FeetMode) -> FeetMode:
        """The feet mode of a take of this capture, when the user asked for ``asked``.

        Raises:
            ParameterError: the capture's take cannot bind feet that way (a browser take by serial).
        """
        if self.feet is None or asked == self.feet:
            return asked
        if asked == "auto":
            # The capture's header says which mode; SegmenterParams refuses one not in FEET_MODES.
            return cast(FeetMode, self.feet)
        raise ParameterError(f"--feet {asked} does not work for {os.fspath(self.path)}: its take needs "
                             f"--feet {self.feet} (every touch is a tool of its own)",
                             hint=f"leave --feet out ({self.feet})")

    def source(self, speed: str | float = "max") -> Any:
        """A new replay source of the capture (``penwalk.sources.Source``)."""
        return self.format.source(self.path, speed=speed, device_index=self.device_index)

    def samples(self) -> Iterator[np.ndarray]:
        """The capture's decoded samples in chunks, without a take (e.g. to list its pens)."""
        return self.format.samples(self.path, self.device_index)


def _with_description(fmt: CaptureFormat, path: Path, description: Path) -> CaptureFormat:
    """The evemu format reading ``path``'s events with the device described in ``description``."""
    if fmt.name != "evemu":
        raise ParameterError(f"--description goes with an evemu events file; {os.fspath(path)} is a {fmt.name} "
                             "capture", hint="leave --description out: this capture describes its device")
    with open_input(description, "description"):  # a missing or unreadable file: one line, exit 2
        pass
    reader = functools.partial(EvemuReader, description=description)

    def spec(p: Path, tablet: str | None, device_index: int | None,
             note: Callable[[str], None] | None) -> tuple[TabletSpec, int | None]:
        return _evemu_spec(p, tablet, device_index, note, reader)

    def source(p: Path, *, speed: str | float = "max", device_index: int | None = None) -> EvemuReplaySource:
        return EvemuReplaySource(p, speed=speed, reader=reader)

    def samples(p: Path, device_index: int | None = None) -> Iterator[np.ndarray]:
        return iter_evemu_samples(p, reader=reader)

    return dataclasses.replace(fmt, spec=spec, source=source, samples=samples)


def open_capture(path: Path, *, tablet: str | None = None, device_index: int | None = None,
                 note: Callable[[str], None] | None = None, description: Path | None = None) -> OpenedCapture:
    """Open a capture of any format the way every caller does (module docstring).

    Args:
        path: the capture.
        tablet: a model that overrides the capture's USB ids (hid-recorder; ``--tablet``).
        device_index: the device of a multi-device capture (hid-recorder; ``--device-index``).
        note: told, in one line, what the reading chose (e.g. the devices ignored).
        description: an evemu events file's device description, a file of its own (``--description``).

    Raises:
        InputFileError: the file cannot be read.
        CaptureFormatError: a malformed header (names the line).
        ParameterError: ``device_index`` names no device, ``tablet`` no model, or an
            option that does not apply to the format.
        UnsupportedTabletError: the device is not a tablet penwalk reads.
        CaptureFormatError: the capture spans more than the longest take (``MAX_TAKE_S``).
    """
    from ..take.span import check_take_span

    fmt = capture_format(path)
    if description is not None:
        fmt = _with_description(fmt, path, description)
    spec, device = fmt.spec(path, tablet, device_index, note)
    check_take_span(fmt.span(path), os.fspath(path), capture=True)
    return OpenedCapture(path, fmt, spec, device, fmt.pause_spans(path), fmt.feet(path))
