"""Tablet millimetres to world metres (docs/segmentation.md section 10).

>>> from penwalk.take.world import WorldMapping
>>> m = WorldMapping(width_mm=304.8, height_mm=240.6, scale=25)
>>> m.to_world(152.4, 120.3)          # the centre of the active area
(0.0, 0.0)
>>> m.to_world(152.4, 80.3)           # 40 mm toward the top edge, 1 m forward at 1:25
(0.0, 1.0)
>>> m.to_tablet(*m.to_world(10.0, 20.0))
(10.0, 20.0)

The two frames, the map and why headings need no conversion: docs/segmentation.md section 10.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

DEFAULT_SCALE: Final = 25.0


@dataclass(frozen=True)
class WorldMapping:
    """Maps tablet millimetres to world metres for one tablet and floor-plan scale."""

    width_mm: float
    height_mm: float
    scale: float = DEFAULT_SCALE

    def __post_init__(self) -> None:
        if not self.scale > 0:
            raise ValueError(f"scale must be positive, not {self.scale!r}")
        # The terms of to_world, computed once (the same floats it computed each time): it
        # runs for every footprint of a take.
        object.__setattr__(self, "_terms", (self.width_mm / 2, self.height_mm / 2, self.metres_per_mm))

    @property
    def metres_per_mm(self) -> float:
        """World metres per tablet millimetre."""
        return self.scale / 1000.0

    def to_world(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        """World (X, Y) in metres of a tablet point."""
        half_w, half_h, k = self._terms  # type: ignore[attr-defined]
        return (round((x_mm - half_w) * k, 12), round((half_h - y_mm) * k, 12))

    def to_tablet(self, x_m: float, y_m: float) -> tuple[float, float]:
        """Tablet (x, y) in millimetres of a world point."""
        k = self.metres_per_mm
        return (round(x_m / k + self.width_mm / 2, 9), round(self.height_mm / 2 - y_m / k, 9))

    def length_to_world(self, mm: float) -> float:
        """A tablet length in millimetres as world metres."""
        return mm * self.metres_per_mm
