"""Simulated dual-pen walks on an Intuos2 9x12: raw reports plus the intended footprints.

>>> from penwalk.simulate.intuos import simulate_walk
>>> walk = simulate_walk("straight", steps=4, seed=1)
>>> t_ns, report = walk.events[0]
>>> t_ns, report.hex(" ")[:5]               # the first report: a pen enters (docs/protocol.md 4.1)
(0, '02 c2')
>>> len(walk.truth["footprints"]), walk.truth["footprints"][0]["foot"]
(4, 'left')
>>> sorted(walk.truth["pens"])
['left', 'right']

What the simulation models (report stream, timestamps, pens, heading and tilt), the
paths, heights and the truth file: docs/simulation.md.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final, cast

import numpy as np

from .._dtypes import Kind
from .._math import wrap_deg
from ..data import intuos2_descriptor
from ..devices import encode
from ..errors import ParameterError
from ..formats.hidrecord import CaptureWriter
from ..fullframe.calib import DISTANCE_MAX, PROXIMITY_HEIGHT_MM
from ..run.fileio import atomic_open, atomic_write_text
from ..tablets import DEFAULT_TABLET_MODEL, TabletSpec, tablet_by_model

PATHS: Final = ("straight", "curve", "turn", "slide", "run", "tour", "route")
GRIP_PEN_ID: Final = 0x852  # Intuos2 grip pen XP-501E (docs/protocol.md 5)
USB_BUS: Final = 3
TRUTH_FORMAT: Final = "penwalk.truth"
TRUTH_VERSION: Final = 1

PEN_PATH_DTYPE: Final = np.dtype(
    [
        ("t_ns", "<i8"),
        ("x_mm", "<f8"),
        ("y_mm", "<f8"),
        ("height_mm", "<f8"),
        ("in_contact", "?"),
        ("in_proximity", "?"),
        ("kind", "u1"),  # Kind.ENTER / PEN / EXIT of the report
        ("pressure", "<f8"),  # noise-free, normalised 0..1
        ("heading_deg", "<f8"),  # the direction the pen leans (toe direction)
    ]
)
"""Rows of ``SimulatedWalk.pen_path``: the intended motion at each of a pen's reports."""

_MARGIN_MM: Final = 8.0  # walks keep their footprints this far inside the active area
_APPROACH_FROM_MM: Final = 14.0  # pens start (and end) this high: out of range
_HIGH_LIFT_MM: Final = (13.0, 20.0)
_LOW_LIFT_MM: Final = (3.0, 7.0)
_RUN_LIFT_MM: Final = (7.0, 15.0)
_TOE_OUT_DEG: Final = 4.0
_TURN_STEP_DEG: Final = 35.0
_SLIDE_FACTOR: Final = 3.4
_ENTER, _PEN, _EXIT = int(Kind.ENTER), int(Kind.PEN), int(Kind.EXIT)  # plain ints for the frame loop


@dataclass(frozen=True)
class _Gait:
    step_length_m: float  # advance of the walk per footprint
    step_time_s: float  # time between successive footprints (alternate feet)
    contact_factor: float  # contact duration / step time (> 1: double support, < 1: flight)


_GAITS: Final = {
    "straight": _Gait(0.6, 0.6, 1.25),
    "curve": _Gait(0.6, 0.6, 1.25),
    "tour": _Gait(0.6, 0.6, 1.25),
    "route": _Gait(0.6, 0.6, 1.25),
    "turn": _Gait(0.1, 0.7, 1.2),
    "slide": _Gait(0.45, 0.9, 1.3),
    "run": _Gait(1.1, 0.35, 0.6),
}


# -- height <-> distance (the calibration full-frame mode uses by default) ------------------


def in_proximity(height_mm: float | np.ndarray) -> bool | np.ndarray:
    """True where a pen at ``height_mm`` is within the tablet's range."""
    r = np.asarray(height_mm, dtype=float) <= PROXIMITY_HEIGHT_MM
    return bool(r) if r.ndim == 0 else r


# -- geometry (tablet mm, x right, y toward the user; headings per docs/segmentation.md section 1) -------


def _forward(h_deg: float) -> np.ndarray:
    """Unit vector of heading h in tablet mm: 0 deg = toward the top edge (-y)."""
    h = math.radians(h_deg)
    return np.array([-math.sin(h), -math.cos(h)])


def _right(h_deg: float) -> np.ndarray:
    h = math.radians(h_deg)
    return np.array([math.cos(h), -math.sin(h)])


def _heading_of(v: np.ndarray) -> float:
    return math.degrees(math.atan2(-v[0], -v[1]))


def _minjerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def tour_loop(spec: TabletSpec | None = None) -> dict:
    """The ``tour`` path's loop: a counterclockwise rounded rectangle around the centre.

    Args:
        spec: the tablet (default XD-0912-U).

    Returns:
        ``{"centre_mm", "half_width_mm", "half_height_mm", "corner_radius_mm",
        "perimeter_mm"}``; the walk starts in the middle of the right side, heading 0.

    >>> loop = tour_loop()
    >>> loop["centre_mm"], round(loop["perimeter_mm"])
    ((152.4, 120.3), 694)
    """
    spec = spec or tablet_by_model(DEFAULT_TABLET_MODEL)
    a, b = 0.36 * spec.width_mm, 0.32 * spec.height_mm
    r = 0.4 * min(a, b)
    perimeter = 4 * (a - r) + 4 * (b - r) + 2 * math.pi * r
    return {"centre_mm": (spec.width_mm / 2, spec.height_mm / 2), "half_width_mm": a, "half_height_mm": b,
            "corner_radius_mm": r, "perimeter_mm": perimeter}  # fmt: skip


class _Loop:
    """A closed centreline of straight lines and left-turning arcs, by arc length."""

    def __init__(self, start: np.ndarray, heading: float, parts: list[tuple[str, float | tuple[float, float]]]) -> None:
        # parts: ("line", length_mm) or ("arc", (radius_mm, left_turn_deg)), walked in order.
        self.segments: list[tuple[float, float, np.ndarray, float, float]] = []  # (s0, length, p0, h0, radius)
        s, p, h = 0.0, np.asarray(start, float), heading
        for kind, value in parts:
            if kind == "line":
                length = cast(float, value)
                self.segments.append((s, length, p.copy(), h, 0.0))
                p = p + _forward(h) * length
                s += length
            else:  # ("arc", (radius, angle)): turn left by angle degrees
                radius, angle = cast("tuple[float, float]", value)
                length = math.radians(angle) * radius
                self.segments.append((s, length, p.copy(), h, radius))
                centre = p - _right(h) * radius
                h = h + angle
                p = centre + _right(h) * radius
                s += length
        self.length = s

    def shift(self, offset: np.ndarray) -> None:
        """Move the whole loop by ``offset`` mm."""
        self.segments = [(s0, n, p + offset, h, r) for s0, n, p, h, r in self.segments]

    def at(self, s: float) -> tuple[np.ndarray, float]:
        """Position and heading at arc length ``s`` (any real: the loop repeats)."""
        s = s % self.length
        segment = next((seg for seg in self.segments if s <= seg[0] + seg[1]), self.segments[-1])
        s0, _, p0, h0, radius = segment
        u = s - s0
        if radius == 0.0:
            return p0 + _forward(h0) * u, h0
        centre = p0 - _right(h0) * radius  # left of the walker: these arcs turn left
        h = h0 + math.degrees(u / radius)
        return centre + _right(h) * radius, h


def _tour(spec: TabletSpec) -> _Loop:
    g = tour_loop(spec)
    (cx, cy), a, b, r = g["centre_mm"], g["half_width_mm"], g["half_height_mm"], g["corner_radius_mm"]
    parts: list = [("line", b - r)]
    for straight in (2 * a - 2 * r, 2 * b - 2 * r, 2 * a - 2 * r):
        parts += [("arc", (r, 90.0)), ("line", straight)]
    parts += [("arc", (r, 90.0)), ("line", b - r)]
    return _Loop(np.array([cx + a, cy]), 0.0, parts)


class _Polyline:
    """A walk along waypoints (tablet mm), corners rounded, by arc length (``route`` path).

    Chaikin corner cutting (four rounds) turns the waypoints into a smooth curve whose
    tangent gives the heading, so turns are gradual like a person's; a route whose last
    waypoint equals its first is a closed loop and is walked round and round.
    """

    def __init__(self, waypoints: Sequence[tuple[float, float]]) -> None:
        pts = np.asarray(waypoints, float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ParameterError("route needs at least two (x_mm, y_mm) waypoints")
        closed = len(pts) > 2 and np.allclose(pts[0], pts[-1])
        for _ in range(4):
            if closed:
                ring = np.vstack([pts[:-1], pts[1:2]])
                q = 0.75 * ring[:-1] + 0.25 * ring[1:]
                r = 0.25 * ring[:-1] + 0.75 * ring[1:]
                pts = np.empty((2 * len(q), 2))
                pts[0::2], pts[1::2] = q, r
                pts = np.vstack([pts, pts[:1]])
            else:
                q = 0.75 * pts[:-1] + 0.25 * pts[1:]
                r = 0.25 * pts[:-1] + 0.75 * pts[1:]
                mid = np.empty((2 * len(q), 2))
                mid[0::2], mid[1::2] = q, r
                pts = np.vstack([pts[:1], mid[1:-1], pts[-1:]])
        seg = np.diff(pts, axis=0)
        keep = np.hypot(seg[:, 0], seg[:, 1]) > 1e-9
        self.points = np.vstack([pts[:1], pts[1:][keep]])
        seg = np.diff(self.points, axis=0)
        self.cum = np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])
        self.length = float(self.cum[-1])
        self.closed = closed

    def at(self, s: float) -> tuple[np.ndarray, float]:
        s = s % self.length if self.closed else min(max(s, 0.0), self.length)
        i = int(np.clip(np.searchsorted(self.cum, s, side="right") - 1, 0, len(self.points) - 2))
        a, b = self.points[i], self.points[i + 1]
        u = (s - self.cum[i]) / (self.cum[i + 1] - self.cum[i])
        return a + (b - a) * u, _heading_of(b - a)


def _circle(centre: np.ndarray, radius: float, heading: float) -> _Loop:
    return _Loop(centre + _right(heading) * radius, heading, [("arc", (radius, 360.0))])


# -- the plan: footprints and per-pen motion -----------------------------------------------


@dataclass
class _Contact:
    foot: str
    index: int  # footprint number in the walk (0-based)
    anchor: np.ndarray
    heading: float
    t_down: float  # pressure starts to rise (simulation seconds)
    t_up: float  # pressure back to zero
    ramp_up: float
    ramp_down: float
    plateau: float
    wobble: tuple[float, float, float]  # amplitude, frequency (Hz), phase of the weight shift
    tilt_mag: float
    slip: np.ndarray  # excursion vector (mm), zero for none
    slip_window: tuple[float, float]
    slide: np.ndarray  # displacement during the contact (mm), zero for none
    slide_window: tuple[float, float]

    def pressure(self, t: np.ndarray) -> np.ndarray:
        up = np.clip((t - self.t_down) / self.ramp_up, 0.0, 1.0)
        down = np.clip((self.t_up - t) / self.ramp_down, 0.0, 1.0)
        env = np.minimum((1 - np.cos(np.pi * up)) / 2, (1 - np.cos(np.pi * down)) / 2)
        amp, freq, phase = self.wobble
        p = self.plateau * (1 + amp * np.sin(2 * np.pi * freq * (t - self.t_down) + phase)) * env
        return np.where((t > self.t_down) & (t < self.t_up), p, 0.0)

    def position(self, t: np.ndarray) -> np.ndarray:
        w0, w1 = self.slip_window
        v = np.clip((t - w0) / max(w1 - w0, 1e-9), 0.0, 1.0)
        bump = (1 - np.cos(2 * np.pi * v)) / 2  # 0 -> 1 -> 0: the slip returns to the anchor
        s0, s1 = self.slide_window
        glide = _minjerk((t - s0) / max(s1 - s0, 1e-9))
        return self.anchor + np.outer(bump, self.slip) + np.outer(glide, self.slide)

    @property
    def end_position(self) -> np.ndarray:
        return self.anchor + self.slide

    def crossing(self, level: float, upward: bool) -> float:
        """Time the noise-free pressure crosses ``level`` (upward on the ramp up, else down).

        The ramps are monotone over their windows; a 4096-point grid finds the crossing
        to about 10 ns, far below the microseconds the truth is written in.
        """
        lo, hi = (self.t_down, self.t_down + self.ramp_up) if upward else (self.t_up - self.ramp_down, self.t_up)
        grid = np.linspace(lo, hi, 4097)
        p = self.pressure(grid)
        i = int(np.argmax(p >= level)) if upward else int(np.argmax(p < level))
        if i == 0:
            return float(grid[0])
        # Linear interpolation between the two grid points around the crossing.
        p0, p1 = p[i - 1], p[i]
        frac = (level - p0) / (p1 - p0) if p1 != p0 else 0.0
        return float(grid[i - 1] + frac * (grid[i] - grid[i - 1]))


@dataclass
class _Air:
    """The pen in the air between ``t0`` and ``t1``: approach, swing or departure."""

    t0: float
    t1: float
    p0: np.ndarray
    p1: np.ndarray
    h0: float  # height at t0 (approach: out of range; swing: 0)
    h1: float  # height at t1
    apex: float  # extra arc height at mid-flight (swings)
    heading0: float
    heading1: float
    mag0: float
    mag1: float

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        u = np.clip((t - self.t0) / max(self.t1 - self.t0, 1e-9), 0.0, 1.0)
        s = _minjerk(u)
        pos = self.p0 + np.outer(s, self.p1 - self.p0)
        height = self.h0 + (self.h1 - self.h0) * s + self.apex * np.sin(np.pi * u)
        heading = self.heading0 + float(wrap_deg(self.heading1 - self.heading0)) * s
        mag = self.mag0 + (self.mag1 - self.mag0) * s
        return pos, height, heading, mag


@dataclass
class _Track:
    """One pen's intended motion: air and contact pieces alternating, in time order."""

    foot: str
    serial: int
    pieces: list = field(default_factory=list)

    def state(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Noise-free x, y, height (mm), pressure (0..1), heading and tilt magnitude at sorted times ``t``."""
        n = len(t)
        out = {"x": np.empty(n), "y": np.empty(n), "h": np.empty(n), "p": np.zeros(n), "heading": np.empty(n),
               "mag": np.empty(n)}  # fmt: skip
        starts = np.array([piece.t0 if isinstance(piece, _Air) else piece.t_down for piece in self.pieces])
        which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.pieces) - 1)
        bounds = np.searchsorted(which, np.arange(len(self.pieces) + 1))  # t is sorted, so each piece is a slice
        for i, piece in enumerate(self.pieces):
            sel = slice(int(bounds[i]), int(bounds[i + 1]))
            if sel.start == sel.stop:
                continue
            ts = t[sel]
            if isinstance(piece, _Air):
                pos, height, heading, mag = piece.evaluate(ts)
                out["h"][sel] = height
                out["heading"][sel] = heading
                out["mag"][sel] = mag
            else:
                pos = piece.position(ts)
                out["h"][sel] = 0.0
                out["p"][sel] = piece.pressure(ts)
                out["heading"][sel] = piece.heading
                out["mag"][sel] = piece.tilt_mag
            out["x"][sel], out["y"][sel] = pos[:, 0], pos[:, 1]
        return out


def _check_params(path: str, steps: int, scale: float, report_rate: float, slide_threshold_mm: float,
                  press_on: float, press_off: float, usb_poll_ms: float) -> None:  # fmt: skip
    if path not in PATHS:
        raise ParameterError(f"unknown path {path!r}; choose one of {', '.join(PATHS)}")
    if int(steps) != steps or steps < 1:
        raise ParameterError(f"steps must be a positive whole number, not {steps!r}")
    if not scale > 0:
        raise ParameterError(f"scale must be positive, not {scale!r}")
    if not math.isfinite(1000.0 / scale):  # tablet mm per world metre: inf would make every position NaN
        raise ParameterError(f"scale {scale!r} is too small: a world metre would be infinitely long on the tablet")
    if not 10.0 <= report_rate <= 1000.0:
        raise ParameterError(f"report_rate must be between 10 and 1000 reports/s, not {report_rate!r}")
    if usb_poll_ms < 0 or (usb_poll_ms > 0 and 1000.0 / report_rate < usb_poll_ms):
        # An interrupt endpoint delivers at most one packet per poll: the device cannot outrun the host.
        raise ParameterError(
            f"report_rate {report_rate:g}/s is faster than one report per {usb_poll_ms:g} ms poll; "
            "lower it or set usb_poll_ms=0"
        )
    if not slide_threshold_mm > 0:
        raise ParameterError(f"slide_threshold_mm must be positive, not {slide_threshold_mm!r}")
    # The plateau pressure is drawn from [max(0.3, 1.3 * press_on + 0.05), 0.6] (simulate_walk):
    # that range is empty above press_on = 0.55 / 1.3 = 0.423.
    if not 0 < press_off <= press_on <= 0.42:
        raise ParameterError(f"need 0 < press_off <= press_on <= 0.42, got press_on={press_on}, press_off={press_off}")


def _centreline(path: str, steps: int, rng: np.random.Generator, spec: TabletSpec, start: np.ndarray | None,
                heading: float, step_mm: float, extra_mm: float,
                route: Sequence[tuple[float, float]] | None = None) -> list[tuple[np.ndarray, float]]:  # fmt: skip
    """Centre-of-body points and headings, one per footprint."""
    w, h = spec.width_mm, spec.height_mm
    centre = np.array([w / 2, h / 2])
    lo, hi = np.array([_MARGIN_MM, _MARGIN_MM]), np.array([w - _MARGIN_MM, h - _MARGIN_MM])
    jitter = np.clip(rng.normal(0, 0.03, steps), -0.06, 0.06)
    if steps > 1:  # uneven steps, but the walk's length as planned
        jitter[:-1] -= jitter[:-1].mean()
    lengths = step_mm * (1 + jitter)
    if path == "route":
        if route is None:  # default: a closed loop through the corners of a centred rectangle
            a, b = 0.3 * w, 0.3 * h
            cx, cy = centre
            route = [(cx + a, cy), (cx + a, cy - b), (cx - a, cy - b), (cx - a, cy + b), (cx + a, cy + b), (cx + a, cy)]
        line = _Polyline(route)
        offsets = np.concatenate([[0.0], np.cumsum(lengths[:-1])])
        if not line.closed and offsets[-1] > line.length:
            raise ParameterError(f"{steps} steps of {step_mm:.1f} mm do not fit the {line.length:.0f} mm route")
        return [line.at(float(s)) for s in offsets]
    if path in ("curve", "tour", "run"):
        if path == "curve":
            radius = 0.38 * min(w, h)
            loop_centre = centre if start is None else start - _right(heading) * radius
            loop, s0 = _circle(loop_centre, radius, heading), 0.0
        else:
            loop = _tour(spec)
            grid = np.linspace(0, loop.length, 720, endpoint=False)  # start where the loop heads `heading`
            s0 = float(grid[np.argmin([abs(float(wrap_deg(loop.at(s)[1] - heading))) for s in grid])])
            if start is not None:
                loop.shift(start - loop.at(s0)[0])
        offsets = s0 + np.concatenate([[0.0], np.cumsum(lengths[:-1])])
        return [loop.at(float(s)) for s in offsets]
    if path == "turn":
        p = centre.copy() if start is None else start.copy()
        points = []
        for i in range(steps):
            hd = heading + i * _TURN_STEP_DEG
            points.append((p.copy(), hd))
            p = p + _forward(hd) * lengths[i]
        return points
    # straight and slide: along the heading; at an edge, turn on the spot toward the centre.
    if start is None:  # centred on the tablet, or from the edge when the walk is longer than the tablet
        back = -_forward(heading)
        room = min((hi[a] - centre[a]) / back[a] if back[a] > 1e-9 else (lo[a] - centre[a]) / back[a]
                   if back[a] < -1e-9 else math.inf for a in (0, 1))  # fmt: skip
        start = centre + back * min((float(np.sum(lengths[:-1])) + extra_mm) / 2, room - 2.0)
    p, hd = np.asarray(start, float).copy(), heading
    points = []

    def inside(q: np.ndarray) -> bool:
        return bool(np.all(q >= lo) and np.all(q <= hi))

    for i in range(steps):
        points.append((p.copy(), hd))
        nxt = p + _forward(hd) * lengths[i]
        if inside(nxt) and inside(nxt + _forward(hd) * extra_mm):
            p = nxt
            continue
        diff = float(wrap_deg(_heading_of(centre - p) - hd))
        hd = hd + math.copysign(min(abs(diff), 45.0), diff if abs(diff) > 1e-6 else 1.0)
        shuffle = p + _forward(hd) * 0.12 * lengths[i]  # turning steps barely advance
        if inside(shuffle):
            p = shuffle
    return points


@dataclass
class SimulatedWalk:
    """A simulated capture and its ground truth (see the module docstring).

    Attributes:
        events: ``(t_ns, report)`` pairs, t_ns from the first report.
        truth: the truth JSON object.
        spec: the simulated tablet.
        pens: ``{"left": serial, "right": serial}``.
        descriptor: the report descriptor written into the capture.
        name: the HID name written into the capture.
    """

    events: list[tuple[int, bytes]]
    truth: dict
    spec: TabletSpec
    pens: dict[str, int]
    descriptor: bytes
    name: str
    _paths: dict[int, np.ndarray] = field(repr=False, default_factory=dict)

    @property
    def duration_s(self) -> float:
        """Time of the last report, in seconds."""
        return self.events[-1][0] / 1e9 if self.events else 0.0

    def pen_path(self, serial: int) -> np.ndarray:
        """The noise-free motion of one pen at each of its reports (``PEN_PATH_DTYPE``).

        Rows are the pen's enter, data and exit reports in time order; ``in_proximity``
        is False only on exit rows, ``in_contact`` is the press_on / press_off
        hysteresis of the noise-free pressure.

        Raises:
            KeyError: no pen has this serial.
        """
        if serial not in self._paths:
            raise KeyError(f"no simulated pen has serial {serial}; pens are {self.pens}")
        return self._paths[serial].copy()

    def write(self, capture_path: str | os.PathLike[str]) -> tuple[Path, Path]:
        """Write the capture and ``<stem>.truth.json`` beside it, each atomically (staged in an active plan).

        Returns:
            ``(capture_path, truth_path)``.
        """
        capture_path = Path(capture_path)
        truth_path = truth_path_for(capture_path)
        with atomic_open(capture_path, "wb") as f:
            with CaptureWriter(f, self.descriptor, self.name, USB_BUS, self.spec.vendor_id, self.spec.product_id) as w:
                t = self.truth
                w.comment(f"penwalk simulate: path={t['path']} steps={t['steps']} seed={t['seed']} "
                          f"scale=1:{t['scale']:g} (synthetic, not a recording of a real tablet)")  # fmt: skip
                w.comment(f"pens: left serial {self.pens['left']}, right serial {self.pens['right']}, tool 0x852")
                for t_ns, report in self.events:
                    w.write(t_ns, report)
        atomic_write_text(truth_path, json.dumps(self.truth, indent=2) + "\n")
        return capture_path, truth_path


def truth_path_for(capture_path: str | os.PathLike[str]) -> Path:
    """``walk.hid`` -> ``walk.truth.json`` (the last suffix is replaced; none is added to)."""
    p = Path(capture_path)
    return p.with_suffix(".truth.json") if p.suffix else p.with_name(p.name + ".truth.json")


def simulate_walk(
    path: str = "straight",
    steps: int = 10,
    seed: int = 0,
    *,
    tablet_model: str = DEFAULT_TABLET_MODEL,
    scale: float = 25.0,
    report_rate: float = 200.0,
    slide_threshold_mm: float = 5.0,
    press_on: float = 0.08,
    press_off: float = 0.04,
    start: tuple[float, float] | None = None,
    heading_deg: float = 0.0,
    step_length_m: float | None = None,
    step_time_s: float | None = None,
    stance_width_m: float = 0.18,
    high_lift_probability: float = 0.2,
    pause: bool = True,
    usb_poll_ms: float = 4.0,
    route: Sequence[tuple[float, float]] | None = None,
) -> SimulatedWalk:
    """Simulate two pens walking ``steps`` footprints along ``path``.

    Args:
        path: one of ``PATHS``.
        steps: footprints planted (contacts; the slide rule may cut more footprints).
        seed: the random seed; the same arguments give the same walk, byte for byte.
        tablet_model: a model from ``penwalk.tablets`` (its size and ids).
        scale: floor-plan scale (1 tablet mm = ``scale`` world mm), for step sizes.
        report_rate: device reports per second (both tools together).
        slide_threshold_mm: the slide rule's threshold, for the truth (and slide path).
        press_on: contact begins at this normalised pressure (truth start times).
        press_off: contact ends below this normalised pressure (truth end times).
        start: centre of the body at the first footprint (tablet mm), or None for the
            path's default (centred).
        heading_deg: the walk's initial heading (docs/segmentation.md section 1).
        step_length_m: world step length (default per path: 0.6 walk, 0.45 slide, 1.1 run).
        step_time_s: seconds between footprints (default per path).
        stance_width_m: world distance between the two feet's lines.
        high_lift_probability: chance that a walking swing leaves the proximity range.
        pause: in walks of 6 or more steps, the animator lifts both pens out of range
            for about a second after a left footprint in the middle; the right pen comes
            back first and so takes channel 0 (the pens swap channels).
        usb_poll_ms: host polling interval that quantizes arrival times (0: none).
        route: waypoints in tablet mm for ``path="route"`` (first == last: a closed loop),
            e.g. ``penwalk.view.plan.DEMO_ROUTE`` through the demo flat's doorways; by
            default a closed loop round a centred rectangle.

    Raises:
        ParameterError: an invalid argument, or a walk that would leave the tablet.
    """
    _check_params(path, steps, scale, report_rate, slide_threshold_mm, press_on, press_off, usb_poll_ms)
    try:
        spec = tablet_by_model(tablet_model)
    except KeyError:
        raise ParameterError(f"unknown tablet model {tablet_model!r}") from None
    rng = np.random.default_rng(seed)
    gait = _GAITS[path]
    mm = 1000.0 / scale  # tablet mm per world metre
    step_mm = (step_length_m if step_length_m is not None else gait.step_length_m) * mm
    period = step_time_s if step_time_s is not None else gait.step_time_s
    if not step_mm > 0:
        raise ParameterError(f"step_length_m must be positive, not {step_length_m!r}")
    if not 0.15 <= period <= 5.0:
        raise ParameterError(f"step_time_s must be between 0.15 and 5 s, not {period!r}")
    half_width = stance_width_m * mm / 2
    slide_mm = _SLIDE_FACTOR * slide_threshold_mm if path == "slide" else 0.0
    if path == "slide":  # a foot must land ahead of where its previous slide ended
        step_mm = max(step_mm, (slide_mm + 6.0) / 2)
    start_arr = None if start is None else np.asarray(start, float)
    if start is not None and start_arr is not None and not (0 <= start_arr[0] <= spec.width_mm
                                                            and 0 <= start_arr[1] <= spec.height_mm):
        raise ParameterError(f"start {tuple(start)} is outside the {spec.width_mm} x {spec.height_mm} mm active area")

    # Distinct serials; the right one has bit 31 set, so readers must keep serials unsigned.
    serial_left = int(rng.integers(1 << 20, 1 << 31))
    serial_right = int(rng.integers(1 << 20, 1 << 31)) | (1 << 31)
    serials = {"left": serial_left, "right": serial_right}
    tracks = {foot: _Track(foot, serials[foot]) for foot in ("left", "right")}

    # Footprints along the centreline, alternating feet, left first.
    points = _centreline(path, steps, rng, spec, start_arr, heading_deg, step_mm, slide_mm, route)
    slip_max = min(2.5, 0.5 * slide_threshold_mm)
    t = 0.6  # the first pen's approach starts at 0
    contacts: list[_Contact] = []
    pause_after = 2 * ((steps - 1) // 4) if pause and steps >= 6 else -1  # a left footprint mid-walk
    for i, (centre, hd) in enumerate(points):
        foot = "left" if i % 2 == 0 else "right"
        side = -1.0 if foot == "left" else 1.0
        toe = float(wrap_deg(hd - side * _TOE_OUT_DEG + rng.normal(0, 1.5)))
        anchor = centre + side * half_width * _right(hd)
        duration = period * gait.contact_factor * (1 + float(np.clip(rng.normal(0, 0.05), -0.1, 0.1)))
        plateau = float(rng.uniform(max(0.3, 1.3 * press_on + 0.05), 0.6))
        slip = np.zeros(2)
        slip_window = (t, t)
        if path != "slide" and rng.random() < 0.35:  # a slip: short excursion that returns
            angle = rng.uniform(0, 2 * np.pi)
            slip = rng.uniform(0.5, 1.0) * slip_max * np.array([math.cos(angle), math.sin(angle)])
            w0 = t + duration * rng.uniform(0.3, 0.6)
            slip_window = (w0, w0 + duration * rng.uniform(0.08, 0.15))
        slide = _forward(hd) * slide_mm
        contacts.append(_Contact(
            foot=foot, index=i, anchor=anchor, heading=toe, t_down=t, t_up=t + duration,
            ramp_up=float(rng.uniform(0.020, 0.040)), ramp_down=float(rng.uniform(0.020, 0.040)),
            plateau=plateau, wobble=(0.08, float(rng.uniform(0.7, 1.5)), float(rng.uniform(0, 2 * np.pi))),
            tilt_mag=float(rng.uniform(25, 40)), slip=slip, slip_window=slip_window,
            slide=slide, slide_window=(t + 0.25 * duration, t + 0.85 * duration),
        ))  # fmt: skip
        t += period * (1 + float(np.clip(rng.normal(0, 0.04), -0.08, 0.08)))
        if i == pause_after:
            t += float(rng.uniform(0.8, 1.2)) + duration

    # Per pen: approach, contacts joined by swings, departure.
    swings: list[tuple[_Track, int]] = []
    for foot, track in tracks.items():
        mine = [c for c in contacts if c.foot == foot]
        if not mine:  # steps == 1: the right pen comes into range, hovers, and leaves
            first = contacts[0]
            spot = first.anchor + 2 * half_width * _right(first.heading)
            mine_start = first.t_down + 0.2
            track.pieces = [
                _Air(mine_start - 0.5, mine_start, spot - _forward(first.heading) * 8, spot, _APPROACH_FROM_MM, 4.0,
                     0.0, first.heading, first.heading, 30.0, 30.0),
                _Air(mine_start, mine_start + 0.6, spot, spot + _forward(first.heading) * 6, 4.0, _APPROACH_FROM_MM,
                     0.0, first.heading, first.heading, 30.0, 30.0),
            ]  # fmt: skip
            continue
        c0 = mine[0]
        approach = float(rng.uniform(0.45, 0.6))
        back = c0.anchor - _forward(c0.heading) * float(rng.uniform(5, 9)) + _right(c0.heading) * rng.normal(0, 1.5)
        track.pieces.append(_Air(c0.t_down - approach, c0.t_down, back, c0.anchor, _APPROACH_FROM_MM, 0.0, 0.0,
                                 c0.heading, c0.heading, c0.tilt_mag, c0.tilt_mag))  # fmt: skip
        for a, b in zip(mine, mine[1:], strict=False):
            track.pieces.append(a)
            swings.append((track, len(track.pieces)))
            track.pieces.append(_Air(a.t_up, b.t_down, a.end_position, b.anchor, 0.0, 0.0, 0.0,
                                     a.heading, b.heading, a.tilt_mag, b.tilt_mag))  # fmt: skip
        last = mine[-1]
        track.pieces.append(last)
        leave = float(rng.uniform(0.3, 0.5))
        track.pieces.append(_Air(last.t_up, last.t_up + leave, last.end_position,
                                 last.end_position + _forward(last.heading) * 6.0, 0.0, _APPROACH_FROM_MM, 0.0,
                                 last.heading, last.heading, last.tilt_mag, last.tilt_mag))  # fmt: skip

    # Swing heights: hover arcs, some lifted out of range (exit / enter between steps).
    swings.sort(key=lambda tp: tp[0].pieces[tp[1]].t0)
    high = [path == "run" or rng.random() < high_lift_probability for _ in swings]
    if path != "run" and len(swings) >= 2 and not any(high):
        high[len(swings) // 2] = True
    for (track, idx), is_high in zip(swings, high, strict=False):
        air = track.pieces[idx]
        across_pause = pause_after >= 0 and air.t0 <= contacts[pause_after].t_up + 1e-9 < air.t1
        if across_pause or (is_high and path != "run"):
            lift = _HIGH_LIFT_MM
        else:
            lift = _RUN_LIFT_MM if path == "run" else _LOW_LIFT_MM
        air.apex = float(rng.uniform(*lift))

    return _render(path, steps, seed, spec, scale, report_rate, slide_threshold_mm, press_on, press_off,
                   tracks, contacts, rng, usb_poll_ms)  # fmt: skip


def _render(path: str, steps: int, seed: int, spec: TabletSpec, scale: float, report_rate: float,
            slide_threshold_mm: float, press_on: float, press_off: float, tracks: dict[str, _Track],
            contacts: list[_Contact], rng: np.random.Generator, usb_poll_ms: float) -> SimulatedWalk:  # fmt: skip
    """Frames, channels, noise, bytes and truth of a planned walk."""
    frame = 1.0 / report_rate
    t_begin = min(track.pieces[0].t0 for track in tracks.values())
    t_end = max(track.pieces[-1].t1 for track in tracks.values()) + 4 * frame
    drift = float(rng.uniform(-1e-4, 1e-4))  # the tablet's crystal
    k_all = np.arange(int(math.ceil((t_end - t_begin) / frame)) + 1)
    g = t_begin + k_all * frame * (1 + drift)  # generation time of each frame (simulation seconds)
    feet = ("left", "right")
    states = {foot: tracks[foot].state(g) for foot in feet}
    prox = {foot: np.asarray(in_proximity(states[foot]["h"])) for foot in feet}

    # The tablet's channel slots, frame by frame (docs/protocol.md 7): frame k serves channel k % 2.
    holder: list[str | None] = [None, None]
    rows: dict[str, list[tuple[int, int, int]]] = {foot: [] for foot in feet}  # (frame, kind, channel)
    for k in range(len(k_all)):
        c = k & 1
        foot = holder[c]
        if foot is not None:
            if prox[foot][k]:
                rows[foot].append((k, _PEN, c))
            else:
                rows[foot].append((k, _EXIT, c))
                holder[c] = None
            continue
        if c == 1 and holder[0] is None:
            continue  # an arriving tool takes the lowest free channel: wait for channel 0's frame
        for cand in feet:
            if cand not in holder and prox[cand][k]:
                holder[c] = cand
                rows[cand].append((k, _ENTER, c))
                break

    # Arrival on the host: 4 ms polling grid plus latency (docs/protocol.md 1).
    if usb_poll_ms > 0:
        poll = usb_poll_ms / 1000.0
        phase = float(rng.uniform(0, poll))
        arrival = phase + np.ceil((g - phase) / poll) * poll
    else:
        arrival = g.copy()
    arrival = arrival + rng.uniform(50e-6, 350e-6, len(g))

    used = sorted(k for foot in feet for k, _, _ in rows[foot])
    if not used:
        raise ParameterError("the simulated walk produced no reports")
    a_first = arrival[used[0]]
    delay = float(np.mean(arrival[used] - g[used]))

    def capture_time(tau: float) -> float:  # simulation seconds -> seconds on the capture's clock
        return float(tau + delay - a_first)

    # Whole microseconds, the resolution of the capture format, so a written capture reads back exactly.
    t_ns_all = np.rint((arrival - a_first) * 1e6).astype(np.int64) * 1000
    if len(used) > 1 and not (np.diff(t_ns_all[used]) > 0).all():
        raise AssertionError("internal: simulated arrival times are not strictly increasing")
    events: dict[int, bytes] = {}
    paths: dict[int, np.ndarray] = {}
    serial_of = {foot: tracks[foot].serial for foot in feet}
    for foot in feet:
        r = np.array(rows[foot], dtype=np.int64).reshape(-1, 3)
        ks, kinds, chans = r[:, 0], r[:, 1], r[:, 2]
        st = states[foot]
        data = np.flatnonzero(kinds == _PEN)
        kd = ks[data]
        n = len(kd)
        x = np.clip(np.rint(st["x"][kd] * spec.counts_per_mm + rng.normal(0, 1.5, n)), 0, spec.x_max)
        y = np.clip(np.rint(st["y"][kd] * spec.counts_per_mm + rng.normal(0, 1.5, n)), 0, spec.y_max)
        p_free = st["p"][kd]
        pressure = np.where(p_free > 0, np.rint(p_free * spec.pressure_max + rng.normal(0, 4.0, n)), 0)
        pressure = np.clip(pressure, 0, spec.pressure_max)
        rad = np.radians(st["heading"][kd])
        mag = st["mag"][kd]
        tilt_x = np.clip(np.rint(-np.sin(rad) * mag + rng.normal(0, 1.5, n)), -64, 63)
        tilt_y = np.clip(np.rint(-np.cos(rad) * mag + rng.normal(0, 1.5, n)), -64, 63)  # + = toward the user
        dist = np.clip(np.rint(st["h"][kd] * (DISTANCE_MAX / PROXIMITY_HEIGHT_MM) + rng.normal(0, 0.3, n)), 0, 31)
        dist = np.where(p_free > 0, 0, dist)
        packets = encode.pen_many(chans[data], x, y, pressure, tilt_x, tilt_y, dist)
        for k, packet in zip(kd, packets, strict=False):
            events[int(k)] = packet.tobytes()
        for k, kind, c in zip(ks, kinds, chans, strict=False):
            if kind == _ENTER:
                events[int(k)] = encode.enter(int(c), GRIP_PEN_ID, serial_of[foot])
            elif kind == _EXIT:
                events[int(k)] = encode.exit(int(c))
        # Noise-free path at the pen's reports, with the hysteresis contact state.
        pen_p = st["p"][ks]
        in_contact = np.zeros(len(ks), bool)
        down = False
        for i, (kind, p) in enumerate(zip(kinds, pen_p, strict=False)):
            if kind == _PEN:
                down = p >= press_on if not down else p >= press_off
            else:
                down = False
            in_contact[i] = down
        table = np.zeros(len(ks), PEN_PATH_DTYPE)
        table["t_ns"] = t_ns_all[ks]
        table["x_mm"], table["y_mm"], table["height_mm"] = st["x"][ks], st["y"][ks], st["h"][ks]
        table["in_contact"] = in_contact
        table["in_proximity"] = kinds != _EXIT
        table["kind"] = kinds
        table["pressure"] = pen_p
        table["heading_deg"] = wrap_deg(st["heading"][ks])
        paths[serial_of[foot]] = table

    xs = np.concatenate([p["x_mm"] for p in paths.values()])
    ys = np.concatenate([p["y_mm"] for p in paths.values()])
    if xs.size and (xs.min() < 0 or ys.min() < 0 or xs.max() > spec.width_mm or ys.max() > spec.height_mm):
        raise ParameterError(
            f"the {path} walk leaves the {spec.width_mm} x {spec.height_mm} mm active area; "
            "choose a start nearer the centre or fewer steps"
        )

    footprints = _truth_footprints(contacts, paths, serial_of, capture_time, press_on, press_off, slide_threshold_mm)
    if path != "slide" and len(footprints) != steps:
        raise AssertionError(f"internal: {len(footprints)} truth footprints for {steps} steps")
    truth = {
        "format": TRUTH_FORMAT,
        "version": TRUTH_VERSION,
        "path": path,
        "steps": steps,
        "seed": seed,
        "tablet": spec.model,
        "scale": scale,
        "pens": dict(serial_of),
        "params": {"press_on": press_on, "press_off": press_off, "slide_threshold_mm": slide_threshold_mm},
        "footprints": footprints,
    }
    ordered = [(int(t_ns_all[k]), events[k]) for k in sorted(events)]
    return SimulatedWalk(events=ordered, truth=truth, spec=spec, pens=dict(serial_of), descriptor=intuos2_descriptor(),
                         name=f"Tablet {spec.model}", _paths=paths)  # fmt: skip


def _truth_footprints(contacts: list[_Contact], paths: dict[int, np.ndarray], serial_of: dict[str, int],
                      capture_time: Callable[[float], float], press_on: float, press_off: float,
                      threshold: float) -> list[dict]:  # fmt: skip
    """The footprints the slide rule gives on the noise-free path (see the module docstring)."""
    out = []
    seconds = {serial: table["t_ns"] / 1e9 for serial, table in paths.items()}
    for c in contacts:
        serial = serial_of[c.foot]
        table = paths[serial]
        t_s = seconds[serial]
        start = capture_time(c.crossing(press_on, upward=True))
        end = capture_time(c.crossing(press_off, upward=False))
        # This contact's samples: the hysteresis says down, within the contact's span.
        a, b = np.searchsorted(t_s, [start - 0.02, end + 0.02], side="left")
        sel = a + np.flatnonzero(table["in_contact"][a:b])
        pieces: list[dict[str, Any]] = []
        anchor = c.anchor
        cur: dict[str, Any] = {"start": start, "anchor": anchor, "slide": False, "rows": []}
        for i in sel:
            pos = np.array([table["x_mm"][i], table["y_mm"][i]])
            if np.hypot(*(pos - cur["anchor"])) > threshold:
                cur["end"] = float(t_s[i])
                pieces.append(cur)
                cur = {"start": float(t_s[i]), "anchor": pos, "slide": True, "rows": []}
            cur["rows"].append(i)
        cur["end"] = end
        pieces.append(cur)
        for piece in pieces:
            rows = piece["rows"] or list(sel[:1])
            med_x = float(np.median(table["x_mm"][rows])) if rows else float(piece["anchor"][0])
            med_y = float(np.median(table["y_mm"][rows])) if rows else float(piece["anchor"][1])
            out.append({
                "foot": c.foot, "start": round(piece["start"], 6), "end": round(piece["end"], 6),
                "x_mm": round(float(piece["anchor"][0]), 4), "y_mm": round(float(piece["anchor"][1]), 4),
                "heading_deg": round(float(wrap_deg(c.heading)), 4), "serial": serial, "slide": piece["slide"],
                "median_x_mm": round(med_x, 4), "median_y_mm": round(med_y, 4),
            })  # fmt: skip
    out.sort(key=lambda f: (f["start"], f["foot"]))
    return out
