"""The native path: a hidraw fd read by the reader thread in ``ext/reader.c``.

>>> import asyncio, socket
>>> from penwalk.simulate.intuos import simulate_walk
>>> from penwalk.sources import FdSource
>>> reports = [r for _, r in simulate_walk(path="straight", steps=1, seed=1).events[:40]]
>>> tablet, ours = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)  # stands in for hidraw
>>> async def take():
...     async with FdSource(ours.fileno()) as source:
...         [tablet.send(report) for report in reports]
...         tablet.close()                      # the tablet is unplugged
...         n = sum([len(batch) async for batch in source])
...     return n > 0, source.lost
>>> asyncio.run(take()), ours.close()
((True, 'device closed (unplugged?)'), None)

The reader thread stamps, decodes and publishes each report without Python; a read error
or EOF ends the take as a state (``source.lost``), never as an exception (docs/protocol.md 1).
"""

from __future__ import annotations

import errno
import functools
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import _native
from .base import ReportSink, RingSource


class FdSource(RingSource):
    """Live reports read from a file descriptor by the native reader thread.

    The fd is a hidraw node on Linux; tests use one end of a SOCK_SEQPACKET socketpair,
    which keeps report boundaries the same way.

    With ``tee`` (a ``ReportSink``: the recorder's ``penwalk.run.record.CaptureTee``) every
    report read is also pushed by the reader thread into the tee's ring.

    Args:
        fd: the open descriptor (not closed by the source).
        hidraw: the fd is a real hidraw node (the reader may then issue GET_FEATURE 5 itself).
        tee: where every raw report goes (a ``ReportSink``), or None.
        service: called with the source in the consumer (to answer the reader's GET_FEATURE 5
            requests or redo a lost mode switch): with the native reader on a wake where it
            has one of those waiting, else on every wake.
    """

    def __init__(self, fd: int, *, hidraw: bool = False, tee: ReportSink | None = None,
                 service: Callable[[FdSource], None] | None = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        if self._wake.kind != "eventfd":  # no eventfd here: not Linux, so no hidraw node either
            self._wake.close()
            raise OSError(errno.ENOSYS, "the native reader needs Linux (an eventfd to wake the consumer)")
        self.fd = fd
        self.service = service  # device upkeep (GET_FEATURE 5 answers, mode switch), on the wakes that need it
        self.tee = tee
        self.reader = _native.make_reader(fd, self.ring, self.wake_fd, hidraw=hidraw,
                                          raw_ring=self.tee.ring if self.tee else None)
        # The native reader (``penwalk._intuos.Reader``: its one-call wake ``wake_take``), None for
        # the pure-Python reader.
        self._native_reader: Any = self.reader if hasattr(self.reader, "wake_take") else None
        # The tee's native lines (``penwalk._intuos.CaptureLines``), run by the native reader's
        # own wake call, which also quantizes the batch.
        self._tee_lines: Any = getattr(self.tee, "lines", None) if self._native_reader is not None else None
        self._upkeep = service is not None or self.tee is not None  # _on_wake has work on each wake
        self._drained_before = 0  # drained, less what the native reader's wake_batch took
        native: Any = self._native_reader
        if native is not None and (self.tee is None or self._tee_lines is not None):
            # The whole wake in one C call (``Reader.wake_batch``), which calls back into Python
            # only for work: the lines due, the device's upkeep, the end.  The live consumer's
            # wake then runs no Python frame of the source's (each costs microseconds, caches cold).
            if self._tee_lines is not None:
                native.tee_lines(self._tee_lines)
            sink: Any = self.tee  # a sink with lines has hand_on (ReportSink)
            native.wake_calls(on_due=sink.hand_on if sink is not None else None, on_end=self._note_end,
                              on_service=functools.partial(service, self) if service else None)
            self._wake_batch = functools.partial(native.wake_batch, self._batch_size)  # type: ignore[method-assign]

    @property
    def drained(self) -> int:  # type: ignore[override]
        """Samples handed to the consumer (``wake_batch``'s counted by the reader)."""
        return self._drained_before + self._taken()

    @drained.setter
    def drained(self, value: int) -> None:
        self._drained_before = value - self._taken()

    @property
    def wake_ns(self) -> int:  # type: ignore[override]
        """CLOCK_MONOTONIC time of the consumer's latest wake (the native reader stamps its own)."""
        reader = getattr(self, "_native_reader", None)
        return max(reader.wake_ns, self._wake_ns) if reader is not None else self._wake_ns

    @wake_ns.setter
    def wake_ns(self, value: int) -> None:
        self._wake_ns = value

    def _taken(self) -> int:
        reader = getattr(self, "_native_reader", None)
        return int(reader.taken) if reader is not None else 0

    def _note_end(self) -> None:
        """The reader's thread was seen ended at a wake (``wake_batch``): the lost message, if any."""
        self._producer_ended = self._producer_done()

    @property
    def first_report_ns(self) -> int | None:
        """Time of the first report read (the take's t0), once the tee has seen it."""
        return self.tee.first_report_ns if self.tee else None

    def _on_wake(self) -> None:
        if self.service is not None:
            self.service(self)
        if self.tee is not None:
            self.tee.drain()

    def _wake_batch(self) -> np.ndarray | None:
        """``RingSource._wake_batch`` with the native reader: stamp, eventfd read, state and drain in one call.

        With a tee whose lines are not native (its writer is not a ``CaptureWriter``);
        otherwise ``Reader.wake_batch`` stands in for this (``__init__``).  The upkeep
        (``_on_wake``: the capture tee, the device's service) runs after the drain here:
        the reader pushes a report's raw copy to the tee before its samples, so the tee then
        holds the report of every sample taken, and knows the take's first report before
        its first batch is fed.
        """
        reader = self._native_reader
        if reader is None:
            return super()._wake_batch()
        batch = reader.wake_take(self._batch_size)
        self._producer_ended = reader.ended and self._producer_done()  # the lost message, set once it ended
        if self._upkeep:
            self._on_wake()
        if batch is None:
            return None
        self.drained += len(batch)
        return batch if self.tee is None else self._adjust(batch)

    def _adjust(self, batch: np.ndarray) -> np.ndarray:
        return self.tee.quantize(batch) if self.tee else batch

    def _start(self) -> None:
        try:
            self.reader.start()
        except RuntimeError:
            # A stop came first (``record --duration`` ending before the take began):
            # a stopped reader cannot start again, and the take simply ends empty.
            if self.reader.state != "stopped":
                raise

    def _stop(self) -> None:
        self.reader.stop()

    def _stop_and_close(self) -> None:
        super()._stop_and_close()
        if self._native_reader is not None:
            self._native_reader.wake_calls()  # no wake comes any more: no cycle through the reader either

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
