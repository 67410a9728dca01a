"""The keyframes JSON (``*.keyframes.json``): the synthesised keys with their tangents.

>>> import os, tempfile
>>> from penwalk.motion.keyframes import synthesize
>>> from penwalk.export.keyframes_json import read_keyframes, write_keyframes
>>> anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.5, "x": 0.0, "y": 0.0, "heading_deg": 0.0},
...                    {"foot": "left", "start": 1.0, "end": 1.5, "x": 0.0, "y": 0.6, "heading_deg": 30.0}])
>>> path = os.path.join(tempfile.mkdtemp(), "walk.keyframes.json")
>>> write_keyframes(anim, path, source={"take": "walk.footprints.json"})
>>> again = read_keyframes(path)
>>> again.tracks["left_foot"].keys == anim.tracks["left_foot"].keys
True
>>> again.tracks["left_foot"].keys[5].pitch_deg    # toe-off: the heel up
-50.0

Format version 1, its Hermite convention, compact streaming and what reading checks:
docs/keyframes.md, "Keyframes JSON, version 1".
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from typing import Any, Final

import numpy as np

from .._native import NATIVE, format_rows
from ..errors import TakeFormatError
from ..formats.jsonfile import (
    READ_HINT,
    check_document,
    check_keyframes,
    dumps_json,
    one_line,
    read_json,
    write_json_list,
)
from ..motion.keyframes import TRACK_NAMES, Animation, Key, KeyColumns, animation_from_json
from ..run.fileio import atomic_open
from ..take.footprints import shown

FORMAT: Final = "penwalk.keyframes"
VERSION: Final = 2
# The versions this penwalk reads: 1 (before the feet's pitch channel; read with pitch 0) and 2.
READ_VERSIONS: Final = (1, 2)
HEADER: Final = {
    "units": "m",
    "up": "Z",
    "heading": "deg, about +Z, counterclockwise, 0 = +Y",
    "interpolation": "cubic-hermite",
    "tangents": "per second",
}


def keyframes_to_json(anim: Animation, source: dict[str, Any] | None = None) -> dict[str, Any]:
    """The animation as the version-2 keyframes JSON object (docs/keyframes.md).

    Args:
        anim: the synthesised keyframes.
        source: optional provenance (e.g. ``{"take": "walk.footprints.json"}``).
    """
    return {
        **_head(anim, source),
        "tracks": {name: {"keys": [k.to_json() for k in anim.tracks[name].keys]} for name in TRACK_NAMES},
    }


def _head(anim: Animation, source: dict[str, Any] | None) -> dict[str, Any]:
    """Every field of the document before ``tracks`` (the last one)."""
    return {
        "format": FORMAT,
        "version": VERSION,
        **HEADER,
        "fps": anim.params.fps,
        "params": anim.params.to_json(),
        "source": dict(source or {}),
        "pauses": [p.to_json() for p in anim.pauses],
        "footsteps": [dict(f) for f in anim.footsteps],
        # A per-frame animation's idle spans cut short (docs/fullframe.md); absent when none were.
        **({"shortened": [dict(s) for s in anim.shortened]} if anim.shortened else {}),
    }


def write_keyframes(
    anim: Animation,
    path: str | os.PathLike[str],
    source: dict[str, Any] | None = None,
    *,
    indent: int | None = None,
) -> None:
    """Write the keyframes JSON atomically, streamed (the document of ``keyframes_to_json``).

    The text is exactly ``dumps_json`` of that document (compact separators without
    ``indent``) plus a newline, but each track's keys are serialised a chunk at a time.

    Args:
        anim: the synthesised keyframes.
        path: the file.
        source: optional provenance.
        indent: spaces per level (None: compact, no whitespace).

    Raises:
        ParameterError: a value is NaN or infinite (JSON has none), naming the field.
    """
    where = os.fspath(path)
    head_text = dumps_json(_head(anim, source), where, indent=indent, compact=indent is None)  # checks the header
    with atomic_open(path, "w") as f:
        f.write(head_text[:-1].rstrip())  # everything but the closing brace: "tracks" comes last
        _write_tracks(f.write, anim, where, indent)
        f.write("}\n" if indent is None else "\n}\n")


def _write_tracks(write: Callable[[str], Any], anim: Animation, where: str, indent: int | None) -> None:
    """``,"tracks":{...}`` laid out at ``indent`` as ``dumps_json`` lays out the whole document."""
    colon = ":" if indent is None else ": "

    def newline(level: int) -> str:
        return "" if indent is None else "\n" + " " * (indent * level)

    write("," + newline(1) + '"tracks"' + colon + "{")
    for i, name in enumerate(TRACK_NAMES):
        write(("," if i else "") + newline(2) + dumps_json(name, where) + colon + "{" + newline(3) + '"keys"' + colon)
        keys = anim.tracks[name].keys
        if indent is None:
            _write_compact_keys(write, keys, where, name)
        else:
            write_json_list(write, (k.to_json() for k in keys), where, path=("tracks", name, "keys"), indent=indent,
                            level=3)  # fmt: skip
        write(newline(2) + "}")
    write(newline(1) + "}")


# ``Key.to_json`` compact, as ``dumps_json`` writes it: floats and ints as their ``repr``
# (what the json module writes for them), the footprint an int or null.
_KEY_TEXT = ('{"t":%r,"position":[%r,%r,%r],"heading_deg":%r,"in_tangent":[%r,%r,%r],"out_tangent":[%r,%r,%r],'
             '"heading_in_tangent":%r,"heading_out_tangent":%r,"footprint":%s,'
             '"pitch_deg":%r,"pitch_in_tangent":%r,"pitch_out_tangent":%r}')  # fmt: skip
# In a chunk of ``_KEY_TEXT``: a NaN or infinity (``nan``, ``inf``), a bool (``True``), a NumPy
# scalar (``np.float64(...)``): texts the json module writes otherwise, or refuses.
_NOT_JSON = ("nan", "inf", "True", "False", "(")


def _write_compact_keys(write: Callable[[str], Any], keys: list[Key] | KeyColumns, where: str, name: str,
                        chunk: int = 4096) -> None:  # fmt: skip
    """A track's keys as ``write_json_list`` writes them compact, formatted directly (the same text, faster).

    A ``KeyColumns`` chunk of finite values is formatted a column at a time (``_column_text``);
    any other chunk key by key, and one whose text is not what ``dumps_json`` would write
    (``_NOT_JSON``) goes through ``write_json_list``'s route, which writes it right or names
    the bad field.
    """
    write("[")
    for start in range(0, len(keys), chunk):
        body = _column_text(keys, start, start + chunk) if isinstance(keys, KeyColumns) else None
        if body is None:
            body = _checked_chunk_text(keys, start, start + chunk, where, name)
        write(("," if start else "") + body)
    write("]")


def _checked_chunk_text(keys: list[Key] | KeyColumns, start: int, stop: int, where: str, name: str) -> str:
    """Keys ``start:stop`` as ``write_json_list`` writes them compact, key by key.

    Raises:
        ParameterError: a value of the track is NaN or infinite, naming its key.
    """
    # Natively when built: the text of ``_KEY_TEXT`` for rows of exact floats, ints and "null";
    # None for anything else (and in the pure build), which the json module's route below decides.
    native = format_rows(_KEY_PIECES, _KEY_CONVERSIONS, _chunk_rows(keys, start, stop), ",")
    if native is not None:
        return native
    body = ",".join(_KEY_TEXT % row for row in _chunk_rows(keys, start, stop))
    if any(bad in body for bad in _NOT_JSON):
        path = ("tracks", name, "keys")
        # The whole track through json: a NaN or an infinity raises, naming its key from 0 ...
        write_json_list(lambda _text: None, (k.to_json() for k in keys), where, path=path, indent=None, level=3)
        pieces: list[str] = []  # ... else this chunk as the json module writes it (bools, NumPy scalars)
        write_json_list(pieces.append, (k.to_json() for k in keys[start:stop]), where, path=path, indent=None,
                        level=3)  # fmt: skip
        body = "".join(pieces)[1:-1]
    return body


def _chunk_rows(keys: list[Key] | KeyColumns, start: int, stop: int) -> Iterable[tuple[Any, ...]]:
    """Keys ``start:stop`` as ``_KEY_TEXT``'s values (a ``Key``'s shared tangent: the same objects)."""
    if isinstance(keys, KeyColumns):  # straight from its arrays: the floats its keys would hold
        return _column_rows(keys, start, stop)
    return ((k.time_s, *k.position, k.heading_deg, *k.in_tangent, *k.out_tangent, k.heading_in_tangent,
             k.heading_out_tangent, "null" if k.footprint is None else int(k.footprint), k.pitch_deg,
             k.pitch_in_tangent, k.pitch_out_tangent)
            for k in keys[start:stop])  # fmt: skip


# ``_KEY_TEXT`` with each value's text given (``%s``): ``_column_text`` formats whole columns.
_KEY_FIELDS = _KEY_TEXT.replace("%r", "%s")
# ``_KEY_TEXT`` for ``format_rows``: the literal text around each value, and each value's conversion.
_KEY_PIECES = tuple(_KEY_FIELDS.split("%s"))
_KEY_CONVERSIONS = "".join(_KEY_TEXT[i + 1] for i in range(len(_KEY_TEXT) - 1) if _KEY_TEXT[i] == "%")


def _column_text(keys: KeyColumns, start: int, stop: int) -> str | None:
    """Keys ``start:stop`` of ``keys`` as ``_KEY_TEXT`` writes them, formatted a column at a time.

    Each float is its ``repr`` (``float.__repr__`` of the array's value, as ``_KEY_TEXT``'s
    ``%r`` and the json module write it; natively, ``format_rows``'s same text); a track
    whose in and out tangents are one array (the pelvis's) has them formatted once.  None
    when a value is NaN or infinite: the caller's checked route then names it.
    """
    c = keys.columns
    part = slice(start, stop)
    shared = c.in_tangents is c.out_tangents
    arrays = (c.times[part], c.values[part], c.in_tangents[part], *(() if shared else (c.out_tangents[part],)))
    pitch = None if keys.pitch is None else keys.pitch[part]
    if not all(np.isfinite(a).all() for a in (*arrays, *(() if pitch is None else (pitch,)))):
        return None

    def texts(column: np.ndarray) -> list[Any]:
        # Natively: the floats, which ``format_rows`` writes as their repr; else the repr texts.
        return column.tolist() if NATIVE else list(map(float.__repr__, column.tolist()))

    times, values, into = texts(arrays[0]), arrays[1], arrays[2]
    v = [texts(values[:, k]) for k in range(4)]
    i = [texts(into[:, k]) for k in range(4)]
    o = i if shared else [texts(arrays[3][:, k]) for k in range(4)]
    footprints = ["null" if f < 0 else str(f) for f in keys.footprints[part].tolist()]
    flat = [0.0 if NATIVE else "0.0"] * len(footprints)  # keys without pitch (the pelvis's): 0
    p = [flat] * 3 if pitch is None else [texts(pitch[:, k]) for k in range(3)]
    columns = (times, v[0], v[1], v[2], v[3], i[0], i[1], i[2], o[0], o[1], o[2], i[3], o[3], footprints,
               p[0], p[1], p[2])
    if NATIVE:  # shared tangents are the same float objects in a row: format_rows writes their text once
        return format_rows(_KEY_PIECES, _KEY_CONVERSIONS, zip(*columns, strict=True), ",")
    return ",".join(map(_KEY_FIELDS.__mod__, zip(*columns, strict=True)))


def _column_rows(keys: KeyColumns, start: int, stop: int) -> list[tuple[Any, ...]]:
    """Keys ``start:stop`` of ``keys`` as ``_KEY_TEXT``'s values, in its order."""
    c = keys.columns
    times = c.times[start:stop].tolist()
    values, into, out = (a[start:stop].tolist() for a in (c.values, c.in_tangents, c.out_tangents))
    footprints = ["null" if f < 0 else f for f in keys.footprints[start:stop].tolist()]
    pitch = [(0.0, 0.0, 0.0)] * len(times) if keys.pitch is None else keys.pitch[start:stop].tolist()
    return [(t, v[0], v[1], v[2], v[3], i[0], i[1], i[2], o[0], o[1], o[2], i[3], o[3], f, p[0], p[1], p[2])
            for t, v, i, o, f, p in zip(times, values, into, out, footprints, pitch, strict=True)]  # fmt: skip


def keyframes_from_json(data: Any, where: str = "<json>") -> Animation:
    """An ``Animation`` from a parsed keyframes JSON, checking everything.

    Raises:
        TakeFormatError: naming ``where`` and the first thing that is wrong
            (format, version, a missing track, a bad key, times not increasing).
    """
    data = check_document(data, where)
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise TakeFormatError(f"{where}: not a penwalk keyframes file (format must be {FORMAT!r})",
                              hint="give a TAKE.keyframes.json written by penwalk export")  # fmt: skip
    version = data.get("version")
    if isinstance(version, bool) or version not in READ_VERSIONS:
        raise TakeFormatError(f"{where}: unsupported version {shown(version)} (this penwalk reads 1 and 2)",
                              hint=READ_HINT)  # fmt: skip
    for field, value in HEADER.items():
        if field in ("units", "up") and data.get(field) != value:
            raise TakeFormatError(f"{where}: {field} must be {value!r}, not {shown(data.get(field))}", hint=READ_HINT)
    check_keyframes(data, where)
    try:
        return animation_from_json(data)
    except KeyError as exc:
        raise TakeFormatError(f"{where}: malformed keyframes (missing field {exc})", hint=READ_HINT) from exc
    except (TypeError, ValueError) as exc:
        raise TakeFormatError(f"{where}: malformed keyframes ({one_line(str(exc))})", hint=READ_HINT) from exc


def read_keyframes(path: str | os.PathLike[str]) -> Animation:
    """Read a ``*.keyframes.json`` file (strictly: ``penwalk.formats.jsonfile.read_json``).

    Raises:
        TakeFormatError: unreadable, not UTF-8, invalid JSON (naming the line) or not a
            version 1 or 2 keyframes file (version 1: every key's pitch 0).
    """
    where = one_line(os.fspath(path))
    return keyframes_from_json(read_json(path, where), where)
