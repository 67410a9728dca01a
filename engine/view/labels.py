"""Where footprint numbers go: beside their sole, never over a sole or another number (pure, no pyglet).

>>> from penwalk.view.labels import LabelPlacer
>>> placer = LabelPlacer()
>>> placer.add_sole(100.0, 100.0, 0.0, 40.0)          # a sole at (100, 100), toes up, 40 px long: covers no number
[]
>>> spot = placer.place(100.0, 100.0, 0.0, 40.0, "left", (10.0, 9.0), owner="number 1")
>>> spot                                               # on its outer (left) side, clear of the sole
(85.0, 100.0)
>>> placer.add_sole(80.0, 100.0, 0.0, 40.0)            # a later sole over that number: it gives way
['number 1']

Where a number goes, when it gives way and when it is left out: docs/window.md,
"Footprint numbers".
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Any, Final

from .layout import heading_vector

CELL_PX: Final = 32.0
"""Side of the grid cells things are filed under."""
GAP_PX: Final = 2.0
"""Room kept between a number and anything else."""

Box = tuple[float, float, float, float]  # x0, y0, x1, y1


def sole_discs(x: float, y: float, heading_deg: float, length_px: float) -> list[tuple[float, float, float]]:
    """The discs (cx, cy, r) that cover a sole centred at (x, y)."""
    fx, fy = heading_vector(heading_deg)
    r = 0.2 * length_px
    return [(x + fx * t * length_px, y + fy * t * length_px, r) for t in (-0.3, 0.0, 0.3)]


def _disc_hits_box(disc: tuple[float, float, float], box: Box) -> bool:
    cx, cy, r = disc
    nx, ny = min(max(cx, box[0]), box[2]), min(max(cy, box[1]), box[3])
    return math.hypot(cx - nx, cy - ny) < r + GAP_PX


def _boxes_overlap(a: Box, b: Box) -> bool:
    return a[0] < b[2] + GAP_PX and b[0] < a[2] + GAP_PX and a[1] < b[3] + GAP_PX and b[1] < a[3] + GAP_PX


class LabelPlacer:
    """The soles and numbers placed so far, and the next number's spot."""

    def __init__(self) -> None:
        self._discs: dict[tuple[int, int], list[tuple[float, float, float]]] = defaultdict(list)
        self._boxes: dict[tuple[int, int], list[tuple[Box, Any]]] = defaultdict(list)  # (box, its owner)
        self._cells_of: dict[int, list[tuple[int, int]]] = {}  # id(owner) -> the cells its box is filed under

    @staticmethod
    def _cells(x0: float, y0: float, x1: float, y1: float) -> list[tuple[int, int]]:
        return [(i, j) for i in range(math.floor(x0 / CELL_PX), math.floor(x1 / CELL_PX) + 1)
                for j in range(math.floor(y0 / CELL_PX), math.floor(y1 / CELL_PX) + 1)]

    def add_sole(self, x: float, y: float, heading_deg: float, length_px: float) -> list[Any]:
        """Keep a sole clear of numbers; returns the owners of the numbers placed before that it covers.

        Those numbers are no longer placed (their spots are free again).
        """
        covered: list[Any] = []
        for disc in sole_discs(x, y, heading_deg, length_px):
            cx, cy, r = disc
            for cell in self._cells(cx - r, cy - r, cx + r, cy + r):
                self._discs[cell].append(disc)
                for box, owner in self._boxes.get(cell, ()):
                    if _disc_hits_box(disc, box) and not any(owner is c for c in covered):
                        covered.append(owner)
        for owner in covered:
            self.forget(owner)
        return covered

    def forget(self, owner: Any) -> None:
        """Free the spot of ``owner``'s number."""
        for cell in self._cells_of.pop(id(owner), ()):
            self._boxes[cell] = [(b, o) for b, o in self._boxes[cell] if o is not owner]

    def free(self, box: Box) -> bool:
        """Whether a number's box overlaps no sole and no number placed."""
        for cell in self._cells(box[0] - GAP_PX, box[1] - GAP_PX, box[2] + GAP_PX, box[3] + GAP_PX):
            if any(_disc_hits_box(d, box) for d in self._discs.get(cell, ())):
                return False
            if any(_boxes_overlap(b, box) for b, _ in self._boxes.get(cell, ())):
                return False
        return True

    def place(self, x: float, y: float, heading_deg: float, length_px: float, foot: str,
              size: tuple[float, float], owner: Any = None) -> tuple[float, float] | None:
        """The centre of the first free spot for a number of ``size`` (w, h) beside a sole; None: none is free.

        The spot found is taken (later numbers keep clear of it).
        """
        fx, fy = heading_vector(heading_deg)
        side = 1.0 if foot == "right" else -1.0
        ox, oy = side * fy, -side * fx  # toward the foot's outer side
        w, h = size
        reach = 0.2 * length_px + GAP_PX + 0.5 * math.hypot(w, h) * 0.75
        along = 0.5 * length_px + GAP_PX + 0.5 * h
        diagonals = [((ox + s * fx) * math.sqrt(0.5), (oy + s * fy) * math.sqrt(0.5)) for s in (1.0, -1.0)]
        diagonals += [(-a, -b) for a, b in diagonals]
        for far in (0.0, 0.5 * max(w, h) + GAP_PX, 0.35 * length_px, 0.7 * length_px, 1.1 * length_px):
            spots = [(ox * (reach + far), oy * (reach + far)), (-ox * (reach + far), -oy * (reach + far)),
                     (fx * (along + far), fy * (along + far)), (-fx * (along + far), -fy * (along + far))]
            spots += [(a * (reach + far), b * (reach + far)) for a, b in diagonals]
            for dx, dy in spots:
                cx, cy = round(x + dx, 1), round(y + dy, 1)
                box = (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
                if self.free(box):
                    cells = self._cells(*box)
                    for cell in cells:
                        self._boxes[cell].append((box, owner))
                    if owner is not None:
                        self._cells_of[id(owner)] = cells
                    return (cx, cy)
        return None
