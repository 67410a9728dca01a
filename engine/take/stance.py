"""Ending a take standing: a closing footprint that brings the trailing foot beside the last one.

>>> from penwalk.take.footprints import Footprint, Take
>>> take = Take.new(model="XD-0912-U", scale=25, fps=30)
>>> for i, (foot, x, y) in enumerate([("left", 146.0, 200.0), ("right", 154.0, 180.0), ("left", 146.0, 160.0)]):
...     _ = take.add(Footprint(index=i, foot=foot, start=0.6 * i, end=0.6 * i + 0.7, x_mm=x, y_mm=y,
...                            heading_deg=0.0, serial=0))
>>> closing = close_stance(take)
>>> closing.foot, closing.synthetic, closing.x_mm, closing.y_mm    # 0.2 m hips at 1:25 = 8 mm to the right
('right', True, 154.0, 160.0)
>>> close_stance(take) is None          # already standing: nothing more to add
True

The closing footprint (``synthetic``) and its side convention: docs/segmentation.md section 11;
``tests/test_stance.py`` pins it on hand-made takes.
"""

from __future__ import annotations

import math
import statistics
from typing import Final

from .footprints import Footprint, Take

# Without a swing to measure (one footprint per foot), the closing foot swings this long (a walk's swing).
DEFAULT_SWING_S: Final = 0.4
# How long the closing footprint lasts at least, past its touch-down (standing, not a step).
MIN_STAND_S: Final = 0.5
# The trailing foot is already beside the last one when it is within this fraction of the hip width of its place.
TOGETHER_TOLERANCE: Final = 0.5


def _right(heading_deg: float) -> tuple[float, float]:
    """Unit vector (tablet x, y) to the right of a heading (see the module's sides)."""
    h = math.radians(heading_deg)
    return (math.cos(h), -math.sin(h))


def _swing_s(take: Take) -> float:
    """The take's median swing (a foot's lift-off to its next touch-down), or DEFAULT_SWING_S."""
    swings = []
    for foot in ("left", "right"):
        steps = take.of_foot(foot)  # type: ignore[arg-type]
        swings += [b.start - a.end for a, b in zip(steps, steps[1:], strict=False) if b.start > a.end]
    return statistics.median(swings) if swings else DEFAULT_SWING_S


def close_stance(take: Take, hip_width_m: float | None = None) -> Footprint | None:
    """Append the closing footprint that brings the feet together; None when they already are.

    The footprint is ``closing_step``'s (see there for the arguments).
    """
    fp = closing_step(take, hip_width_m)
    if fp is None:
        return None
    take.add(fp)
    take.duration = max(take.duration, fp.end)
    return fp


def closing_step(take: Take, hip_width_m: float | None = None) -> Footprint | None:
    """The closing footprint that would bring the feet together, not added; None when they already are.

    Args:
        take: the ended take (its footprints in time order).
        hip_width_m: how far apart the feet stand (default: the take's motion parameter
            ``hip_width_m``, ``penwalk.take.checks.motion_params``).

    Returns:
        The footprint (``synthetic``; its world pose not yet filled), or None: no footprint,
        or the trailing foot is beside the last one already.
    """
    if not take.footprints:
        return None
    if hip_width_m is None:
        from .checks import motion_params

        hip_width_m = motion_params(take).hip_width_m
    last = max(take.footprints, key=lambda f: (f.start, f.index))
    foot = "right" if last.foot == "left" else "left"
    width_mm = hip_width_m / take.mapping.metres_per_mm
    rx, ry = _right(last.heading_deg)
    side = 1.0 if foot == "right" else -1.0
    x, y = last.x_mm + side * rx * width_mm, last.y_mm + side * ry * width_mm
    previous = take.of_foot(foot)  # type: ignore[arg-type]
    before = previous[-1] if previous else None
    if before is not None and before.start >= last.start:
        return None  # the other foot came down after the "last" one (both down together): standing
    if before is not None and math.hypot(before.x_mm - x, before.y_mm - y) <= TOGETHER_TOLERANCE * width_mm:
        return None
    lift = max(before.end, last.start) if before is not None else last.start
    start = lift + _swing_s(take)
    end = max(last.end, start + MIN_STAND_S, take.duration)
    serial = before.serial if before is not None else next(
        (s for s, f in sorted(take.bindings.items()) if f == foot), 0)
    return Footprint(index=len(take.footprints), foot=foot, start=start, end=end, x_mm=x,  # type: ignore[arg-type]
                     y_mm=y, heading_deg=last.heading_deg, serial=serial, synthetic=True)
