"""Full-frame synthesis: every recorded sample -> foot targets and pelvis at every frame (docs/fullframe.md).

>>> import asyncio
>>> from penwalk.simulate.intuos import simulate_walk
>>> from penwalk.run.pipeline import TakeConfig, run_take
>>> from penwalk.sources import MemoryReplaySource
>>> walk = simulate_walk("straight", steps=4, seed=3)
>>> session = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, TakeConfig(full_frame=True)))
>>> anim = synthesize_fullframe(session.samples(), session.take, FullFrameParams(fps=60), t0_ns=session.t0_ns)
>>> keys = anim.tracks["left_foot"].keys
>>> len(keys) == int(session.take.duration * 60) + 1, min(k.position[2] for k in keys) >= 0.0
(True, True)

Owns the per-frame animation of a full-frame take (feet following the pens, planted where a pen
only hovers; the pelvis of keyframe mode over them) and ``write_fullframe_exports``.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np

from .._dtypes import Kind, ToolClass
from .._math import hermite
from ..export.registry import FULLFRAME_GLB, FULLFRAME_KEYFRAMES

# The frames and their idle spans: one rule for every per-frame output (re-exported here for callers).
from ..export.timeline import IDLE_SPAN_S, MAX_FRAMES, Timeline, frame_times, timeline  # noqa: F401
from ..motion import keyframes as kf
from ..take.footprints import Footprint, Take
from ..take.heading import direction_heading_deg
from .calib import HeightCalibration
from .samples import POSITION_KINDS, SampleTable

DEFAULT_FPS: Final = 60.0
FULLFRAME_SUFFIXES: Final = (FULLFRAME_GLB, FULLFRAME_KEYFRAMES)  # the names penwalk.export.registry gives them


@dataclass(frozen=True)
class FullFrameParams:
    """Parameters of the full-frame synthesis (module docstring).

    Attributes:
        fps: output frame rate (docs/fullframe.md: 60 by default in full-frame mode).
        pelvis_phase: pelvis key at start + phase x duration of each footprint.
        pelvis_weight: weight of the current foot in the pelvis, 0..1; None (the default) derives it
            from the take's step time, as the motion model does (``keyframes.pelvis_weight_of``).
        pelvis_height_m: the pelvis's fixed height, world metres (None: the legs' standing height,
            ``penwalk.motion.legs.LegModel.standing_hip_height_m``).
        heading_window_s: half-width of the centred triangular heading filter.
        heading_blend_s: air heading blended into the footprint's within this time of contact.
        max_gap_s: a pause between two samples of a pen longer than this is a gap.
        calibration: distance field -> height.
        leg_length_m: the figure's legs, hip joint to ankle (``--leg-length``; docs/motion.md).
        hip_width_m: distance between its hip joints (``--hip-width``).
        max_flight_s: both feet in the air longer than this is a pause (``--max-flight``).
        pause: ``hold`` plants the feet through a pause (``--pause``); ``flight`` follows the pens.
    """

    fps: float = DEFAULT_FPS
    pelvis_phase: float = kf.PELVIS_PHASE
    pelvis_weight: float | None = None
    pelvis_height_m: float | None = None
    heading_window_s: float = 0.06
    heading_blend_s: float = 0.12
    max_gap_s: float = 0.1
    calibration: HeightCalibration = field(default_factory=HeightCalibration.default)
    leg_length_m: float = kf.KeyframeParams.leg_length_m
    hip_width_m: float = kf.KeyframeParams.hip_width_m
    max_flight_s: float = kf.KeyframeParams.max_flight_s
    pause: str = kf.KeyframeParams.pause

    def __post_init__(self) -> None:
        for name in ("heading_window_s", "heading_blend_s", "max_gap_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"FullFrameParams.{name} must be > 0 seconds, not {value!r}")
        self.keyframe_params()  # checks fps and the pelvis options

    def keyframe_params(self) -> kf.KeyframeParams:
        """The ``KeyframeParams`` stored with the animation (and checked by it)."""
        # The pens mark the ankles themselves (no roll to synthesise): the paper's flat feet, the ankle on the floor.
        # pelvis_weight None is KeyframeParams's own default (derived from the steps), typed float there.
        weight: Any = self.pelvis_weight
        motion = kf.KeyframeParams(pelvis_phase=self.pelvis_phase, pelvis_weight=weight, fps=self.fps,
                                   leg_length_m=self.leg_length_m, hip_width_m=self.hip_width_m,
                                   max_flight_s=self.max_flight_s, pause=self.pause,
                                   foot_mode="flat", pelvis_mode="reach")  # fmt: skip
        if self.pelvis_height_m is None:  # the legs' standing height, as KeyframeParams derives it
            return motion
        return dataclasses.replace(motion, pelvis_height_m=self.pelvis_height_m)

    @classmethod
    def of_motion(cls, motion: kf.KeyframeParams, calibration: HeightCalibration | None = None) -> FullFrameParams:
        """The full-frame parameters of a take's motion options (its pelvis rule and its figure)."""
        # A height derived for rolling feet stands over the ankle's height; the pens' ankles are on the floor.
        derived = dataclasses.replace(motion, pelvis_height_m=None)  # type: ignore[arg-type]  # None: derived
        height = None if motion.pelvis_height_m == derived.pelvis_height_m else motion.pelvis_height_m
        return cls(fps=motion.fps, pelvis_phase=motion.pelvis_phase, pelvis_weight=motion.pelvis_weight,
                   pelvis_height_m=height, leg_length_m=motion.leg_length_m,
                   hip_width_m=motion.hip_width_m, max_flight_s=motion.max_flight_s, pause=motion.pause,
                   calibration=calibration if calibration is not None else HeightCalibration.default())  # fmt: skip


def foot_serials(take: Take) -> dict[int, str]:
    """Serial -> foot: the take's bindings, completed from its footprints' serials."""
    out = {int(s): str(f) for s, f in take.bindings.items()}
    for fp in take.footprints:
        out.setdefault(int(fp.serial), fp.foot)
    return out


def monotone_slopes(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Fritsch-Butland monotone cubic slopes, zero at the ends and at extrema (``keyframes._pchip_slopes``)."""
    return kf._pchip_slopes(times, values)


def _smoothstep(u: np.ndarray) -> np.ndarray:
    return u * u * (3.0 - 2.0 * u)


def _tilt_heading_deg(sx: np.ndarray, sy: np.ndarray, backward: bool) -> np.ndarray:
    """Heading of summed unit tilt vectors, NaN where they cancel (``heading.heading_of_resultant``)."""
    h = direction_heading_deg(sx, sy) + (180.0 if backward else 0.0)
    return np.where(np.hypot(sx, sy) > 1e-9, h, np.nan)


def _triangular_sum(ts: np.ndarray, u: np.ndarray, tq: np.ndarray, half: float) -> np.ndarray:
    """``sum_i max(0, half - |tq - ts_i|) u_i`` at each query time (O(n log n), prefix sums).

    Left of ``tq`` the weight is ``half - tq + ts_i``, right of it ``half + tq - ts_i``;
    both are linear in ``ts_i``, so prefix sums of ``u`` and ``ts * u`` give the window sums.
    """
    cu = np.concatenate([[0.0], np.cumsum(u)])
    ctu = np.concatenate([[0.0], np.cumsum(ts * u)])
    a = np.searchsorted(ts, tq - half, side="left")
    b = np.searchsorted(ts, tq, side="right")
    c = np.searchsorted(ts, tq + half, side="right")
    left = (half - tq) * (cu[b] - cu[a]) + (ctu[b] - ctu[a])
    right = (half + tq) * (cu[c] - cu[b]) - (ctu[c] - ctu[b])
    return left + right


def _fill_angles(h: np.ndarray) -> np.ndarray:
    """NaN headings interpolated (unwrapped) between their valid neighbours, held at the ends."""
    ok = np.flatnonzero(~np.isnan(h))
    if len(ok) == 0:
        return np.zeros_like(h)
    valid = np.unwrap(h[ok], period=360.0)
    return np.interp(np.arange(len(h)), ok, valid)


@dataclass
class PenFrames:
    """One pen resampled at the frames (tablet units; see ``pen_frames``).

    Attributes:
        x_mm: position per frame, tablet mm.
        y_mm: position per frame, tablet mm.
        height_mm: height above the surface per frame, tablet mm.
        heading_deg: heading per frame, degrees, unwrapped.
        footprint: index of the footprint the frame lies in, -1 in the air.
        gap: the frame lies in a gap bridged by an arc (no samples around it).
    """

    x_mm: np.ndarray
    y_mm: np.ndarray
    height_mm: np.ndarray
    heading_deg: np.ndarray
    footprint: np.ndarray
    gap: np.ndarray


def pen_frames(
    samples: np.ndarray,
    t0_ns: int,
    footprints: list[Footprint],
    times: np.ndarray,
    params: FullFrameParams,
    *,
    counts_per_mm: float = 100.0,
    min_tilt: float = 10.0,
    backward: bool = False,
) -> PenFrames | None:
    """Resample one pen (all ``samples`` are of its serial) at ``times``.

    Args:
        samples: the pen's ``SAMPLE_DTYPE`` records in time order (enter, data, exit).
        t0_ns: the take's t0.
        footprints: the pen's footprints, in time order.
        times: frame times, seconds since t0.
        params: synthesis parameters.
        counts_per_mm: the tablet's resolution.
        min_tilt: tilt magnitude below which a sample has no direction.
        backward: the pen leans toward the heels.

    Returns:
        The frames, or None when the pen has no data sample.
    """
    data = samples[np.isin(samples["kind"], POSITION_KINDS)]
    if len(data) == 0:
        return None
    ts = (data["t_ns"] - t0_ns) / 1e9
    px = data["x"] / counts_per_mm
    py = data["y"] / counts_per_mm
    ph = params.calibration.height(data["distance"].astype(float))
    exits = np.sort((samples["t_ns"][samples["kind"] == Kind.EXIT] - t0_ns) / 1e9)
    n = len(ts)

    # Segment of each frame: data sample j .. j + 1 (holding before the first / after the last).
    j = np.clip(np.searchsorted(ts, times, side="right") - 1, 0, max(n - 2, 0))
    x, y, h = np.empty(len(times)), np.empty(len(times)), np.empty(len(times))
    gap = np.zeros(len(times), bool)
    if n == 1:
        x[:], y[:], h[:] = px[0], py[0], ph[0]
    else:
        dt = np.diff(ts)
        n_exit = np.searchsorted(exits, ts, side="right")
        exited = np.diff(n_exit) > 0
        is_gap = exited | (dt > params.max_gap_s)
        t0s, dts = ts[j], dt[j]
        # Two records of one pen at the same instant (dt 0) are one point: take the later.
        u = np.clip(np.divide(times - t0s, dts, out=np.ones_like(times), where=dts > 0), 0.0, 1.0)
        x = px[j] + (px[j + 1] - px[j]) * u
        y = py[j] + (py[j + 1] - py[j]) * u
        # Height is a function of the interpolated distance field (monotonic in it).
        d = data["distance"].astype(float)
        h = params.calibration.height(d[j] + (d[j + 1] - d[j]) * u)
        inside = (times > ts[0]) & (times < ts[-1])
        g = inside & is_gap[j]
        gap = g
        if g.any():
            x[g], y[g], h[g] = _arcs(j[g], u[g], ts, px, py, ph, is_gap, exited, params.calibration.out_of_range_mm)
        before, after = times <= ts[0], times >= ts[-1]
        x[before], y[before], h[before] = px[0], py[0], ph[0]
        x[after], y[after], h[after] = px[-1], py[-1], ph[-1]

    # Contact: the frame lies in one of the pen's footprints (the segmenter's decision).
    fp_index = np.full(len(times), -1, dtype=np.int64)
    fp_heading = np.zeros(len(times))
    starts = np.array([f.start for f in footprints])
    ends = np.array([f.end for f in footprints])
    if len(footprints):
        k = np.searchsorted(starts, times, side="right") - 1
        in_fp = (k >= 0) & (times <= ends[np.maximum(k, 0)])
        fp_index[in_fp] = np.array([f.index for f in footprints])[k[in_fp]]
        fp_heading[in_fp] = np.array([f.heading_deg for f in footprints])[k[in_fp]]
        h[in_fp] = 0.0
    contact = fp_index >= 0

    heading = _headings(data, ts, times, contact, fp_heading, starts, ends, footprints, params, min_tilt, backward)
    return PenFrames(x, y, h, heading, fp_index, gap)


def _arcs(
    j: np.ndarray,
    u: np.ndarray,
    ts: np.ndarray,
    px: np.ndarray,
    py: np.ndarray,
    ph: np.ndarray,
    is_gap: np.ndarray,
    exited: np.ndarray,
    apex_mm: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions and heights on the arcs bridging gaps (module docstring, "Gaps")."""
    n = len(ts)
    T = ts[j + 1] - ts[j]

    def velocity(k: np.ndarray, valid: np.ndarray, coord: np.ndarray) -> np.ndarray:
        # Finite difference over the segment k .. k + 1, where it exists and is not a gap itself.
        kk = np.clip(k, 0, n - 2)
        v = (coord[kk + 1] - coord[kk]) / (ts[kk + 1] - ts[kk])
        return np.where(valid & ~is_gap[kk], v, 0.0)

    before_ok, after_ok = j - 1 >= 0, j + 1 <= n - 2
    vx0, vy0 = velocity(j - 1, before_ok, px), velocity(j - 1, before_ok, py)
    vx1, vy1 = velocity(j + 1, after_ok, px), velocity(j + 1, after_ok, py)
    chord = np.maximum(np.hypot(px[j + 1] - px[j], py[j + 1] - py[j]), 1.0)
    for vx, vy in ((vx0, vy0), (vx1, vy1)):
        # Limit the tangent's reach (|v| T) to the chord: no loops or overshoot on long gaps.
        reach = np.hypot(vx, vy) * T
        k = np.where(reach > chord, chord / np.maximum(reach, 1e-12), 1.0)
        vx *= k
        vy *= k
    x = hermite(px[j], vx0, px[j + 1], vx1, T, u)
    y = hermite(py[j], vy0, py[j + 1], vy1, T, u)
    h0, h1 = ph[j], ph[j + 1]
    base = h0 + (h1 - h0) * _smoothstep(u)
    lift = np.where(exited[j], np.maximum(0.0, apex_mm - 0.5 * (h0 + h1)), 0.0)
    return x, y, base + lift * 4.0 * u * (1.0 - u)


def _headings(
    data: np.ndarray,
    ts: np.ndarray,
    times: np.ndarray,
    contact: np.ndarray,
    fp_heading: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    footprints: list[Footprint],
    params: FullFrameParams,
    min_tilt: float,
    backward: bool,
) -> np.ndarray:
    """Per-frame heading: footprint heading in contact, smoothed tilt in the air, blended between."""
    from ..take.heading import ROTATION_SIGN, ROTATION_UNITS_PER_TURN, unit_tilt

    if (data["tool_class"] == ToolClass.MOUSE4D).any():
        # A 4D mouse: the direction is its rotation (heading.rotation_heading's convention),
        # carried by the ROTATION packets only; as unit vectors whose "tilt heading" it is.
        rot = data["kind"] == Kind.ROTATION
        ts = ts[rot]
        h = np.radians(ROTATION_SIGN * data["rotation"][rot] * (360.0 / ROTATION_UNITS_PER_TURN))
        ux, uy, backward = -np.sin(h), -np.cos(h), False  # heading_vector(h): direction_heading_deg gives h back
    else:
        ux, uy = unit_tilt(data["tilt_x"], data["tilt_y"], min_tilt)
    half = params.heading_window_s
    air = _tilt_heading_deg(_triangular_sum(ts, ux, times, half), _triangular_sum(ts, uy, times, half), backward)
    air[contact] = fp_heading[contact]
    air = _fill_angles(air)  # continuous (unwrapped) through frames without a direction
    out = air.copy()
    out[contact] = fp_heading[contact]
    if len(footprints) and params.heading_blend_s > 0:
        headings = np.array([f.heading_deg for f in footprints])
        k = np.searchsorted(starts, times, side="right") - 1  # footprint at or before each frame
        near_prev = np.where(k >= 0, times - ends[np.maximum(k, 0)], np.inf)
        nxt = k + 1
        near_next = np.where(nxt < len(footprints), starts[np.minimum(nxt, len(footprints) - 1)] - times, np.inf)
        use_next = near_next < near_prev
        dist = np.where(use_next, near_next, near_prev)
        which = np.where(use_next, nxt, k)
        blend = np.flatnonzero(~contact & (dist < params.heading_blend_s))
        w = 1.0 - _smoothstep(dist[blend] / params.heading_blend_s)
        out[blend] = kf.blend_heading(headings[which[blend]], air[blend], w)  # the keyframe rule, on arrays
    return np.unwrap(out, period=360.0)


def _track(
    name: str,
    times: np.ndarray,
    pos: tuple[np.ndarray, np.ndarray, np.ndarray],
    heading: np.ndarray,
    footprint: np.ndarray | None = None,
) -> kf.Track:
    """A track of one key per frame with monotone tangents (in and out the same), held as arrays.

    The keys are a ``keyframes.KeyColumns`` (as keyframe mode's pelvis): 36 000 per track
    per 10 minutes, which the writers (the glTF's samplers, the keyframes JSON) and what
    evaluates the track at many instants (the pelvis, the reach check) read as columns;
    a ``Key`` is made only where one is asked for.
    """
    values = np.column_stack([*pos, heading]).astype(np.float64, copy=False).reshape(-1, 4)
    slopes = np.column_stack([monotone_slopes(times, v) for v in (*pos, heading)]).reshape(-1, 4)
    times = np.asarray(times, dtype=np.float64)
    footprints = np.full(len(times), -1, dtype=np.int64) if footprint is None else footprint.astype(np.int64)
    return kf.Track(name, kf._keys_of(times, values, slopes, footprints))


def _as_table(source: Any, t0_ns: int | None) -> SampleTable:
    if isinstance(source, SampleTable):
        return source if t0_ns is None else SampleTable(source.samples, int(t0_ns), source.tablet)
    if hasattr(source, "samples") and callable(source.samples):  # a pipeline TakeSession
        t0 = t0_ns if t0_ns is not None else getattr(source, "t0_ns", None)
        samples = source.samples()
    else:
        samples, t0 = np.asarray(source), t0_ns
    if t0 is None:
        t0 = int(samples["t_ns"][0]) if len(samples) else 0
    return SampleTable(samples, int(t0))


def synthesize_fullframe(
    samples: Any, take: Take, params: FullFrameParams | None = None, *, t0_ns: int | None = None
) -> kf.Animation:
    """Foot targets and pelvis at every frame from a take's samples (module docstring).

    Args:
        samples: a ``SampleTable``, a ``SAMPLE_DTYPE`` array, or a pipeline ``TakeSession``.
        take: the take (tablet, scale, bindings, footprints, duration).
        params: synthesis parameters (defaults: 60 fps, the default calibration).
        t0_ns: the take's t0 for a bare array (default: the table's or session's t0,
            else the first sample's time).

    Returns:
        An ``Animation`` with one key per frame on ``left_foot``, ``right_foot`` and ``pelvis``.
    """
    params = params or FullFrameParams()
    table = _as_table(samples, t0_ns)
    rows = table.samples
    last_s = float((rows["t_ns"][-1] - table.t0_ns) / 1e9) if len(rows) else 0.0
    serials = foot_serials(take)
    # Something happens at each sample of a foot's pen and where a footprint starts or ends; between, idle.
    own_rows = np.isin(rows["serial"], np.array(list(serials), dtype=np.uint32))
    events = np.concatenate([(rows["t_ns"][own_rows] - table.t0_ns) / 1e9,
                             [t for fp in take.footprints for t in (fp.start, fp.end)]])  # fmt: skip
    line = timeline(max(float(take.duration), last_s), params.fps, events)
    times, frame_s = line.take_s, line.frame_s  # the take instants shown, and the exports' frame times
    mapping = take.mapping
    k = mapping.metres_per_mm
    cpm = float(take.tablet.get("counts_per_mm", 100.0))
    tparams = take.params or {}
    min_tilt = float(tparams.get("min_tilt", 10.0))
    backward = tparams.get("tilt", "forward") == "backward"
    feet: dict[str, kf.Track] = {}  # keyed at the take instants (the pelvis rule reads the take's times)
    for foot in kf.FEET:
        mine = [s for s, f in serials.items() if f == foot]
        frames = None
        if mine:
            serial = mine[0]
            own = rows[rows["serial"] == np.uint32(serial)]
            fps_own = sorted((f for f in take.footprints if f.serial == serial), key=lambda f: f.start)
            frames = pen_frames(
                own, table.t0_ns, fps_own, times, params, counts_per_mm=cpm, min_tilt=min_tilt, backward=backward
            )
        name = f"{foot}_foot"
        if frames is None:
            feet[name] = kf.Track(name)
            continue
        wx = (frames.x_mm - mapping.width_mm / 2) * k
        wy = (mapping.height_mm / 2 - frames.y_mm) * k
        feet[name] = _track(name, times, (wx, wy, frames.height_mm * k), frames.heading_deg, frames.footprint)
    kparams = params.keyframe_params()
    steps = kf._steps(take)
    pauses = kf._pauses(steps, kparams)
    held = [p for p in pauses if p.held]
    swing_s = kf._typical_swing_s([[s for s in steps if s.foot == f] for f in kf.FEET], pauses, 1.0 / kparams.fps)
    # Planted where the pen only hovered (before its first footprint, after its last, in a held pause).
    feet = {name: _planted(track, kf._foot_track(name, [s for s in steps if s.foot == name.split("_")[0]], kparams,
                                                   held, swing_s), held)
            for name, track in feet.items()}  # fmt: skip
    for name, other in (("left_foot", "right_foot"), ("right_foot", "left_foot")):
        if not feet[name].keys and feet[other].keys:  # as keyframe mode: stand where the other foot starts
            first = feet[other].keys[0]
            feet[name].keys.append(kf.Key(first.time_s, first.position, first.heading_deg))
    pelvis_keys = kf._pelvis_track(steps, feet, kparams, held, swing_s)
    pelvis = kf.Track("pelvis")
    if pelvis_keys.keys:
        # All frames at once: the floats ``kf.evaluate`` gives one instant at a time.
        px, py, pz, ph = kf.evaluate_many(pelvis_keys, times).T
        pelvis = _track("pelvis", times, (px, py, pz), ph)
    tracks = {"left_foot": feet["left_foot"], "right_foot": feet["right_foot"], "pelvis": pelvis}
    if line.shortened:  # the same frames, keyed at the exports' frame times
        tracks = {name: _rekeyed(track, frame_s) for name, track in tracks.items()}
    return kf.Animation(tracks, kparams, shortened=line.shortened)


def _planted(track: kf.Track, keyed: kf.Track, held: list[kf.Pause]) -> kf.Track:
    """A per-frame foot planted where its pen only hovered: before its first footprint, after its last, in held pauses.

    There the foot is keyframe mode's (``keyed``: standing on its footprint, lifting off a
    swing before its next touch-down), offset to meet the pen's own frames on each side,
    the offset eased linearly across the span, so the foot is continuous (docs/fullframe.md,
    "Planted feet").
    """
    if not isinstance(track.keys, kf.KeyColumns) or not keyed.keys:
        return track
    c = track.keys.columns
    times, values, fp = c.times, c.values.copy(), track.keys.footprints.copy()
    contact = np.flatnonzero(fp >= 0)
    if not len(contact):
        return track
    spans = [(0, int(contact[0])), (int(contact[-1]) + 1, len(times))]  # [a, b): frames to plant
    gaps = np.flatnonzero(np.diff(contact) > 1)
    for a, b in zip((contact[gaps] + 1).tolist(), contact[gaps + 1].tolist(), strict=True):
        if any(times[a - 1] < p.end_s and times[b] > p.start_s for p in held):
            spans.append((a, b))
    model = kf._columns(keyed)
    model_footprints = kf._footprint_index(keyed)
    for a, b in spans:
        if b <= a:
            continue
        at = times[a:b]
        planted = kf._evaluate_columns(model, at)
        offset = np.zeros((len(at), values.shape[1]))
        if a > 0 and b < len(times):  # between two contacts: the offsets at both ends, eased along the swing
            w = _travelled(kf._evaluate_columns(model, times[a - 1:b + 1]), times[a - 1:b + 1])[1:-1]
            ends = [(a - 1, 1.0 - w), (b, w)]
        else:  # before the first contact, or after the last: the offset where the pen touches
            ends = [(b if a == 0 else a - 1, np.ones(len(at)))]
        for k, w in ends:
            delta = values[k] - kf._evaluate_columns(model, times[k:k + 1])[0]
            delta[3] = kf.wrap_deg(delta[3])  # the same heading, whatever its turns
            offset += w[:, None] * delta
        values[a:b] = planted + offset
        fp[a:b] = kf._footprints_at(model_footprints, model, at)
    values[:, 3] = np.unwrap(values[:, 3], period=360.0)
    return _track(track.name, times, (values[:, 0], values[:, 1], values[:, 2]), values[:, 3], fp)


def _travelled(poses: np.ndarray, times: np.ndarray) -> np.ndarray:
    """0 .. 1 along a foot's path (rows of x, y, z, heading): its share of the way travelled, heading included.

    Standing still it does not grow, so an offset eased by it moves the foot only while it
    swings; a foot that turns or moves not at all is eased over time instead.
    """
    step = np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1) + np.abs(np.diff(poses[:, 3])) * (math.pi / 180)
    way = np.concatenate([[0.0], np.cumsum(step)])
    if way[-1] > 0:
        return way / way[-1]
    return (times - times[0]) / (times[-1] - times[0])


def _rekeyed(track: kf.Track, frame_s: np.ndarray) -> kf.Track:
    """A per-frame track's keys at the frame times ``frame_s`` (its tangents made anew for them)."""
    if not isinstance(track.keys, kf.KeyColumns):  # no key, or one at the start (a foot that never stepped)
        return track
    values = track.keys.columns.values
    return _track(track.name, frame_s, (values[:, 0], values[:, 1], values[:, 2]), values[:, 3], track.keys.footprints)


def fullframe_source(params: FullFrameParams, samples_name: str | None = None) -> dict[str, Any]:
    """Provenance stored in the full-frame keyframes JSON (``source``)."""
    out: dict[str, Any] = {
        "mode": "full-frame",
        "interpolation": "one key per frame",
        "calibration": params.calibration.to_json(),
    }
    if samples_name is not None:
        out["samples"] = samples_name
    return out


def write_fullframe_exports(
    source: Any,
    take: Take,
    stem: str | os.PathLike[str],
    fps: float = DEFAULT_FPS,
    *,
    params: FullFrameParams | None = None,
    t0_ns: int | None = None,
) -> list[Path]:
    """Write ``STEM.fullframe.glb`` (LINEAR sampled glTF) and ``STEM.fullframe.keyframes.json``.

    Args:
        source: a pipeline ``TakeSession``, a ``SampleTable`` or a ``SAMPLE_DTYPE`` array.
        take: the take the samples belong to.
        stem: path stem of the take (``walk`` -> ``walk.fullframe.glb``).
        fps: output frame rate (ignored when ``params`` is given).
        params: full synthesis parameters.
        t0_ns: the take's t0 for a bare array.

    Returns:
        The files written (atomically); none when the take has no samples, or none
        of a pen bound to a foot (nothing to animate).
    """
    from ..export.gltf import write_gltf
    from ..export.keyframes_json import write_keyframes

    if params is None:  # the take's own motion options: its pelvis rule and its figure's legs
        from ..take.checks import motion_params

        params = FullFrameParams.of_motion(motion_params(take, float(fps)))
    table = _as_table(source, t0_ns)
    if not len(table.samples):
        return []
    anim = synthesize_fullframe(table, take, params)
    if not any(track.keys for track in anim.tracks.values()):
        return []
    stem = Path(stem)
    glb = stem.with_name(stem.name + FULLFRAME_SUFFIXES[0])
    keys = stem.with_name(stem.name + FULLFRAME_SUFFIXES[1])
    posable = all(track.keys for track in anim.tracks.values())  # a puck alone moves no pelvis: no figure
    written = write_gltf(anim, glb, sampled=True, rig=anim.params.legs if posable else None)
    write_keyframes(anim, keys, source=fullframe_source(params, stem.name + ".samples.npz"))
    return [*written, keys]


def record_capture(
    path: str | os.PathLike[str], *, scale: float = 25.0, fps: float = DEFAULT_FPS, tablet: str | None = None,
    device_index: int | None = None, description: str | None = None,
) -> tuple[Take, SampleTable]:
    """Replay a capture flat out in full-frame mode: its take and every decoded sample.

    The same pipeline as ``penwalk replay --full-frame`` (no window, no files), so a
    raw capture (README "Outputs": ``TAKE.hid`` always exists) gives full-frame exports too.

    Raises:
        CaptureFormatError: the capture is damaged (names the line).
    """
    from ..run.pipeline import TakeConfig, replay_capture

    config = TakeConfig(scale=scale, fps=fps, full_frame=True)
    session = replay_capture(path, config, tablet=tablet, device_index=device_index, description=description)
    return session.take, SampleTable(session.samples(), int(session.t0_ns or 0), session.tablet.to_json())
