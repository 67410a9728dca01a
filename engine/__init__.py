"""penwalk: walk two pens over a dual-track Wacom Intuos tablet; get footprints and animation.

>>> import penwalk
>>> dec = penwalk.Decoder()
>>> rec = dec.decode(bytes.fromhex("02c28521234567800000"), t_ns=0)
>>> penwalk.Kind(int(rec["kind"][0])).label
'enter'

``penwalk.Decoder`` is the native (Cython) decoder when the extension is built, and
the pure-Python reference otherwise or when ``PENWALK_PUREPYTHON=1`` is set.
``penwalk.NATIVE`` says which one is in use.
"""

from __future__ import annotations

import os

from ._dtypes import SAMPLE_DTYPE, Button, Flag, Kind, ToolClass
from .decode import ReferenceDecoder
from .errors import PenwalkError
from .footprints import Footprint, Take, load_take, save_take
from .tablets import TabletSpec, find_tablet
from .world import WorldMapping

NATIVE = False
Decoder = ReferenceDecoder
if os.environ.get("PENWALK_PUREPYTHON") != "1":
    try:
        from ._intuos import Decoder  # type: ignore[no-redef]  # noqa: F811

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
    "PenwalkError",
    "ReferenceDecoder",
    "TabletSpec",
    "Take",
    "ToolClass",
    "WorldMapping",
    "find_tablet",
    "load_take",
    "save_take",
]
