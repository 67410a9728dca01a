"""Sample sources: one module per input, each feeding sample batches to the same consumer.

>>> import asyncio
>>> from penwalk.simulate.intuos import simulate_walk
>>> from penwalk.sources import MemoryReplaySource
>>> walk = simulate_walk(path="straight", steps=2, seed=1)
>>> async def count():
...     async with MemoryReplaySource(walk.events, speed="max") as source:
...         return sum([len(batch) async for batch in source])
>>> asyncio.run(count()) > 100
True

Every source is a ``Source`` (below): ``async with``, ``async for batch in source``, ``stats()``,
``lost``, ``aclose()``.  ``base``: the consumer all share; live inputs ``native`` (hidraw, the
native reader), ``hidapi``, ``evdev``, ``web``; replays ``replay``, ``evemu``; ``formats``: the
capture formats, told apart by content.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from .base import ReportSink, RingSource, events_to_arrays
from .evemu import EvemuReplaySource
from .formats import CAPTURE_FORMATS, CaptureFormat, OpenedCapture, capture_format, open_capture
from .hidapi import CallbackSource, HidapiSource
from .native import FdSource
from .replay import CaptureReplaySource, MemoryReplaySource, ReplaySource, parse_speed

if TYPE_CHECKING:
    from .evdev import EvdevSource


def __getattr__(name: str) -> Any:
    """``EvdevSource`` imported when asked for: it needs Linux (evdev, ioctls), the rest of the inputs do not."""
    if name == "EvdevSource":
        from .evdev import EvdevSource

        return EvdevSource
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@runtime_checkable
class Source(Protocol):
    """What the take's consumer needs of an input (every class in this package has it)."""

    lost: str | None
    """Why the device went away (None while it is there, and for files)."""

    async def __aenter__(self) -> Source: ...

    async def __aexit__(self, *exc: object) -> None: ...

    def __aiter__(self) -> AsyncIterator[np.ndarray]: ...

    def stats(self) -> dict[str, Any]:
        """Counters: samples written and drained, drops, decode errors, high-water mark."""
        ...

    def request_stop(self) -> None:
        """End the input from any thread; the iteration then finishes."""
        ...

    async def aclose(self) -> None:
        """Stop the producer and release the input."""
        ...


__all__ = [
    "CAPTURE_FORMATS",
    "CallbackSource",
    "CaptureFormat",
    "CaptureReplaySource",
    "EvdevSource",
    "EvemuReplaySource",
    "FdSource",
    "HidapiSource",
    "MemoryReplaySource",
    "ReplaySource",
    "ReportSink",
    "RingSource",
    "Source",
    "capture_format",
    "open_capture",
    "OpenedCapture",
    "events_to_arrays",
    "parse_speed",
]
