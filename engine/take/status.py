"""The live status of a take: reports/s per pen over the last second, latency, what the status line shows.

>>> import numpy as np
>>> from penwalk import SAMPLE_DTYPE, Kind
>>> from penwalk.take.status import LiveStatus
>>> status = LiveStatus()
>>> batch = np.zeros(200, SAMPLE_DTYPE)
>>> batch["t_ns"] = np.arange(200) * 5_000_000          # one second of a pen at 200 reports/s
>>> batch["serial"], batch["kind"] = 0x1234, Kind.PEN
>>> status.observe(batch, latency_ms=0.3)
>>> status.reports_per_s([0x1234])
{4660: 200.0}
>>> status.latency_p99_ms()
0.3

The consumer notes each batch (``note``: one C-level append on a live wake) and ``settle``s
every ``SETTLE_RECORDS`` records or when asked, at display rate (``observe``: both at once).
Nothing here touches the segmenter or the take.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from typing import Final

import numpy as np

from .._dtypes import Kind

RATE_WINDOW_S: Final = 1.0  # reports/s per pen are counted over the last second
LATENCY_WINDOW: Final = 2000  # the p99 is over this many latest batches
_RATE_WINDOW_NS: Final = int(RATE_WINDOW_S * 1e9)
_DATA_KIND = np.zeros(256, bool)  # records that count as a pen's reports: data, not enter/exit
_DATA_KIND[int(Kind.PEN):] = True
SETTLE_RECORDS: Final = 1024
"""The consumer settles the batches it noted once they hold this many records (a live take: every few seconds)."""


class LiveStatus:
    """Report rates and latency of a running take (consumer side)."""

    def __init__(self) -> None:
        # The batches fed since the status last asked, as (last stamp, batch); what is older
        # than RATE_WINDOW_S is let go a window at a time.  Then per pen the stamps of its last second.
        self._recent: deque[tuple[int, np.ndarray]] = deque()
        self._rates: dict[int, np.ndarray] = {}
        self._rate_t_ns: int | None = None  # the newest stamp fed
        self._trim_after_ns: int | None = None  # past this newest stamp, the batches older than a window go
        self._latency_ms: deque[float] = deque(maxlen=LATENCY_WINDOW)
        # Noted, not yet settled: (newest stamp, batch, latency ms or None) per batch.
        self._noted: deque[tuple[int, np.ndarray, float | None]] = deque()
        self.note = self._noted.append
        """``note((t_last_ns, batch, latency_ms))``: one non-empty batch, its newest stamp and (live) latency.

        A live wake's whole share of the status (no Python frame); ``settle`` once the noted
        batches hold ``SETTLE_RECORDS`` records, so they never pile up.
        """

    def observe(self, batch: np.ndarray, latency_ms: float | None = None, t_last_ns: int | None = None) -> None:
        """Note one non-empty batch (and, live, the latency of its newest sample), and settle it.

        ``t_last_ns``: the batch's newest stamp, when the caller has it already (it is
        read from the batch otherwise).
        """
        self.note((int(batch["t_ns"][-1]) if t_last_ns is None else t_last_ns, batch, latency_ms))
        self.settle()

    def settle(self) -> None:
        """Count in the noted batches: their latencies, and the batches of the rate window.

        The batches older than RATE_WINDOW_S are let go in bulk, once the oldest is two
        windows old (``reports_per_s`` counts only the last window).
        """
        noted, latencies, recent = self._noted, self._latency_ms, self._recent
        while noted:
            t_last, batch, latency_ms = noted.popleft()
            if latency_ms is not None:
                latencies.append(latency_ms)
            recent.append((t_last, batch))
            self._rate_t_ns = t_last
            if self._trim_after_ns is None or t_last > self._trim_after_ns:
                self._trim(t_last)

    def _trim(self, t_last: int) -> None:
        recent = self._recent
        while recent[0][0] <= t_last - _RATE_WINDOW_NS:  # the newest batch always stays
            recent.popleft()
        self._trim_after_ns = recent[0][0] + 2 * _RATE_WINDOW_NS

    def reports_per_s(self, known: Iterable[int]) -> dict[int, float]:
        """Data reports per second of each pen over the last RATE_WINDOW_S (``known`` pens: 0 if none).

        Counted over the samples of the last second up to the newest one (enter/exit
        records do not count).
        """
        self.settle()
        if self._rate_t_ns is None:
            return {}
        horizon = self._rate_t_ns - _RATE_WINDOW_NS
        if self._recent:
            batches = [b for _, b in self._recent]
            self._recent.clear()
            self._trim_after_ns = None
            t = np.concatenate([b["t_ns"] for b in batches])
            mine = _DATA_KIND[np.concatenate([b["kind"] for b in batches])]
            serials = np.concatenate([b["serial"] for b in batches])[mine]
            t = t[mine]
            for serial in np.unique(serials).tolist():
                old = self._rates.get(serial)
                new = t[serials == serial]
                self._rates[serial] = new if old is None else np.concatenate((old, new))
        rates = dict.fromkeys(known, 0.0)
        for serial, stamps in self._rates.items():
            stamps = self._rates[serial] = stamps[np.searchsorted(stamps, horizon, side="right"):]
            rates[serial] = len(stamps) / RATE_WINDOW_S
        return rates

    def latency_p99_ms(self) -> float | None:
        """The 99th percentile of the latest latencies (None before any live batch)."""
        self.settle()
        return p99(self._latency_ms) if self._latency_ms else None


def p99(values: Iterable[float]) -> float:
    """99th percentile, linear between the closest ranks (np.percentile's default).

    By a partial sort: np.percentile costs 0.1 ms, too much for every frame.

    >>> p99([1.0, 2.0, 3.0])
    2.98
    """
    a = np.fromiter(values, np.float64)
    pos = 0.99 * (len(a) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(a) - 1)
    a.partition((lo, hi))
    return float(a[lo] + (a[hi] - a[lo]) * (pos - lo))
