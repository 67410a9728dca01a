"""Capture replay: report arrays from a capture file or from memory, through the same ring and consumer.

>>> import asyncio
>>> from importlib import resources
>>> from penwalk.sources import CaptureReplaySource, parse_speed
>>> demo = resources.files("penwalk.data") / "demo.hid"
>>> parse_speed("realtime"), parse_speed("max"), parse_speed("2.5")
(1.0, 0.0, 2.5)
>>> async def count():
...     async with CaptureReplaySource(demo, speed="max") as source:
...         return sum([len(batch) async for batch in source]) > 0, source.reports > 0
>>> asyncio.run(count())
(True, True)

Replay goes through the same ring and consumer as a live tablet, but waits for room where a
live producer drops and counts: a file can wait, and a dropped sample would make replays differ.
"""

from __future__ import annotations

import io
import os
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from typing import Any, BinaryIO, Final

import numpy as np

from .. import _native
from ..errors import ParameterError
from .base import _ThreadedFeedSource, events_to_arrays

REPLAY_CHUNK: Final = 4096  # reports decoded per feed call during replay
# A replay at max speed hands the consumer batches as large as the ring holds: the segmenter's
# batch route pays per batch and per footprint, not per sample (penwalk.benchmarks.segment,
# "whole-pipeline replay"), so larger batches than a live tablet's are cheaper per sample.
REPLAY_RING_CAPACITY: Final = 1 << 17  # 131 072 samples, 6 MB
REPLAY_BATCH: Final = 1 << 16


def parse_speed(speed: str | float) -> float:
    """Replay speed: ``"realtime"`` (1.0), ``"max"`` (0.0 = no pacing) or a positive factor.

    Raises:
        ParameterError: anything else.
    """
    if isinstance(speed, (int, float)):
        value = float(speed)
    elif speed == "realtime":
        value = 1.0
    elif speed == "max":
        value = 0.0
    else:
        try:
            value = float(speed)
        except ValueError:
            raise ParameterError(f"--speed must be realtime, max or a positive factor, not {speed!r}") from None
    if value < 0 or not np.isfinite(value):
        raise ParameterError(f"--speed must be realtime, max or a positive factor, not {speed!r}")
    return value


class InputLines:
    """The lines of a replay's input file, and how far into the file the lines read so far go.

    A reader is handed this in place of its file (``penwalk.formats.evemu.EvemuReader``,
    ``penwalk.formats.pointerlog.read_pointer_log``) and reads its lines as bytes, as from the
    file, while its replay source notes ``end`` after each whole unit it fed the take: the
    take's copy of its capture is then the file's first ``end`` bytes
    (``penwalk.run.record.copy_replayed_part``).

    Attributes:
        name: the file's name (for the reader's messages).
        start: the byte offset where the latest line read starts.
        end: the byte offset just past it.
    """

    def __init__(self, file: BinaryIO, name: str | os.PathLike[str]) -> None:
        self._file = file
        self.name = os.fspath(name)
        self._last = b""  # the latest line

    @property
    def end(self) -> int:
        """The byte offset just past the latest line read."""
        # The lines come from the file's own iterator (no Python call per line): it knows where it is.
        return self._file.tell()

    @property
    def start(self) -> int:
        """The byte offset where the latest line read starts."""
        return self.end - len(self._last)

    def readline(self) -> bytes:
        """The next line (empty at the end of the file)."""
        self._last = self._file.readline()
        return self._last

    def read(self, size: int = -1) -> Any:
        """Readers take whole lines; ``read`` is here for those that check for a stream."""
        raise io.UnsupportedOperation("read by lines")

    def __iter__(self) -> Iterator[bytes]:
        for line in self._file:
            self._last = line
            yield line

    def close(self) -> None:
        """Close the file."""
        self._file.close()


class ReplayThreadSource(_ThreadedFeedSource):
    """A replay's producer thread, which a stop request ends between whole units of its input.

    ``request_stop`` does not wait for the producer: it finishes the unit it is pushing (a
    run of reports, a run of evemu frames), while the consumer keeps draining, and ends.  So
    a take that was stopped holds whole units of its input, no more and no fewer than its
    source says it fed (``reports``, ``fed_end``), and the take's copy of its capture is
    exactly what was replayed.  ``_stop`` (``aclose``) also ends a push waiting for room.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._end = threading.Event()  # set by a stop request: no unit is started after it

    def request_stop(self) -> None:
        """End after the unit being pushed (from any thread; does not wait)."""
        self._end.set()
        self.wake()

    def _stop(self) -> None:
        self._end.set()
        super()._stop()


class ReplaySource(ReplayThreadSource):
    """Replays report arrays (from a capture file or memory) at recorded timing, a factor, or flat out.

    Args:
        chunks: iterable of ``(times_ns int64[N], reports uint8[N, W], lengths uint16[N])``
            with times relative to the first report.
        speed: ``"realtime"``, ``"max"`` or a factor (2.0 = twice as fast).
    """

    def __init__(self, chunks: Iterable[tuple[np.ndarray, np.ndarray, np.ndarray]], *, speed: str | float = "max",
                 **kwargs: Any) -> None:
        kwargs.setdefault("capacity", REPLAY_RING_CAPACITY)
        kwargs.setdefault("batch", REPLAY_BATCH)
        super().__init__(**kwargs)
        self.speed = parse_speed(speed)
        self._chunks = chunks
        self.reports = 0
        self.first_report_ns: int | None = None  # the take's t0 (a capture's first report)

    def _produce(self) -> None:
        start = time.monotonic_ns()
        for times_ns, reports, lengths in self._chunks:
            if self.first_report_ns is None and len(times_ns):
                self.first_report_ns = int(times_ns[0])
            for lo in range(0, len(times_ns), REPLAY_CHUNK):
                if self._end.is_set():
                    return
                hi = min(lo + REPLAY_CHUNK, len(times_ns))
                t = times_ns[lo:hi]
                if self.speed > 0:
                    self._pace(start, t, reports[lo:hi], lengths[lo:hi])
                else:
                    self._feed(t, reports[lo:hi], lengths[lo:hi])

    def _pace(self, start_ns: int, t: np.ndarray, reports: np.ndarray, lengths: np.ndarray) -> None:
        """Feed reports when their (scaled) recorded time has come, in runs that are due together."""
        i = 0
        while i < len(t):
            due = start_ns + int(t[i] / self.speed)
            delay = due - time.monotonic_ns()
            if delay > 0 and self._end.wait(delay / 1e9):
                return
            now_rel = (time.monotonic_ns() - start_ns) * self.speed
            j = int(np.searchsorted(t, now_rel, side="right"))
            j = max(j, i + 1)
            self._feed(t[i:j], reports[i:j], lengths[i:j])
            i = j

    def _feed(self, t: np.ndarray, reports: np.ndarray, lengths: np.ndarray) -> None:
        """Decode and push, waiting for room: a replay never drops."""
        done = 0
        while done < len(t):
            room = self.ring.capacity - self.ring.fill()
            if room < len(t) - done and room < min(2 * REPLAY_CHUNK, self.ring.capacity // 2):
                # Ring nearly full: the consumer is behind; let it drain (replay may wait).  (Half a
                # small ring is room enough: it never has 2 chunks' room.)
                if self._stop_event.wait(0.0005):
                    return
                continue
            n = min(len(t) - done, max(1, room // 2))  # each report yields at most 2 samples
            # The wake written in C where it is an fd C may write (an eventfd, a pipe), else here.
            pushed = _native.feed_reports(self.ring, self.decoder, reports[done : done + n], lengths[done : done + n],
                                          t[done : done + n], self.wake_fd if self._wake_in_c else -1)
            if pushed and not self._wake_in_c:
                self.wake()
            done += n
            self.reports += n


class CaptureReplaySource(ReplaySource):
    """Replays a hid-recorder capture file through the ring (streaming: never loads it whole).

    Args:
        path: the capture.
        speed: as for ``ReplaySource``.
        device_index: the device to read of a capture holding several (``D:`` lines).
        allow_truncated_tail: a last line cut off without its newline (a take that ended
            mid-write) is dropped instead of refused; ``truncated_tail`` then says so.
    """

    def __init__(self, path: str | os.PathLike[str], *, speed: str | float = "max", device_index: int | None = None,
                 allow_truncated_tail: bool = False, **kwargs: Any) -> None:
        from ..formats.hidrecord import CaptureReader

        self.path = os.fspath(path)
        self.capture = CaptureReader(path, device_index=device_index)  # one device of a multi-device capture
        self.capture.allow_truncated_tail = allow_truncated_tail
        self.header = self.capture.header
        super().__init__(self.capture.iter_event_arrays(), speed=speed, **kwargs)

    @property
    def truncated_tail(self) -> bool:
        """Whether the capture's cut-off last line was dropped."""
        return bool(self.capture.truncated_tail)

    def _stop(self) -> None:
        super()._stop()  # the producer thread has ended: nothing reads the file any more
        self.capture.close()


class MemoryReplaySource(ReplaySource):
    """Replays ``(t_ns, report_bytes)`` pairs held in memory (the simulator's output)."""

    def __init__(self, events: Sequence[tuple[int, bytes]], *, speed: str | float = "max", **kwargs: Any) -> None:
        super().__init__([events_to_arrays(events)], speed=speed, **kwargs)
