"""The footprint rules, each defined once, for both of the segmenter's routes (docs/segmentation.md).

>>> from penwalk.segment import SegmenterParams
>>> from penwalk.segment.rules import Rules
>>> rules = Rules.from_params(SegmenterParams(), counts_per_mm=100.0)
>>> rules.contact(82)            # raw pressure 82 of 1023 = 0.080: decides "in contact"
(True, True)
>>> rules.contact(60)            # 0.059: between press_off and press_on, keeps the state it had
(False, False)
>>> rules.confirmed_from(1_000_000_000)   # a contact counts from 30 ms after its touch-down
1030000000
>>> bool(rules.slid(400, 300)), bool(rules.slid(300, 300))   # 5.0 mm is not more than 5 mm
(False, False)
>>> bool(rules.slid(400, 301))
True
>>> rules.pressure_stats([1023, 511, 1023, 512])   # a contact's raw pressures: peak and mean, normalised
(1.0, 0.75)
>>> rules.pressure_of(1023, 2046, 4)   # the same from the raw peak, sum and count (the batch route's sums)
(1.0, 0.5)
>>> rules.jump(0x01), rules.jump(0x02)       # lower side switch held at touch-down: a jump landing
(True, False)

The segmenter runs every record through the same rules whether it takes a batch at once
(NumPy arrays: replays, large drains) or record by record (Python scalars: the live
consumer's one-report wakes).  Each rule here accepts either, so a change to a rule is
one edit and the two routes cannot drift apart; the route-invariance tests
(tests/test_segment.py) hold them bit-identical.

* Contact (hysteresis): normalised pressure ``p = raw / pressure_max``; ``p >= press_on``
  decides "in contact", ``p < press_off`` decides "lifted", anything between keeps the
  state (``contact`` returns whether a record decides, and what).
* Minimum contact: a contact shorter than ``min_contact_s`` is noise; it is confirmed
  at its first sample at or after ``confirmed_from(touch-down)``.
* Slide: while in contact, a sample more than the slide threshold from the footprint's
  anchor ends that footprint there and begins the next (``slid``).
* Heading: the circular mean of the unit tilt vectors of the contact samples (samples
  with a tilt below ``min_tilt`` carry no direction, ``unit_tilt``), else a 4D mouse's
  rotation (``own_heading``); the segmenter falls back to the direction of travel.
* Pressure (a motion control, docs/keyframes.md): a footprint's peak and mean normalised
  pressure over its contact samples (``pressure_stats``); None for tools without pressure.
* Jump: the pen's lower side switch (``Button.LOWER``) held on the touch-down sample marks
  the footprint as a jump landing (``jump``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._dtypes import Button
from ..heading import heading_of_resultant, rotation_heading

_LOWER: int = int(Button.LOWER)  # a plain int: an IntFlag's & costs a microsecond and a half
# A zero tilt vector has no direction whatever min_tilt is (penwalk.heading.unit_tilt).
_TILT_FLOOR_MIN = 1e-12


@dataclass(frozen=True)
class Rules:
    """The segmentation parameters in the units the rules use (raw counts, nanoseconds).

    Attributes:
        press_on: normalised pressure from which a record decides "in contact".
        press_off: normalised pressure below which a record decides "lifted".
        pressure_max: the tablet's raw pressure maximum.
        min_contact_ns: the shortest contact that is a footprint.
        slide2: the squared slide threshold, counts squared.
        tilt_floor: tilt magnitude (device units) from which a sample has a direction.
        backward: the pen leans toward the heel (``--tilt backward``): headings turn by 180 degrees.
        counts_per_mm: the tablet's resolution.
    """

    press_on: float
    press_off: float
    pressure_max: float
    min_contact_ns: int
    slide2: float
    tilt_floor: float
    backward: bool
    counts_per_mm: float
    # ``sample_heading``'s results by unit tilt vector: tilts are small integers in the
    # tablet's units, so a take has a few hundred distinct vectors (a bounded memo).
    _sample_headings: dict[tuple[float, float], float | None] = field(
        default_factory=dict, init=False, repr=False, compare=False, hash=False)

    @classmethod
    def from_params(cls, params: Any, counts_per_mm: float) -> Rules:
        """The rules of ``SegmenterParams`` on a tablet of ``counts_per_mm``."""
        return cls(
            press_on=params.press_on,
            press_off=params.press_off,
            pressure_max=float(params.pressure_max),
            min_contact_ns=round(params.min_contact_s * 1e9),
            slide2=(params.slide_threshold_mm * counts_per_mm) ** 2,
            tilt_floor=max(params.min_tilt, _TILT_FLOOR_MIN),
            backward=params.tilt == "backward",
            counts_per_mm=counts_per_mm,
        )

    def contact(self, pressure_raw: Any) -> tuple[Any, Any]:
        """Hysteresis: whether each record decides the contact state, and the state it decides.

        Scalars give Python bools, arrays boolean arrays; a record that does not decide
        keeps the state of the last one that did.
        """
        p = pressure_raw / self.pressure_max
        on = p >= self.press_on
        return on | (p < self.press_off), on

    def confirmed_from(self, touch_down_ns: Any) -> Any:
        """The time from which a contact that touched down at ``touch_down_ns`` is a footprint (ints or arrays)."""
        return touch_down_ns + self.min_contact_ns

    def slid(self, dx: Any, dy: Any) -> Any:
        """Whether a displacement from the anchor (counts) is beyond the slide threshold."""
        return dx * dx + dy * dy > self.slide2

    def unit_tilt(self, tilt_x: Any, tilt_y: Any) -> tuple[Any, Any]:
        """Unit tilt direction of each sample; (0, 0) below the tilt floor.

        Python ints give Python floats (the record-by-record route: a NumPy call would cost
        more than the record), arrays give float64 arrays; the two are bit-identical (the
        same IEEE operations, sqrt and division correctly rounded, 0 * negative = -0.0).
        """
        if isinstance(tilt_x, np.ndarray):
            tx = tilt_x.astype(np.float64)
            ty = np.asarray(tilt_y, dtype=np.float64)
            mag = np.sqrt(tx * tx + ty * ty)
            inv = np.divide(1.0, mag, out=np.zeros_like(mag), where=mag >= self.tilt_floor)
            return tx * inv, ty * inv
        fx, fy = float(tilt_x), float(tilt_y)
        magnitude = math.sqrt(fx * fx + fy * fy)
        scale = 1.0 / magnitude if magnitude >= self.tilt_floor else 0.0
        return fx * scale, fy * scale

    def tilt_heading(self, sum_x: float, sum_y: float, n: int) -> float | None:
        """Heading of ``n`` unit tilt vectors summed (None: no sample had a direction)."""
        return heading_of_resultant(sum_x, sum_y, n, backward=self.backward)

    def sample_heading(self, ux: float, uy: float) -> float | None:
        """``tilt_heading`` of one sample's unit tilt vector (a footprint's provisional heading).

        Memoised: ``tilt_heading`` is a pure function of the vector, and a replay asks for
        it at every touch-down and slide.  0.0 and -0.0 share an entry, which is exact: a
        zero component gives the same heading whatever its sign (atan2 of a signed zero
        gives 0 or 180 degrees either way once folded into (-180, 180]).

        >>> from penwalk.segment import SegmenterParams
        >>> rules = Rules.from_params(SegmenterParams(), counts_per_mm=100.0)
        >>> rules.sample_heading(-0.6, -0.8), rules.sample_heading(-0.6, -0.8) == rules.tilt_heading(-0.6, -0.8, 1)
        (36.869897646, True)
        """
        key = (ux, uy)
        cache = self._sample_headings
        if key in cache:
            return cache[key]
        heading = cache[key] = self.tilt_heading(ux, uy, 1)
        return heading

    def own_heading(self, ux: np.ndarray | list[float] | None, uy: np.ndarray | list[float] | None,
                    rotations: np.ndarray | None) -> tuple[float | None, str]:
        """A footprint's heading from its own samples, and where it came from.

        Pens: the circular mean of the unit tilt vectors (``"tilt"``); a 4D mouse: its
        rotation (``"rotation"``); None when the samples carry no direction (the segmenter
        then uses the direction of travel).
        """
        if ux is not None and uy is not None and len(ux):
            # np.add.reduce is what ndarray.sum calls (the same pairwise sum), without its wrapper.
            return self.tilt_heading(float(np.add.reduce(ux)), float(np.add.reduce(uy)), len(ux)), "tilt"
        if rotations is not None and len(rotations):
            return rotation_heading(rotations), "rotation"
        return None, "none"

    def pressure_stats(self, pressure_raw: Any) -> tuple[float | None, float | None]:
        """Peak and mean normalised pressure of a footprint's contact samples (None, None without any).

        Integer sums, so the batch and the record-by-record routes agree to the bit.
        """
        if pressure_raw is None or len(pressure_raw) == 0:
            return None, None
        raw = np.asarray(pressure_raw, dtype=np.int64)
        return self.pressure_of(int(raw.max()), int(raw.sum()), len(raw))

    def pressure_of(self, peak_raw: int, sum_raw: int, n: int) -> tuple[float, float]:
        """Peak and mean normalised pressure from the raw peak, the raw sum and the count (``pressure_stats``)."""
        return peak_raw / self.pressure_max, sum_raw / n / self.pressure_max

    @staticmethod
    def jump(buttons: int) -> bool:
        """Whether a pen's touch-down sample, with these ``Button`` bits, lands a jump (lower switch held)."""
        return bool(int(buttons) & _LOWER)
