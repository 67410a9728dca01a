"""glTF 2.0 export of the synthesised keyframes: .gltf (embedded or side-car .bin) and .glb.

>>> import json, os, tempfile
>>> from penwalk.motion.keyframes import synthesize
>>> from penwalk.export.gltf import write_gltf
>>> anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.5, "x": 0.0, "y": 0.0, "heading_deg": 0.0},
...                    {"foot": "left", "start": 1.0, "end": 1.5, "x": 0.0, "y": 0.6, "heading_deg": 30.0}])
>>> folder = tempfile.mkdtemp()
>>> [os.path.basename(p) for p in write_gltf(anim, os.path.join(folder, "walk.gltf"), separate_buffer=True)]
['walk.bin', 'walk.gltf']
>>> doc = json.load(open(os.path.join(folder, "walk.gltf")))
>>> [n["name"] for n in doc["nodes"]], doc["animations"][0]["samplers"][0]["interpolation"]
(['left_foot', 'right_foot', 'pelvis'], 'LINEAR')

What is written (nodes, LINEAR channels of the fewest keys within ``keyfit.POSE_TOLERANCE``, axes,
the skinned figure): docs/keyframes.md, "glTF 2.0".
"""

from __future__ import annotations

import base64
import math
import os
import struct
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any, Final, NamedTuple, cast
from urllib.parse import quote

import numpy as np

from ..formats.jsonfile import dumps_json
from ..motion.ik import sample_pitch
from ..motion.keyfit import POSE_TOLERANCE, fit_cubic_chords
from ..motion.keyframes import TRACK_NAMES, Animation, KeyColumns, Track, hermite, track_columns
from ..run.fileio import atomic_open, atomic_write_bytes, atomic_write_text
from . import figure_keys
from . import rig as rig_model
from . import skeleton as sk
from .rig import LegModel

GENERATOR: Final = "penwalk glTF exporter"
# Frames of the figure posed at a time (``_baked_pose``): memory, not results.
BAKE_FRAMES: Final = 4096

_FLOAT: Final = 5126  # GL_FLOAT, the only component type glTF allows for animation input (spec 3.11)
FLOAT32_MAX: Final = 3.4028234663852886e38  # largest finite IEEE 754 binary32 (glTF stores float32, spec 3.6)
_GLB_MAGIC: Final = 0x46546C67  # "glTF", GLB header (spec section 4.4)
_GLB_JSON: Final = 0x4E4F534A  # "JSON" chunk
_GLB_BIN: Final = 0x004E4942  # "BIN\0" chunk


def world_to_gltf(v: Sequence[float]) -> tuple[float, float, float]:
    """A Z-up world vector (X, Y, Z) as a Y-up glTF vector (X, Z, -Y).

    >>> world_to_gltf((1.0, 2.0, 3.0))
    (1.0, 3.0, -2.0)
    """
    return (v[0], v[2], -v[1])


def heading_quaternion(heading_deg: float) -> tuple[float, float, float, float]:
    """The glTF rotation (x, y, z, w) of a heading about world Z (= glTF +Y).

    >>> [round(c, 6) for c in heading_quaternion(90.0)]
    [0.0, 0.707107, 0.0, 0.707107]
    """
    half = math.radians(heading_deg) / 2
    return (0.0, math.sin(half), 0.0, math.cos(half))


def quaternion_heading(q: Sequence[float]) -> float:
    """The heading in degrees of a (normalised or not) quaternion about glTF +Y."""
    return math.degrees(2 * math.atan2(q[1], q[3]))


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _world_to_gltf_rows(v: np.ndarray) -> np.ndarray:
    """``world_to_gltf`` on rows of world vectors: (X, Y, Z) -> (X, Z, -Y)."""
    return np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1)


# Rows ``_Buffer.add`` converts to float32 at once: memory, not results.
_ADD_ROWS: Final = 1 << 16


def _pitch_columns(track: Track) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """A foot track's pitch (degrees), its in and out rates per key; None when every key is flat (0)."""
    keys = track.keys
    if isinstance(keys, KeyColumns):  # a foot's arrays hold their pitch; the pelvis's none
        if keys.pitch is None or not keys.pitch.any():
            return None
        return keys.pitch[:, 0].copy(), keys.pitch[:, 1].copy(), keys.pitch[:, 2].copy()
    if not any(k.pitch_deg or k.pitch_in_tangent or k.pitch_out_tangent for k in keys):
        return None
    return tuple(np.array([getattr(k, f) for k in keys], dtype=np.float64)
                 for f in ("pitch_deg", "pitch_in_tangent", "pitch_out_tangent"))  # type: ignore[return-value]


def pitched_quaternion(heading_deg: Any, pitch_deg: Any) -> tuple[Any, Any, Any, Any]:
    """The glTF rotation (x, y, z, w) of a foot: its heading about glTF +Y, then its pitch about its own +X.

    ``q_y(h) q_x(p)``; toes up is a positive pitch (the toes, glTF -Z at rest, turn toward +Y).
    Floats or arrays.

    >>> [round(float(c), 6) for c in pitched_quaternion(0.0, 90.0)]
    [0.707107, 0.0, -0.0, 0.707107]
    """
    sy, cy = np.sin(np.radians(heading_deg) / 2), np.cos(np.radians(heading_deg) / 2)
    sx, cx = np.sin(np.radians(pitch_deg) / 2), np.cos(np.radians(pitch_deg) / 2)
    return (cy * sx, cx * sy, -sy * sx, cy * cx)


def _half_heading(heading_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sine and cosine of half of each heading: ``heading_quaternion``'s operations on an array."""
    half = heading_deg * (math.pi / 180) / 2  # math.radians: x * (pi / 180)
    return np.sin(half), np.cos(half)


class _SpooledBytes:
    """Bytes appended (``+=``, ``len`` as a bytearray's) to an anonymous temporary file, not kept in memory.

    A long take's .glb buffer is tens of megabytes: ``write_gltf`` spools it here as
    each accessor is made, then copies it into the file a block at a time.
    """

    def __init__(self, file: IO[bytes]) -> None:
        self._file = file
        self._size = 0

    def __iadd__(self, data: Any) -> _SpooledBytes:
        view = memoryview(data)
        self._file.write(view)
        self._size += view.nbytes
        return self

    def __len__(self) -> int:
        return self._size

    def copy_to(self, write: Callable[[bytes], Any], block: int = 1 << 20) -> None:
        """Give every byte to ``write``, ``block`` bytes at a time."""
        self._file.flush()
        self._file.seek(0)
        while chunk := self._file.read(block):
            write(chunk)


class _Buffer:
    """Accumulates float32 accessors in one buffer, one bufferView each (in memory, or spooled)."""

    def __init__(self, data: bytearray | _SpooledBytes | None = None) -> None:
        # A bytearray or a _SpooledBytes: the same ``+=`` and ``len`` (Any: mypy takes ``+=`` on a union for ``+``).
        self.data: Any = bytearray() if data is None else data
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def align(self) -> None:
        """Pad the buffer to a 4-byte boundary, where every accessor and vertex attribute starts (spec 3.6.2.4)."""
        self.data += b"\0" * (-len(self.data) % 4)

    def add(self, rows: Sequence[Sequence[float]] | Sequence[float] | np.ndarray | Iterator[np.ndarray], kind: str,
            what: str, bounds: bool = False) -> int:  # fmt: skip
        """One float32 accessor of ``rows`` (an iterator: blocks of rows, ``_add_blocks``); its index."""
        if isinstance(rows, Iterator):
            return self._add_blocks(rows, kind, what)
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[kind]
        values = np.asarray(rows, dtype=np.float64).reshape(-1, width)
        # Checked, then converted and appended, ``_ADD_ROWS`` rows at a time: a long take's
        # pelvis rows are tens of megabytes, and whole-array temporaries would double them.
        pieces = [slice(start, start + _ADD_ROWS) for start in range(0, len(values), _ADD_ROWS)]
        for part in pieces:
            finite = np.abs(values[part]) <= FLOAT32_MAX  # also false for NaN
            if not finite.all():
                bad = part.start + int(np.argmin(finite.all(axis=1)))
                shown = values[bad, 0].item() if kind == "SCALAR" else tuple(values[bad].tolist())
                raise ValueError(f"glTF export: {what}: element {bad} is not a finite float32 ({shown!r})")
        self.views.append({"buffer": 0, "byteOffset": len(self.data), "byteLength": values.size * 4})
        accessor: dict[str, Any] = {
            "bufferView": len(self.views) - 1,
            "componentType": _FLOAT,
            "count": len(values),
            "type": kind,
        }
        if bounds:  # required on animation inputs; must equal the stored float32 values (key times: small)
            stored = values.astype("<f4")  # round to nearest, as struct's "<f" does
            self.data += stored.data  # appended without a bytes copy
            accessor["min"] = stored.min(axis=0).tolist()
            accessor["max"] = stored.max(axis=0).tolist()
        else:
            for part in pieces:
                self.data += values[part].astype("<f4").data
        self.accessors.append(accessor)
        return len(self.accessors) - 1

    def _add_blocks(self, pieces: Iterator[np.ndarray], kind: str, what: str) -> int:
        """``add`` of the rows of ``pieces`` one after the other, never all of them at once (no bounds).

        A piece that is not finite float32 fails as ``add`` would (naming the element);
        the buffer is then part-filled, and the export it was for is abandoned.
        """
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[kind]
        view: dict[str, Any] = {"buffer": 0, "byteOffset": len(self.data), "byteLength": 0}
        count = 0
        for piece in pieces:
            values = np.asarray(piece, dtype=np.float64).reshape(-1, width)
            with np.errstate(over="ignore"):  # a value beyond float32 becomes infinite, and is refused below
                stored = values.astype("<f4")
            # Within float32's finite range at once from the stored floats' extremes (NaN compares false);
            # one at the range's ends may be a rounded larger one, so then the float64 values decide.
            if stored.size and not (-FLOAT32_MAX < stored.min() and stored.max() < FLOAT32_MAX):
                finite = np.abs(values) <= FLOAT32_MAX  # also false for NaN
                if not finite.all():
                    bad = int(np.argmin(finite.all(axis=1)))
                    shown = values[bad, 0].item() if kind == "SCALAR" else tuple(values[bad].tolist())
                    raise ValueError(f"glTF export: {what}: element {count + bad} is not a finite float32 ({shown!r})")
            self.data += stored.data
            count += len(values)
        view["byteLength"] = count * width * 4
        self.views.append(view)
        self.accessors.append({"bufferView": len(self.views) - 1, "componentType": _FLOAT, "count": count,
                               "type": kind})  # fmt: skip
        return len(self.accessors) - 1


def _check_times(name: str, path: str, times: Sequence[float] | np.ndarray) -> None:
    values = np.asarray(times, dtype=np.float64)
    bad = ~(np.abs(values) <= FLOAT32_MAX)
    if bad.any():
        first_bad = values[int(np.argmax(bad))].item()
        raise ValueError(f"glTF export: track {name!r} has a key time that is not a finite float32 ({first_bad!r})")
    stored = values.astype(np.float32)
    if len(stored) and stored[0] < 0:
        first = values[0].item()
        raise ValueError(f"glTF export: track {name!r} has a key at {first} s; glTF times cannot be negative")
    same = ~(stored[1:] > stored[:-1])
    if same.any():
        i = int(np.argmax(same))
        raise ValueError(
            f"glTF export: track {name!r} {path} keys at {values[i].item()!r} s and {values[i + 1].item()!r} s "
            "are the same time in float32; glTF needs strictly increasing key times"
        )


# Samples per frame the LINEAR keys are chosen among (``linear_keys``), and at most per key interval.
LINEAR_SAMPLES_PER_FRAME: Final = 8
_LINEAR_MOST: Final = 512
# The most a heading turns from one LINEAR rotation key to the next: players blend quaternion
# components and normalise (Blender), or slerp (spec appendix C); 10 degrees apart the two differ
# by less than 0.01 degree, so the keys, fitted to the heading, hold for either.
MAX_LINEAR_TURN_DEG: Final = 10.0
# The fewest float32 steps (at the interval's end) between two samples: their times stay apart in the file.
_F32_STEPS_APART: Final = 3
# Key intervals fitted at once (``_LinearFit.of``): memory, not results.
_FIT_PIECES: Final = 1 << 15
# Kept samples evaluated at once (``_LinearFit.values``): memory, not results.
_LINEAR_ROWS: Final = 1 << 13


def linear_keys(track: Track, fps: float, path: str = "") -> Track:
    """The track as the fewest LINEAR keys that follow its curve within ``keyfit.POSE_TOLERANCE``.

    ``path``: ``translation`` fits the position alone, ``rotation`` the angles alone (each
    sampler its own keys: a heading turns far less often than a foot moves); ``""`` both.

    The keys are chosen among samples ``LINEAR_SAMPLES_PER_FRAME`` times per frame within each
    key interval (a still interval, equal ends and no tangents, not at all; a long one at most
    ``_LINEAR_MOST`` times), every key of the track kept (its kinks: a touch-down, a
    lift-off), by ``keyfit.fit_cubic_chords`` on each interval's cubic (docs/keyframes.md,
    "glTF 2.0").  The keys carry values only (no tangents): a sampler's LINEAR rows.
    """
    fit = _linear_fit(track, fps, path)
    if fit is None:  # one key (or none): the track as it is
        c = _with_pitch(track)
        return Track(track.name, KeyColumns(c, np.full(len(c.times), -1, dtype=np.int64)))
    times, values = fit.times(), np.vstack(list(fit.values()))
    zero = np.zeros(values.shape)  # no tangents
    return Track(track.name, KeyColumns(type(fit.columns)(times, values, zero, zero),
                                        np.full(len(times), -1, dtype=np.int64)))  # fmt: skip


def _linear_rows(track: Track, fps: float, path: str) -> tuple[np.ndarray, Iterator[np.ndarray]]:
    """``linear_keys``' key times and the sampler's rows (``_sampled_rows``' of them), the rows a block at a time.

    What ``_add_sampler`` writes: a long take's keys are never all made at once.
    """
    fit = _linear_fit(track, fps, path)
    if fit is None:  # one key: its own row (a rolling foot's pitch too)
        c = _with_pitch(track)
        return c.times, iter([_rows(c.values, path)])
    columns = _path_columns(path)
    return fit.times(), (_path_rows(values, path) for values in fit.values(columns, whole=False))


def _path_columns(path: str) -> slice:
    """The columns (x, y, z, heading[, pitch]) a sampler of ``path`` holds; ``""``: all of them."""
    return slice(None) if not path else slice(0, 3) if path == "translation" else slice(3, None)


def _linear_fit(track: Track, fps: float, path: str) -> _LinearFit | None:
    """``linear_keys``' fit: which samples of which key intervals are kept (None: fewer than two keys)."""
    c = _with_pitch(track)
    n_keys = len(c.times)
    width = c.values.shape[1]
    if n_keys < 2:
        return None
    tolerance = np.array([*POSE_TOLERANCE[:3], *([POSE_TOLERANCE[3]] * (width - 3))])  # positions, then angles
    turn = np.array([math.inf] * 3 + [MAX_LINEAR_TURN_DEG] * (width - 3))
    fitted = np.arange(width)[_path_columns(path)]  # the others are another sampler's, fitted there
    with np.errstate(all="ignore"):  # a non-finite key is refused, naming it, when the buffer is packed
        return _LinearFit.of(c, fps, fitted, tolerance[fitted], turn[fitted])


def _with_pitch(track: Track) -> Any:
    """``track_columns``, with a rolling foot's pitch as a fifth column (x, y, z, heading, pitch)."""
    c = track_columns(track)
    pitch = _pitch_columns(track)
    if pitch is None:
        return c
    value, rate_in, rate_out = (p.reshape(-1, 1) for p in pitch)
    return type(c)(c.times, np.hstack([c.values, value]), np.hstack([c.in_tangents, rate_in]),
                   np.hstack([c.out_tangents, rate_out]))  # fmt: skip


class _LinearFit(NamedTuple):
    """The samples ``linear_keys`` keeps: key k is sample ``j[k]`` of key interval ``piece[k]``."""

    columns: Any  # the track's columns (``_with_pitch``)
    piece: np.ndarray
    j: np.ndarray
    counts: np.ndarray  # samples per key interval
    dt: np.ndarray

    @classmethod
    def of(cls, c: Any, fps: float, fitted: np.ndarray, tolerance: np.ndarray, turn: np.ndarray) -> _LinearFit:
        """The fit of the columns ``fitted`` of the track's columns ``c``."""
        t = c.times
        a = np.arange(len(t) - 1)
        b = a + 1
        dt = t[b] - t[a]
        still = ((c.values[a] == c.values[b]).all(axis=1) & (c.out_tangents[a] == 0).all(axis=1)
                 & (c.in_tangents[b] == 0).all(axis=1))  # fmt: skip
        count = np.where(still, 1, np.clip(np.ceil(dt * fps * LINEAR_SAMPLES_PER_FRAME), 1, _LINEAR_MOST))
        # Samples (and so keys) stay distinct float32 times: a few float32 steps apart, far into a long take.
        fewest = np.floor(dt / (_F32_STEPS_APART * np.spacing(np.abs(t[b]).astype(np.float32)).astype(np.float64)))
        count = np.clip(np.minimum(count, fewest), 1, None)
        count = np.where(np.isfinite(count), count, 1).astype(np.int64)
        # Each interval's Hermite as a cubic in s (hermite's polynomial; tangents per second, scaled by dt),
        # fitted ``_FIT_PIECES`` intervals at a time (each interval's fit is its own): a long take's
        # cubics and the fit's temporaries for every interval at once are tens of MB.
        kept: list[tuple[np.ndarray, np.ndarray]] = []
        for start in range(0, len(a), _FIT_PIECES):
            ia, ib = a[start:start + _FIT_PIECES], b[start:start + _FIT_PIECES]
            h = dt[ia][:, None]
            p0, p1 = c.values[ia][:, fitted], c.values[ib][:, fitted]
            m0, m1 = c.out_tangents[ia][:, fitted] * h, c.in_tangents[ib][:, fitted] * h
            cubics = np.stack([p0, m0, 3 * (p1 - p0) - 2 * m0 - m1, 2 * (p0 - p1) + m0 + m1], axis=1)
            piece, j = fit_cubic_chords(cubics, count[ia], tolerance, max_step=turn)
            kept.append((piece + start, j))
        piece = np.concatenate([np.empty(0, dtype=np.int64), *(p for p, _ in kept)])
        j = np.concatenate([np.empty(0, dtype=np.int64), *(j for _, j in kept)])
        return cls(c, piece, j, count, dt)

    def times(self) -> np.ndarray:
        """The kept samples' times, and the last key's."""
        t = self.columns.times
        out = np.empty(len(self.piece) + 1)
        out[-1] = t[-1]
        for start in range(0, len(self.piece), _LINEAR_ROWS):  # the temporaries a block at a time (memory)
            piece, j = self.piece[start:start + _LINEAR_ROWS], self.j[start:start + _LINEAR_ROWS]
            with np.errstate(all="ignore"):  # a non-finite time is refused, naming it, by ``_check_times``
                inner = t[piece] + (j / self.counts[piece]) * self.dt[piece]
            out[start:start + len(piece)] = np.where(j == 0, t[piece], inner)
        return out

    def values(self, columns: slice = slice(None), whole: bool = True) -> Iterator[np.ndarray]:
        """The kept samples' values (a key's own exactly), ``_LINEAR_ROWS`` at a time; the last key's.

        ``columns``: those evaluated (a sampler's own, ``_path_columns``); the others hold the
        key interval's first key's values, or are left out (not ``whole``).
        """
        c, curve = self.columns, cast(Callable[..., np.ndarray], hermite)
        for start in range(0, len(self.piece), _LINEAR_ROWS):
            at, j = self.piece[start:start + _LINEAR_ROWS], self.j[start:start + _LINEAR_ROWS]
            s = (j / self.counts[at])[:, None]
            first = c.values[at, columns]
            with np.errstate(all="ignore"):  # a non-finite key is refused, naming it, when the buffer is packed
                inner = curve(first, c.out_tangents[at, columns], c.values[at + 1, columns],
                              c.in_tangents[at + 1, columns], self.dt[at][:, None], s)  # fmt: skip
            mine = np.where(j[:, None] == 0, first, inner)
            if whole:
                out = c.values[at]
                out[:, columns] = mine
                yield out
            else:
                yield mine
        yield c.values[-1:] if whole else c.values[-1:, columns]


def _sampled_rows(track: Track, path: str) -> tuple[np.ndarray, np.ndarray]:
    """Key times and values only (LINEAR samplers of a sampled animation).

    From the track's arrays (``track_columns``: the very floats of its keys), not one
    ``Key`` at a time: a full-frame track has a key per frame.  ``world_to_gltf`` and
    ``heading_quaternion`` on arrays, the same operations (``_rotation_rows``).
    """
    columns = track_columns(track)
    return columns.times, _rows(columns.values, path)


def _rows(values: np.ndarray, path: str) -> np.ndarray:
    """A sampler's rows of keys' values (x, y, z, heading[, pitch]): glTF translations, or rotation quaternions."""
    return _path_rows(values[:, _path_columns(path)], path)


def _path_rows(values: np.ndarray, path: str) -> np.ndarray:
    """``_rows`` of a sampler's own columns of the values (``_path_columns``: x, y, z, or heading[, pitch])."""
    if path == "translation":
        return _world_to_gltf_rows(values)
    if values.shape[1] > 1:  # a rolling foot: heading, then pitch (``pitched_quaternion``)
        return np.column_stack(pitched_quaternion(values[:, 0], values[:, 1]))
    rows = np.zeros((len(values), 4))  # x and z stay 0
    rows[:, 1], rows[:, 3] = _half_heading(values[:, 0])
    return rows


def build_gltf(
    anim: Animation, *, buffer_uri: str | None = None, sampled: bool = False, rig: LegModel | sk.Figure | None = None
) -> tuple[dict[str, Any], bytes]:
    """The glTF JSON document and its binary buffer for an animation.

    Args:
        anim: the synthesised keyframes.
        buffer_uri: the buffer's ``uri`` (a data URI or a side-car file name);
            None leaves it out, as a GLB's buffer requires (spec section 4.4).
        sampled: one key per frame (full-frame mode, ``--bake``): LINEAR samplers of the
            keys themselves, instead of the fewest LINEAR keys that follow the curves (``linear_keys``).
        rig: also the skinned humanoid with these legs, or of this figure
            (``add_rig``); None: the three target nodes only.

    Returns:
        (document, buffer bytes).

    Raises:
        ValueError: the animation has no keys, a key time is negative, or two key
            times collapse to one float32 value.
    """
    doc, buf = _build(anim, buffer_uri=buffer_uri, sampled=sampled, rig=rig)
    return doc, bytes(cast(bytearray, buf.data))


def _build(anim: Animation, *, buffer_uri: str | None, sampled: bool, rig: LegModel | sk.Figure | None,
           data: _SpooledBytes | None = None) -> tuple[dict[str, Any], _Buffer]:  # fmt: skip
    """``build_gltf``'s document and its buffer (in memory, or into ``data``: ``write_gltf``'s .glb)."""
    if not any(anim.tracks[name].keys for name in TRACK_NAMES):
        raise ValueError("glTF export: the take has no footprints, so there is nothing to animate")
    buf = _Buffer(data)
    nodes: list[dict[str, Any]] = []
    samplers: list[dict[str, Any]] = []
    channels: list[dict[str, Any]] = []
    for name in TRACK_NAMES:
        track = anim.tracks[name]
        node: dict[str, Any] = {"name": name}
        if track.keys:
            first = track.keys[0]
            node["translation"] = list(world_to_gltf(first.position))
            rest = heading_quaternion(first.heading_deg) if not first.pitch_deg else pitched_quaternion(
                first.heading_deg, first.pitch_deg)  # fmt: skip
            node["rotation"] = [float(c) for c in rest]
        nodes.append(node)
        if not track.keys:
            continue
        times = None  # a sampled track's key times' accessor, shared by the node's two samplers
        for path in ("translation", "rotation"):
            sampler = _add_sampler(buf, name, track, path, times, None if sampled else anim.params.fps)
            times = sampler["input"] if sampled else None
            samplers.append(sampler)
            channels.append({"sampler": len(samplers) - 1, "target": {"node": len(nodes) - 1, "path": path}})
    buffer: dict[str, Any] = {"byteLength": len(buf.data)}
    if buffer_uri is not None:
        buffer["uri"] = buffer_uri
    doc: dict[str, Any] = {
        "asset": {
            "version": "2.0",
            "generator": GENERATOR,
            "extras": {
                "penwalk": {
                    "params": anim.params.to_json(),
                    "pelvis_mode": anim.params.pelvis_mode,  # which pelvis rule made the pelvis curve
                    "pauses": [p.to_json() for p in anim.pauses],
                    "footsteps": [dict(f) for f in anim.footsteps],  # pressure, pelvis dip, jump per footprint
                    "sampled": sampled,
                    # A per-frame animation's idle spans cut short (docs/fullframe.md); absent when none were.
                    **({"shortened": [dict(s) for s in anim.shortened]} if anim.shortened else {}),
                    "world": "penwalk world Z-up converted to glTF Y-up: (X, Y, Z) -> (X, Z, -Y), metres",
                }
            },
        },
        "scene": 0,
        "scenes": [{"name": "penwalk", "nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "animations": [{"name": "penwalk", "channels": channels, "samplers": samplers}],
        "buffers": [buffer],
        "bufferViews": buf.views,
        "accessors": buf.accessors,
    }
    if rig is not None:
        add_rig(doc, buf, anim, rig, sampled=sampled)
    return doc, buf


def _add_sampler(buf: _Buffer, name: str, track: Track, path: str, times_accessor: int | None,
                 fps: float | None) -> dict[str, Any]:  # fmt: skip
    """Track ``name``'s ``translation`` or ``rotation`` keys in the buffer, as a LINEAR sampler (``_build``).

    ``times_accessor``: the key times already in the buffer (the node's other sampler), or
    None to add them.  ``fps``: the fewest keys that follow the curve (``linear_keys``, their
    rows made a block at a time); None: the track's own keys.  A function of its own, so that
    a long take's rows are gone before the next ones (and the figure's bake) are made.
    """
    times, rows = _sampled_rows(track, path) if fps is None else _linear_rows(track, fps, path)
    if times_accessor is None:
        _check_times(name, path, times)
        times_accessor = buf.add(times, "SCALAR", f"track {name!r} key times", bounds=True)
    return {
        "input": times_accessor,
        "output": buf.add(rows, "VEC3" if path == "translation" else "VEC4", f"track {name!r} {path}"),
        "interpolation": "LINEAR" if len(times) > 1 else "STEP",
    }


def glb_bytes(doc: dict[str, Any], data: bytes, where: str = "the .glb") -> bytes:
    """A GLB container (spec section 4.4) of a document and its binary chunk.

    Raises:
        ParameterError: the document holds NaN or an infinity (``penwalk.formats.jsonfile``).
    """
    pieces: list[bytes | bytearray] = []
    _glb_pieces(pieces.append, doc, data, where)
    return b"".join(pieces)


def _glb_pieces(write: Callable[[bytes | bytearray], Any], doc: dict[str, Any], data: bytes | bytearray | _SpooledBytes,
                where: str) -> None:  # fmt: skip
    """``glb_bytes``'s container given to ``write`` piece by piece, ``data`` not copied."""
    text = dumps_json(doc, where, compact=True).encode("utf-8")
    text += b" " * (-len(text) % 4)  # JSON chunk padded with spaces
    padding = b"\0" * (-len(data) % 4)  # BIN chunk padded with zeros
    total = 12 + 8 + len(text) + 8 + len(data) + len(padding)
    write(struct.pack("<III", _GLB_MAGIC, 2, total) + struct.pack("<II", len(text), _GLB_JSON) + text)
    write(struct.pack("<II", len(data) + len(padding), _GLB_BIN))
    if isinstance(data, _SpooledBytes):
        data.copy_to(write)
    else:
        write(data)
    write(padding)


def write_gltf(
    anim: Animation,
    path: str | os.PathLike[str],
    *,
    separate_buffer: bool = False,
    sampled: bool = False,
    rig: LegModel | sk.Figure | None = None,
) -> list[Path]:
    """Write the animation as glTF 2.0, atomically; the format follows the suffix.

    Args:
        anim: the synthesised keyframes.
        path: ``*.glb`` for binary glTF, ``*.gltf`` for JSON.
        separate_buffer: for ``.gltf``, write the buffer to ``<stem>.bin`` beside it
            instead of embedding it as a base64 data URI.
        sampled: one key per frame: LINEAR samplers (see ``build_gltf``).
        rig: add the skinned humanoid with these legs, or this figure (``add_rig``); None leaves it out.

    Returns:
        The files written (the .bin first, so the .gltf never points at a missing one).

    Raises:
        ValueError: the suffix is neither .gltf nor .glb, or ``build_gltf`` refuses.
    """
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix == ".glb":
        # The buffer spooled to an unnamed scratch file (created exclusively, gone when closed; in
        # the temporary directory, as the target's may not exist yet while the outputs are
        # staged), then copied after the JSON chunk: a long take's buffer is never held whole.
        with tempfile.TemporaryFile() as spool:
            doc, buf = _build(anim, buffer_uri=None, sampled=sampled, rig=rig, data=_SpooledBytes(spool))
            with atomic_open(target, "wb") as f:  # a refusal (NaN) leaves no file
                _glb_pieces(f.write, doc, buf.data, os.fspath(target))
        return [target]
    if suffix != ".gltf":
        raise ValueError(f"glTF export: {target.name}: the file name must end in .gltf or .glb")
    if separate_buffer:
        bin_path = target.with_suffix(".bin")
        doc, data = build_gltf(anim, buffer_uri=quote(bin_path.name), sampled=sampled, rig=rig)
        text = dumps_json(doc, os.fspath(target)) + "\n"  # checked before anything is written
        atomic_write_bytes(bin_path, data)
        atomic_write_text(target, text)
        return [bin_path, target]
    doc, data = build_gltf(anim, buffer_uri="", sampled=sampled, rig=rig)
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")
    atomic_write_text(target, dumps_json(doc, os.fspath(target)) + "\n")
    return [target]


# ---------------------------------------------------------------------------
# the skinned figure (``rig``): penwalk.export.skeleton's humanoid, baked per frame

_UNSIGNED_BYTE: Final = 5121
_UNSIGNED_SHORT: Final = 5123
_ARRAY_BUFFER: Final = 34962  # bufferView targets of vertex attributes and indices (spec 3.6.1.2)
_ELEMENT_ARRAY_BUFFER: Final = 34963
# World (X, Y, Z) -> glTF (X, Z, -Y) as a matrix (``world_to_gltf``): vectors v -> C v, rotations R -> C R C^T.
_WORLD_TO_GLTF: Final = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
_PART_NAMES: Final = {"body": "figure body", "left": "figure left side", "right": "figure right side"}
# ``_WORLD_TO_GLTF`` as a reordering of axes and their signs, read from it: row i of it is
# ``_GLTF_SIGNS[i]`` times the unit vector along world axis ``_GLTF_AXES[i]``.
_GLTF_AXES: Final = np.argmax(np.abs(_WORLD_TO_GLTF), axis=1)
_GLTF_SIGNS: Final = _WORLD_TO_GLTF[np.arange(3), _GLTF_AXES]
# The figure's joints that turn in their parent: each has a rotation channel (``skeleton.RIGID_JOINTS`` do not).
_MOVING_JOINTS: Final = [j for j, name in enumerate(sk.JOINTS) if name not in sk.RIGID_JOINTS]


assert np.linalg.det(_WORLD_TO_GLTF) == 1.0, "a proper rotation: quaternions convert by their vector part"


def _quaternions_to_gltf(q: np.ndarray, axis: int = -1) -> np.ndarray:
    """Quaternions (x, y, z, w) (..., 4) of world rotations R as those of ``_WORLD_TO_GLTF @ R @ _WORLD_TO_GLTF.T``.

    ``axis``: the one of the components (1: rows (joints, 4, frames)).

    Conjugating a rotation by the proper rotation C turns its axis by C and keeps its angle,
    so the quaternion's vector part is C times it and w stays (Shoemake, "Animating rotation
    with quaternion curves", SIGGRAPH 1985; Kuipers, "Quaternions and Rotation Sequences",
    5.10): C reorders axes and signs, so no product is formed.
    """
    q = np.moveaxis(q, axis, 0)  # component by component: each a block of its own when ``axis`` is a leading one
    out = np.empty_like(q)
    for k in range(3):
        np.multiply(q[_GLTF_AXES[k]], _GLTF_SIGNS[k], out=out[k])
    out[3] = q[3]
    return np.moveaxis(out, 0, axis)


def _add_array(buf: _Buffer, array: np.ndarray, kind: str, component: int, what: str, *,
               target: int | None = None, bounds: bool = False) -> int:  # fmt: skip
    """Append one accessor of any component type (``_Buffer.add`` writes float32 only).

    The bufferView starts on a 4-byte boundary, which every component type and
    vertex attributes need (spec 3.6.2.4, "Data Alignment").
    """
    dtype = {_FLOAT: "<f4", _UNSIGNED_BYTE: "u1", _UNSIGNED_SHORT: "<u2"}[component]
    if component == _FLOAT and not np.all(np.abs(array) <= np.finfo(np.float32).max):  # also false for NaN
        raise ValueError(f"glTF export: {what}: a value is not a finite float32")
    raw = np.ascontiguousarray(array, dtype=dtype)
    buf.align()
    view: dict[str, Any] = {"buffer": 0, "byteOffset": len(buf.data), "byteLength": raw.nbytes}
    if target is not None:
        view["target"] = target
    buf.views.append(view)
    buf.data += raw.reshape(-1).data  # appended without a bytes copy
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[kind]
    accessor: dict[str, Any] = {"bufferView": len(buf.views) - 1, "componentType": component,
                                "count": raw.size // width, "type": kind}  # fmt: skip
    if bounds:
        flat = raw.reshape(-1, width)
        accessor["min"] = [v.item() for v in flat.min(axis=0)]
        accessor["max"] = [v.item() for v in flat.max(axis=0)]
    buf.accessors.append(accessor)
    return len(buf.accessors) - 1


def _linear_rgba(rgba: Sequence[int]) -> list[float]:
    """Colour bytes (sRGB) as the linear factors of glTF's ``baseColorFactor`` (spec 3.9.2; IEC 61966-2-1)."""
    def linear(c: float) -> float:
        return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4

    return [round(linear(c / 255), 6) for c in rgba[:3]] + [1.0]


def _figure_mesh(buf: _Buffer, figure: sk.Figure, doc: dict[str, Any]) -> int:
    """The humanoid's box mesh, one primitive per colour, bound rigidly (weight 1) to its joints; returns the mesh."""
    boxes = sk.figure_boxes(figure)
    materials = doc.setdefault("materials", [])
    primitives = []
    for part, name in _PART_NAMES.items():
        mesh = rig_model.box_mesh([b for b in boxes if b.part == part])
        colour = _linear_rgba(rig_model.PART_COLOURS[part])
        materials.append({"name": name, "pbrMetallicRoughness": {
            "baseColorFactor": colour, "metallicFactor": 0.0, "roughnessFactor": 0.8}})
        joints = np.zeros((len(mesh.joints), 4), dtype=np.uint8)
        joints[:, 0] = mesh.joints
        weights = np.zeros((len(mesh.joints), 4))
        weights[:, 0] = 1.0
        attributes = {
            "POSITION": _add_array(buf, mesh.positions @ _WORLD_TO_GLTF.T, "VEC3", _FLOAT, f"figure {part} positions",
                                   target=_ARRAY_BUFFER, bounds=True),
            "NORMAL": _add_array(buf, mesh.normals @ _WORLD_TO_GLTF.T, "VEC3", _FLOAT, f"figure {part} normals",
                                 target=_ARRAY_BUFFER),
            "JOINTS_0": _add_array(buf, joints, "VEC4", _UNSIGNED_BYTE, f"figure {part} joints",
                                   target=_ARRAY_BUFFER),
            "WEIGHTS_0": _add_array(buf, weights, "VEC4", _FLOAT, f"figure {part} weights", target=_ARRAY_BUFFER),
        }
        indices = _add_array(buf, mesh.indices, "SCALAR", _UNSIGNED_SHORT, f"figure {part} indices",
                             target=_ELEMENT_ARRAY_BUFFER)
        primitives.append({"attributes": attributes, "indices": indices, "material": len(materials) - 1})
    meshes = doc.setdefault("meshes", [])
    meshes.append({"name": "figure", "primitives": primitives})
    return len(meshes) - 1


def add_rig(doc: dict[str, Any], buf: _Buffer, anim: Animation, rig: LegModel | sk.Figure, *,
            sampled: bool = False) -> None:
    """Add the skinned humanoid of ``penwalk.export.skeleton`` to a document being built.

    The figure's joints are nodes named by the VRM 1.0 humanoid bones (``skeleton.JOINTS``,
    root ``hips``), each at its rest offset from its parent (``skeleton.rest_offsets``);
    a mesh node ``figure`` (a scene root without a transform, as skinned meshes should
    be, spec 3.7.3) holds the box mesh (``skeleton.figure_boxes``) and the skin, whose
    inverse bind matrices undo each joint's rest-pose transform (the T-pose: no
    rotation).  Each joint's rotation (and the root's translation) is the pose of
    ``skeleton.pose_targets`` at every frame of ``rig.bake_times``: the legs are the
    motion model's two-bone IK exactly, the upper body its secondary motion; written as
    LINEAR samplers in the ``penwalk`` animation of the fewest of those frames that
    reproduce every frame (``figure_keys.fit_figure``: each joint within 0.5 degree, the
    feet within 1 mm), or of every frame (``sampled``), the quaternions made continuous
    frame to frame.  Joints that never turn in their parent (``skeleton.RIGID_JOINTS``) have
    no channel.  The three target nodes are left as they are.  ``asset.extras.penwalk.rig``
    records the figure's proportions, the bone naming, the frame rate and, per foot,
    how many frames the target was out of reach and by how much at most.

    Args:
        doc: the document being built (``_build``'s).
        buf: its buffer.
        anim: the animation whose targets pose the figure.
        rig: the legs (the figure's ankle height then the take's, ``skeleton.figure_for``)
            or the whole figure.
        sampled: one key per frame (``--bake``).

    Raises:
        ValueError: the poses or the frame times cannot be stored (non-finite, or
            two frames one float32 time).
    """
    figure = rig if isinstance(rig, sk.Figure) else sk.Figure(rig, sk.figure_for(anim.params).ankle_height_m)
    times = rig_model.bake_times(anim)
    with tempfile.TemporaryFile() as scratch:  # the joints' quaternions while posed: tens of MB for a long take
        baked = _baked_pose(anim, times, figure, scratch)
        _add_figure(doc, buf, anim, figure, times, baked, sampled)


def _add_figure(doc: dict[str, Any], buf: _Buffer, anim: Animation, figure: sk.Figure, times: np.ndarray,
                baked: tuple[Callable[[int, int, int], np.ndarray], np.ndarray, np.ndarray, dict[str, int],
                             dict[str, float]], sampled: bool) -> None:  # fmt: skip
    """``add_rig``'s nodes, skin and channels of the baked figure (``_baked_pose``'s)."""
    c = _WORLD_TO_GLTF
    rotations, first_quats, root_path, out_of_reach, shortfall = baked
    offsets = sk.rest_offsets(figure) @ c.T
    nodes = doc["nodes"]
    mesh_node, first = len(nodes), len(nodes) + 1
    nodes.append({"name": "figure", "mesh": _figure_mesh(buf, figure, doc), "skin": len(doc.get("skins", []))})
    for j, name in enumerate(sk.JOINTS):
        node: dict[str, Any] = {"name": name, "translation": (root_path[0] if j == 0 else offsets[j]).tolist(),
                                "rotation": first_quats[j].tolist()}  # fmt: skip
        children = [first + k for k, parent in enumerate(sk.PARENTS) if parent == j]
        if children:
            node["children"] = children
        nodes.append(node)
    # Inverse bind matrices: the rest pose has no rotation, so each is a translation by -rest position.
    ibm = np.tile(np.eye(4), (len(sk.JOINTS), 1, 1))
    ibm[:, :3, 3] = -(sk.rest_positions(figure) @ c.T)
    column_major = np.swapaxes(ibm, 1, 2)  # glTF stores matrices column by column (spec 3.6.2.3)
    ibm_accessor = _add_array(buf, column_major, "MAT4", _FLOAT, "figure inverse bind matrices")
    doc.setdefault("skins", []).append({"name": "figure", "joints": list(range(first, first + len(sk.JOINTS))),
                                        "skeleton": first, "inverseBindMatrices": ibm_accessor})  # fmt: skip
    _check_times("figure", "joint", times)
    fitted = None if sampled or len(times) < 2 else \
        figure_keys.fit_figure(figure, c, times, root_path, rotations, MAX_LINEAR_TURN_DEG)  # fmt: skip
    # Each channel's frames and its time line's accessor (a group's channels share one; a sampled figure's all).
    group_of = {j: k for k, (g, _frames) in enumerate(fitted or []) for j in g.joints}
    accessors: dict[int, int] = {}
    every = np.arange(len(times))
    animation = doc["animations"][0]
    for j, path in [(0, "translation")] + [(j, "rotation") for j in _MOVING_JOINTS]:
        k = group_of[j] if fitted else -1
        group, frames = fitted[k] if fitted else (None, every)
        if k not in accessors:
            what = "figure frame times" if group is None else f"figure {group.name} key times"
            accessors[k] = _add_array(buf, times[frames], "SCALAR", _FLOAT, what, bounds=True)
        kind = "VEC3" if path == "translation" else "VEC4"
        buf.align()  # after the mesh's bytes, as ``_add_array``
        # One joint's frames, ``_ADD_ROWS`` keys at a time, read back from the bake's scratch file: a long take's
        # whole channel (and its gathered copy and check) would be the export's peak of memory.
        output = buf.add(_channel_blocks(j, path, frames, root_path, rotations), kind, f"figure {sk.JOINTS[j]} {path}")
        animation["samplers"].append({"input": accessors[k], "output": output,
                                      "interpolation": "LINEAR" if len(frames) > 1 else "STEP"})  # fmt: skip
        animation["channels"].append({"sampler": len(animation["samplers"]) - 1,
                                      "target": {"node": first + j, "path": path}})  # fmt: skip
    doc["scenes"][0]["nodes"] += [mesh_node, first]
    doc["buffers"][0]["byteLength"] = len(buf.data)
    doc["asset"]["extras"]["penwalk"]["rig"] = {
        **figure.to_json(),
        "bones": "VRM 1.0 humanoid (docs/character.md)",
        "fps": anim.params.fps,
        "frames": len(times),
        # Per channel group (``figure_keys.figure_groups``), the frames it keys; a sampled figure keys every frame.
        **({"keys": {g.name: len(frames) for g, frames in fitted}} if fitted else {}),
        "out_of_reach_frames": {f"{foot}_foot": n for foot, n in out_of_reach.items()},
        "max_shortfall_m": {f"{foot}_foot": round(m, 6) for foot, m in shortfall.items()},
    }


def _channel_blocks(j: int, path: str, frames: np.ndarray, root_path: np.ndarray,
                    rotations: Callable[[int, int, int], np.ndarray]) -> Iterator[np.ndarray]:  # fmt: skip
    """Joint ``j``'s ``path`` at ``frames`` (ascending), ``_ADD_ROWS`` at a time: the root's path or its quaternions."""
    for start in range(0, len(frames), _ADD_ROWS):
        keyed = frames[start:start + _ADD_ROWS]
        if path == "translation":  # the root's
            yield root_path[keyed]
        else:  # only the span of frames these keys lie in is read back
            yield rotations(j, int(keyed[0]), int(keyed[-1]) + 1)[keyed - keyed[0]]


def _baked_pose(anim: Animation, times: np.ndarray, figure: sk.Figure, scratch: IO[bytes]
                ) -> tuple[Callable[[int, int, int], np.ndarray], np.ndarray, np.ndarray, dict[str, int],
                           dict[str, float]]:  # fmt: skip
    """The humanoid's continuous joint quaternions (glTF axes), root path, frames out of reach and worst shortfall.

    Posed ``BAKE_FRAMES`` frames at a time (``skeleton.local_quaternions``: the joints'
    rotations of ``skeleton.pose_targets`` as quaternions, without its matrices), the targets
    sampled per piece too (each frame's pose is its own; only the quaternions' signs
    carry over, ``rig.continuous_flips``' across the pieces), so a long take's bake never holds
    every frame's targets or rotation matrices at once.  The quaternions are kept as
    float32, the precision the buffer stores (the same rounding as ``_add_array``'s),
    each joint's frames one after the other in ``scratch`` (a binary file), not in
    memory; the first frame's also at full precision, for the joints' rest rotations in
    the document.

    Returns:
        (joint with a channel, first and end frame -> its quaternions (frames, 4) float32 there, read back
        from ``scratch``;
        the first frame's (joints, 4); root path; frames out of reach; worst shortfall).
    """
    c = _WORLD_TO_GLTF
    n_joints = len(sk.JOINTS)
    moving = _MOVING_JOINTS  # the joints with a channel: only theirs are stored per frame
    slot = {j: k for k, j in enumerate(moving)}
    frames, quaternion = len(times), 4 * np.dtype(np.float32).itemsize  # bytes of one stored quaternion
    first = np.empty((n_joints, 4))
    root_path = np.empty((len(times), 3))
    out_of_reach: dict[str, int] = {}
    shortfall: dict[str, float] = {}
    previous: np.ndarray | None = None  # the last frame's quaternions as computed (moving joints, 4)
    sign = np.ones((len(moving), 1))  # and the sign each was given
    pitch = sample_pitch(anim, times)  # once: a track's pitch keys cost as much to read as to sample
    for start in range(0, len(times), BAKE_FRAMES):
        part = slice(start, min(start + BAKE_FRAMES, len(times)))
        targets = rig_model.sample_targets(anim, times[part], {foot: p[part] for foot, p in pitch.items()})
        local, legs = sk.local_quaternions(targets, figure, moving)  # (moving joints, 4, frames)
        root_path[part] = targets.pelvis @ c.T  # the root joint is at the pelvis target (``pose_targets``)
        for foot, (_hip, leg) in legs.items():
            out_of_reach[foot] = out_of_reach.get(foot, 0) + int(np.sum(~leg.reached))
            worst = float(np.max(leg.shortfall))
            shortfall[foot] = worst if foot not in shortfall else max(shortfall[foot], worst)
        del targets, legs  # the IK's arrays gone before the quaternions' temporaries come (memory)
        raw = _quaternions_to_gltf(local, axis=1)  # the same rotations, in glTF's axes
        del local
        if previous is None:  # every joint's rest rotation in the document: the first frame's, from its matrices
            pose = sk.pose_targets(rig_model.sample_targets(anim, times[:1], {f: p[:1] for f, p in pitch.items()}),
                                   figure)  # fmt: skip
            first[:] = _quaternions_to_gltf(rig_model.quaternions(pose.local_rotation[0]))
            # Each joint's signs as its matrix's quaternion at the first frame (the rest
            # rotation's), from where the signs are carried on frame to frame.
            raw *= np.where(np.sum(raw[:, :, 0] * first[moving], axis=-1) < 0, -1.0, 1.0)[:, None, None]
        flips = rig_model.continuous_flips(raw, previous) * sign  # (moving joints, frames)
        previous = raw[:, :, -1].copy()
        sign = flips[:, -1:]
        raw *= flips[:, None]
        stored = np.empty((len(moving), raw.shape[2], 4), dtype=np.float32)  # joint-major: each block written as is
        stored[...] = np.swapaxes(raw, 1, 2)
        for k in range(len(moving)):  # the k-th moving joint's frames are at [k * frames, (k + 1) * frames)
            scratch.seek((k * frames + start) * quaternion)
            scratch.write(stored[k].data)
        del raw, flips, stored  # gone before the next block's pose is made (memory)

    def rotations(j: int, start: int, stop: int) -> np.ndarray:
        scratch.seek((slot[j] * frames + start) * quaternion)
        want = (stop - start) * quaternion
        data = scratch.read(want)
        if len(data) != want:
            raise OSError(f"glTF export: the figure's scratch file gave {len(data)} bytes, not {want}")
        return np.frombuffer(data, dtype=np.float32).reshape(stop - start, 4)

    return rotations, first, root_path, out_of_reach, shortfall
