"""Hover height from the distance field: the calibration full-frame mode uses (docs/fullframe.md).

>>> from penwalk.fullframe.calib import HeightCalibration
>>> cal = HeightCalibration.default()
>>> round(float(cal.height(0)), 3), round(float(cal.height(31)), 3), cal.out_of_range_mm
(0.0, 10.0, 15.0)
>>> table = HeightCalibration(distance=(0, 10, 31), height_mm=(0.0, 2.0, 12.0), out_of_range_mm=18.0)
>>> float(table.height(20.5))
7.0
>>> HeightCalibration.from_json(table.to_json()) == table
True

Owns the distance field -> height mapping (a table of points, linear between them, held
beyond them; the simulator's documented default) and its JSON (docs/fullframe.md section 3).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from ..errors import ParameterError, TakeFormatError
from ..formats.jsonfile import Fields, check_document, loads_json, one_line

FORMAT: Final = "penwalk.height-calibration"
VERSION: Final = 1
CALIBRATION_HINT: Final = "write the calibration as in docs/fullframe.md (format penwalk.height-calibration)"
DISTANCE_MAX: Final = 31  # the field is 5 bits (docs/protocol.md 4.4)
PROXIMITY_HEIGHT_MM: Final = 10.0  # modelled reading height; above it the pen is out of proximity


def distance_from_height(height_mm: float | np.ndarray) -> int | np.ndarray:
    """The distance field (0..31) of a pen ``height_mm`` above the surface.

    Linear, 0 at the surface and 31 at ``PROXIMITY_HEIGHT_MM``; heights above that are
    out of proximity (no reports), so they clip to 31 here.

    >>> distance_from_height(0.0), distance_from_height(5.0), distance_from_height(10.0)
    (0, 16, 31)
    """
    d = np.clip(np.rint(np.asarray(height_mm, dtype=float) * (DISTANCE_MAX / PROXIMITY_HEIGHT_MM)), 0, DISTANCE_MAX)
    return int(d) if d.ndim == 0 else d.astype(np.int64)


def height_from_distance(distance: float | np.ndarray) -> float | np.ndarray:
    """The height in mm of a distance field value (inverse of ``distance_from_height``).

    >>> round(height_from_distance(31), 3), round(height_from_distance(16), 3)
    (10.0, 5.161)
    """
    h = np.asarray(distance, dtype=float) * (PROXIMITY_HEIGHT_MM / DISTANCE_MAX)
    return float(h) if h.ndim == 0 else h


@dataclass(frozen=True)
class HeightCalibration:
    """Distance field -> height above the surface (tablet mm).

    Attributes:
        distance: distance-field values, strictly increasing.
        height_mm: the height at each of them, strictly increasing, >= 0.
        out_of_range_mm: apex height of an arc across an out-of-proximity gap
            (at least the last table height).
        source: where the points come from.

    Raises:
        ParameterError: the table is too short, not strictly increasing, or not finite.
    """

    distance: tuple[float, ...]
    height_mm: tuple[float, ...]
    out_of_range_mm: float
    source: str = ""

    def __post_init__(self) -> None:
        d = np.asarray(self.distance, dtype=float)
        h = np.asarray(self.height_mm, dtype=float)
        if d.ndim != 1 or len(d) < 2 or d.shape != h.shape:
            raise ParameterError(
                "height calibration: need at least two (distance, height_mm) points of equal count, "
                f"not {d.size} distance(s) and {h.size} height(s)"
            )
        if not (np.isfinite(d).all() and np.isfinite(h).all() and math.isfinite(self.out_of_range_mm)):
            raise ParameterError("height calibration: every value must be a finite number")
        if not (np.diff(d) > 0).all():
            raise ParameterError(f"height calibration: distances must increase strictly, not {list(self.distance)}")
        if not (np.diff(h) > 0).all() or h[0] < 0:
            raise ParameterError(
                "height calibration: heights must be >= 0 and increase strictly with distance, "
                f"not {list(self.height_mm)}"
            )
        if self.out_of_range_mm < h[-1]:
            raise ParameterError(
                f"height calibration: out_of_range_mm {self.out_of_range_mm} is below the highest reading {h[-1]}"
            )
        object.__setattr__(self, "distance", tuple(float(v) for v in d))
        object.__setattr__(self, "height_mm", tuple(float(v) for v in h))
        object.__setattr__(self, "out_of_range_mm", float(self.out_of_range_mm))

    @classmethod
    def default(cls) -> HeightCalibration:
        """The documented linear model (``height_from_distance``), which the simulator also uses."""
        d = np.arange(DISTANCE_MAX + 1, dtype=float)
        return cls(
            tuple(d),
            tuple(np.asarray(height_from_distance(d), dtype=float)),
            1.5 * PROXIMITY_HEIGHT_MM,
            # The label the files have always carried (the model was first the simulator's; the same
            # numbers, so the full-frame files written with it stay byte for byte the same).
            "penwalk.simulate.height_from_distance (model, UNVERIFIED on hardware)",
        )

    def height(self, distance: float | np.ndarray) -> np.ndarray:
        """Heights in tablet mm of distance-field values (linear between points, held beyond)."""
        return np.interp(np.asarray(distance, dtype=float), self.distance, self.height_mm)

    def __call__(self, distance: float | np.ndarray) -> np.ndarray:
        """Same as ``height``."""
        return self.height(distance)

    def to_json(self) -> dict[str, Any]:
        """The calibration as its JSON object (module docstring)."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "distance": list(self.distance),
            "height_mm": list(self.height_mm),
            "out_of_range_mm": self.out_of_range_mm,
            "source": self.source,
        }

    @classmethod
    def from_json(cls, data: Any, where: str = "<json>") -> HeightCalibration:
        """A calibration from its parsed JSON.

        Raises:
            TakeFormatError: wrong format or version, or a bad table (naming ``where``).
        """
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise TakeFormatError(f"{where}: not a height calibration (format must be {FORMAT!r})")
        if data.get("version") != VERSION:
            raise TakeFormatError(
                f"{where}: unsupported version {data.get('version')!r} (this penwalk reads {VERSION})"
            )
        data = check_document(data, where)
        top = Fields(data, where)
        try:
            return cls(
                top.numbers("distance", lo=-1e6, hi=1e6),
                top.numbers("height_mm", lo=-1e6, hi=1e6),
                top.number("out_of_range_mm", lo=0, hi=1e6),
                top.text("source", default=""),
            )
        except ParameterError as exc:
            raise TakeFormatError(f"{where}: bad height calibration ({exc})", hint=CALIBRATION_HINT) from exc

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> HeightCalibration:
        """Read a calibration JSON file.

        Raises:
            InputFileError: no such file, not a regular file, or unreadable.
            TakeFormatError: not UTF-8 JSON (a binary file) or not a calibration.
        """
        from ..formats.input_files import read_input

        where = one_line(os.fspath(path))
        raw = read_input(path, "calibration")
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise TakeFormatError(f"{where}: not a calibration JSON (byte {exc.start} is not UTF-8 text)",
                                  hint=CALIBRATION_HINT) from None
        return cls.from_json(loads_json(text, where), where)
