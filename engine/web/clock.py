"""The page's clock on the engine's: an offset estimated from the messages' arrival times.

>>> from penwalk.web.clock import ClockOffset
>>> clock = ClockOffset(window_ns=10_000_000_000)
>>> ms = 1_000_000                                     # ns per ms
>>> clock.observe(page_ns=1_000 * ms, arrival_ns=5_003 * ms)   # 3 ms on the way
>>> clock.observe(page_ns=1_016 * ms, arrival_ns=5_017 * ms)   # 1 ms: the new minimum
>>> clock.offset_ns // ms
4001
>>> clock.to_engine(1_010 * ms) // ms                  # a pointer event stamped by the page
5011

The offset is the minimum of ``arrival - t`` over the last ``window_ns`` (10 s); times handed out
never go back.  Why that bounds the jitter: docs/web.md, "Time".
"""

from __future__ import annotations

from collections import deque
from typing import Final

DEFAULT_WINDOW_NS: Final = 10_000_000_000


class ClockOffset:
    """Sliding-window minimum of ``arrival - page time`` (ns), and the mapping it gives.

    Args:
        window_ns: how far back the minimum looks, on the arrival clock.
    """

    def __init__(self, window_ns: int = DEFAULT_WINDOW_NS) -> None:
        self.window_ns = window_ns
        # (arrival_ns, arrival - page) with increasing differences: the front is the minimum.
        self._candidates: deque[tuple[int, int]] = deque()
        self._last_out: int | None = None
        self.observed = 0

    @property
    def known(self) -> bool:
        """Whether any message has been seen."""
        return bool(self._candidates)

    @property
    def offset_ns(self) -> int:
        """The current estimate: engine time = page time + offset."""
        if not self._candidates:
            raise ValueError("no message observed yet")
        return self._candidates[0][1]

    def observe(self, page_ns: int, arrival_ns: int) -> None:
        """One message sent at ``page_ns`` (page clock) arrived at ``arrival_ns`` (monotonic)."""
        diff = arrival_ns - page_ns
        q = self._candidates
        while q and q[-1][1] >= diff:  # a newer, smaller difference makes older larger ones useless
            q.pop()
        q.append((arrival_ns, diff))
        while q[0][0] < arrival_ns - self.window_ns:
            q.popleft()
        self.observed += 1

    def to_engine(self, page_ns: int) -> int:
        """Engine time of a page time, never before the previous one handed out."""
        t = page_ns + self.offset_ns
        if self._last_out is not None and t < self._last_out:
            t = self._last_out
        self._last_out = t
        return t
