"""A browser take again from its ``TAKE.pointer.jsonl``: the same decoder, consumer and segmenter.

>>> import asyncio, json, os, tempfile
>>> from penwalk.sources.web import virtual_tablet
>>> from penwalk.web.pointerlog import PointerLogWriter
>>> from penwalk.web.replay import segment_pointer_log
>>> path = os.path.join(tempfile.mkdtemp(), "walk.pointer.jsonl")
>>> ms = 1_000_000
>>> with PointerLogWriter(path, tablet=virtual_tablet().to_json()) as log:
...     log.write({"at": 5_000 * ms, "open": {"ua": "doctest"}})
...     for t, kind in ((1000.0, "down"), (1300.0, "up")):
...         ev = [kind, 1, "touch", t, 0.5, 0.5, 0.5, 0, 0]
...         log.write({"at": round((t + 4000.5) * ms), "msg": {"type": "pointers", "t": t, "ev": [ev]}})
>>> take = segment_pointer_log(path)
>>> [(fp.foot, fp.start, fp.end, fp.x_mm, fp.y_mm) for fp in take.footprints]
[('left', 0.0, 0.3, 152.4, 120.3)]
"""

from __future__ import annotations

import asyncio
import os

from ..footprints import Take
from ..pipeline import TakeConfig, TakeSession, run_take
from ..segment import SegmenterParams
from ..sources.web import PointerLogReplaySource


def segment_pointer_log(path: str | os.PathLike[str], params: SegmenterParams | None = None, *,
                        scale: float = 25.0, fps: float = 30.0) -> Take:
    """Segment a pointer log flat out, with no window and no outputs; returns its take."""
    source = PointerLogReplaySource(path, speed="max")
    if params is None:  # the feet the take was recorded with (a browser take alternates)
        params = SegmenterParams(feet=source.header.get("feet", "alternate"))
    config = TakeConfig(scale=scale, fps=fps, params=params)
    session = TakeSession(source.spec, config)
    source.bind_session(session)
    session = asyncio.run(run_take(source, source.spec, config, session=session))
    session.take.source = {"pointer_log": os.fspath(path)}
    return session.take
