"""What a CLI take changes in the process, and only it: the garbage collector and the GIL hand-over.

>>> import gc, sys
>>> before = sys.getswitchinterval()
>>> with live_tuning(freeze=True, handover=True):
...     gc.get_freeze_count() > 0, sys.getswitchinterval() == GIL_HANDOVER_S
(True, True)
>>> gc.get_freeze_count(), sys.getswitchinterval() == before
(0, True)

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
