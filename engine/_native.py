"""One door to the native extension, with pure-Python stand-ins when it is absent.

>>> from penwalk import _native
>>> ring = _native.make_ring(1024)
>>> ring.capacity
1024

The engine asks this module for rings, readers, decoders and the replay feeder.
With the extension built (and ``PENWALK_PUREPYTHON`` unset) they are the lock-free
C implementations; otherwise slower Python twins with the same methods serve, so
every path still runs (CI runs the decoder suite both ways).
"""

from __future__ import annotations

import collections
import errno as errno_mod
import os
import select
import threading
import time
from typing import Any

import numpy as np

from ._dtypes import RAW_DTYPE, RAW_REPORT_MAX, SAMPLE_DTYPE
from .decode import ReferenceDecoder

try:
    if os.environ.get("PENWALK_PUREPYTHON") == "1":
        raise ImportError("PENWALK_PUREPYTHON=1")
    from . import _intuos  # type: ignore[attr-defined]

    NATIVE = True
except ImportError:
    _intuos = None  # type: ignore[assignment]
    NATIVE = False

REPORT_READ_SIZE = 64  # larger than any Intuos report; hidraw returns one report per read()


class PyRing:
    """Python stand-in for the native SPSC ring (a lock-protected deque of arrays)."""

    def __init__(self, capacity: int) -> None:
        if capacity <= 0 or capacity & (capacity - 1):
            raise ValueError(f"ring capacity must be a power of two, not {capacity}")
        self.capacity = capacity
        self._chunks: collections.deque[np.ndarray] = collections.deque()
        self._fill = 0
        self._lock = threading.Lock()
        self._written = self._dropped = self._high_water = 0

    def push(self, records: np.ndarray) -> int:
        """Append records; those that do not fit are dropped and counted. Returns how many fit."""
        with self._lock:
            room = self.capacity - self._fill
            keep = records[:room]
            if len(keep):
                self._chunks.append(np.array(keep, SAMPLE_DTYPE))
                self._fill += len(keep)
            self._written += len(keep)
            self._dropped += len(records) - len(keep)
            self._high_water = max(self._high_water, self._fill)
            return len(keep)

    def drain_into(self, out: np.ndarray) -> int:
        """Move up to ``len(out)`` records into ``out``; returns the count."""
        n = 0
        with self._lock:
            while self._chunks and n < len(out):
                chunk = self._chunks[0]
                take = min(len(chunk), len(out) - n)
                out[n : n + take] = chunk[:take]
                n += take
                if take == len(chunk):
                    self._chunks.popleft()
                else:
                    self._chunks[0] = chunk[take:]
            self._fill -= n
        return n

    def fill(self) -> int:
        """Records waiting."""
        return self._fill

    def stats(self) -> dict[str, int]:
        """Counters with the native ring's names."""
        return {"capacity": self.capacity, "written": self._written, "dropped": self._dropped,
                "high_water": self._high_water, "fill": self._fill}


class PyReader:
    """Python stand-in for the native reader thread (select on the fd and a stop pipe)."""

    def __init__(self, fd: int, ring: Any, wake_fd: int, *, hidraw: bool = False, raw_ring: Any = None) -> None:
        self.fd, self.ring, self.wake_fd, self.hidraw, self.raw_ring = fd, ring, wake_fd, hidraw, raw_ring
        self.decoder = ReferenceDecoder()
        self.state = "idle"
        self.errno = 0
        self.reads = 0
        self._stop_r, self._stop_w = os.pipe()
        self._inject: bytes | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start the thread."""
        self.state = "running"
        self._thread = threading.Thread(target=self._run, name="penwalk-reader", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop and join the thread (idempotent)."""
        if self._thread is not None:
            os.write(self._stop_w, b"x")
            self._thread.join()
            self._thread = None
        if self.state == "running":
            self.state = "stopped"

    def inject_feature5(self, reply: bytes) -> None:
        """Queue a GET_FEATURE 5 reply for the reader's decoder."""
        self._inject = bytes(reply)

    def stats(self) -> dict[str, int]:
        """Reads plus the decoder's counters."""
        out = {"reads": self.reads}
        out.update(self.decoder.stats)
        return out

    def _run(self) -> None:
        try:
            while True:
                ready, _, _ = select.select([self.fd, self._stop_r], [], [])
                if self._stop_r in ready:
                    self.state = "stopped"
                    return
                try:
                    data = os.read(self.fd, REPORT_READ_SIZE)
                except OSError as exc:
                    if exc.errno in (errno_mod.EAGAIN, errno_mod.EINTR):
                        continue
                    self.errno = exc.errno or 0
                    self.state = "device_lost"
                    return
                t_ns = time.monotonic_ns()
                if not data:
                    self.state = "device_lost"
                    return
                self.reads += 1
                if self.raw_ring is not None:
                    self.raw_ring.push(raw_record(t_ns, data))
                if self._inject is not None:
                    reply, self._inject = self._inject, None
                    self.ring.push(self.decoder.feed_feature5(reply, t_ns))
                self.ring.push(self.decoder.decode(data, t_ns))
                os.eventfd_write(self.wake_fd, 1)
        finally:
            os.eventfd_write(self.wake_fd, 1)  # let the consumer see the final state


def raw_record(t_ns: int, data: bytes) -> np.ndarray:
    """One report as a ``RAW_DTYPE`` record in a sample-sized array (the capture tee's slot)."""
    out = np.zeros(1, SAMPLE_DTYPE)
    raw = out.view(RAW_DTYPE)
    kept = bytes(data[:RAW_REPORT_MAX])
    raw["t_ns"], raw["len"], raw["truncated"] = t_ns, len(kept), len(data) > RAW_REPORT_MAX
    raw["data"][0, : len(kept)] = np.frombuffer(kept, np.uint8)
    return out


def make_ring(capacity: int) -> Any:
    """A ring of ``capacity`` samples (power of two): native if built."""
    return _intuos.Ring(capacity) if NATIVE else PyRing(capacity)


def make_decoder() -> Any:
    """A fresh decoder: native if built."""
    return _intuos.Decoder() if NATIVE else ReferenceDecoder()


def make_reader(fd: int, ring: Any, wake_fd: int, *, hidraw: bool = False, raw_ring: Any = None) -> Any:
    """A reader thread on ``fd`` publishing into ``ring`` (and every raw report into ``raw_ring``)."""
    if NATIVE and isinstance(ring, _intuos.Ring):
        return _intuos.Reader(fd, ring, wake_fd=wake_fd, hidraw=hidraw, raw_ring=raw_ring)
    return PyReader(fd, ring, wake_fd, hidraw=hidraw, raw_ring=raw_ring)


def feed_reports(ring: Any, decoder: Any, reports: np.ndarray, lengths: np.ndarray, times_ns: np.ndarray,
                 wake_fd: int) -> None:
    """Decode a run of reports on the calling thread, publish the samples and wake the consumer."""
    if NATIVE and isinstance(ring, _intuos.Ring) and isinstance(decoder, _intuos.Decoder):
        _intuos.feed_reports(ring, decoder, reports, lengths, times_ns, wake_fd)
        return
    records = decoder.decode_many((bytes(reports[i, : lengths[i]]) for i in range(len(lengths))), times_ns)
    ring.push(records)
    os.eventfd_write(wake_fd, 1)
