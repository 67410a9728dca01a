"""The portable path: reports handed in by a hidapi read thread (``penwalk.devices.wacom.HidapiReadLoop``).

>>> import asyncio, threading, time
>>> from penwalk.simulate.intuos import simulate_walk
>>> from penwalk.sources import CallbackSource
>>> events = simulate_walk(path="straight", steps=1, seed=1).events[:40]
>>> async def take():
...     async with CallbackSource() as source:
...         def read_loop():                    # what HidapiReadLoop does with hid.read()
...             for _, report in events:
...                 source.push_report(time.monotonic_ns(), report)
...             source.end()
...         threading.Thread(target=read_loop).start()
...         n = sum([len(batch) async for batch in source])
...     return n > 0, source.lost
>>> asyncio.run(take())
(True, None)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .. import _native
from .base import ReportSink, _ThreadedFeedSource, events_to_arrays


class CallbackSource(_ThreadedFeedSource):
    """Reports handed in from another thread (the portable hidapi read loop).

    ``push_report(t_ns, data)`` may be called from any one producer thread; ``end(reason)``
    finishes the source (``reason`` set means the device was lost).  With ``tee`` (a
    ``ReportSink``: the recorder's ``penwalk.run.record.CaptureTee``) every report also goes to it.
    """

    def __init__(self, *, tee: ReportSink | None = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.tee = tee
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
        self._publish(reports, lengths, times)
        if self.feature5 is not None and self.decoder.take_feature5_requests():
            # Data on a channel with no known tool: ask the tablet which tool it is (docs/protocol.md 2).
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
    ``penwalk.devices.wacom.HidapiReadLoop`` (stamps with time.monotonic_ns right after read).

    Args:
        tablet: an open ``penwalk.devices.wacom.Tablet``.
        tee: optional ``ReportSink`` receiving every report.
    """

    def __init__(self, tablet: Any, *, tee: ReportSink | None = None, **kwargs: Any) -> None:
        super().__init__(tee=tee, **kwargs)
        self.tablet = tablet
        self.feature5 = lambda decoder, t_ns: tablet.recover_tools(decoder, t_ns)
        self._loop: Any = None

    def _start(self) -> None:
        from ..devices.wacom import HidapiReadLoop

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
