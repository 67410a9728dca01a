"""Contact numbers: what every view labels a footprint with, counted from 1.

>>> from penwalk.take.footprints import Footprint
>>> steps = [Footprint(0, "left", 0.0, 0.5, 100.0, 100.0, 0.0, serial=1),
...          Footprint(1, "right", 0.4, 0.9, 110.0, 90.0, 0.0, serial=2),
...          Footprint(2, "left", 0.5, 0.7, 100.0, 94.0, 0.0, serial=1, slide=True),  # the left foot slides on
...          Footprint(3, "left", 1.0, 1.5, 100.0, 80.0, 0.0, serial=1)]
>>> numbering = ContactNumbers()
>>> [numbering.number(fp) for fp in steps]
[1, 2, 1, 3]

Views label contacts, not slide pieces, counted from 1: docs/segmentation.md section 4.
"""

from __future__ import annotations

from typing import Any


class ContactNumbers:
    """Numbers footprints as they arrive in time order (a slide piece shares its foot's current contact's)."""

    def __init__(self) -> None:
        self.count = 0
        self._current: dict[str, int] = {}  # foot -> the number of its latest contact

    def number(self, fp: Any) -> int:
        """The contact number of the next footprint ``fp`` (its ``foot`` and ``slide``)."""
        if fp.slide and fp.foot in self._current:
            return self._current[fp.foot]
        self.count += 1
        self._current[fp.foot] = self.count
        return self.count

