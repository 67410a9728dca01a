"""A browser take of four touches through the web source, with no browser: the portable tests run it."""

from __future__ import annotations

import asyncio

from penwalk.run.pipeline import TakeConfig, TakeSession, run_take
from penwalk.segment import SegmenterParams
from penwalk.sources.web import WebSource, virtual_tablet


async def four_touch_take() -> TakeSession:
    """A page's four touches (one footprint each) fed as its messages, through a take; the ended session."""
    spec = virtual_tablet()
    source = WebSource(spec)
    config = TakeConfig(params=SegmenterParams(feet="alternate"))
    task = asyncio.create_task(run_take(source, spec, config, session=TakeSession(spec, config), save=False))
    source.connect(10**12, {"ua": "test"})
    page_ms = 1.7e12
    for k in range(4):
        u, v = 0.45 + 0.1 * (k % 2), 0.8 - 0.08 * k
        for i in range(21):
            t = page_ms + k * 250 + i * 16
            kind = "down" if i == 0 else "up" if i == 20 else "move"
            ev = [kind, k + 1, "touch", t, u, v, 0.5 if kind != "up" else 0.0, 0, 0]
            source.message({"type": "pointers", "t": t, "ev": [ev]}, 10**12 + round((t - page_ms + 1) * 1e6))
            await asyncio.sleep(0)
    source.request_stop()
    return await task
