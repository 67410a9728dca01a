"""What a CLI take changes in the process, and only it: the garbage collector and the GIL hand-over.

>>> import gc, sys
>>> before, threshold = sys.getswitchinterval(), gc.get_threshold()
>>> with live_tuning(freeze=True, handover=True):
...     gc.get_freeze_count() > 0, sys.getswitchinterval() == GIL_HANDOVER_S
(True, True)
>>> gc.get_freeze_count(), sys.getswitchinterval() == before
(0, True)
>>> with batch_tuning():
...     gc.get_threshold()[0] == BATCH_GC_YOUNG
True
>>> gc.get_threshold() == threshold
True

Why each pays (and what ``penwalk bench --only latency`` shows it buys): docs/performance.md,
"Process tuning for a live take".
"""

from __future__ import annotations

import contextlib
import gc
import sys
from collections.abc import Iterator
from typing import Final

GIL_HANDOVER_S: Final = 0.0005  # with the window beside the engine: hand the GIL over within 0.5 ms

# Work nobody waits on frame by frame (a replay flat out, a take's exports, ``penwalk export``)
# allocates millions of containers that live on (footprints, keys, their lists); a young
# collection every 700 of them (the default) walks each survivor again until it is promoted.
# On the 2.5-hour benchmark take that was about 1 130 collections, 0.5-1.0 s of a 7-10 s replay
# (gc.callbacks); collected every 100 000, about 2 (0.06 s), the peak memory the same.
BATCH_GC_YOUNG: Final = 100_000


@contextlib.contextmanager
def live_tuning(*, freeze: bool, handover: bool) -> Iterator[None]:
    """For the block: the heap collected and frozen (``freeze``), the switch interval lowered (``handover``)."""
    interval = sys.getswitchinterval()
    if freeze:
        gc.collect()
        gc.freeze()
    if handover:
        sys.setswitchinterval(GIL_HANDOVER_S)
    try:
        yield
    finally:
        if handover:
            sys.setswitchinterval(interval)
        if freeze:
            gc.unfreeze()


@contextlib.contextmanager
def batch_tuning() -> Iterator[None]:
    """For the block: young collections every ``BATCH_GC_YOUNG`` allocations (never during a live take).

    A collection of that many young objects takes milliseconds: a live take keeps the default.
    """
    threshold = gc.get_threshold()
    gc.set_threshold(BATCH_GC_YOUNG, *threshold[1:])
    try:
        yield
    finally:
        gc.set_threshold(*threshold)
