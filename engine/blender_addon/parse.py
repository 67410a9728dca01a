"""File parsing and curve maths of the Blender add-on, free of bpy (runs under plain pytest).

>>> from penwalk.blender_addon.parse import bezier_channels, keyframes_beside, read_animation
>>> keyframes_beside("takes/walk.footprints.json")                    # the animation the import takes
'takes/walk.keyframes.json'
>>> anim = read_animation({"params": {"fps": 30}, "tracks": {"pelvis": {"keys": []}, "right_foot": {"keys": []},
...     "left_foot": {"keys": [{"t": 0, "position": [0, 0, 0], "heading_deg": 0, "out_tangent": [0, 0, 0.32]},
...                            {"t": 0.5, "position": [0, 0.6, 0], "heading_deg": 0}]}}})
>>> [p.co for p in bezier_channels(anim, fps=30, start_frame=1)["left_foot"][("location", 2)]]
[(1.0, 0.0), (16.0, 0.0)]

Inside Blender it is ``penwalk_blender.parse`` beside vendored copies of penwalk's readers
(``animation``, ``legs``, ``jsonfile``, ``errors``; no synthesis): docs/character.md, "The
Blender add-on".
"""

from __future__ import annotations

import math
import os
import shlex
from dataclasses import dataclass
from typing import Any

try:  # inside penwalk_blender.zip: the copies vendored next to this file
    from . import animation, jsonfile, legs  # type: ignore[attr-defined]  # the vendored copies exist only in the zip
except ImportError:  # inside the penwalk package
    from ..formats import jsonfile
    from ..motion import animation, legs

read_animation = animation.read_animation  # a keyframes JSON object's tracks, their params as a ParamsRecord

FOOTPRINTS_FORMAT = "penwalk.footprints"
KEYFRAMES_FORMAT = "penwalk.keyframes"
VERSION = 1
# Footstep times this far from the footprints' are theirs (both files round seconds to 6 decimals).
TIME_SLACK_S = 2e-6
# The versions read of each format: keyframes files of version 1 (no pitch: flat feet) and 2 (docs/keyframes.md).
READ_VERSIONS: dict[str, tuple[int, ...]] = {FOOTPRINTS_FORMAT: (1,), KEYFRAMES_FORMAT: (1, 2)}
TRACK_NAMES: tuple[str, ...] = tuple(animation.TRACK_NAMES)
# The heading is the Z Euler angle and a foot's pitch the X one: Blender's XYZ Euler is Rz Ry Rx, the heading
# after the pitch about the foot's own lateral axis, as in the glTF (docs/keyframes.md).
CHANNELS: tuple[tuple[str, int], ...] = (("location", 0), ("location", 1), ("location", 2), ("rotation_euler", 2),
                                         ("rotation_euler", 0))
PITCH = ("rotation_euler", 0)  # keyed only on a track that pitches (a rolling foot)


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
        params: the take's recorded parameters (the motion options it was recorded with).
    """

    name: str
    footprints: list[dict[str, Any]]
    scale: float
    fps: float
    width_mm: float
    height_mm: float
    params: dict[str, Any] | None = None


@dataclass(frozen=True)
class BezierPoint:
    """One Blender keyframe: ``co``, ``left`` and ``right`` handles as (frame, value)."""

    co: tuple[float, float]
    left: tuple[float, float]
    right: tuple[float, float]


# Longest data-block name the add-on makes: the 63 bytes Blender allowed before 5.0
# (MAX_ID_NAME 66 minus the 2-byte type code and the NUL, DNA_ID.h), so no version cuts
# a name.  The take's name leaves room for the longest suffix, " right_foot".
MAX_ID_NAME_BYTES = 63
MAX_TAKE_NAME_BYTES = MAX_ID_NAME_BYTES - len(" right_foot")


def blender_name(text: str, limit: int = MAX_TAKE_NAME_BYTES) -> str:
    r"""``text`` made a safe part of a Blender data-block name.

    Characters that are not printable (line breaks, controls, NUL - which would cut the
    name in Blender's C strings) become ``_``; the result is cut to ``limit`` UTF-8 bytes
    on a character boundary, so "<name> right_foot" keeps its suffix.

    >>> blender_name('walk\nDOSCommand "calc"\x00'), len(blender_name("é" * 100).encode())
    ('walk_DOSCommand "calc"_', 52)
    """
    safe = "".join(c if c.isprintable() else "_" for c in text)
    return safe.encode("utf-8")[:limit].decode("utf-8", "ignore") or "take"


def _stem(base: str) -> str:
    """A take file's name without ``.footprints.json``, ``.keyframes.json`` or ``.json`` (the take's stem)."""
    for suffix in (".footprints.json", ".keyframes.json", ".json"):
        if base.lower().endswith(suffix) and len(base) > len(suffix):
            return base[: -len(suffix)]
    return base


def take_name(path: str | os.PathLike[str]) -> str:
    """The take name of a file: its base name without ``.footprints.json`` etc.

    Made a safe Blender name part by ``blender_name``.
    """
    return blender_name(_stem(os.path.basename(os.fspath(path))))


def keyframes_beside(footprints_path: str | os.PathLike[str]) -> str:
    """``TAKE.keyframes.json`` beside ``TAKE.footprints.json``: where ``penwalk export`` writes it by default."""
    folder, base = os.path.split(os.fspath(footprints_path))
    return os.path.join(folder, _stem(base) + ".keyframes.json")


def missing_keyframes(footprints_path: str | os.PathLike[str], count: int) -> str:
    """The report of a footprints import without its keyframes: what is missing and the command that makes it."""
    footprints, keyframes = (shlex.quote(jsonfile.one_line(p, 300))
                             for p in (os.fspath(footprints_path), keyframes_beside(footprints_path)))  # fmt: skip
    name = jsonfile.one_line(os.path.basename(keyframes_beside(footprints_path)))
    return (f"penwalk: imported the {count} footprint markers only: {name} is not beside them; for the animation "
            f"run: penwalk export {footprints} --keyframes {keyframes}")  # fmt: skip


def footprints_differ(take: FootprintsFile, anim: Any) -> str | None:
    """How a keyframes file's footsteps differ from the footprints beside it (edits applied, a newer take); None: not.

    A file without ``footsteps`` (full-frame, older ones) is not compared.
    """
    steps = [(f.get("start"), f.get("foot"), f.get("end")) for f in anim.footsteps]
    if not steps:
        return None
    if len(steps) != len(take.footprints):
        return f"{len(steps)} footsteps for {len(take.footprints)} footprints"
    if not all(isinstance(start, float) and isinstance(end, float) for start, _, end in steps):
        return "footsteps without their times"
    prints = sorted(take.footprints, key=lambda f: (f["start"], f["foot"]))
    steps.sort(key=lambda s: (s[0], str(s[1])))
    for i, ((start, foot, end), f) in enumerate(zip(steps, prints, strict=True)):
        if foot != f["foot"] or abs(start - f["start"]) > TIME_SLACK_S or abs(end - f["end"]) > TIME_SLACK_S:
            return f"footstep {i} is not footprint {f['index']} ({f['foot']} {f['start']:g}-{f['end']:g} s)"
    return None


def _read_json(path: str | os.PathLike[str], fmt: str) -> tuple[dict[str, Any], str]:
    """The checked top-level object of a ``fmt`` file of a version it reads, and the file's name for messages."""
    where = jsonfile.one_line(os.path.basename(os.fspath(path)))
    try:
        data = jsonfile.read_json(path, where)
    except ValueError as exc:  # penwalk's TakeFormatError, one line naming the file and field
        raise ParseError(str(exc)) from exc
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise ParseError(f'{where}: not a {fmt} file (its "format" must be {fmt!r})')
    version = data.get("version")
    readable = READ_VERSIONS[fmt]
    if isinstance(version, bool) or version not in readable:
        shown = jsonfile.one_line(repr(version), 40)
        raise ParseError(f"{where}: unsupported version {shown} (this add-on reads {' and '.join(map(str, readable))})")
    return data, where


def load_footprints(path: str | os.PathLike[str]) -> FootprintsFile:
    """Read and check a ``*.footprints.json``.

    Raises:
        ParseError: unreadable, not JSON, not a version-1 footprints file, or a bad field.
    """
    data, where = _read_json(path, FOOTPRINTS_FORMAT)
    lim = jsonfile
    try:
        top = jsonfile.Fields(data, where)
        tablet = top.object("tablet")
        width = tablet.number("width_mm", lo=0, hi=lim.MAX_TABLET_MM, above=True)
        height = tablet.number("height_mm", lo=0, hi=lim.MAX_TABLET_MM, above=True)
        scale = top.number("scale", lo=0, hi=lim.MAX_SCALE, above=True, default=25.0)
        fps = top.number("fps", lo=0, hi=lim.MAX_FPS, above=True, default=30.0)
        params = top.scalars("params", default={})
        prints = []
        for i, f in enumerate(top.objects("footprints")):
            foot = f.text("foot", choices=("left", "right"))
            start = f.number("start", lo=-lim.MAX_SECONDS, hi=lim.MAX_SECONDS)
            end = f.number("end", lo=-lim.MAX_SECONDS, hi=lim.MAX_SECONDS)
            if end < start:
                raise ParseError(f"{where}: footprints[{i}]: end {end} is before start {start}")
            world = f.object("world")
            prints.append(
                {
                    "index": i,
                    "foot": foot,
                    "start": start,
                    "end": end,
                    "x_mm": f.number("x_mm", lo=-lim.MAX_POSITION_MM, hi=lim.MAX_POSITION_MM),
                    "y_mm": f.number("y_mm", lo=-lim.MAX_POSITION_MM, hi=lim.MAX_POSITION_MM),
                    "slide": f.boolean("slide", default=False),
                    "jump": f.boolean("jump", default=False),
                    "pressure_peak": None if f.obj.get("pressure_peak") is None
                    else f.number("pressure_peak", lo=0, hi=1),
                    "world": {
                        "x": world.number("x", lo=-lim.MAX_WORLD_M, hi=lim.MAX_WORLD_M),
                        "y": world.number("y", lo=-lim.MAX_WORLD_M, hi=lim.MAX_WORLD_M),
                        "heading_deg": world.number("heading_deg", lo=-lim.MAX_DEGREES, hi=lim.MAX_DEGREES),
                    },
                }
            )
    except ParseError:
        raise
    except ValueError as exc:  # TakeFormatError from the field checks: file, field, reason
        raise ParseError(str(exc)) from exc
    if not prints:
        raise ParseError(f"{where}: the take has no footprints")
    return FootprintsFile(take_name(path), prints, scale, fps, width, height, params)


def scene_frame_rate(fps: float) -> tuple[int, float]:
    """Blender's ``(render.fps, render.fps_base)`` for a frame rate: ``fps / fps_base`` is it.

    >>> scene_frame_rate(25.0), scene_frame_rate(29.97)
    ((25, 1.0), (30, 1.001001001001001))
    """
    whole = max(1, round(fps))
    return whole, whole / fps


def unreachable_frames(anim: Any, model: Any, *, fps: float, start_frame: float,
                       tolerance_m: float = 1e-4) -> list[int]:  # fmt: skip
    """The whole frames at which a leg of ``model`` (``legs.LegModel``) cannot reach its foot.

    The hips are the leg model's (``penwalk.motion.legs.hip_positions``) on the pelvis
    track; a frame is listed when either hip is farther than ``model.reach_m``
    (+ ``tolerance_m``) from its foot target.
    """
    tracks = anim.tracks
    if not all(tracks[n].keys for n in TRACK_NAMES):
        return []
    first = math.ceil(frame_of(anim.start_s, fps=fps, start_frame=start_frame))
    last = math.floor(frame_of(anim.end_s, fps=fps, start_frame=start_frame))
    out = []
    for frame in range(first, last + 1):
        t = (frame - start_frame) / fps
        x, y, z, h = animation.evaluate(tracks["pelvis"], t)
        hips = legs.hip_positions((x, y, z), h, model)
        for hip, name in zip(hips, ("left_foot", "right_foot"), strict=True):
            if legs.hip_to_foot(hip, animation.evaluate(tracks[name], t)[:3]) > model.reach_m + tolerance_m:
                out.append(frame)
                break
    return out


def frame_list(frames: list[int], limit: int = 8) -> str:
    """Frames for a report: ``12-14, 30, 41`` (runs joined), at most ``limit`` items then ``...``.

    >>> frame_list([12, 13, 14, 30, 41])
    '12-14, 30, 41'
    """
    runs: list[list[int]] = []
    for f in frames:
        if runs and f == runs[-1][1] + 1:
            runs[-1][1] = f
        else:
            runs.append([f, f])
    items = [f"{a}-{b}" if b > a else str(a) for a, b in runs]
    return ", ".join(items[:limit]) + (", ..." if len(items) > limit else "")


def load_keyframes(path: str | os.PathLike[str]) -> Any:
    """Read and check a ``*.keyframes.json`` into an ``animation.Animation`` (its params a ``ParamsRecord``).

    Raises:
        ParseError: unreadable, not JSON, not a version-1 keyframes file, or a bad key.
    """
    data, where = _read_json(path, KEYFRAMES_FORMAT)
    try:
        jsonfile.check_keyframes(data, where)
    except ValueError as exc:
        raise ParseError(str(exc)) from exc
    try:
        if data.get("units") != "m" or data.get("up") != "Z":
            raise ValueError(f"units must be 'm' and up 'Z', not {data.get('units')!r} / {data.get('up')!r}")
        anim = read_animation(data)
    except KeyError as exc:
        raise ParseError(f"{where}: malformed keyframes (missing field {exc})") from exc
    except (TypeError, ValueError) as exc:
        raise ParseError(f"{where}: malformed keyframes ({jsonfile.one_line(str(exc))})") from exc
    if not any(t.keys for t in anim.tracks.values()):
        raise ParseError(f"{where}: the keyframes file has no keys")
    return anim


def _channel_keys(track: Any, channel: tuple[str, int]) -> list[tuple[float, float, float, float]]:
    """(time, value, in-tangent, out-tangent) per key of one channel, in Blender units."""
    path, i = channel
    if path == "location":
        return [(k.time_s, k.position[i], k.in_tangent[i], k.out_tangent[i]) for k in track.keys]
    r = math.pi / 180.0
    if i == 0:  # a foot's pitch (0 on the pelvis and on version-1 files)
        return [(k.time_s, k.pitch_deg * r, k.pitch_in_tangent * r, k.pitch_out_tangent * r) for k in track.keys]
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
            if ch != PITCH or any(k.pitch_deg or k.pitch_in_tangent or k.pitch_out_tangent for k in track.keys)
        }
    return out


def frame_of(time_s: float, *, fps: float, start_frame: float) -> float:
    """The (fractional) Blender frame of a time in seconds."""
    return start_frame + time_s * fps
