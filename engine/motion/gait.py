"""The gait model: rolling feet, the riding pelvis's height keys, each contact change's gait (docs/motion.md).

>>> foot = FootModel.of_leg(0.9)
>>> round(foot.ankle_height_m, 4), [round(c, 4) for c in foot.ankle_offset(0.0)]
(0.0715, [0.0, 0.0715])
>>> [round(c, 4) for c in foot.ankle_offset(25.0)]     # heel strike: on the heel, toes up
[-0.0367, 0.0942]
>>> steps = [{"foot": "left", "start": 0.0, "end": 0.7}, {"foot": "right", "start": 0.6, "end": 1.3},
...          {"foot": "left", "start": 1.4, "end": 1.6}]
>>> classify(steps), transition_gaits(steps)
(['walk', 'walk', 'run'], ['double', 'flight'])

Standard library and NumPy only (tests/blender/check_import.py loads it inside Blender).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Final, Literal

import numpy as np

GRAVITY_M_S2: Final = 9.81
"""Standard gravity (ISO 80000-3), the run's flight."""
ANKLE_FRACTION: Final = 0.039 / (0.530 - 0.039)
"""Ankle height per hip-to-ankle leg length (Winter 2009, fig. 4.1: ankle 0.039, hip 0.530 of body height)."""
FOOT_FRACTION: Final = 0.152 / (0.530 - 0.039)
"""Foot length per leg length (Winter 2009, fig. 4.1: foot 0.152 of body height)."""
HEEL_FRACTION: Final = 0.25
"""The heel behind the ankle, as a fraction of the foot length (``penwalk.export.skeleton``'s)."""
BALL_FRACTION: Final = 0.55
"""The ball of the foot ahead of the ankle, as a fraction of the foot length (``penwalk.export.skeleton``'s)."""
TOE_FRACTION: Final = 0.75
"""The toe tip ahead of the ankle, per foot length (``penwalk.export.skeleton``'s): the push-off's pivot."""
HEEL_STRIKE_PITCH_DEG: Final = 25.0
"""The foot's pitch at heel strike, toes up (people: +24...34 degrees, docs/motion.md)."""
TOE_OFF_PITCH_DEG: Final = -50.0
"""The foot's pitch at toe-off, heel up, on its toe tip (people: -52...-60 degrees, the CMU walks; docs/motion.md)."""
BACKWARD_OFF_PITCH_DEG: Final = 30.0
"""A backward step's foot leaves from its heel at this pitch, toes up (docs/motion.md, "Feet")."""
FOOT_FLAT_AT: Final = 0.15
"""Foot flat, as a fraction of the contact after heel strike (Perry & Burnfield: loading response, 0-10 %)."""
HEEL_OFF_AT: Final = 0.4
"""Heel rise, as a fraction of the contact (the CMU walks: the heel 1 cm up at 0.36-0.45 of it; docs/motion.md)."""
KNEE_EXTENSION_SPAN: Final = 0.45
"""The stance knee extends from its loading-response flexion (12 % of the gait cycle) to its terminal-stance
extension (40 %) over this share of a contact (a 62 % stance; Perry & Burnfield 2010, "Knee"; docs/motion.md)."""
LOW_AFTER_S: Final = 0.06
"""The walking low at most this long after heel strike, seconds: later, the legs (no pelvic rotation) would not
reach the curve at the strike (the CMU walks' lows: -17...83 ms, median 57; docs/motion.md, "The pelvis rides")."""
PUSH_OFF_M_S: Final = 0.27
"""The trailing leg's push-off takes this off the pendulum's fall by heel strike, m/s (the CMU walks of 1.2-1.4 m/s:
0.23-0.29; Donelan, Kram & Kuo 2002; docs/motion.md, "The pelvis rides")."""
LOW_DECELERATION_M_S2: Final = 0.2 * GRAVITY_M_S2
"""The double support stops the pelvis's fall at this rate, m/s^2: the vertical ground reaction force's first
peak, about 1.2 body weights at 1.5 m/s (Keller et al. 1996), less gravity (docs/motion.md, "The pelvis rides")."""
LIFT_PER_STRIDE: Final = 0.12
"""A swing's apex over the ankle's height per metre the foot travels (people: the ankle rises 18 cm in a
1.3-1.6 m/s walk's 1.4-1.6 m strides, issue 22's motion capture, with the heel's rise at toe-off)."""
LIFT_BOUNDS_M: Final = (0.02, 0.3)
"""The derived swing apex stays within these, metres: a toe clearance's 2 cm (Winter 2009: 1-2 cm
minimum toe clearance), at most a high-knee run's 30 cm."""
Gait = Literal["walk", "run", "hop", "jump"]
GAITS: Final = ("walk", "run", "hop", "jump")
"""Each step's gait (``classify``; the footprints JSON's ``gait``, docs/segmentation.md section 11)."""
TOGETHER_S: Final = 1.0 / 30.0
"""Two feet touching down this close together land together (one frame at 30 fps)."""
MAX_FLIGHT_S: Final = 0.25
"""Both feet up longer than this is a pause, not a run's flight (``KeyframeParams.max_flight_s``; docs/keyframes.md)."""
_SAME_INSTANT_S: Final = 1e-9
REACH_MARGIN_M: Final = 0.01
"""The riding pelvis's lows stay this far under the reach ceiling (the spline between keys rises from them)."""


@dataclass(frozen=True)
class FootModel:
    """A rigid heel-ankle-ball foot (docs/motion.md, "Feet").

    Attributes:
        ankle_height_m: the ankle above the sole at foot flat, metres (``--ankle-height``).
        heel_m: the heel behind the ankle along the foot, metres.
        ball_m: the ball ahead of the ankle along the foot, metres.
        toe_m: the toe tip ahead of the ankle along the foot, metres: the pivot of a heel-up foot.
    """

    ankle_height_m: float
    heel_m: float
    ball_m: float
    toe_m: float

    @classmethod
    def of_leg(cls, leg_length_m: float, ankle_height_m: float | None = None) -> FootModel:
        """The foot of a ``leg_length_m`` leg (Winter's proportions); ``ankle_height_m`` given: that one."""
        foot = FOOT_FRACTION * leg_length_m
        ankle = ANKLE_FRACTION * leg_length_m if ankle_height_m is None else ankle_height_m
        return cls(ankle, HEEL_FRACTION * foot, BALL_FRACTION * foot, TOE_FRACTION * foot)

    def ankle_offset(self, pitch_deg: Any) -> tuple[Any, Any]:
        """(forward, up) of the ankle from its footprint, the foot pitched ``pitch_deg`` on its heel (>0) or ball (<0).

        The footprint is the ankle's ground projection at foot flat; the pivot (the heel
        below and behind, the ball below and ahead) stays where foot flat puts it.  A float,
        or an array: each of its pitches.
        """
        c, s, pivot = self._turned(pitch_deg)
        a = self.ankle_height_m
        # The ankle relative to its pivot, (-pivot, a) at foot flat, turned by the pitch about the lateral axis.
        return (pivot - pivot * c - a * s, -pivot * s + a * c)

    def ankle_rate(self, pitch_deg: Any) -> tuple[Any, Any]:
        """d(``ankle_offset``)/d(pitch) at ``pitch_deg`` (a float, or an array), metres per degree."""
        c, s, pivot = self._turned(pitch_deg)
        a = self.ankle_height_m
        k = math.pi / 180.0
        return (k * (pivot * s - a * c), k * (-pivot * c - a * s))

    def _turned(self, pitch_deg: Any) -> tuple[Any, Any, Any]:
        """The pitch's cosine and sine, and its pivot's distance ahead of the ankle (the heel's or the toe tip's)."""
        if isinstance(pitch_deg, np.ndarray):
            turned = np.radians(pitch_deg)
            return np.cos(turned), np.sin(turned), np.where(pitch_deg >= 0, -self.heel_m, self.toe_m)
        th = math.radians(pitch_deg)
        return math.cos(th), math.sin(th), (-self.heel_m if pitch_deg >= 0 else self.toe_m)

    def contact_point(self, pitch_deg: float) -> float:
        """Where the foot touches the floor, forward of the footprint: the heel, the sole (0: the ankle) or the ball."""
        if pitch_deg > 0:
            return -self.heel_m
        if pitch_deg < 0:
            return self.toe_m
        return 0.0


ROLL_SPAN_S: Final = 1.0
"""The longest contact (seconds) whose rolls scale with it; a longer one (a stance across a pause) rolls as this one."""


def foot_flat(t0: float, t1: float, duration: float, arrive: bool = True, leave: bool = True) -> tuple[float, float]:
    """From when to when a foot keyed from ``t0`` to ``t1`` on a contact of ``duration`` stands flat.

    Foot flat begins ``FOOT_FLAT_AT`` of the contact after a rolled landing (``arrive``) and
    ends ``1 - HEEL_OFF_AT`` of it before a rolled lift-off (``leave``); a contact longer than
    ``ROLL_SPAN_S`` rolls as one that long.

    >>> [round(t, 3) for t in foot_flat(0.0, 0.7, 0.7)]
    [0.105, 0.28]
    """
    rolling = min(duration, ROLL_SPAN_S)
    return (t0 + FOOT_FLAT_AT * rolling if arrive else t0, t1 - (1.0 - HEEL_OFF_AT) * rolling if leave else t1)


def swing_lift(travel_m: float) -> float:
    """The apex of a swing over ``travel_m`` metres, over the ankle's height at foot flat (``--lift`` overrides).

    It follows the step: a longer stride (a faster walk, a run) swings higher.

    >>> swing_lift(1.4), swing_lift(0.0)
    (0.168, 0.02)
    """
    return round(min(max(LIFT_PER_STRIDE * travel_m, LIFT_BOUNDS_M[0]), LIFT_BOUNDS_M[1]), 12)


def sway_share(step_s: float, pendulum_m: float) -> float:
    """The pelvis's side-to-side sway per the feet's lateral spacing, for steps of ``step_s`` seconds.

    The linear inverted pendulum of the lateral motion (Hof, Gazendam & Sinke, "The condition
    for dynamic stability", J. Biomech. 38 (2005) 1-8; Kajita et al., "The 3D linear inverted
    pendulum mode", IROS 2001): over a stance foot at ``b / 2`` the pelvis obeys
    ``x'' = w0^2 (x - b / 2)``, ``w0 = sqrt(g / l)``; crossing the midline at each change of
    support, it is ``b / 2 (1 - 1 / cosh(w0 T / 2))`` toward the foot at mid-step: the slower
    the steps, the more it sways (docs/motion.md, "Sway toward the stance foot").

    >>> round(sway_share(0.54, 0.86), 3)
    0.308
    """
    if not (step_s > 0 and pendulum_m > 0):
        return 0.0
    w0_t_half = 0.5 * step_s * math.sqrt(GRAVITY_M_S2 / pendulum_m)
    # math.cosh overflows past 710 (steps of minutes, or a tiny leg); 1 - 1 / cosh is already 1.0 from 38 on.
    return 1.0 if w0_t_half > 700 else 1.0 - 1.0 / math.cosh(w0_t_half)


def _get(fp: Any, name: str, default: Any = None) -> Any:
    if isinstance(fp, dict):
        return fp.get(name, default)
    return getattr(fp, name, default)


def _fields(items: Sequence[Any], name: str, default: Any = None) -> list[Any]:
    """``_get(fp, name, default)`` of each footprint: one pass of ``getattr`` when none is a dict (takes are long)."""
    if any(isinstance(fp, dict) for fp in items):
        return [_get(fp, name, default) for fp in items]
    return [getattr(fp, name, default) for fp in items]


def classify(footprints: Iterable[Any], max_flight_s: float = MAX_FLIGHT_S) -> list[Gait]:
    """The gait of each footprint's step, in the order given (the rules: docs/segmentation.md section 11).

    Args:
        footprints: footprints (``foot``, ``start``, ``end``, optional ``jump``; attributes
            or keys), any order.
        max_flight_s: both feet up longer than this before a touch-down is a pause; the
            step after it walks (a take's ``params.max_flight_s``).
    """
    items: Sequence[Any] = list(footprints)
    n = len(items)
    start = [float(v) for v in _fields(items, "start")]
    end = [float(v) for v in _fields(items, "end")]
    foot = _fields(items, "foot")
    jump = _fields(items, "jump", False)
    # In start order, equal starts in the order given: a stable sort by start alone (a NaN compares by index too).
    order = (sorted(range(n), key=start.__getitem__) if all(map(math.isfinite, start))
             else sorted(range(n), key=lambda i: (start[i], i)))  # fmt: skip
    gaits: list[Gait | None] = [None] * n
    support_end = float("-inf")  # the latest lift-off of the footprints begun before the window
    last_foot: Any = None  # the foot of the latest of those touch-downs
    k = 0  # order[:k] began more than TOGETHER_S before the footprint at hand
    for rank, i in enumerate(order):
        while k < rank and start[order[k]] < start[i] - TOGETHER_S:
            support_end = max(support_end, end[order[k]])
            last_foot = foot[order[k]]
            k += 1
        if jump[i]:
            gaits[i] = "jump"
        elif support_end >= start[i] - _SAME_INSTANT_S:
            gaits[i] = "walk"  # a foot is still down: double support
        elif k == 0:
            gaits[i] = None  # nothing before it (a take's first steps): its successor's gait, below
        elif any(foot[j] != foot[i] and abs(start[j] - start[i]) <= TOGETHER_S
                 for j in order[max(rank - 3, 0):rank + 4] if j != i):  # fmt: skip
            gaits[i] = "jump"  # both feet land together after a flight
        elif start[i] - support_end > max_flight_s:
            gaits[i] = "walk"  # a pause, not a flight
        elif last_foot == foot[i]:
            gaits[i] = "hop"
        else:
            gaits[i] = "run"
    for rank, i in enumerate(order):
        if gaits[i] is None:
            following = next((gaits[j] for j in order[rank + 1:] if gaits[j] is not None), None)
            gaits[i] = following if following in ("run", "hop") else "walk"
    return [g if g is not None else "walk" for g in gaits]


def transition_gaits(footprints: Sequence[Any], max_flight_s: float = MAX_FLIGHT_S) -> list[str]:
    """Per change of support between consecutive footprints (in start order): what the pelvis does.

    ``double`` (a foot is still down when the next touches down: a walk), ``flight`` (both
    feet up, and ``classify`` calls the landing a run, a hop or a jump: at most
    ``max_flight_s``) or ``pause`` (both feet up longer). The same rule as the footprints
    JSON's gait, ``classify``.
    """
    gaits = classify(footprints, max_flight_s)
    out = []
    ground_until = -math.inf
    ends, starts = _fields(footprints, "end"), _fields(footprints, "start")
    for end, start, g in zip(ends, starts[1:], gaits[1:], strict=False):
        ground_until = max(ground_until, float(end))
        gap = float(start) - ground_until
        if gap > max_flight_s:
            out.append("pause")
        else:  # a landing ``classify`` walks (a foot still down, to within an instant) changes support on the ground
            out.append("double" if gap < 0 or g == "walk" else "flight")
    return out


def c2_slopes(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Slopes of the C2 cubic spline through ``values`` at ``times``, zero at both ends (clamped).

    Keyed as cubic Hermite with these tangents, the curve's acceleration is continuous
    at every key (de Boor, "A Practical Guide to Splines", 2001, ch. IV: the slope
    equations of the complete cubic spline interpolant).  Thomas's tridiagonal sweep.
    """
    n = len(times)
    m = np.zeros(n)
    if n < 3:
        return m
    h = np.diff(times)
    d = np.diff(values) / h
    # Row i (1 .. n-2): h[i] m[i-1] + 2 (h[i-1] + h[i]) m[i] + h[i-1] m[i+1] = 3 (h[i] d[i-1] + h[i-1] d[i]).
    lower = h[1:].tolist()
    diag = (2.0 * (h[:-1] + h[1:])).tolist()
    upper = h[:-1].tolist()
    rhs = (3.0 * (h[1:] * d[:-1] + h[:-1] * d[1:])).tolist()
    k = n - 2
    for i in range(1, k):
        w = lower[i] / diag[i - 1]
        diag[i] -= w * upper[i - 1]
        rhs[i] -= w * rhs[i - 1]
    out = [0.0] * k
    out[-1] = rhs[-1] / diag[-1]
    for i in range(k - 2, -1, -1):
        out[i] = (rhs[i] - upper[i] * out[i + 1]) / diag[i]
    m[1:-1] = out
    return m
