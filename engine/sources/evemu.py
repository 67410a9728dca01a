"""evemu capture replay: a kernel input device's recorded events through the same frame decoder and ring.

>>> import asyncio
>>> from importlib import resources
>>> from penwalk.sources.evemu import EvemuReplaySource
>>> walk = resources.files("penwalk.data") / "touch-walk.evemu"
>>> async def count():
...     async with EvemuReplaySource(walk, speed="max") as source:
...         n = sum([len(batch) async for batch in source])
...     return n, source.spec.family, source.decoder_stats()["frames"] > 0
>>> samples, family, framed = asyncio.run(count())
>>> samples > 100, family, framed
(True, 'evdev-touchscreen', True)

Read by ``EvemuReader`` on a producer thread, decoded by the live source's ``FrameDecoder``, at
the capture's pace, a factor or flat out, never dropping; ``fed_end`` is how far into the file
the fed frames go, so a replay stopped early copies the capture up to there (docs/evdev.md).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from typing import Any, Final

import numpy as np

from ..devices import evcodes as ec
from ..devices.evframes import FrameDecoder, UnsupportedDeviceError
from ..formats.evemu import EvemuReader
from ..formats.input_files import open_input
from ..tablets import TabletSpec
from .replay import InputLines, ReplayThreadSource, parse_speed

CHUNK_EVENTS: Final = 4096  # events decoded per push when replaying flat out (then up to the frame's end)
MAX_CHUNK_EVENTS: Final = 16 * CHUNK_EVENTS  # pushed even inside a frame: a file without SYN_REPORT is bounded too


def open_evemu(source: str | os.PathLike[str] | InputLines,
               reader: Callable[[Any], Any] = EvemuReader) -> tuple[Any, FrameDecoder]:
    """The capture's reader (header read) and a frame decoder for its device.

    ``reader(path)`` opens the capture: an ``EvemuReader`` by default, or any reader of
    kernel events with its ``description`` (``penwalk.formats.librecord.LibinputRecordReader``).

    Raises:
        CaptureFormatError: a malformed header.
        UnsupportedDeviceError: a device penwalk cannot read (the message says what it lacks).
    """
    opened = reader(source)
    try:
        return opened, FrameDecoder(opened.description)
    except UnsupportedDeviceError as exc:
        opened.close()
        name = source.name if isinstance(source, InputLines) else os.fspath(source)
        raise UnsupportedDeviceError(f"{name}: {exc}") from None


def evemu_spec(path: str | os.PathLike[str], reader: Callable[[Any], Any] = EvemuReader) -> TabletSpec:
    """The tablet geometry of an evemu capture's device (reads only the header)."""
    opened, frames = open_evemu(path, reader)
    opened.close()
    return frames.spec


def iter_evemu_samples(path: str | os.PathLike[str], chunk_events: int = CHUNK_EVENTS,
                       reader: Callable[[Any], Any] = EvemuReader) -> Iterator[np.ndarray]:
    """Decode a whole capture, streaming: ``SAMPLE_DTYPE`` arrays, times relative to its first event."""
    opened, frames = open_evemu(path, reader)
    with opened:
        chunk: list[tuple[int, int, int, int]] = []
        for event in opened:
            chunk.append(event)
            if len(chunk) >= chunk_events:
                yield frames.feed(chunk)
                chunk = []
        yield frames.feed(chunk)


class EvemuReplaySource(ReplayThreadSource):
    """Replays an evemu capture at recorded timing, a factor, or flat out (``speed``).

    Args:
        path: the capture.
        speed: ``"realtime"``, ``"max"`` or a factor.

    Attributes:
        spec: the device's geometry (``FrameDecoder.spec``).
        description: the capture's device description.
        first_report_ns: the capture's first event (the take's t0), once read.
        fed_end: how many bytes of the file the take was fed: its header, then whole
            frames (the end of the last one fed, or of the file once it was all fed).

    Raises:
        CaptureFormatError: on open for the header; later lines raise on the producer
            thread and reach the consumer as ``error``.
    """

    def __init__(self, path: str | os.PathLike[str], *, speed: str | float = "max",
                 reader: Callable[[Any], Any] | None = None, **kwargs: Any) -> None:
        self.path = os.fspath(path)
        # An evemu file is read through InputLines, which knows where each line ends (fed_end);
        # another reader of kernel events (libinput record's YAML) is copied whole.
        self._lines: InputLines | None = None
        if reader is None or reader is EvemuReader or getattr(reader, "func", None) is EvemuReader:
            self._lines = InputLines(open_input(path, "capture"), path)
        try:
            self.reader, self.frames = open_evemu(self._lines or path, reader or EvemuReader)
        except BaseException:
            if self._lines is not None:
                self._lines.close()
            raise
        self.fed_end: int | None = self._lines.start if self._lines is not None else None
        self.description = self.reader.description
        self.spec = self.frames.spec
        super().__init__(**kwargs)
        self.speed = parse_speed(speed)
        self.first_report_ns: int | None = None
        self.events = 0

    def _produce(self) -> None:
        start = time.monotonic_ns()
        chunk: list[tuple[int, int, int, int]] = []
        paced = self.speed > 0
        for event in self.reader:
            if self.first_report_ns is None:
                self.first_report_ns = event[0]
            chunk.append(event)
            frame_end = event[1] == ec.EV_SYN  # every record of the events so far is decoded here
            if len(chunk) < MAX_CHUNK_EVENTS and not (frame_end and (paced or len(chunk) >= CHUNK_EVENTS)):
                continue
            if paced:
                delay = start + int(event[0] / self.speed) - time.monotonic_ns()
                if delay > 0 and self._end.wait(delay / 1e9):
                    return
            if self._end.is_set():  # a stop request: these events are not fed
                return
            self._feed(chunk)
            chunk = []
        if not self._end.is_set():
            self._feed(chunk)  # fed_end: the whole file, comments after the last frame too

    def _feed(self, chunk: list[tuple[int, int, int, int]]) -> None:
        """Decode and push a run of events, then note where in the file it ends."""
        self._push(self.frames.feed(chunk))
        self.events += len(chunk)
        if self._lines is not None:
            self.fed_end = self._lines.end

    def _push(self, records: np.ndarray) -> None:
        """Publish records, waiting for room: a replay never drops."""
        done = 0
        while done < len(records):
            room = self.ring.capacity - self.ring.fill()
            if room == 0:
                if self._stop_event.wait(0.0005):  # the consumer is behind: let it drain
                    return
                continue
            n = min(room, len(records) - done)
            self.ring.push(records[done : done + n])
            done += n
            self.wake()

    def _stop(self) -> None:
        super()._stop()  # the producer thread has ended: nothing reads the file any more
        self.reader.close()
        if self._lines is not None:
            self._lines.close()

    def decoder_stats(self) -> dict[str, int]:
        """The frame decoder's counters (events, frames, records, syn_dropped, contacts)."""
        return dict(self.frames.stats)
