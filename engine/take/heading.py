"""Footprint headings: tilt, 4D-mouse rotation and direction of travel (docs/segmentation.md section 6).

>>> import numpy as np
>>> from penwalk.take.heading import tilt_heading, travel_heading
>>> tilt_heading(np.array([0, 0]), np.array([-30, -30]))   # pen top leans toward the top edge
0.0
>>> tilt_heading(np.array([30]), np.array([0]))            # leans right: toes point right, CW -90
-90.0
>>> round(tilt_heading(np.array([10, 10]), np.array([30, 30]), backward=True), 6)
18.434949
>>> tilt_heading(np.array([3, -2]), np.array([4, 1]), min_tilt=10) is None   # too upright
True
>>> travel_heading((100.0, 100.0), (100.0, 70.0))          # stepped 30 mm toward the top edge
0.0

Conventions and the tilt sign (two public sources, cited at ``direction_heading_deg``, the one
place the rule lives): docs/segmentation.md sections 1 and 6.  Results are folded into (-180, 180].
"""

from __future__ import annotations

import math
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike

from .._math import wrap_deg

MIN_TILT: Final = 10
"""Tilt magnitude (device units) below which a sample carries no direction (docs/segmentation.md section 6)."""

ROTATION_UNITS_PER_TURN: Final = 1800
"""4D mouse rotation: kernel axis -900..899, about 0.2 degree per unit (docs/protocol.md 4.6)."""

ROTATION_SIGN: Final = -1
"""Heading = ROTATION_SIGN x rotation angle.

UNVERIFIED (no public capture): we assume the 4D mouse's rotation grows clockwise
seen from above (the screen sense of the kernel's ABS_RZ) and is 0 with the puck's
nose toward the tablet's top edge; penwalk headings grow counterclockwise, hence -1.
"""

MIN_TRAVEL_MM: Final = 1.0
"""Shorter displacements than this have no usable direction of travel."""

# A mean resultant this short means the directions cancel out: no heading.
_MIN_RESULTANT: Final = 1e-9


def circular_mean_deg(angles_deg: np.ndarray) -> float | None:
    """Circular mean of angles in degrees; None if empty or the directions cancel.

    >>> circular_mean_deg(np.array([170.0, -170.0]))     # across the +-180 seam
    180.0
    """
    if len(angles_deg) == 0:
        return None
    a = np.radians(np.asarray(angles_deg, dtype=np.float64))
    s, c = float(np.sin(a).sum()), float(np.cos(a).sum())
    if math.hypot(s, c) <= _MIN_RESULTANT * len(a):
        return None
    return _fold(math.degrees(math.atan2(s, c)))


def tilt_heading(
    tilt_x: np.ndarray, tilt_y: np.ndarray, *, min_tilt: float = MIN_TILT, backward: bool = False
) -> float | None:
    """Heading of the circular mean tilt direction of contact samples.

    Samples whose tilt magnitude is below ``min_tilt`` carry no direction and are
    ignored; each remaining sample counts once, whatever its magnitude (the mean
    of unit vectors).

    Args:
        tilt_x: tilt x per sample (device units, + = pen top leans right).
        tilt_y: tilt y per sample (+ = pen top leans toward the bottom edge, the user).
        min_tilt: magnitude threshold (docs/segmentation.md section 6: 10 units).
        backward: the pen leans toward the heels (``--tilt backward``): add 180 degrees.

    Returns:
        Degrees in (-180, 180], or None when no sample carries a direction.
    """
    ux, uy = unit_tilt(tilt_x, tilt_y, min_tilt)
    return heading_of_resultant(float(ux.sum()), float(uy.sum()), len(ux), backward=backward)


def unit_tilt(tilt_x: np.ndarray, tilt_y: np.ndarray, min_tilt: float = MIN_TILT) -> tuple[np.ndarray, np.ndarray]:
    """Unit tilt direction vectors per sample; (0, 0) for samples below ``min_tilt``.

    The segmenter computes these once per batch and sums them per footprint.
    """
    tx = np.asarray(tilt_x, dtype=np.float64)
    ty = np.asarray(tilt_y, dtype=np.float64)
    mag = np.sqrt(tx * tx + ty * ty)
    keep = mag >= max(min_tilt, 1e-12)  # a zero vector has no direction whatever min_tilt is
    inv = np.divide(1.0, mag, out=np.zeros_like(mag), where=keep)
    return tx * inv, ty * inv


def heading_of_resultant(sum_x: float, sum_y: float, n: int, *, backward: bool = False) -> float | None:
    """Heading of a sum of ``n`` unit tilt vectors; None if it is empty or cancels out."""
    if n == 0 or math.hypot(sum_x, sum_y) <= _MIN_RESULTANT * n:
        return None
    heading = _direction_heading(float(sum_x), float(sum_y))
    return _fold(heading + 180.0 if backward else heading)


# The tilt sign, from two independent public sources: tilt_x > 0 means the pen's top leans
# right (+x), tilt_y > 0 toward the tablet's bottom edge, toward the user (+y).
# * The Linux kernel's drivers/hid/wacom_wac.c (wacom_intuos_general, general pen packet)
#   reports (((data[7] << 1) & 0x7e) | (data[8] >> 7)) - 64 and (data[8] & 0x7f) - 64 unchanged
#   as ABS_TILT_X / ABS_TILT_Y, and libinput's documentation (Tablet support, "Special axes on
#   tablet tools"; libinput_event_tablet_tool_get_tilt_y) says the tilt is positive when the
#   tool's top tilts toward the logical bottom/right of the tablet.
# * The W3C Pointer Events specification: tiltY positive for a tilt toward the user, tiltX
#   positive to the right (Apple's NSEvent.tilt uses the same sense).
# So a tilt vector (tx, ty) points along tablet (tx, ty), like a travel vector in tablet mm:
# both have the heading atan2(-x, -y).  tests/test_heading_convention.py pins it with
# hand-built reports, independently of the simulator.
def direction_heading_deg(x: ArrayLike, y: ArrayLike) -> Any:
    """Heading (degrees, unfolded) of a direction in tablet coordinates, per element.

    x grows to the right and y toward the user, so a direction toward the top edge
    (-y) is heading 0 and one toward the right (+x) is -90.  Tilt vectors
    (``tilt_x``, ``tilt_y``) and travel vectors (dx, dy) are both such directions
    (module docstring).  Scalars give a NumPy float, arrays an array; (0, 0) has no
    direction, so callers test the length first.

    >>> float(direction_heading_deg(0.0, -1.0)), float(direction_heading_deg(1.0, 0.0))
    (0.0, -90.0)
    """
    if type(x) is float and type(y) is float:
        return np.float64(_direction_heading(x, y))
    return np.degrees(np.arctan2(np.negative(x), np.negative(y))) + 0.0  # + 0.0: no -0.0 for x = 0


def _direction_heading(x: float, y: float) -> float:
    """``direction_heading_deg`` of one direction, as a Python float.

    One direction (a footprint's resultant, a step): math costs 0.2 us where NumPy's scalar
    ufuncs cost 7; the same IEEE operations (atan2, then * 180/pi), so the same bits.
    """
    return math.degrees(math.atan2(-x, -y)) + 0.0


def rotation_heading(rotation: np.ndarray) -> float | None:
    """Heading from 4D mouse rotation samples (circular mean); None if there are none.

    >>> rotation_heading(np.array([-450, -450]))          # a quarter turn: 90 degrees
    90.0
    """
    r = np.asarray(rotation, dtype=np.float64)
    if len(r) == 0:
        return None
    mean = circular_mean_deg(r * (360.0 / ROTATION_UNITS_PER_TURN))
    return None if mean is None else _fold(ROTATION_SIGN * mean)


def travel_heading(frm: tuple[float, float], to: tuple[float, float]) -> float | None:
    """Heading of the step from ``frm`` to ``to`` (tablet mm); None if shorter than MIN_TRAVEL_MM."""
    dx, dy = to[0] - frm[0], to[1] - frm[1]
    if math.hypot(dx, dy) < MIN_TRAVEL_MM:
        return None
    return _fold(_direction_heading(float(dx), float(dy)))


def heading_vector(heading_deg: float) -> tuple[float, float]:
    """Unit vector (tablet x, y) pointing along a heading.

    >>> heading_vector(90.0)        # toward -x
    (-1.0, 0.0)
    """
    h = math.radians(heading_deg)
    return (round(-math.sin(h), 15) + 0.0, round(-math.cos(h), 15) + 0.0)


def _fold(deg: float) -> float:
    """Fold into (-180, 180] and round off float noise below 1e-9 degree."""
    return wrap_deg(round(float(deg), 9)) + 0.0
