"""The capture tee: every raw report of a live source, written to the take's capture by the consumer."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import _native
from .._dtypes import RAW_DTYPE, SAMPLE_DTYPE
from .base import DEFAULT_BATCH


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
