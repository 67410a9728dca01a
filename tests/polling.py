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
