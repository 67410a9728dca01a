"""penwalk: walk two pens over a dual-track Wacom Intuos tablet; get footprints and animation.

>>> import penwalk
>>> dec = penwalk.Decoder()
>>> rec = dec.decode(bytes.fromhex("02c28521234567800000"), t_ns=0)
>>> penwalk.Kind(int(rec["kind"][0])).label
'enter'

``penwalk.Decoder`` is native when built (``penwalk.NATIVE``).  A whole take, without a tablet:

>>> import asyncio
>>> from penwalk.sources import MemoryReplaySource
>>> walk = penwalk.simulate_walk(path="curve", steps=6, seed=1)
>>> session = asyncio.run(penwalk.run_take(MemoryReplaySource(walk.events), walk.spec, penwalk.TakeConfig()))
>>> [fp.foot for fp in session.take.footprints][:4]
['left', 'right', 'left', 'right']
"""

from __future__ import annotations

import os

from ._dtypes import SAMPLE_DTYPE, Button, Flag, Kind, ToolClass
from .devices.decode import ReferenceDecoder
from .errors import PenwalkError
from .run.pipeline import TakeConfig, TakeSession, run_take, segment_capture
from .segment import PenState, Segmenter, SegmenterParams
from .simulate.intuos import simulate_walk
from .tablets import TabletSpec, find_tablet
from .take.footprints import Footprint, Take, load_take, save_take
from .take.world import WorldMapping

NATIVE = False
Decoder = ReferenceDecoder
if os.environ.get("PENWALK_PUREPYTHON") != "1":
    try:
        # The native Decoder has the reference decoder's interface (tests/test_decoder.py holds them equal).
        from ._intuos import Decoder  # type: ignore[assignment]  # noqa: F811

        NATIVE = True
    except ImportError:  # extension not built: the reference decoder serves
        pass

__version__ = "0.1.0"

__all__ = [
    "NATIVE",
    "SAMPLE_DTYPE",
    "Button",
    "Decoder",
    "Flag",
    "Footprint",
    "Kind",
    "PenState",
    "PenwalkError",
    "ReferenceDecoder",
    "Segmenter",
    "SegmenterParams",
    "TabletSpec",
    "Take",
    "TakeConfig",
    "TakeSession",
    "ToolClass",
    "WorldMapping",
    "find_tablet",
    "load_take",
    "run_take",
    "save_take",
    "segment_capture",
    "simulate_walk",
]
