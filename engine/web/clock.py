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
never go back; each connection starts its own estimate (``restart``).  ``PageClock`` refuses a
message whose time no clock of its page gave.  Why: docs/web.md, "Time".
"""

from __future__ import annotations

from collections import deque
from typing import Any, Final

DEFAULT_WINDOW_NS: Final = 10_000_000_000
MAX_CLOCK_LEAD_NS: Final = 60_000_000_000
"""How far a message's page time may go back, or run ahead of its arrival (``PageClock``)."""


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

    def restart(self) -> None:
        """A new connection: estimate afresh (its page may have another clock); times still never go back."""
        self._candidates.clear()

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


class PageClock:
    """The page's clock against arrivals, one connection at a time: a message that breaks it is refused.

    The page stamps every message with ``performance.timeOrigin + performance.now()``
    when it sends it (engine/web/page/link.js), from one worker, over one WebSocket:
    within a connection the times do not go back.  And nothing arrives before it was
    sent: ``arrival - t`` is the clock offset plus a delay that is never negative, so
    no message can undercut the smallest difference seen so far by more than that
    message's delay (milliseconds on a LAN) plus the clocks' drift.  A message that
    goes back, or undercuts it, by more than ``MAX_CLOCK_LEAD_NS`` (60 s: room for
    stalls, drift and hand-made logs) carries a time from no clock of that page (a
    ``ping`` stamped years ahead); taken, it would pull the clock estimate
    (``ClockOffset``) so far that every sample of the next 10 s fell on one instant and
    the take lost its footprints.  The live route refuses such a message (closing that
    connection, ``penwalk.sources.web``), and the pointer log's reader such a line,
    naming it (``penwalk.formats.pointerlog``): a log holds what the live route took.
    """

    def __init__(self) -> None:
        self.restart()

    def restart(self) -> None:
        """A new connection: a new page clock."""
        self.min_diff: int | None = None
        self.last_t: float | None = None
        self.last_line = 0

    def check(self, msg: dict[str, Any], at: int, line: int) -> None:
        """Raise ValueError (the reason) unless message ``msg``, arrived ``at`` on ``line``, fits the clock."""
        t = msg["t"]
        if self.last_t is not None and (self.last_t - t) * 1_000_000 > MAX_CLOCK_LEAD_NS:
            raise ValueError(f"message time t={t:.3f} ms is {(self.last_t - t) / 1000:.6g} s before line "
                             f"{self.last_line}'s: a page's clock does not go back within a connection")
        diff = at - round(t * 1_000_000)
        if self.min_diff is not None and self.min_diff - diff > MAX_CLOCK_LEAD_NS:
            raise ValueError(f"message time t={t:.3f} ms is {(self.min_diff - diff) / 1e9:.6g} s ahead of its "
                             f"arrival on the page's clock (at most {MAX_CLOCK_LEAD_NS / 1e9:g} s)")
        self.min_diff = diff if self.min_diff is None else min(self.min_diff, diff)
        self.last_t, self.last_line = t, line
