"""penwalk's foot-flat rule (``penwalk.motion.gait.foot_flat``) for the scripts that run inside Blender.

The add-on bundles readers, not the motion model, so these checks load the rule from the source
tree: one definition, the very one the synthesis keys the feet with.  Used as
``from foot_flat import mid_foot_flat`` by the scripts beside it.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

_GAIT = Path(__file__).resolve().parents[2] / "engine" / "motion" / "gait.py"


def _gait():
    spec = importlib.util.spec_from_file_location("penwalk_gait_rule", _GAIT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


foot_flat = _gait().foot_flat


def mid_foot_flat(start: float, end: float) -> float:
    """The middle of the foot flat of a footprint down from ``start`` to ``end`` (seconds)."""
    return 0.5 * sum(foot_flat(start, end, end - start))
