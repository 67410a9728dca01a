"""File parsing and curve maths of the Blender add-on, free of bpy (runs under plain pytest).

>>> from penwalk.blender_addon.parse import bezier_channels, synthesize_footprints
>>> steps = [{"foot": "left", "start": 0.0, "end": 0.5, "world": {"x": -0.1, "y": 0.0, "heading_deg": 0.0}},
...          {"foot": "left", "start": 1.0, "end": 1.5, "world": {"x": -0.1, "y": 0.6, "heading_deg": 0.0}}]
>>> anim = synthesize_footprints(steps, lift_m=0.08, fps=30)
>>> z = bezier_channels(anim, fps=30, start_frame=1)["left_foot"][("location", 2)]
>>> [p.co for p in z]                              # keys at frames 1, 16, 31, 46, all on the floor
[(1.0, 0.0), (16.0, 0.0), (31.0, 0.0), (46.0, 0.0)]
>>> [round(c, 6) for c in z[1].right]              # leaving the floor: 1/3 of the gap, tangent * dt / 3
[21.0, 0.106667]

Inside Blender this module is ``penwalk_blender.parse`` and its sibling
``penwalk_blender.keyframes`` is a copy of ``penwalk.export.keyframes`` put into the
add-on zip when it is built (``penwalk blender-addon``): the keyframe synthesis is that
module's, not repeated here.  Under pytest the same code imports
``penwalk.export.keyframes`` instead.

* ``load_footprints`` reads a ``*.footprints.json`` (format ``penwalk.footprints``,
  version 1; see ``penwalk.footprints``) and ``load_keyframes`` a ``*.keyframes.json``
  (format ``penwalk.keyframes``, version 1; see ``penwalk.export.keyframes_json``).
  Anything wrong raises ``ParseError`` with a one-line message naming the file and the
  field, which the operator shows with ``self.report({'ERROR'}, ...)``.
* ``world_footprints`` gives each footprint's world pose, optionally at another floor-plan
  scale (1 tablet mm = ``scale`` world mm, about the centre of the active area as in
  ``penwalk.world``).
* ``bezier_channels`` turns the cubic Hermite keys into Blender Bezier keyframes.  A
  Hermite segment from ``(t0, p0)`` with out-tangent ``m0`` to ``(t1, p1)`` with in-tangent
  ``m1`` (units per second, ``dt = t1 - t0``) is exactly the cubic Bezier with control
  points ``p0``, ``p0 + m0 dt / 3``, ``p1 - m1 dt / 3``, ``p1``; placing the handles at a
  third of the segment in time too makes the time parametrisation linear, so Blender's
  F-curve evaluates to the same curve.  Frames are ``start_frame + t * fps``; headings
  (degrees about +Z) become ``rotation_euler[2]`` in radians.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Any

try:  # inside penwalk_blender.zip: the copy vendored next to this file
    from . import keyframes as kf  # type: ignore[attr-defined]
except ImportError:  # inside the penwalk package
    from ..export import keyframes as kf

FOOTPRINTS_FORMAT = "penwalk.footprints"
KEYFRAMES_FORMAT = "penwalk.keyframes"
VERSION = 1
TRACK_NAMES: tuple[str, ...] = tuple(kf.TRACK_NAMES)
_num = kf.json_number  # the one finite-number check, shared with the keyframes reader
CHANNELS: tuple[tuple[str, int], ...] = (("location", 0), ("location", 1), ("location", 2), ("rotation_euler", 2))


class ParseError(ValueError):
    """A file the add-on cannot import; the message names the file and what is wrong."""


@dataclass(frozen=True)
class FootprintsFile:
    """A parsed footprints JSON.

    Attributes:
        name: the take's name (file name without ``.footprints.json``).
        footprints: one dict per footprint: ``foot``, ``start``, ``end``, ``x_mm``,
            ``y_mm``, ``slide``, ``index`` and ``world`` (``x``, ``y``, ``heading_deg``).
        scale: the take's floor-plan scale.
        fps: the take's frame rate.
        width_mm: tablet active-area width.
        height_mm: tablet active-area height.
    """

    name: str
    footprints: list[dict[str, Any]]
    scale: float
    fps: float
    width_mm: float
    height_mm: float


@dataclass(frozen=True)
class BezierPoint:
    """One Blender keyframe: ``co``, ``left`` and ``right`` handles as (frame, value)."""

    co: tuple[float, float]
    left: tuple[float, float]
    right: tuple[float, float]


def take_name(path: str | os.PathLike[str]) -> str:
    """The take name of a file: its base name without ``.footprints.json`` etc."""
    base = os.path.basename(os.fspath(path))
    for suffix in (".footprints.json", ".keyframes.json", ".json"):
        if base.endswith(suffix):
            return base[: -len(suffix)] or base
    return base


def _read_json(path: str | os.PathLike[str], fmt: str) -> tuple[dict[str, Any], str]:
    """The checked top-level object of a version-1 ``fmt`` file, and the file's name for messages."""
    where = os.path.basename(os.fspath(path))
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except OSError as exc:
        raise ParseError(f"{where}: cannot read ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise ParseError(f"{where}: not a text file ({exc.reason})") from exc
    except json.JSONDecodeError as exc:
        raise ParseError(f"{where}:{exc.lineno}: invalid JSON ({exc.msg})") from exc
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise ParseError(f'{where}: not a {fmt} file (its "format" must be {fmt!r})')
    if data.get("version") != VERSION:
        raise ParseError(f"{where}: unsupported version {data.get('version')!r} (this add-on reads {VERSION})")
    return data, where


def load_footprints(path: str | os.PathLike[str]) -> FootprintsFile:
    """Read and check a ``*.footprints.json``.

    Raises:
        ParseError: unreadable, not JSON, not a version-1 footprints file, or a bad field.
    """
    data, where = _read_json(path, FOOTPRINTS_FORMAT)
    try:
        tablet = data["tablet"]
        width, height = _num(tablet["width_mm"], "tablet.width_mm"), _num(tablet["height_mm"], "tablet.height_mm")
        scale = _num(data.get("scale", 25.0), "scale")
        fps = _num(data.get("fps", 30.0), "fps")
        prints = []
        for i, f in enumerate(data["footprints"]):
            what = f"footprints[{i}]"
            if not isinstance(f, dict):
                raise ValueError(f"{what} must be an object")
            if f.get("foot") not in ("left", "right"):
                raise ValueError(f"{what}.foot must be 'left' or 'right', not {f.get('foot')!r}")
            start, end = _num(f.get("start"), f"{what}.start"), _num(f.get("end"), f"{what}.end")
            if end < start:
                raise ValueError(f"{what}: end {end} is before start {start}")
            world = f.get("world")
            if not isinstance(world, dict):
                raise ValueError(f"{what}.world must be an object with x, y, heading_deg")
            prints.append(
                {
                    "index": i,
                    "foot": f["foot"],
                    "start": start,
                    "end": end,
                    "x_mm": _num(f.get("x_mm"), f"{what}.x_mm"),
                    "y_mm": _num(f.get("y_mm"), f"{what}.y_mm"),
                    "slide": bool(f.get("slide", False)),
                    "world": {
                        "x": _num(world.get("x"), f"{what}.world.x"),
                        "y": _num(world.get("y"), f"{what}.world.y"),
                        "heading_deg": _num(world.get("heading_deg"), f"{what}.world.heading_deg"),
                    },
                }
            )
    except KeyError as exc:
        raise ParseError(f"{where}: malformed footprints (missing field {exc})") from exc
    except (TypeError, ValueError) as exc:
        raise ParseError(f"{where}: malformed footprints ({exc})") from exc
    if not prints:
        raise ParseError(f"{where}: the take has no footprints")
    if not scale > 0:
        raise ParseError(f"{where}: scale must be positive, not {scale}")
    return FootprintsFile(take_name(path), prints, scale, fps, width, height)


def world_footprints(take: FootprintsFile, scale: float = 0.0) -> list[dict[str, Any]]:
    """The footprints with their world poses, at the take's scale or at ``scale`` (> 0).

    A different scale maps the tablet millimetres again, as ``penwalk.world`` does: X =
    (x_mm - width/2) * k, Y = (height/2 - y_mm) * k with k = scale / 1000 metres per mm.
    """
    if scale <= 0:
        return [dict(f) for f in take.footprints]
    k = scale / 1000.0
    out = []
    for f in take.footprints:
        g = dict(f)
        g["world"] = {
            "x": (f["x_mm"] - take.width_mm / 2) * k,
            "y": (take.height_mm / 2 - f["y_mm"]) * k,
            "heading_deg": f["world"]["heading_deg"],
        }
        out.append(g)
    return out


def synthesize_footprints(
    footprints: list[dict[str, Any]],
    *,
    lift_m: float = 0.08,
    pelvis_phase: float = 0.2,
    pelvis_weight: float = 0.5,
    pelvis_height_m: float = 0.9,
    fps: float = 30.0,
) -> Any:
    """The keyframes of ``penwalk.export.keyframes.synthesize`` for these footprints.

    Raises:
        ParseError: a parameter is out of range or a footprint is unusable.
    """
    try:
        params = kf.KeyframeParams(lift_m, pelvis_phase, pelvis_weight, pelvis_height_m, fps)
        return kf.synthesize(footprints, params)
    except ValueError as exc:
        raise ParseError(str(exc)) from exc


def load_keyframes(path: str | os.PathLike[str]) -> Any:
    """Read and check a ``*.keyframes.json`` into a ``keyframes.Animation``.

    Raises:
        ParseError: unreadable, not JSON, not a version-1 keyframes file, or a bad key.
    """
    data, where = _read_json(path, KEYFRAMES_FORMAT)
    try:
        if data.get("units") != "m" or data.get("up") != "Z":
            raise ValueError(f"units must be 'm' and up 'Z', not {data.get('units')!r} / {data.get('up')!r}")
        anim = kf.animation_from_json(data)
    except KeyError as exc:
        raise ParseError(f"{where}: malformed keyframes (missing field {exc})") from exc
    except (TypeError, ValueError) as exc:
        raise ParseError(f"{where}: malformed keyframes ({exc})") from exc
    if not any(t.keys for t in anim.tracks.values()):
        raise ParseError(f"{where}: the keyframes file has no keys")
    return anim


def _channel_keys(track: Any, channel: tuple[str, int]) -> list[tuple[float, float, float, float]]:
    """(time, value, in-tangent, out-tangent) per key of one channel, in Blender units."""
    path, i = channel
    if path == "location":
        return [(k.time_s, k.position[i], k.in_tangent[i], k.out_tangent[i]) for k in track.keys]
    r = math.pi / 180.0
    return [(k.time_s, k.heading_deg * r, k.heading_in_tangent * r, k.heading_out_tangent * r) for k in track.keys]


def hermite_to_bezier(
    keys: list[tuple[float, float, float, float]], *, fps: float, start_frame: float
) -> list[BezierPoint]:
    """Bezier keyframes for cubic Hermite keys ``(time_s, value, in_tangent, out_tangent)``.

    The outer handles (before the first key, after the last) point along the key's
    own tangent over a third of the neighbouring segment (one frame for a lone key);
    the F-curve's constant extrapolation makes them irrelevant to the values.
    """
    pts: list[BezierPoint] = []
    n = len(keys)
    for j, (t, v, m_in, m_out) in enumerate(keys):
        frame = start_frame + t * fps
        dt_before = t - keys[j - 1][0] if j > 0 else (keys[1][0] - t if n > 1 else 1.0 / fps)
        dt_after = keys[j + 1][0] - t if j + 1 < n else dt_before
        left = (frame - dt_before * fps / 3.0, v - m_in * dt_before / 3.0)
        right = (frame + dt_after * fps / 3.0, v + m_out * dt_after / 3.0)
        pts.append(BezierPoint((frame, v), left, right))
    return pts


def bezier_channels(
    anim: Any, *, fps: float, start_frame: float
) -> dict[str, dict[tuple[str, int], list[BezierPoint]]]:
    """Per track name, per (data path, index), the Bezier keyframes of an Animation."""
    out: dict[str, dict[tuple[str, int], list[BezierPoint]]] = {}
    for name in TRACK_NAMES:
        track = anim.tracks[name]
        out[name] = {
            ch: hermite_to_bezier(_channel_keys(track, ch), fps=fps, start_frame=start_frame) for ch in CHANNELS
        }
    return out


def frame_of(time_s: float, *, fps: float, start_frame: float) -> float:
    """The (fractional) Blender frame of a time in seconds."""
    return start_frame + time_s * fps
