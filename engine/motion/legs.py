"""The leg model: where the hips are and how far a leg reaches (docs/motion.md, "Legs").

>>> from penwalk.motion.legs import LegModel, hip_positions, max_hip_height
>>> model = LegModel(leg_length_m=0.9, hip_width_m=0.2)
>>> hip_positions((0.0, 0.0, 0.85), 0.0, model)                   # facing +Y
((-0.1, 0.0, 0.85), (0.1, 0.0, 0.85))
>>> round(model.reach_m, 3), round(max_hip_height((0.1, 0.0), (0.1, 0.4, 0.0), model), 4)  # a foot 0.4 m ahead
(0.891, 0.7962)

Floats or NumPy arrays (one value per instant), the very floats either way (``hypot``), so a
synthesis vectorised over a long take is the short one's.  The standard library and NumPy
only: the Blender add-on vendors this file (the figure's geometry) beside the keyframes reader.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

Vec3 = tuple[float, float, float]

REACH_FRACTION = 0.99
"""A leg reaches a target no farther than this fraction of its length from the hip."""

LEG_NAMES = ("left", "right")

MIN_LEG_LENGTH_M = 0.001
"""The shortest leg, metres (a figure a millimetre tall still walks; far shorter ones lost the
knee's law of cosines to underflow: NaN rotations at 1e-320 m)."""
MAX_LEG_LENGTH_M = 100.0
"""The longest leg, metres: ``--leg-length``'s bound and a take's (its squares, the knee's law of
cosines, stay far from overflow; docs/cli.md, "Option ranges")."""
LEG_LENGTH_RULE = f"must be >= {MIN_LEG_LENGTH_M:g} and <= {MAX_LEG_LENGTH_M:g}"


def leg_length_ok(metres: object) -> bool:
    """Whether ``metres`` is a leg length the motion takes (a number in MIN_LEG_LENGTH_M..MAX_LEG_LENGTH_M)."""
    return isinstance(metres, int | float) and MIN_LEG_LENGTH_M <= metres <= MAX_LEG_LENGTH_M

STANDING_KNEE_FLEX_DEG = 20.0
"""The knee flexion of the figure's standing pelvis height (``LegModel.standing_hip_height_m``).

A walking knee is never straight in stance: it flexes to about 15-20 degrees in loading
response and stays bent through mid-stance (Perry & Burnfield, "Gait Analysis: Normal and
Pathological Function", 2nd ed. 2010, ch. "Knee"; Kadaba, Ramakrishnan & Wootten, "Measurement
of lower extremity kinematics during level walking", J. Orthop. Res. 8 (1990) 383-392).  20
degrees is also above the 16.2 degrees at which a leg of equal thigh and shin is
``REACH_FRACTION`` (0.99) of its length from hip to ankle, so the figure can stand."""

# ``math.radians``'s own factor (CPython multiplies by pi / 180), so arrays convert as floats do.
_RADIANS_PER_DEGREE = math.pi / 180.0
# Veltkamp's constant 2**27 + 1: splits a float into two halves whose products are exact.
_SPLIT = 134217729.0
# ``hypot``: a root whose correction is within this fraction of a unit in the last place of
# half a unit is too near a midpoint to be sure of (the correction is good to about 1e-15 of one).
_UNSURE = 1e-6
# Roots whose squares and splits ``hypot`` computes exactly in floats (no under- or overflow).
_EXACT_RANGE = (2.0**-450, 2.0**450)


@dataclass(frozen=True)
class LegModel:
    """The character's legs.

    Attributes:
        leg_length_m: hip joint to ankle with the leg straight, world metres (``--leg-length``).
        hip_width_m: distance between the two hip joints, world metres (``--hip-width``).
        thigh_fraction: the thigh's share of the leg (the figure's knee); the default 0.5
            follows anthropometric tables that give thigh and shank nearly equal (0.245 and
            0.246 of body height: Winter, "Biomechanics and Motor Control of Human
            Movement", segment lengths after Drillis and Contini).

    Raises:
        ValueError: a length that is not a positive finite number (hip width may be 0), a leg
            outside ``MIN_LEG_LENGTH_M``..``MAX_LEG_LENGTH_M``.
    """

    leg_length_m: float = 0.9
    hip_width_m: float = 0.2
    thigh_fraction: float = 0.5

    def __post_init__(self) -> None:
        if not leg_length_ok(self.leg_length_m):
            raise ValueError(f"LegModel.leg_length_m {LEG_LENGTH_RULE}, not {self.leg_length_m!r}")
        if not (isinstance(self.hip_width_m, int | float) and math.isfinite(self.hip_width_m)
                and self.hip_width_m >= 0):  # fmt: skip
            raise ValueError(f"LegModel.hip_width_m must be >= 0, not {self.hip_width_m!r}")
        if not 0 < self.thigh_fraction < 1:  # also false for NaN
            raise ValueError(f"LegModel.thigh_fraction must be in (0, 1), not {self.thigh_fraction!r}")

    @property
    def thigh_m(self) -> float:
        """Hip to knee, metres (the figure of ``penwalk.export.rig``)."""
        return self.leg_length_m * self.thigh_fraction

    @property
    def shin_m(self) -> float:
        """Knee to ankle, metres."""
        return self.leg_length_m - self.thigh_m

    def to_json(self) -> dict[str, float]:
        """The model as a plain dict."""
        return {"leg_length_m": self.leg_length_m, "hip_width_m": self.hip_width_m,
                "thigh_m": self.thigh_m, "shin_m": self.shin_m}  # fmt: skip

    @property
    def reach_m(self) -> float:
        """The farthest a hip may be from its foot target: ``REACH_FRACTION x leg_length_m``."""
        return REACH_FRACTION * self.leg_length_m

    @property
    def standing_hip_height_m(self) -> float:
        """Hip joint above the ankle of a leg standing with its knee flexed ``STANDING_KNEE_FLEX_DEG``.

        The law of cosines over thigh ``a``, shin ``b`` and the knee's inner angle
        ``180 - flex``: ``sqrt(a^2 + b^2 + 2ab cos(flex))``, at most 0.999 x ``reach_m`` (a
        leg of a very short thigh or shin), so a figure standing over its feet always reaches.

        >>> round(LegModel(0.9).standing_hip_height_m, 4)        # 0.9 cos 10 degrees
        0.8863
        """
        a, b = self.thigh_m, self.shin_m
        flexed = math.sqrt(a * a + b * b + 2 * a * b * math.cos(math.radians(STANDING_KNEE_FLEX_DEG)))
        return min(flexed, 0.999 * self.reach_m)


def hypot(*components: Any) -> Any:
    """``math.hypot`` of floats, or of NumPy arrays element by element: the same floats.

    ``math.hypot`` is correctly rounded, ``np.hypot`` is not always (one value in a
    few hundred differs in its last bit), and the reach lowering's keys must not depend
    on whether a take was evaluated at once or instant by instant.  So on arrays the
    float root ``h`` of the rounded sum of squares is corrected: the squares' and the
    sum's rounding errors are recovered exactly (Veltkamp's split and Dekker's exact
    product, T. J. Dekker, "A floating-point technique for extending the available
    precision", Numer. Math. 18, 1971; Knuth's two-sum, TAOCP vol. 2, 4.2.2), which
    gives ``sqrt(sum) - h`` to far better than a unit in the last place, hence the
    correctly rounded root; the rare root too near a midpoint between two floats to be
    sure of is left to ``math.hypot`` itself.

    >>> hypot(3.0, 4.0), hypot(np.array([3.0, 0.5]), np.array([4.0, 0.25])).tolist()
    (5.0, [5.0, 0.5590169943749475])
    """
    if not isinstance(components[0], np.ndarray):
        return math.hypot(*components)
    floats = [np.asarray(c, dtype=np.float64) for c in components]
    with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):  # those: math.hypot's
        squares = [c * c for c in floats]
        total = squares[0]
        carry = sum(_square_error(c, q) for c, q in zip(floats, squares, strict=True))
        for q in squares[1:]:  # two-sum: total + q exactly as a float plus its error
            s = total + q
            back = s - total
            carry = carry + ((total - (s - back)) + (q - back))
            total = s
        root = np.sqrt(total)
        root_sq = root * root
        residual = (total - root_sq) + (carry - _square_error(root, root_sq))  # sum of squares - root^2
        gap = residual / (2.0 * root)  # exact root - root, to first order
        up = np.spacing(root)
        down = root - np.nextafter(root, 0.0)
        out = np.where(gap > 0.5 * up, root + up, np.where(gap < -0.5 * down, root - down, root))
        unsure = (np.abs(np.abs(gap) - 0.5 * up) < _UNSURE * up) | (np.abs(np.abs(gap) - 0.5 * down) < _UNSURE * down)
        unsure |= (np.abs(gap) > 1.5 * down) | ~np.isfinite(gap)
        unsure |= (root < _EXACT_RANGE[0]) | (root > _EXACT_RANGE[1])  # squares that under- or overflow: not exact
    unsure &= np.logical_or.reduce([c != 0.0 for c in floats])  # all zero: exactly 0
    for i in np.flatnonzero(unsure).tolist():
        out[i] = math.hypot(*(float(c[i]) for c in floats))
    return out


def _square_error(a: np.ndarray, square: np.ndarray) -> np.ndarray:
    """``a * a - square`` exactly, ``square`` being the rounded ``a * a`` (Dekker's product)."""
    # ((hi hi - square) + 2 hi lo) + lo lo, its temporaries reused (the reach lowering's arrays are long)
    t = _SPLIT * a
    if not isinstance(t, np.ndarray):  # 0-d: NumPy scalars, nothing to reuse
        hi = t - (t - a)
        lo = a - hi
        return ((hi * hi - square) + 2.0 * hi * lo) + lo * lo
    hi = t - a
    np.subtract(t, hi, out=hi)  # hi = t - (t - a)
    lo = a - hi
    error = np.multiply(hi, hi, out=t)
    error -= square
    hi *= 2.0
    hi *= lo
    error += hi
    lo *= lo
    error += lo
    return error


def lateral_axis(heading_deg: Any) -> tuple[Any, Any]:
    """The unit vector (x, y) pointing to the right of something facing ``heading_deg`` (float or array).

    >>> lateral_axis(0.0)
    (1.0, 0.0)
    """
    h = heading_deg * _RADIANS_PER_DEGREE
    if isinstance(h, np.ndarray):
        return (np.cos(h), np.sin(h))
    return (math.cos(h), math.sin(h))


def hip_positions(pelvis_xyz: Vec3 | tuple[Any, Any, Any], heading_deg: Any, model: LegModel) -> tuple[Any, Any]:
    """The (left, right) hip joints of a pelvis at ``pelvis_xyz`` facing ``heading_deg``.

    Args:
        pelvis_xyz: the pelvis node's position, world metres (floats or arrays).
        heading_deg: the pelvis's heading, degrees (docs/segmentation.md section 10).
        model: the legs.

    Returns:
        Two points at the pelvis's height, ``hip_width_m / 2`` to its left and right.
    """
    rx, ry = lateral_axis(heading_deg)
    half = 0.5 * model.hip_width_m
    px, py, pz = pelvis_xyz
    return (px - half * rx, py - half * ry, pz), (px + half * rx, py + half * ry, pz)


def hip_to_foot(hip: Vec3 | tuple[Any, Any, Any], foot: Vec3 | tuple[Any, Any, Any]) -> Any:
    """Distance from a hip joint to its foot target, metres (``math.dist``; arrays: ``hypot``)."""
    if isinstance(hip[0], np.ndarray) or isinstance(foot[0], np.ndarray):
        return hypot(*(h - f for h, f in zip(hip, foot, strict=True)))
    return math.dist(hip, foot)


def max_hip_height(hip_xy: tuple[Any, Any], foot_xyz: Vec3 | tuple[Any, Any, Any], model: LegModel) -> Any:
    """The highest a hip at ``hip_xy`` may be and still reach ``foot_xyz``.

    Returns:
        ``foot z + sqrt(reach^2 - horizontal distance^2)``; None when the foot is farther
        than the reach horizontally, so no hip height reaches it (on arrays: NaN there).
    """
    horizontal = hypot(foot_xyz[0] - hip_xy[0], foot_xyz[1] - hip_xy[1])
    reach = model.reach_m
    if isinstance(horizontal, np.ndarray):
        with np.errstate(invalid="ignore"):  # the unreachable ones: NaN, as said
            return np.where(horizontal >= reach, np.nan, foot_xyz[2] + np.sqrt(reach * reach - horizontal * horizontal))
    if horizontal >= reach:
        return None
    return foot_xyz[2] + math.sqrt(reach * reach - horizontal * horizontal)
