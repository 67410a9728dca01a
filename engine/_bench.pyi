"""The ring's benchmark producer (ext/_bench.pyx): its API documentation (PEP 484 stub)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ._intuos import Ring

class Producer:
    """A native producer thread pushing ``bench_samples(0, n)`` into ``ring`` one at a time.

    For the ring test and benchmark.  ``wait_when_full``: spin until there is room
    instead of dropping (a test mode; the reader never waits).  ``rate``: offered
    samples/s (0 = flat out).  The ring is held as producer until ``join()``.
    """

    def __init__(self, ring: Ring, n: int, *, wait_when_full: bool = False, rate: float = 0.0) -> None: ...
    @property
    def done(self) -> bool:
        """The thread has pushed (or dropped) all its samples."""

    def join(self) -> dict[str, Any]:
        """Wait for the thread; ``pushed``, ``dropped`` and ``seconds`` (its own clock)."""

def bench_samples(start: int, n: int) -> np.ndarray:
    """The samples the benchmark producer pushes, indices ``start .. start+n-1``."""
