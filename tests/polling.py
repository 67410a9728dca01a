"""Waiting in tests for another thread (the native reader, a read loop): poll a condition.

The timeout only keeps a hang from blocking the suite; it is never what a test measures.
"""

from __future__ import annotations

import time
from collections.abc import Callable

WAIT_S = 10.0  # generous: a test that waits this long has failed


def wait_until(predicate: Callable[[], bool], what: str, timeout_s: float = WAIT_S, poll_s: float = 0.001) -> None:
    """Return once ``predicate()`` holds; fail naming ``what`` if it has not after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting for {what}"
        time.sleep(poll_s)


def pace_until(due_ns: int) -> None:
    """Hold a simulated hand until ``due_ns`` (CLOCK_MONOTONIC), the walk's own timing.

    Not a wait for a result: the live engine stamps reports as they arrive, so a fake
    device must send them at their recorded pace.  The one place tests pace a device.
    """
    delay = due_ns - time.monotonic_ns()
    if delay > 0:
        time.sleep(delay / 1e9)
