"""The consumer every source shares: a ring, a wake (an eventfd, a pipe elsewhere) and the asyncio drain loop.

>>> import asyncio
>>> from penwalk.simulate.intuos import simulate_walk
>>> from penwalk.sources import MemoryReplaySource
>>> walk = simulate_walk(path="straight", steps=2, seed=1)
>>> async def drain():
...     sizes = []
...     async with MemoryReplaySource(walk.events, speed="max") as source:
...         async for batch in source:      # each wake drains everything the producer published
...             sizes.append(len(batch))
...     return sum(sizes) == source.drained, source.stats()["dropped"]
>>> asyncio.run(drain())                # a replay waits for room: nothing is ever dropped
(True, 0)

Producers write fixed-size records into the SPSC ring and its wake (``make_wake``); ``RingSource``
drains on each wake (``loop.add_reader``) into ``SAMPLE_DTYPE`` batches (copies) until the
producer ends, then ``source.lost`` says why (docs/architecture.md).
"""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import os
import socket
import sys
import threading
import time
from collections.abc import AsyncIterator, Callable, Sequence
from typing import Any, Final, Protocol, runtime_checkable

import numpy as np

from .. import _native
from .._dtypes import SAMPLE_DTYPE

WAKE_WORD: Final = _native.WAKE_WORD  # what a producer writes to wake the consumer (an eventfd's 1)
_WAKE_READ: Final = 4096  # bytes read at once from a pipe wake (512 writes; more fire the reader again)
DEFAULT_RING_CAPACITY: Final = 1 << 16  # 65 536 samples: > 5 minutes of a 200 Hz tablet
DEFAULT_BATCH: Final = 8192
_NO_SAMPLES: Final = np.zeros(0, SAMPLE_DTYPE)  # what a drain of an empty ring returns (read-only)
_NO_SAMPLES.flags.writeable = False


@runtime_checkable
class ReportSink(Protocol):
    """Where a live source tees every raw report it reads (the recorder stage's ``record.CaptureTee``).

    The sources define what they hand on; the recorder implements it, so no source imports
    the recorder (docs/architecture.md).  The producer thread pushes each report, stamped
    like its samples, into ``ring`` (``RAW_DTYPE`` records, a ring of the sink's own, which
    the native reader fills without Python); the consumer calls ``drain`` on each wake and
    ``quantize`` on each batch before it is handed on.  A sink may also have ``lines``, a
    native ``penwalk._intuos.CaptureLines`` on ``ring``: the native reader then drains into
    it and quantizes in its own wake call, and calls ``hand_on()`` when they are due
    (``FdSource``).
    """

    ring: Any

    @property
    def first_report_ns(self) -> int | None:
        """The first report's time, once the consumer has drained it."""
        ...

    def drain(self) -> None:
        """Take what the producer pushed (consumer side)."""
        ...

    def quantize(self, batch: np.ndarray) -> np.ndarray:
        """``batch`` with its times in the sink's resolution."""
        ...


class RingSource:
    """Base of every source: a ring, a wake (``make_wake``) and the asyncio drain loop.

    Subclasses start a producer in ``_start()`` and make ``_producer_done()`` true
    when it has ended (after writing the eventfd one last time).
    """

    def __init__(self, *, capacity: int = DEFAULT_RING_CAPACITY, batch: int = DEFAULT_BATCH) -> None:
        self.ring = _native.make_ring(capacity)
        # The native ring (``penwalk._intuos.Ring``: its one-call drain ``take`` and its drop
        # counter), None for the pure-Python ring.
        self._native_ring: Any = self.ring if hasattr(self.ring, "take") else None
        if self._native_ring is not None:
            # The live consumer asks on every batch: the native counter read by a C-level call
            # (no Python frame, which a cold live wake pays several microseconds for).
            self.dropped = functools.partial(getattr, self._native_ring, "dropped")  # type: ignore[method-assign]
        # The consumer's wake (``make_wake``): ``wake_fd`` is written (a producer thread, in C or
        # Python), ``_watch_fd`` watched by the loop.  ``_wake_in_c``: a producer in C may write
        # ``wake_fd`` itself (an eventfd or a pipe; a socket pair's end is woken by ``wake()`` only).
        self._wake = make_wake()
        self.wake_fd, self._watch_fd = self._wake.write_fd, self._wake.watch_fd
        self._wake_in_c = self._wake.kind != "socket"
        self._write_wake: Callable[[], object] = self._wake.write
        self._read_wake: Callable[[], object] = self._wake.read
        # The fd number is closed only when nothing can use it any more: wake() holds this
        # lock to write it, aclose() to close it (a closed number may already be reused by
        # another file, so a late write must not reach it), and the loop's reader callback
        # is removed first.
        self._wake_lock = threading.Lock()
        self._wake_loop: asyncio.AbstractEventLoop | None = None  # whose add_reader watches wake_fd
        self._waiter: asyncio.Future[None] | None = None  # set while batches() waits for a wake
        self._batch_size = batch  # the most records one drain hands the consumer
        self._started = False
        self._closed = False
        self.lost: str | None = None  # why the device went away, if it did
        self.drained = 0  # samples handed to the consumer
        self.wake_ns = 0  # CLOCK_MONOTONIC time of the consumer's latest wake (latency attribution)
        self._producer_ended = False  # whether the producer had ended at the latest wake (consume_each)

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

    def _drain(self) -> np.ndarray:
        """What the ring holds (at most one batch), adjusted, in a new array the consumer may keep.

        The ring copies its records straight into the array it returns (one memcpy, in C): no
        staging buffer and second copy (which cost a replay at max speed a tenth of its time).
        The native ring does it in one call (``Ring.take``): on a live wake, a cold-cache
        ``np.zeros`` of the record dtype and the buffer checks of ``drain_into`` cost the
        event loop thread about 30 us per report on this project's 2-core VM, for one record
        (``penwalk bench --only latency``, "CPU per report").
        """
        if self._native_ring is not None:
            taken = self._native_ring.take(self._batch_size)
            if taken is None:
                return _NO_SAMPLES
            self.drained += len(taken)
            return self._adjust(taken)
        # Zeros (calloc: no cost for fresh pages), not empty: the pure-Python ring copies field
        # by field, and a record's padding bytes must not be left as whatever memory held.
        out = np.zeros(min(self.ring.fill(), self._batch_size), SAMPLE_DTYPE)
        n = self.ring.drain_into(out)
        self.drained += n
        return self._adjust(out if n == len(out) else out[:n])

    def wake(self) -> None:
        """Wake the consumer (safe from any thread, a no-op once closed)."""
        with self._wake_lock:
            if self.wake_fd >= 0:
                try:
                    self._write_wake()
                except BlockingIOError:  # a full pipe or socket: wakes are pending already
                    pass

    def request_stop(self) -> None:
        """Ask the producer to end early (the user quit); the consumer then finishes."""
        self._stop()
        self.wake()

    # -- consumer side ------------------------------------------------------------------

    def dropped(self) -> int:
        """Samples the ring has dropped so far (cheap: the consumer asks on every batch).

        The native ring's counter alone, no stats dict (bound in ``__init__``).
        """
        return int(self.ring.stats()["dropped"])

    def stats(self) -> dict[str, Any]:
        """Ring counters (written, dropped, high water ...) plus what the consumer drained."""
        out = dict(self.ring.stats())
        out["drained"] = self.drained
        return out

    def __aiter__(self) -> AsyncIterator[np.ndarray]:
        return self.batches()

    async def batches(self) -> AsyncIterator[np.ndarray]:
        """Yield batches of samples until the producer has ended and the ring is empty.

        After ``aclose()`` (even one called while this iteration is suspended) the
        iteration ends after a last drain of what the ring holds.
        """
        if self._closed:
            return
        loop = asyncio.get_running_loop()
        pending = True  # a wake (or a full buffer) not yet followed by a drain

        def on_wake() -> None:
            nonlocal pending
            self._acknowledge_wake()
            pending = True
            if self._waiter is not None and not self._waiter.done():
                self._waiter.set_result(None)

        loop.add_reader(self._watch_fd, on_wake)  # once for the whole iteration, not per wake-up
        self._wake_loop = loop
        try:
            if not self._started:
                self._started = True
                self._start()
            while True:
                if not pending:
                    if self._closed or self._producer_done():
                        self._on_wake()
                        batch = self._drain()  # anything pushed just before the end
                        if len(batch):
                            yield batch
                            continue
                        break
                    # No wakeup is lost: every push writes the eventfd, and on_wake runs
                    # only while this task is suspended, so a push after the last drain
                    # either set `pending` (the task was suspended at the yield) or will
                    # complete this future.  A bare future: less work than asyncio.Event.
                    self._waiter = loop.create_future()
                    try:
                        await self._waiter
                    finally:
                        self._waiter = None
                pending = False
                self._on_wake()
                batch = self._drain()
                if len(batch):
                    pending = len(batch) == self._batch_size  # a full batch: the ring may hold more
                    yield batch
        finally:
            self._unwatch_wake_fd()

    async def consume_each(self, sink: Callable[[np.ndarray], None]) -> None:
        """``async for batch in self: sink(batch)``, with ``sink`` called in the wake callback itself.

        The live consumer's route: the same batches in the same order, cut the same way
        (each wake drains everything, a full buffer is drained again at once), but no
        future, task switch and generator resumption per wake: on this 2-core VM those cost
        about 40 us of the event loop thread's CPU per report, more than the segmenter's work
        on it (``penwalk bench --only latency``, "CPU per report").  An exception from
        ``sink`` ends the iteration and is raised here, as it would be from the loop body.
        A subclass that cuts the batches its own way (its own ``__aiter__``) is iterated.
        """
        if type(self).__aiter__ is not RingSource.__aiter__:
            async for batch in self:
                sink(batch)
            return
        if self._closed:
            return
        loop = asyncio.get_running_loop()
        done: asyncio.Future[None] = loop.create_future()

        # Bound once: this runs on every wake, where each lookup and call finds the caches
        # cold (a live wake every 5 ms on a loaded machine), so it costs several times its
        # warm price.
        wake_batch, drain_batch, batch_size = self._wake_batch, self._drain_batch, self._batch_size

        def drain_all() -> None:
            while True:
                batch = drain_batch()
                if batch is None:
                    return
                sink(batch)
                if len(batch) < batch_size:  # not a full batch: the ring held no more
                    return

        def fail(exc: BaseException) -> None:
            self._unwatch_wake_fd()
            done.set_exception(exc)

        def finish() -> None:
            self._unwatch_wake_fd()
            done.set_result(None)

        # Each wake: wake_batch, sink, and a full batch's drain_all (``_native.live_wake``: in C
        # with the extension, so a wake runs no frame of its own).
        on_wake = _native.live_wake(self, wake_batch, sink, drain_all, done, fail, finish, batch_size)
        loop.add_reader(self._watch_fd, on_wake)
        self._wake_loop = loop
        self._waiter = done  # aclose() completes it: then a last drain, as batches() does
        try:
            if not self._started:
                self._started = True
                self._start()
            on_wake()  # what was published before the reader callback was watching
            await done
            if self._closed:
                drain_all()
        finally:
            self._waiter = None
            self._unwatch_wake_fd()

    def _wake_batch(self) -> np.ndarray | None:
        """A wake of ``consume_each``: acknowledge it, ask whether the producer ended, drain one batch.

        Returns at most one batch (None: the ring held nothing) and sets ``_producer_ended``,
        asked after the eventfd was read and before the drain: whatever the producer pushed
        before an end seen here is in this batch or still in the ring, and an end not seen
        here writes the eventfd again.  ``FdSource`` does the three in one native call.
        """
        self._acknowledge_wake()
        self._producer_ended = self._producer_done()
        return self._drain_batch()

    def _drain_batch(self) -> np.ndarray | None:
        """``_on_wake`` then ``_drain``: at most one batch, None when the ring held nothing."""
        self._on_wake()
        batch = self._drain()
        return batch if len(batch) else None

    def _acknowledge_wake(self) -> None:
        """A wake's first step, for both consumers: stamp it and read the eventfd.

        The wake is level-triggered: unread, it would fire again.
        """
        self.wake_ns = time.monotonic_ns()
        try:
            self._read_wake()
        except BlockingIOError:
            pass

    def _unwatch_wake_fd(self) -> None:
        """Remove the loop's reader callback on the eventfd, if there is one (loop thread only)."""
        if self._wake_loop is not None:
            self._wake_loop.remove_reader(self._watch_fd)
            self._wake_loop = None

    async def aclose(self) -> None:
        """Stop the producer and release the eventfd.

        Safe while an ``async for`` over this source is suspended (it then ends) and with
        ``wake()`` still being called from other threads (those become no-ops): the fd is
        closed only after the producer was joined and the loop stopped watching it.
        """
        if self._closed:
            return
        self._closed = True
        # On the loop's thread, before anything else: no callback may read a closed number.
        self._unwatch_wake_fd()
        if self._waiter is not None and not self._waiter.done():
            self._waiter.set_result(None)  # a suspended iteration resumes, sees _closed, ends
        # Stop and close in the executor as one job: even if this coroutine is cancelled
        # while waiting, the fd is closed, and only after the join.
        await asyncio.get_running_loop().run_in_executor(None, self._stop_and_close)

    def _stop_and_close(self) -> None:
        self._stop()
        with self._wake_lock:
            self.wake_fd = -1
        self._wake.close()

    async def __aenter__(self) -> RingSource:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()


@dataclasses.dataclass(frozen=True)
class Wake:
    """The consumer's wake, non-blocking at both ends (``BlockingIOError``: nothing to do).

    ``write()`` wakes the consumer (any thread); the loop watches ``watch_fd`` (``add_reader``)
    and its callback calls ``read()``; ``close()`` releases both ends (once).  ``kind``:
    ``"eventfd"`` (Linux: one fd, which the native reader writes and reads in C), ``"pipe"``
    (other POSIX systems: the 8-byte writes of an eventfd fill it) or ``"socket"`` (Windows,
    where the loop's selector watches sockets only: a socket pair, written by ``write()``).
    """

    kind: str
    write_fd: int
    watch_fd: int
    write: Callable[[], object]
    read: Callable[[], object]
    close: Callable[[], None]


def pipes_selectable() -> bool:
    """Whether an event loop can watch a pipe: everywhere but Windows, whose ``select`` takes sockets only."""
    return sys.platform != "win32"


def make_wake() -> Wake:
    """The consumer's wake: an eventfd where the OS has one, else a pipe, else (Windows) a socket pair."""
    if hasattr(os, "eventfd"):
        fd = os.eventfd(0, os.EFD_NONBLOCK | os.EFD_CLOEXEC)
        return Wake("eventfd", fd, fd, functools.partial(os.eventfd_write, fd, 1),
                    functools.partial(os.eventfd_read, fd), functools.partial(os.close, fd))
    if pipes_selectable():
        watch, write = os.pipe()  # close-on-exec by default (PEP 446)
        os.set_blocking(watch, False)
        os.set_blocking(write, False)

        def close_pipe() -> None:
            os.close(write)
            os.close(watch)

        return Wake("pipe", write, watch, functools.partial(os.write, write, WAKE_WORD),
                    functools.partial(os.read, watch, _WAKE_READ), close_pipe)
    # Bound methods of the sockets (they keep them, and so their fds, open until close()).
    ours, theirs = socket.socketpair()
    ours.setblocking(False)
    theirs.setblocking(False)

    def close_sockets() -> None:
        ours.close()
        theirs.close()

    return Wake("socket", ours.fileno(), theirs.fileno(), functools.partial(ours.send, WAKE_WORD),
                functools.partial(theirs.recv, _WAKE_READ), close_sockets)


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

    def _publish(self, reports: np.ndarray, lengths: np.ndarray, times_ns: np.ndarray) -> int:
        """Decode reports into the ring and wake the consumer; returns the samples pushed.

        The wake goes through ``wake()``, so a producer the source cannot join (a caller's
        thread feeding ``CallbackSource``) never writes the eventfd's number after ``aclose``.
        """
        pushed = _native.feed_reports(self.ring, self.decoder, reports, lengths, times_ns, -1)
        if pushed:
            self.wake()
        return pushed

    def decoder_stats(self) -> dict[str, int]:
        """The producer's decoder counters."""
        return dict(self.decoder.stats)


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
