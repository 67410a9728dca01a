"""Which pen is the left foot: the "left of the walking direction" rule (docs/segmentation.md section 8).

>>> from penwalk.take.binding import FirstStep, choose_left, walking_direction
>>> a = FirstStep(serial=1, x_mm=150.0, y_mm=120.0, own_heading=2.0)    # first to step
>>> b = FirstStep(serial=2, x_mm=138.0, y_mm=105.0, own_heading=-2.0)   # 12 mm to the left
>>> h = walking_direction(a, b)
>>> h
0.0
>>> choose_left(a, b, h)
2

Pens are bound to feet by tool serial; the walking direction, "left of it" and the feet
modes (``serial``, ``alternate``, ``auto``): docs/segmentation.md section 8.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Final, Literal

import numpy as np

from .heading import circular_mean_deg, heading_vector, travel_heading

DEFAULT_WALKING_DIRECTION = 0.0
"""Used only by ``Segmenter.finish`` when nothing else tells the direction."""

FeetMode = Literal["serial", "alternate", "auto"]
FEET_MODES: Final[tuple[FeetMode, ...]] = ("serial", "alternate", "auto")
"""How footprints get their foot (module docstring)."""

_OTHER: Final = {"left": "right", "right": "left"}


@dataclass(frozen=True)
class FirstStep:
    """A pen's first footprint, as the binding rule sees it.

    Attributes:
        serial: tool serial.
        x_mm: footprint position, tablet mm.
        y_mm: footprint position, tablet mm.
        own_heading: heading measured by the pen itself (tilt / rotation), or None.
    """

    serial: int
    x_mm: float
    y_mm: float
    own_heading: float | None


def walking_direction(
    a: FirstStep, b: FirstStep, second: tuple[FirstStep, tuple[float, float]] | None = None
) -> float | None:
    """The walking direction by rules 1 and 2 of the module docstring.

    Args:
        a: first footprint of one pen.
        b: first footprint of the other pen.
        second: optionally ``(first, (x_mm, y_mm))``: a pen's first footprint and the
            position of its second footprint (rule 2).

    Returns:
        Heading in degrees, or None when neither rule applies yet.
    """
    own = [s.own_heading for s in (a, b) if s.own_heading is not None]
    if own:
        mean = circular_mean_deg(np.array(own))
        if mean is not None:
            return mean
    if second is not None:
        first, (x, y) = second
        return travel_heading((first.x_mm, first.y_mm), (x, y))
    return None


def choose_left(a: FirstStep, b: FirstStep, walking_heading_deg: float) -> int:
    """Serial of the pen whose first footprint lies left of the walking direction.

    Args:
        a: the first footprint made first (wins an exact tie).
        b: the other pen's first footprint.
        walking_heading_deg: the walking direction (degrees, docs/segmentation.md section 1).

    Returns:
        ``a.serial`` or ``b.serial``.
    """
    lx, ly = heading_vector(walking_heading_deg + 90.0)
    lateral = (b.x_mm - a.x_mm) * lx + (b.y_mm - a.y_mm) * ly
    return b.serial if lateral > 0 else a.serial


def alternate_foot(down: Collection[str], last: str | None) -> Literal["left", "right"]:
    """The foot of a new footprint in ``alternate`` mode (a slide piece keeps its own instead).

    Args:
        down: feet of the footprints in contact now (other contacts than the new one).
        last: foot of the latest footprint before this one, or None for the first.

    Returns:
        The foot that is not down; with both or neither down, the other foot than
        ``last``'s; ``"left"`` for the very first footprint (a guess the walking-direction
        rule confirms or turns round once a footprint of the other foot exists).
    """
    if len(down) == 1:
        return _OTHER[next(iter(down))]  # type: ignore[return-value]
    if last is None:
        return "left"
    return _OTHER[last]  # type: ignore[return-value]
