"""Sample sources: report producers feeding a ring that an asyncio task drains.

>>> import asyncio
>>> from penwalk.simulate import simulate_walk
>>> from penwalk.source import MemoryReplaySource
>>> walk = simulate_walk(path="straight", steps=2, seed=1)
>>> async def count():
...     n = 0
...     async with MemoryReplaySource(walk.events, speed="max") as source:
...         async for batch in source:
...             n += len(batch)
...     return n
>>> asyncio.run(count()) > 100
True

Every source has the same shape (STYLE rule 3): a producer (the native reader thread
on a hidraw fd, a hidapi read thread, or a capture replay thread) decodes reports into
a single-producer / single-consumer ring and writes an eventfd; the consumer is an
asyncio task that registered that eventfd with ``loop.add_reader`` once and, on each
wake, drains everything into a NumPy batch.  ``async for batch in source`` yields
``SAMPLE_DTYPE`` arrays (copies: keep them as long as you like) until the producer
ends; ``source.lost`` then says whether the device went away and why.

Replay goes through the same ring and consumer as a live tablet, so what is tested
on captures is what runs on the device.  Live producers never block: a full ring
drops and counts (``stats()["dropped"]``); replay instead waits for room, since a file
can wait and a dropped sample would make replays differ.
"""

from __future__ import annotations

import asyncio
import os
import threading
import time
from collections.abc import AsyncIterator, Callable, Iterable, Sequence
from typing import Any, Final

import numpy as np

from . import _native
from ._dtypes import RAW_DTYPE, SAMPLE_DTYPE
from .decode import ReferenceDecoder
from .errors import ParameterError

DEFAULT_RING_CAPACITY: Final = 1 << 16  # 65 536 samples: > 5 minutes of a 200 Hz tablet
DEFAULT_BATCH: Final = 8192
REPLAY_CHUNK: Final = 4096  # reports decoded per feed call during replay
# The records as opaque 48-byte items: NumPy copies a structured array field by field
# (5 us for one record, 110 us for 4096); as plain bytes it is a memcpy (1.5 us / 4.5 us).
_RECORD_BYTES: Final = np.dtype((np.void, SAMPLE_DTYPE.itemsize))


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


class RingSource:
    """Base of every source: a ring, a wake eventfd and the asyncio drain loop.

    Subclasses start a producer in ``_start()`` and make ``_producer_done()`` true
    when it has ended (after writing the eventfd one last time).
    """

    def __init__(self, *, capacity: int = DEFAULT_RING_CAPACITY, batch: int = DEFAULT_BATCH) -> None:
        self.ring = _native.make_ring(capacity)
        self.wake_fd = os.eventfd(0, os.EFD_NONBLOCK | os.EFD_CLOEXEC)
        self._buffer = np.zeros(batch, SAMPLE_DTYPE)
        self._buffer_bytes = self._buffer.view(_RECORD_BYTES)
        self._started = False
        self._closed = False
        self.lost: str | None = None  # why the device went away, if it did
        self.drained = 0  # samples handed to the consumer
        self.wake_ns = 0  # CLOCK_MONOTONIC time of the consumer's latest wake (latency attribution)

    # -- producer side, for subclasses ------------------------------------------------

    def _start(self) -> None:
        raise NotImplementedError

    def _stop(self) -> None:
        """Ask the producer to end and wait for it."""

    def _producer_done(self) -> bool:
        raise NotImplementedError

    def _on_wake(self) -> None:
        """Work to do on each wake before the samples are drained (the capture tee)."""

    def _adjust(self, batch: np.ndarray) -> np.ndarray:
        """A hook to adjust a drained batch before it is yielded."""
        return batch

    def _batch(self, n: int) -> np.ndarray:
        """A copy of the first ``n`` drained records, adjusted (a memcpy: see _RECORD_BYTES)."""
        self.drained += n
        return self._adjust(self._buffer_bytes[:n].copy().view(SAMPLE_DTYPE))

    def wake(self) -> None:
        """Wake the consumer (eventfd write; safe from any thread)."""
        os.eventfd_write(self.wake_fd, 1)

    def request_stop(self) -> None:
        """Ask the producer to end early (the user quit); the consumer then finishes."""
        self._stop()
        self.wake()

    # -- consumer side ------------------------------------------------------------------

    def dropped(self) -> int:
        """Samples the ring has dropped so far (cheap: the consumer asks on every batch)."""
        return int(self.ring.stats()["dropped"])

    def stats(self) -> dict[str, Any]:
        """Ring counters (written, dropped, high water ...) plus what the consumer drained."""
        out = dict(self.ring.stats())
        out["drained"] = self.drained
        return out

    def __aiter__(self) -> AsyncIterator[np.ndarray]:
        return self.batches()

    async def batches(self) -> AsyncIterator[np.ndarray]:
        """Yield batches of samples until the producer has ended and the ring is empty."""
        loop = asyncio.get_running_loop()
        waiter: asyncio.Future[None] | None = None  # set while the drain loop waits for a wake
        pending = True  # a wake (or a full buffer) not yet followed by a drain

        def on_wake() -> None:
            nonlocal pending
            self.wake_ns = time.monotonic_ns()
            # Read the eventfd here: it is level-triggered and would fire again otherwise.
            try:
                os.eventfd_read(self.wake_fd)
            except BlockingIOError:
                pass
            pending = True
            if waiter is not None and not waiter.done():
                waiter.set_result(None)

        loop.add_reader(self.wake_fd, on_wake)  # once for the whole iteration (STYLE rule 3)
        try:
            if not self._started:
                self._started = True
                self._start()
            while True:
                if not pending:
                    if self._producer_done():
                        self._on_wake()
                        n = self.ring.drain_into(self._buffer)  # anything pushed just before the end
                        if n:
                            yield self._batch(n)
                            continue
                        break
                    # No wakeup is lost: every push writes the eventfd, and on_wake runs
                    # only while this task is suspended, so a push after the last drain
                    # either set `pending` (the task was suspended at the yield) or will
                    # complete this future.  A bare future: less work than asyncio.Event.
                    waiter = loop.create_future()
                    try:
                        await waiter
                    finally:
                        waiter = None
                pending = False
                self._on_wake()
                n = self.ring.drain_into(self._buffer)
                if n:
                    pending = n == len(self._buffer)  # a full buffer: the ring may hold more
                    yield self._batch(n)
        finally:
            loop.remove_reader(self.wake_fd)

    async def aclose(self) -> None:
        """Stop the producer and release the eventfd."""
        if self._closed:
            return
        self._closed = True
        await asyncio.get_running_loop().run_in_executor(None, self._stop)
        os.close(self.wake_fd)

    async def __aenter__(self) -> RingSource:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()


class CaptureTee:
    """Every raw report of a live source, written to a capture by the consumer.

    The producer (the native reader thread, or the hidapi read thread) pushes each
    report as read, stamped like its samples, into ``ring`` (``RAW_DTYPE`` records in
    sample-sized slots); the consumer empties it into the ``CaptureWriter`` on each wake,
    so disk writes never touch the producer.  ``quantize`` truncates sample times to the
    capture's whole microseconds from its first report, so that replaying the capture
    reproduces the take exactly.
    """

    def __init__(self, writer: Any, capacity: int) -> None:
        self.writer = writer
        self.ring = _native.make_ring(capacity)
        self.first_report_ns: int | None = None
        self._buffer = np.zeros(min(capacity, DEFAULT_BATCH), SAMPLE_DTYPE)

    def drain(self) -> None:
        """Write every report waiting in the ring (consumer side)."""
        while True:
            n = self.ring.drain_into(self._buffer)
            if not n:
                break
            raw = self._buffer[:n].view(RAW_DTYPE)
            if self.first_report_ns is None:
                self.first_report_ns = int(raw["t_ns"][0])
            write = self.writer.write
            for t_ns, length, data in zip(raw["t_ns"].tolist(), raw["len"].tolist(), raw["data"], strict=True):
                write(t_ns, data[:length].tobytes())
        self.writer.flush_if_due()

    def quantize(self, batch: np.ndarray) -> np.ndarray:
        """Sample times in the capture's resolution (whole microseconds from its first report)."""
        if self.first_report_ns is not None:
            rel = batch["t_ns"] - self.first_report_ns
            batch["t_ns"] = self.first_report_ns + (rel // 1000) * 1000
        return batch


class FdSource(RingSource):
    """Live reports read from a file descriptor by the native reader thread.

    The fd is a hidraw node on Linux; tests use one end of a SOCK_SEQPACKET socketpair,
    which keeps report boundaries the same way.

    With ``capture`` (a ``penwalk.capture.CaptureWriter``) every report read is also
    written to the capture, through a ``CaptureTee`` the reader thread fills.

    Args:
        fd: the open descriptor (not closed by the source).
        hidraw: the fd is a real hidraw node (the reader may then issue GET_FEATURE 5 itself).
        capture: where to write every raw report, or None.
        service: called with the source on every wake, in the consumer (e.g. to answer
            the reader's GET_FEATURE 5 requests or redo a lost mode switch).
    """

    def __init__(self, fd: int, *, hidraw: bool = False, capture: Any = None,
                 service: Callable[[FdSource], None] | None = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.fd = fd
        self.service = service  # device upkeep on each wake (GET_FEATURE 5 answers, mode switch)
        self.tee = CaptureTee(capture, self.ring.capacity) if capture is not None else None
        self.reader = _native.make_reader(fd, self.ring, self.wake_fd, hidraw=hidraw,
                                          raw_ring=self.tee.ring if self.tee else None)

    @property
    def first_report_ns(self) -> int | None:
        """Time of the first report read (the take's t0), once the tee has seen it."""
        return self.tee.first_report_ns if self.tee else None

    def _on_wake(self) -> None:
        if self.service is not None:
            self.service(self)
        if self.tee is not None:
            self.tee.drain()

    def _adjust(self, batch: np.ndarray) -> np.ndarray:
        return self.tee.quantize(batch) if self.tee else batch

    def _start(self) -> None:
        self.reader.start()

    def _stop(self) -> None:
        self.reader.stop()

    def stop_reading(self) -> None:
        """End the take from any thread: stop the reader, then wake the consumer to finish."""
        self.reader.stop()
        self.wake()

    request_stop = stop_reading

    def _producer_done(self) -> bool:
        state = self.reader.state
        if state == "device_lost" and self.lost is None:
            err = self.reader.errno
            self.lost = f"read error: {os.strerror(err)}" if err else "device closed (unplugged?)"
        return state in ("device_lost", "stopped")

    def stats(self) -> dict[str, Any]:
        """Reader counters (reads, decode errors by cause) and ring counters."""
        out = dict(self.reader.stats())
        out.update(super().stats())
        return out

    def inject_feature5(self, reply: bytes) -> None:
        """Hand a GET_FEATURE 5 reply to the reader thread's decoder."""
        self.reader.inject_feature5(reply)


class _ThreadedFeedSource(RingSource):
    """A Python producer thread that decodes reports into the ring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.decoder = _native.make_decoder()
        self._stop_event = threading.Event()
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def _start(self) -> None:
        self._thread = threading.Thread(target=self._run_guarded, name=type(self).__name__, daemon=True)
        self._thread.start()

    def _stop(self) -> None:
        self._stop_event.set()
        if self._thread is not None:
            self._thread.join()

    def _producer_done(self) -> bool:
        return self._done.is_set()

    def _run_guarded(self) -> None:
        try:
            self._produce()
        except BaseException as exc:  # noqa: BLE001 - handed to the consumer via .error
            self.error = exc
        finally:
            self._done.set()
            self.wake()

    def _produce(self) -> None:
        raise NotImplementedError

    def decoder_stats(self) -> dict[str, int]:
        """The producer's decoder counters."""
        return dict(self.decoder.stats)


class ReplaySource(_ThreadedFeedSource):
    """Replays report arrays (from a capture file or memory) at recorded timing, a factor, or flat out.

    Args:
        chunks: iterable of ``(times_ns int64[N], reports uint8[N, W], lengths uint16[N])``
            with times relative to the first report.
        speed: ``"realtime"``, ``"max"`` or a factor (2.0 = twice as fast).
    """

    def __init__(self, chunks: Iterable[tuple[np.ndarray, np.ndarray, np.ndarray]], *, speed: str | float = "max",
                 **kwargs: Any) -> None:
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
                if self._stop_event.is_set():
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
            if delay > 0 and self._stop_event.wait(delay / 1e9):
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
            if room < len(t) - done and room < 2 * REPLAY_CHUNK:
                # Ring nearly full: the consumer is behind; let it drain (replay may wait).
                if self._stop_event.wait(0.0005):
                    return
                continue
            n = min(len(t) - done, max(1, room // 2))  # each report yields at most 2 samples
            _native.feed_reports(self.ring, self.decoder, reports[done : done + n], lengths[done : done + n],
                                 t[done : done + n], self.wake_fd)
            done += n
            self.reports += n


class CaptureReplaySource(ReplaySource):
    """Replays a hid-recorder capture file through the ring (streaming: never loads it whole)."""

    def __init__(self, path: str | os.PathLike[str], *, speed: str | float = "max", **kwargs: Any) -> None:
        from .capture import CaptureReader

        self.capture = CaptureReader(path)
        self.header = self.capture.header
        super().__init__(self.capture.iter_event_arrays(), speed=speed, **kwargs)

    def _stop(self) -> None:
        super()._stop()  # the producer thread has ended: nothing reads the file any more
        self.capture.close()


class MemoryReplaySource(ReplaySource):
    """Replays ``(t_ns, report_bytes)`` pairs held in memory (the simulator's output)."""

    def __init__(self, events: Sequence[tuple[int, bytes]], *, speed: str | float = "max", **kwargs: Any) -> None:
        super().__init__([events_to_arrays(events)], speed=speed, **kwargs)


def events_to_arrays(events: Sequence[tuple[int, bytes]], width: int = 64) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t_ns, bytes)`` pairs as the (times, reports, lengths) arrays replay feeds on."""
    n = len(events)
    times = np.fromiter((t for t, _ in events), np.int64, count=n)
    lengths = np.fromiter((min(len(r), width) for _, r in events), np.uint16, count=n)
    reports = np.zeros((n, width), np.uint8)
    for i, (_, r) in enumerate(events):
        b = bytes(r[:width])
        reports[i, : len(b)] = np.frombuffer(b, np.uint8)
    return times, reports, lengths


class CallbackSource(_ThreadedFeedSource):
    """Reports handed in from another thread (the portable hidapi read loop).

    ``push_report(t_ns, data)`` may be called from any one producer thread; ``end(reason)``
    finishes the source (``reason`` set means the device was lost).  With ``capture`` every
    report is also written to it, through a ``CaptureTee``.
    """

    def __init__(self, *, capture: Any = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.tee = CaptureTee(capture, self.ring.capacity) if capture is not None else None
        self.feature5: Callable[[Any, int], np.ndarray] | None = None  # answers GET_FEATURE 5 requests

    @property
    def first_report_ns(self) -> int | None:
        """Time of the first report (the take's t0), once the tee has seen it."""
        return self.tee.first_report_ns if self.tee else None

    def _start(self) -> None:
        """Nothing to start: the caller's thread produces."""

    def _stop(self) -> None:
        self._done.set()
        self.wake()

    def _on_wake(self) -> None:
        if self.tee is not None:
            self.tee.drain()

    def _adjust(self, batch: np.ndarray) -> np.ndarray:
        return self.tee.quantize(batch) if self.tee else batch

    def push_report(self, t_ns: int, data: bytes) -> None:
        """Decode one report and publish it (never blocks: a full ring drops and counts)."""
        if self.tee is not None:
            self.tee.ring.push(_native.raw_record(t_ns, data))
        times, reports, lengths = events_to_arrays([(t_ns, data)])
        _native.feed_reports(self.ring, self.decoder, reports, lengths, times, self.wake_fd)
        if self.feature5 is not None and self.decoder.take_feature5_requests():
            # Data on a channel with no known tool: ask the tablet which tool it is (PROTOCOL.md 2).
            self.ring.push(self.feature5(self.decoder, t_ns))
            self.wake()

    def end(self, reason: str | None = None) -> None:
        """The producer is finished; ``reason`` says why the device was lost, if it was."""
        if reason:
            self.lost = reason
        self._done.set()
        self.wake()


class HidapiSource(CallbackSource):
    """A tablet read through hidapi on a thread: the portable path where there is no hidraw fd.

    Same decoder, ring and consumer as the native reader; the read thread is
    ``penwalk.device.HidapiReadLoop`` (stamps with time.monotonic_ns right after read).

    Args:
        tablet: an open ``penwalk.device.Tablet``.
        capture: optional ``CaptureWriter`` receiving every report.
    """

    def __init__(self, tablet: Any, *, capture: Any = None, **kwargs: Any) -> None:
        super().__init__(capture=capture, **kwargs)
        self.tablet = tablet
        self.feature5 = lambda decoder, t_ns: tablet.recover_tools(decoder, t_ns)
        self._loop: Any = None

    def _start(self) -> None:
        from .device import HidapiReadLoop

        self._loop = HidapiReadLoop(self.tablet, self.push_report, self._stop_event,
                                    on_lost=lambda exc: self.end(str(exc)))
        self._loop.start()

    def _stop(self) -> None:
        self._stop_event.set()
        if self._loop is not None:
            self._loop.join()
        if not self._done.is_set():
            self.end()

    def stop_reading(self) -> None:
        """End the take from any thread."""
        self._stop()


__all__ = [
    "CallbackSource",
    "CaptureTee",
    "HidapiSource",
    "CaptureReplaySource",
    "FdSource",
    "MemoryReplaySource",
    "ReferenceDecoder",
    "ReplaySource",
    "RingSource",
    "events_to_arrays",
    "parse_speed",
]
