"""Keyframe synthesis: footprints -> keyed foot targets and pelvis (SPEC section 5).

>>> from penwalk.export.keyframes import KeyframeParams, evaluate, synthesize
>>> steps = [
...     {"foot": "left", "start": 0.0, "end": 0.5, "x": -0.1, "y": 0.0, "heading_deg": 0.0},
...     {"foot": "right", "start": 0.4, "end": 1.0, "x": 0.1, "y": 0.3, "heading_deg": 0.0},
...     {"foot": "left", "start": 0.9, "end": 1.5, "x": -0.1, "y": 0.6, "heading_deg": 0.0},
... ]
>>> anim = synthesize(steps, KeyframeParams(lift_m=0.08))
>>> [k.time_s for k in anim.tracks["left_foot"].keys]
[0.0, 0.5, 0.9, 1.5]
>>> x, y, z, heading = evaluate(anim.tracks["left_foot"], 0.7)   # mid-swing
>>> round(y, 6), round(z, 6)
(0.3, 0.08)
>>> [round(c, 6) for c in evaluate(anim.tracks["pelvis"], 0.1)]  # left foot's key at 0.0 + 0.2 * 0.5
[0.0, 0.15, 0.9, 0.0]

This module is the single source of the animation maths: glTF, the keyframes
JSON and the Blender add-on all use it.  It depends on the Python standard
library only, because the add-on vendors this very file into its zip and runs it
inside Blender.

Input: any iterable of footprints, each an object or a dict with ``foot``
(``"left"``/``"right"``), ``start`` and ``end`` (seconds) and a world pose, either
nested as ``world`` (with ``x``, ``y``, ``heading_deg``; as
``penwalk.footprints.Footprint`` has it) or flat (``x``, ``y``, ``heading_deg``).
World: metres, X right, Y forward, Z up; heading in degrees, 0 = toes along +Y,
counterclockwise positive (SPEC section 4).  A ``Take`` is accepted too (its
``footprints`` are used).  Optional fields: ``slide`` (began by the slide rule)
and ``index``.

Output: an ``Animation`` with three ``Track`` s, ``left_foot``, ``right_foot`` and
``pelvis``.  A track is a list of ``Key`` s with strictly increasing times; each
key carries a position, a heading and their cubic Hermite in/out tangents in
units per second (the convention of glTF's CUBICSPLINE sampler, glTF 2.0 spec
appendix C).  ``evaluate(track, t)`` is the curve: cubic Hermite between keys,
constant before the first key and after the last.

Rules (SPEC section 5):

* **Foot**: a key at the start and one at the end of each of its footprints,
  at z = 0, all tangents zero inside a stance, so the foot stands still.  Between
  two footprints (gap ``T`` seconds) the horizontal motion and the heading are
  eased (zero tangents: smoothstep), and the vertical tangents are bent upward:
  ``+m`` leaving the first footprint, ``-m`` arriving at the next.  A cubic
  Hermite with z = 0 at both ends is then ``z(s) = m T s (1 - s)`` (s in 0..1), whose
  apex at ``s = 1/2`` is ``m T / 4``; so ``m = 4 lift / T`` puts the apex exactly at
  ``lift_m``.  A footprint that began by the slide rule (``slide``), or a gap
  shorter than one frame at ``fps``, is a slide: the foot stays on the floor.
  Key times must increase strictly (glTF requires it), so a gap shorter than
  one frame is widened to one frame around its middle, borrowing at most half of
  each neighbouring stance; a zero-length footprint gives one key.
* **Pelvis**: one key per footprint at ``start + pelvis_phase * duration``, at
  ``pelvis_height_m``.  Its x, y and heading are the weighted average of the
  current foot (the footprint's own pose, weight ``pelvis_weight``) and the other
  foot at that instant on its own keyed path (weight ``1 - pelvis_weight``).
  Headings are averaged on the circle, along the shorter arc:
  ``a + (1 - w) * wrap(b - a)``; two feet at 170 and -170 degrees average to 180, not 0.
  Pelvis tangents are monotone cubic (Fritsch-Butland / PCHIP, the scheme of
  SciPy's ``PchipInterpolator``) so the pelvis never overshoots its keys; zero at
  the first and last key.  Keys that fall at the same instant are merged.
* **Headings** of every track are unwrapped (each key within 180 degrees of the
  one before), so no track spins through 360 degrees at the +-180 seam; values
  may therefore leave (-180, 180].
* **Missing feet**: before a foot's first footprint it holds its first pose, after
  its last it holds its last (constant extrapolation).  A foot with no footprints
  at all gets one key, standing at the other foot's first footprint, and the
  pelvis then follows the feet that exist.  An empty input gives empty tracks.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

TRACK_NAMES = ("left_foot", "right_foot", "pelvis")
FEET = ("left", "right")

Vec3 = tuple[float, float, float]
ZERO: Vec3 = (0.0, 0.0, 0.0)

# Times closer than this are "the same instant" (seconds).  Far below the 5 ms
# between tablet reports (SPEC section 1: at most 200 reports/s), so no two real
# events are this close; and above float32 spacing up to t = 1024 s, so keys kept
# apart here stay apart in glTF's float32 times on takes up to 17 minutes.
_SAME_TIME_S = 1e-4


@dataclass(frozen=True)
class KeyframeParams:
    """Parameters of the synthesis (SPEC section 5 defaults).

    Attributes:
        lift_m: apex height of a foot between footprints, world metres (>= 0).
        pelvis_phase: where in each footprint the pelvis key falls, 0 = start, 1 = end.
        pelvis_weight: weight of the current foot in the pelvis average, 0..1.
        pelvis_height_m: the pelvis's fixed height, world metres.
        fps: output frame rate; one frame is the shortest foot transition.
    """

    lift_m: float = 0.08
    pelvis_phase: float = 0.2
    pelvis_weight: float = 0.5
    pelvis_height_m: float = 0.9
    fps: float = 30.0

    def __post_init__(self) -> None:
        checks = (
            ("lift_m", self.lift_m >= 0, "must be >= 0"),
            ("pelvis_phase", 0 <= self.pelvis_phase <= 1, "must be between 0 and 1"),
            ("pelvis_weight", 0 <= self.pelvis_weight <= 1, "must be between 0 and 1"),
            ("pelvis_height_m", math.isfinite(self.pelvis_height_m), "must be a finite number"),
            ("fps", self.fps > 0 and math.isfinite(self.fps), "must be > 0"),
        )
        for name, ok, why in checks:
            if not ok:  # also catches NaN, for which every comparison is False
                raise ValueError(f"KeyframeParams.{name} {why}, not {getattr(self, name)!r}")

    def to_json(self) -> dict[str, float]:
        """The parameters as a plain dict."""
        return {
            "lift_m": self.lift_m,
            "pelvis_phase": self.pelvis_phase,
            "pelvis_weight": self.pelvis_weight,
            "pelvis_height_m": self.pelvis_height_m,
            "fps": self.fps,
        }


@dataclass(frozen=True)
class Key:
    """One key of a track.

    Attributes:
        time_s: seconds since the take's t0.
        position: (x, y, z) world metres, Z up.
        heading_deg: degrees about world Z, counterclockwise, unwrapped along the track.
        in_tangent: d(position)/dt arriving at this key, metres per second.
        out_tangent: d(position)/dt leaving this key, metres per second.
        heading_in_tangent: d(heading)/dt arriving, degrees per second.
        heading_out_tangent: d(heading)/dt leaving, degrees per second.
        footprint: index of the footprint this key comes from (None if none).
    """

    time_s: float
    position: Vec3
    heading_deg: float
    in_tangent: Vec3 = ZERO
    out_tangent: Vec3 = ZERO
    heading_in_tangent: float = 0.0
    heading_out_tangent: float = 0.0
    footprint: int | None = None

    def to_json(self) -> dict[str, Any]:
        """The key as a keyframes-JSON key object (docs/keyframes.md; ``animation_from_json`` reads it)."""
        return {
            "t": self.time_s,
            "position": list(self.position),
            "heading_deg": self.heading_deg,
            "in_tangent": list(self.in_tangent),
            "out_tangent": list(self.out_tangent),
            "heading_in_tangent": self.heading_in_tangent,
            "heading_out_tangent": self.heading_out_tangent,
            "footprint": self.footprint,
        }


@dataclass
class Track:
    """The keys of one animated object, in strictly increasing time."""

    name: str
    keys: list[Key] = field(default_factory=list)

    @property
    def times(self) -> list[float]:
        """The key times, seconds."""
        return [k.time_s for k in self.keys]


@dataclass
class Animation:
    """The three tracks of a take and the parameters that made them."""

    tracks: dict[str, Track]
    params: KeyframeParams

    @property
    def start_s(self) -> float:
        """Time of the earliest key (0.0 when there are no keys)."""
        times = [t.keys[0].time_s for t in self.tracks.values() if t.keys]
        return min(times) if times else 0.0

    @property
    def end_s(self) -> float:
        """Time of the latest key (0.0 when there are no keys)."""
        times = [t.keys[-1].time_s for t in self.tracks.values() if t.keys]
        return max(times) if times else 0.0


@dataclass(frozen=True)
class _Step:
    """A footprint reduced to what the synthesis needs."""

    index: int
    foot: str
    start: float
    end: float
    x: float
    y: float
    heading_deg: float
    slide: bool


# ---------------------------------------------------------------------------
# the keyframes JSON's params and tracks, read back (here, not in keyframes_json,
# because the Blender add-on vendors only this file and reads the same objects)


def json_number(value: Any, what: str) -> float:
    """A finite JSON number as a float.

    Raises:
        ValueError: naming ``what``, for a bool, a non-number, NaN or an infinity.
    """
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{what} must be a finite number, not {value!r}")
    return float(value)


def _json_vec3(value: Any, what: str) -> Vec3:
    if not isinstance(value, list) or len(value) != 3:
        raise ValueError(f"{what} must be a list of 3 numbers, not {value!r}")
    return (json_number(value[0], what), json_number(value[1], what), json_number(value[2], what))


def _key_from_json(k: Any, what: str) -> Key:
    if not isinstance(k, dict):
        raise ValueError(f"{what} must be an object")
    footprint = k.get("footprint")
    if footprint is not None and (isinstance(footprint, bool) or not isinstance(footprint, int)):
        raise ValueError(f"{what}.footprint must be an integer or null, not {footprint!r}")
    return Key(
        time_s=json_number(k.get("t"), f"{what}.t"),
        position=_json_vec3(k.get("position"), f"{what}.position"),
        heading_deg=json_number(k.get("heading_deg"), f"{what}.heading_deg"),
        in_tangent=_json_vec3(k.get("in_tangent", [0, 0, 0]), f"{what}.in_tangent"),
        out_tangent=_json_vec3(k.get("out_tangent", [0, 0, 0]), f"{what}.out_tangent"),
        heading_in_tangent=json_number(k.get("heading_in_tangent", 0.0), f"{what}.heading_in_tangent"),
        heading_out_tangent=json_number(k.get("heading_out_tangent", 0.0), f"{what}.heading_out_tangent"),
        footprint=footprint,
    )


def animation_from_json(data: Mapping[str, Any]) -> Animation:
    """The ``params`` and ``tracks`` of a keyframes JSON object as an ``Animation``.

    The caller checks the header (format, version, units) and names the file.

    >>> anim = animation_from_json({"params": {"fps": 24}, "tracks": {
    ...     "left_foot": {"keys": [{"t": 0, "position": [0, 0, 0], "heading_deg": 0}]},
    ...     "right_foot": {"keys": []}, "pelvis": {"keys": []}}})
    >>> anim.params.fps, anim.tracks["left_foot"].keys[0].position
    (24.0, (0.0, 0.0, 0.0))

    Raises:
        ValueError: a missing track, a bad value or key times not increasing (naming
            the field, e.g. ``tracks.pelvis.keys[3].t``).
        KeyError: a missing ``tracks`` or ``keys`` field.
        TypeError: an unknown parameter.
    """
    params = KeyframeParams(**{k: json_number(v, f"params.{k}") for k, v in dict(data.get("params", {})).items()})
    tracks_json = data["tracks"]
    tracks: dict[str, Track] = {}
    for name in TRACK_NAMES:
        if name not in tracks_json:
            raise ValueError(f"track {name!r} is missing")
        keys = [_key_from_json(k, f"tracks.{name}.keys[{i}]") for i, k in enumerate(tracks_json[name]["keys"])]
        for i in range(1, len(keys)):
            if not keys[i].time_s > keys[i - 1].time_s:
                raise ValueError(f"tracks.{name}.keys[{i}].t {keys[i].time_s} is not after the previous key's")
        tracks[name] = Track(name, keys)
    return Animation(tracks, params)


# ---------------------------------------------------------------------------
# small maths


def wrap_deg(a: float) -> float:
    """An angle folded into (-180, 180] degrees.

    >>> wrap_deg(190.0), wrap_deg(-180.0)
    (-170.0, 180.0)
    """
    a = math.fmod(a, 360.0)
    if a <= -180.0:
        a += 360.0
    elif a > 180.0:
        a -= 360.0
    return a


def unwrap_near(a: float, ref: float) -> float:
    """The angle equal to ``a`` modulo 360 that lies within 180 degrees of ``ref``."""
    return ref + wrap_deg(a - ref)


def blend_heading(current: float, other: float, weight: float) -> float:
    """Weighted average of two headings on the circle, along the shorter arc.

    Args:
        current: heading with weight ``weight``, degrees.
        other: heading with weight ``1 - weight``, degrees.
        weight: 0..1.

    Returns:
        Degrees, within 180 of ``current`` (unwrapped relative to it).

    >>> blend_heading(170.0, -170.0, 0.5)
    180.0
    """
    return current + (1.0 - weight) * wrap_deg(other - current)


def hermite(p0: float, m0: float, p1: float, m1: float, dt: float, s: float) -> float:
    """Cubic Hermite value at ``s`` in 0..1 of a segment of ``dt`` seconds.

    Tangents are per second and scaled by ``dt``, as in glTF's CUBICSPLINE.  Written
    as ``p0 + (p1 - p0) h01 + dt (m0 h10 + m1 h11)``, the same polynomial as the
    four-basis form, so that a still segment (p0 == p1, zero tangents) is exactly
    ``p0`` at every ``s`` instead of drifting by rounding.
    """
    s2 = s * s
    s3 = s2 * s
    return p0 + (p1 - p0) * (3 * s2 - 2 * s3) + dt * (m0 * (s3 - 2 * s2 + s) + m1 * (s3 - s2))


def hermite_slope(p0: float, m0: float, p1: float, m1: float, dt: float, s: float) -> float:
    """d/dt of ``hermite`` (per second) at ``s`` in 0..1."""
    s2 = s * s
    return (p1 - p0) / dt * (6 * s - 6 * s2) + m0 * (3 * s2 - 4 * s + 1) + m1 * (3 * s2 - 2 * s)


def _time_of(key: Key) -> float:
    return key.time_s


def _segment(track: Track, t: float) -> tuple[Key, Key, float] | Key:
    """The key pair around ``t`` and its parameter, or the key that holds at ``t``."""
    keys = track.keys
    if not keys:
        raise ValueError(f"track {track.name!r} has no keys to evaluate")
    if t <= keys[0].time_s:
        return keys[0]
    if t >= keys[-1].time_s:
        return keys[-1]
    i = bisect.bisect_right(keys, t, key=_time_of) - 1  # O(log n): long takes evaluate often
    k0, k1 = keys[i], keys[i + 1]
    return k0, k1, (t - k0.time_s) / (k1.time_s - k0.time_s)


def evaluate(track: Track, t: float) -> tuple[float, float, float, float]:
    """The track's (x, y, z, heading_deg) at time ``t`` seconds.

    Cubic Hermite between keys, constant before the first key and after the last.

    Raises:
        ValueError: the track has no keys.
    """
    seg = _segment(track, t)
    if isinstance(seg, Key):
        return (*seg.position, seg.heading_deg)
    k0, k1, s = seg
    dt = k1.time_s - k0.time_s
    pos = [hermite(k0.position[i], k0.out_tangent[i], k1.position[i], k1.in_tangent[i], dt, s) for i in range(3)]
    heading = hermite(k0.heading_deg, k0.heading_out_tangent, k1.heading_deg, k1.heading_in_tangent, dt, s)
    return (pos[0], pos[1], pos[2], heading)


def evaluate_velocity(track: Track, t: float) -> tuple[float, float, float, float]:
    """d/dt of ``evaluate`` at ``t``: (vx, vy, vz) m/s and heading degrees/s.

    Zero outside the keyed range; at a key, the slope of the segment that starts there.
    """
    seg = _segment(track, t)
    if isinstance(seg, Key):
        return (0.0, 0.0, 0.0, 0.0)
    k0, k1, s = seg
    dt = k1.time_s - k0.time_s
    vel = [hermite_slope(k0.position[i], k0.out_tangent[i], k1.position[i], k1.in_tangent[i], dt, s) for i in range(3)]
    dh = hermite_slope(k0.heading_deg, k0.heading_out_tangent, k1.heading_deg, k1.heading_in_tangent, dt, s)
    return (vel[0], vel[1], vel[2], dh)


# ---------------------------------------------------------------------------
# input


def _field(obj: Any, name: str, default: Any = None) -> Any:
    if isinstance(obj, Mapping):
        return obj.get(name, default)
    return getattr(obj, name, default)


def _as_step(obj: Any, position: int) -> _Step:
    """One input footprint as a ``_Step``; names the footprint on bad input."""
    index = _field(obj, "index", None)
    index = position if index is None else int(index)
    foot = _field(obj, "foot")
    if foot not in FEET:
        raise ValueError(f"footprint {index}: foot must be 'left' or 'right', not {foot!r}")
    world = _field(obj, "world", None)
    pose = world if world is not None else obj
    try:
        values = [float(_field(obj, n)) for n in ("start", "end")]
        values += [float(_field(pose, n)) for n in ("x", "y", "heading_deg")]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"footprint {index}: needs numeric start, end, x, y, heading_deg ({exc})") from exc
    start, end, x, y, heading = values
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"footprint {index}: start, end, x, y and heading_deg must be finite")
    if end < start:
        raise ValueError(f"footprint {index}: end {end} is before start {start}")
    return _Step(index, foot, start, end, x, y, heading, bool(_field(obj, "slide", False)))


def _steps(footprints: Any) -> list[_Step]:
    items = _field(footprints, "footprints", None) if not isinstance(footprints, list | tuple) else None
    source: Iterable[Any] = items if items is not None else footprints
    steps = [_as_step(obj, i) for i, obj in enumerate(source)]
    steps.sort(key=lambda s: (s.start, s.foot, s.index))
    return steps


# ---------------------------------------------------------------------------
# foot tracks


def _foot_times(steps: list[_Step], frame_s: float, foot: str) -> list[tuple[float, float]]:
    """Key times (contact start, end) per footprint, gaps widened to one frame.

    A gap shorter than a frame (or an overlap) is widened symmetrically around its
    middle, taking at most half of each neighbouring stance.
    """
    times = [(s.start, s.end) for s in steps]
    for i in range(len(times) - 1):
        (a0, a1), (b0, b1) = times[i], times[i + 1]
        if b0 - a1 >= frame_s:
            continue
        middle = 0.5 * (a1 + b0)
        new_a1 = max(middle - 0.5 * frame_s, 0.5 * (a0 + a1))
        new_b0 = min(middle + 0.5 * frame_s, 0.5 * (b0 + b1))
        if new_b0 - new_a1 <= _SAME_TIME_S:
            raise ValueError(
                f"footprints {steps[i].index} and {steps[i + 1].index} of the {foot} foot overlap in time "
                f"({a0}-{a1} s and {b0}-{b1} s); a foot can make one footprint at a time"
            )
        times[i] = (a0, new_a1)
        times[i + 1] = (new_b0, b1)
    return times


def _foot_track(name: str, steps: list[_Step], params: KeyframeParams) -> Track:
    """Keys of one foot from its own footprints (time order)."""
    frame_s = 1.0 / params.fps
    times = _foot_times(steps, frame_s, name.split("_")[0])
    headings: list[float] = []
    for s in steps:
        headings.append(s.heading_deg if not headings else unwrap_near(s.heading_deg, headings[-1]))
    # Vertical tangent leaving footprint i (and, negated, arriving at i + 1).
    rise: list[float] = []
    for i in range(len(steps) - 1):
        gap = times[i + 1][0] - times[i][1]
        slide = steps[i + 1].slide or (steps[i + 1].start - steps[i].end) < frame_s
        rise.append(0.0 if slide else 4.0 * params.lift_m / gap)
    keys: list[Key] = []
    for i, s in enumerate(steps):
        pos = (s.x, s.y, 0.0)
        arrive = (0.0, 0.0, -rise[i - 1]) if i > 0 else ZERO
        leave = (0.0, 0.0, rise[i]) if i < len(rise) else ZERO
        t0, t1 = times[i]
        if t1 - t0 <= _SAME_TIME_S:  # zero-length footprint: one key, arc in and arc out
            keys.append(Key(t0, pos, headings[i], arrive, leave, footprint=s.index))
        else:
            keys.append(Key(t0, pos, headings[i], arrive, ZERO, footprint=s.index))
            keys.append(Key(t1, pos, headings[i], ZERO, leave, footprint=s.index))
    return Track(name, keys)


# ---------------------------------------------------------------------------
# pelvis


def _pchip_slopes(times: list[float], values: list[float]) -> list[float]:
    """Monotone cubic slopes (Fritsch-Butland weighted harmonic mean), zero at the ends.

    Where the neighbouring secants differ in sign (a local extremum) the slope is
    zero, so the curve never overshoots its keys.
    """
    n = len(values)
    slopes = [0.0] * n
    for k in range(1, n - 1):
        h0, h1 = times[k] - times[k - 1], times[k + 1] - times[k]
        d0, d1 = (values[k] - values[k - 1]) / h0, (values[k + 1] - values[k]) / h1
        if d0 * d1 <= 0.0:
            continue
        w0, w1 = 2 * h1 + h0, h1 + 2 * h0
        slopes[k] = (w0 + w1) / (w0 / d0 + w1 / d1)
    return slopes


def _pelvis_track(steps: list[_Step], feet: dict[str, Track], params: KeyframeParams) -> Track:
    w = params.pelvis_weight
    raw: list[tuple[float, float, float, float, int]] = []  # t, x, y, heading, footprint
    for s in steps:
        t = s.start + params.pelvis_phase * (s.end - s.start)
        other = feet["right_foot" if s.foot == "left" else "left_foot"]
        if other.keys:
            ox, oy, _oz, oh = evaluate(other, t)
            x, y = w * s.x + (1 - w) * ox, w * s.y + (1 - w) * oy
            h = blend_heading(s.heading_deg, oh, w)
        else:  # the other foot never steps: follow the one that does
            x, y, h = s.x, s.y, s.heading_deg
        raw.append((t, x, y, h, s.index))
    # Steps are in start order but keys are at start + phase * duration: re-sort,
    # then merge footprints keyed at one instant (glTF needs increasing times).
    raw.sort(key=lambda r: r[0])
    merged: list[tuple[float, float, float, float, int]] = []
    for r in raw:
        if merged and r[0] - merged[-1][0] <= _SAME_TIME_S:
            pt, px, py, ph, pi = merged[-1]
            merged[-1] = (pt, 0.5 * (px + r[1]), 0.5 * (py + r[2]), blend_heading(ph, r[3], 0.5), pi)
        else:
            merged.append(r)
    times = [r[0] for r in merged]
    xs = [r[1] for r in merged]
    ys = [r[2] for r in merged]
    hs: list[float] = []
    for r in merged:
        hs.append(r[3] if not hs else unwrap_near(r[3], hs[-1]))
    mx, my, mh = _pchip_slopes(times, xs), _pchip_slopes(times, ys), _pchip_slopes(times, hs)
    z = params.pelvis_height_m
    keys = []
    for k, r in enumerate(merged):
        tangent = (mx[k], my[k], 0.0)
        keys.append(Key(times[k], (xs[k], ys[k], z), hs[k], tangent, tangent, mh[k], mh[k], footprint=r[4]))
    return Track("pelvis", keys)


# ---------------------------------------------------------------------------


def synthesize(footprints: Any, params: KeyframeParams | None = None) -> Animation:
    """Keyframes of the feet and the pelvis from a take's footprints.

    Args:
        footprints: an iterable of footprints (objects or dicts; see the module
            docstring) or a ``Take``.
        params: synthesis parameters; the SPEC defaults when None.

    Returns:
        The ``Animation`` with tracks ``left_foot``, ``right_foot`` and ``pelvis``.

    Raises:
        ValueError: a footprint lacks a field, has a bad value, or overlaps the
            previous footprint of the same foot; the message names the footprint.
    """
    params = params or KeyframeParams()
    steps = _steps(footprints)
    feet = {f"{foot}_foot": _foot_track(f"{foot}_foot", [s for s in steps if s.foot == foot], params) for foot in FEET}
    pelvis = _pelvis_track(steps, feet, params)
    for name, other in (("left_foot", "right_foot"), ("right_foot", "left_foot")):
        if not feet[name].keys and feet[other].keys:
            first = feet[other].keys[0]
            feet[name].keys.append(Key(first.time_s, first.position, first.heading_deg))
    return Animation({"left_foot": feet["left_foot"], "right_foot": feet["right_foot"], "pelvis": pelvis}, params)
