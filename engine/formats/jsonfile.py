"""Strict JSON in and out: every JSON file penwalk reads or writes goes through here.

>>> from penwalk.formats.jsonfile import dumps_json, loads_json
>>> loads_json('{"fps": 30, "feet": ["left", "right"]}', "take.json")
{'fps': 30, 'feet': ['left', 'right']}
>>> loads_json('{"fps": NaN}', "take.json")
Traceback (most recent call last):
...
penwalk.errors.TakeFormatError: take.json: fps: NaN is not a JSON number (RFC 8259 section 6)
>>> dumps_json({"fps": float("inf")}, "walk.keyframes.json")
Traceback (most recent call last):
...
penwalk.errors.ParameterError: cannot write walk.keyframes.json: fps is inf, and JSON has no NaN or infinities

What Python's json module gets wrong, the limits (RFC 8259 section 9) and why the module is
standard-library only: docs/outputs.md, "JSON, strictly".
"""

from __future__ import annotations

import itertools
import json
import math
import os
import stat
from collections.abc import Callable, Iterable, Iterator
from typing import Any, Final, TypeVar

try:
    from ..errors import ParameterError, TakeFormatError
except ImportError:  # the Blender add-on's zip, where errors.py is vendored beside this module
    from .errors import ParameterError, TakeFormatError  # type: ignore[import-not-found, no-redef]

try:  # the native indented writer and its check (ext/_jsonfmt.pyx); absent in the pure build and the add-on's copy
    from .._native import plain_document as _plain_document
    from .._native import write_indented as _write_indented
except ImportError:
    _plain_document = _write_indented = None

MAX_DEPTH: Final = 32
MAX_INT: Final = 2**53 - 1  # RFC 8259 section 6: integers in [-(2**53)+1, 2**53-1] are interoperable
MAX_INT_DIGITS: Final = len(str(MAX_INT))
MAX_STRING: Final = 65536
# Ranges of a take's values (footprints JSON, keyframes JSON); far beyond any real take,
# they keep every derived value (frames, world metres, float32 glTF data) finite.
MAX_FPS: Final = 4800.0  # 3ds Max counts 4800 ticks per second (SDK TIME_TICKSPERSEC): no shorter frame
MAX_SCALE: Final = 1e6  # 1 tablet mm = at most 1 km
MAX_TABLET_MM: Final = 10_000.0
MAX_POSITION_MM: Final = 1e5  # tablet mm, either side of the active area
MAX_WORLD_M: Final = MAX_POSITION_MM * MAX_SCALE / 1000.0
MAX_SECONDS: Final = 1e7  # about 116 days
MAX_DEGREES: Final = 1e6
MAX_KEY_VALUE: Final = 1e15  # keyframes: positions, headings, tangents; squares stay finite in float32 maths
MAX_SERIAL: Final = 2**32 - 1  # a tool serial is 32 bits (ext/sample.h, struct pen_sample)
READ_HINT: Final = "the file is damaged or was not written by penwalk; re-export it (penwalk replay CAPTURE)"
WRITE_HINT: Final = "an option or an input value is out of range; check them"


class _Rejected:
    """A number literal the reader refuses; reported with its field by ``_check``."""

    def __init__(self, reason: str) -> None:
        self.reason = reason


def _parse_int(text: str) -> int | _Rejected:
    # Count the digits before calling int(): no 4300-digit ValueError, no quadratic time.
    if len(text.lstrip("-")) > MAX_INT_DIGITS or abs(int(text)) > MAX_INT:
        return _Rejected(f"the integer {shown_text(text)} is out of range (at most {MAX_INT} in magnitude)")
    return int(text)


def _parse_float(text: str) -> float | _Rejected:
    value = float(text)
    if not math.isfinite(value):
        return _Rejected(f"{shown_text(text)} is out of range for a number (IEEE 754 double)")
    return value


def _parse_constant(text: str) -> _Rejected:
    return _Rejected(f"{text} is not a JSON number (RFC 8259 section 6)")


def field_name(path: tuple[str | int, ...]) -> str:
    """A field path as text: ``("footprints", 3, "x_mm")`` -> ``footprints[3].x_mm``.

    >>> field_name(("footprints", 3, "world", "x")), field_name(())
    ('footprints[3].world.x', 'the top level')
    """
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part.isidentifier() and part.isascii():
            out += f".{part}" if out else part
        else:  # a hostile key must not break the message's one line
            out += f"[{shown_text(part)}]"
    return out or "the top level"


def shown_text(text: str, limit: int = 40) -> str:
    r"""``text`` for a one-line message: repr (escapes newlines, quotes, controls), shortened.

    >>> print(shown_text('a\nDOSCommand "calc"'))
    'a\nDOSCommand "calc"'
    >>> print(shown_text("x" * 100, limit=5))
    'xxxxx...'
    """
    short = text if len(text) <= limit else text[:limit] + "..."
    return repr(short)


def shown_value(v: Any) -> str:
    """A JSON value for a one-line message: a text quoted and shortened, a number as written, else its kind.

    >>> shown_value("left"), shown_value(10**30), shown_value([1, 2]), shown_value(None)
    ("'left'", '1000000000000000000000000000000', 'a list', 'null')
    """
    if isinstance(v, str):
        return shown_text(v)
    if isinstance(v, int | float) and not isinstance(v, bool):
        return repr(v)[:60]
    return type_name(v)


def one_line(message: str, limit: int = 300) -> str:
    r"""A message made safe for one line: control characters escaped, shortened.

    >>> print(one_line("bad\nline"))
    bad\nline
    """
    safe = "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)
    return safe if len(safe) <= limit else safe[:limit] + "..."


def _walk(value: Any) -> Iterator[tuple[tuple[str | int, ...], Any]]:
    """Every (path, value) of a document, depth first, without recursion."""
    stack: list[tuple[tuple[str | int, ...], Any]] = [((), value)]
    while stack:
        path, v = stack.pop()
        yield path, v
        if len(path) > MAX_DEPTH:
            return
        if isinstance(v, dict):
            stack.extend(((*path, str(k)), item) for k, item in reversed(v.items()))
        elif isinstance(v, list | tuple):
            stack.extend(((*path, i), item) for i, item in reversed(list(enumerate(v))))


def _problem(path: tuple[str | int, ...], v: Any, max_string: float = MAX_STRING) -> str | None:
    if len(path) > MAX_DEPTH:
        return f"nested deeper than {MAX_DEPTH} levels"
    if isinstance(v, _Rejected):
        return v.reason
    if isinstance(v, float) and not math.isfinite(v):
        return f"is {float(v)!r}"  # nan, inf or -inf, also of a NumPy float (whose repr names its type)
    if isinstance(v, str) and len(v) > max_string:
        return f"a text of {len(v)} characters (at most {MAX_STRING})"
    return None


def _within_limits(data: Any, max_string: float = MAX_STRING) -> bool:
    """Whether no value of ``data`` has a ``_problem``, found without paths (the common case, fast).

    The same rules as ``_problem`` over ``_walk``'s values, level by level; only when
    this says no is the document walked again with paths, to name the first field.
    ``max_string``: ``MAX_STRING`` for a document read, infinite for one written
    (module docstring).
    """
    level = [data]
    for _depth in range(MAX_DEPTH + 1):
        deeper: list[Any] = []
        for v in level:
            if isinstance(v, float):
                if not math.isfinite(v):
                    return False
            elif isinstance(v, str):
                if len(v) > max_string:
                    return False
            elif isinstance(v, dict):
                deeper.extend(v.values())
            elif isinstance(v, list | tuple):
                deeper.extend(v)
            elif isinstance(v, _Rejected):
                return False
        if not deeper:
            return True
        level = deeper
    return False  # values nested deeper than MAX_DEPTH


def check_document(data: Any, where: str) -> Any:
    """``data`` after checking every value against the limits (module docstring).

    Raises:
        TakeFormatError: naming ``where`` and the first field that breaks a limit.
    """
    if _within_limits(data):
        return data
    for path, v in _walk(data):
        reason = _problem(path, v)
        if reason:
            raise TakeFormatError(f"{where}: {field_name(path)}: {reason}", hint=READ_HINT)
    return data


def loads_json(text: str, where: str = "<json>") -> Any:
    """Parse JSON text strictly (module docstring).

    Raises:
        TakeFormatError: invalid JSON, NaN/Infinity, a number out of range, too deep.
    """
    try:
        data = json.loads(text, parse_int=_parse_int, parse_float=_parse_float, parse_constant=_parse_constant)
    except json.JSONDecodeError as exc:
        raise TakeFormatError(f"{where}:{exc.lineno}: invalid JSON ({exc.msg})", hint=READ_HINT) from exc
    except RecursionError as exc:  # the C scanner's own guard against deep nesting
        raise TakeFormatError(f"{where}: nested deeper than {MAX_DEPTH} levels", hint=READ_HINT) from exc
    return check_document(data, where)


def read_json(path: str | os.PathLike[str], where: str | None = None) -> Any:
    """Read and parse a JSON file strictly; names the file (or ``where``) in every error.

    Raises:
        TakeFormatError: not a regular file, unreadable, not UTF-8, or ``loads_json`` refuses.
    """
    where = one_line(os.fspath(path)) if where is None else where  # a file name may hold a line break
    try:
        # O_NONBLOCK: a FIFO planted as the input opens at once (and is refused below).  getattr: the flags
        # of other systems (penwalk.formats.input_files; this module is vendored alone into the add-on).
        flags = getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
        fd = os.open(path, os.O_RDONLY | flags)
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise TakeFormatError(f"{where}: not a regular file", hint="give the path of a .json file")
        with os.fdopen(fd, "rb") as f:
            raw = f.read()
    except OSError as exc:
        raise TakeFormatError(
            f"{where}: cannot read ({exc.strerror or exc})", hint="check the path and its permissions"
        ) from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TakeFormatError(
            f"{where}: not UTF-8 text (byte {exc.start} is {raw[exc.start]:#04x}; RFC 8259 section 8.1)",
            hint=READ_HINT,
        ) from exc
    return loads_json(text, where)


def dumps_json(data: Any, where: str, *, indent: int | None = 1, compact: bool = False, sort_keys: bool = False) -> str:
    """JSON text of ``data``, refusing NaN and infinities (``allow_nan=False``).

    Args:
        data: the document (dicts, lists, str, int, float, bool, None).
        where: the file it is for, for the message.
        indent: indentation (ignored when ``compact``).
        compact: no whitespace at all (``separators=(",", ":")``), e.g. a GLB's JSON chunk.
        sort_keys: write object keys sorted.

    Raises:
        ParameterError: naming the field that is NaN, infinite, or nested too deeply.
    """
    _check_writable(data, where)
    if compact:
        return json.dumps(data, allow_nan=False, separators=(",", ":"), sort_keys=sort_keys)
    return json.dumps(data, allow_nan=False, indent=indent, sort_keys=sort_keys)


def write_json(write: Callable[[str], Any], data: Any, where: str, *, indent: int | None = 1,
               batch: int = 8192) -> None:  # fmt: skip
    """Give ``dumps_json(data, where, indent=indent)`` to ``write`` piece by piece, never held whole.

    The text is the same (``json.dumps`` joins the very pieces the encoder yields here);
    ``data`` is checked before the first piece is written.  An indented document's
    pieces are many and small (a long take's footprints JSON: over a million), so they
    are joined ``batch`` at a time: all of them at once would be most of a replay's memory.
    Natively (docs/outputs.md, "JSON, strictly") the text comes a megabyte or so a piece.

    >>> out = []
    >>> write_json(out.append, {"fps": 30.0, "feet": ["left"]}, "take.json", batch=2)
    >>> "".join(out) == dumps_json({"fps": 30.0, "feet": ["left"]}, "take.json")
    True

    Raises:
        ParameterError: naming the field that is NaN, infinite, or nested too deeply.
    """
    # Natively when built: the same text, from a walk that first finds the document plain
    # (exact JSON types, str keys, finite floats, at most MAX_DEPTH deep); else json's own route.
    if type(indent) is int and _write_indented is not None and _write_indented(write, data, indent, MAX_DEPTH):
        return
    _check_writable(data, where)
    pieces = json.JSONEncoder(allow_nan=False, indent=indent).iterencode(data)
    while part := list(itertools.islice(pieces, batch)):
        write("".join(part))


def _check_writable(data: Any, where: str, prefix: tuple[str | int, ...] = ()) -> None:
    """Raise ``ParameterError`` naming the first field of ``data`` (at ``prefix``) JSON cannot hold.

    Texts of any length are written: the string limit guards reading only (module docstring).
    """
    # A plain document (exact JSON types, finite floats, at most MAX_DEPTH deep) has no such
    # field: the native walk tells it in a thirteenth of the time of the walk below.
    if _plain_document is not None and _plain_document(data, MAX_DEPTH):
        return
    if _within_limits(data, max_string=math.inf):
        return
    for path, v in _walk(data):
        reason = _problem(path, v, max_string=math.inf)
        if reason:
            if isinstance(v, float):
                reason = f"is {float(v)!r}, and JSON has no NaN or infinities"
            raise ParameterError(f"cannot write {where}: {field_name(prefix + path)} {reason}", hint=WRITE_HINT)


def write_json_list(
    write: Callable[[str], Any],
    items: Iterable[Any],
    where: str,
    *,
    path: tuple[str | int, ...],
    indent: int | None,
    level: int,
    chunk: int = 512,
) -> None:
    """Stream a JSON list of records, ``chunk`` items per ``json.dumps`` call.

    The text is exactly what ``dumps_json`` gives for that list inside its document
    (compact separators when ``indent`` is None), so a whole file can be written piece
    by piece without ever holding its text or its items.  The encoder itself refuses NaN
    and infinities, and only then is the chunk walked to name the field.  Indented, a
    chunk of plain JSON values is laid out by the native writer where it is built
    (``write_json``), which gives the same text as the json module's Python encoder.

    >>> out = []
    >>> write_json_list(out.append, ({"t": i / 2} for i in range(3)), "k.json", path=("keys",),
    ...                 indent=None, level=1, chunk=2)
    >>> "".join(out)
    '[{"t":0.0},{"t":0.5},{"t":1.0}]'

    Args:
        write: takes each piece of text in order.
        items: the list's items (any iterable: consumed once).
        where: the file, for the message.
        path: the list's field path in its document, for the message.
        indent: spaces per level, as ``json.dumps`` (None: compact).
        level: the nesting level of the list's opening bracket (the document's top level is 0).
        chunk: items serialised per call.

    Raises:
        ParameterError: an item holds a NaN or an infinity, naming the field.
    """
    pad = "" if indent is None else "\n" + " " * (indent * level)  # json.dumps lays a chunk out at level 0
    source = iter(items)
    done = 0
    while part := list(itertools.islice(source, chunk)):
        pieces: list[str] = []
        try:
            if indent is not None and _write_indented is not None and _write_indented(
                    pieces.append, part, indent, MAX_DEPTH - level):  # fmt: skip
                body = "".join(pieces)[1:-2].replace("\n", pad)
            elif indent is None:
                body = json.dumps(part, allow_nan=False, separators=(",", ":"))[1:-1]
            else:  # "[\n  item,\n  item\n]" without its brackets, shifted right to this level
                body = json.dumps(part, allow_nan=False, indent=indent)[1:-2].replace("\n", pad)
        except ValueError:
            for i, item in enumerate(part):
                _check_writable(item, where, (*path, done + i))
            raise
        write(("," if done else "[") + body)
        done += len(part)
    write(pad + "]" if done else "[]")


def write_json_ending_in_list(write: Callable[[str], Any], head: dict[str, Any], name: str, items: Iterable[Any],
                             where: str, *, indent: int = 1) -> None:  # fmt: skip
    """``write_json`` of ``{**head, name: list(items)}``, the list streamed (``write_json_list``).

    The same text, but neither the list nor its text is ever held whole: a long take's
    footprints JSON is mostly its footprints.

    >>> out = []
    >>> write_json_ending_in_list(out.append, {"fps": 30.0}, "feet", iter(["left"]), "t.json")
    >>> "".join(out) == dumps_json({"fps": 30.0, "feet": ["left"]}, "t.json")
    True

    Raises:
        ParameterError: naming the field that is NaN, infinite, or nested too deeply.
    """
    pieces: list[str] = []
    write_json(pieces.append, head, where, indent=indent)  # checks the head
    opened = "".join(pieces)[:-1].rstrip()  # all but its closing brace: the list comes last
    write(opened + ("," if head else "") + "\n" + " " * indent + dumps_json(name, where) + ": ")
    write_json_list(write, items, where, path=(name,), indent=indent, level=1)
    write("\n}")


# --- typed fields of a checked document ---------------------------------------------------

_MISSING: Final[Any] = object()
T = TypeVar("T")


def type_name(v: Any) -> str:
    """What a JSON value is, for a message: ``a number``, ``a text``, ``a list``, ``null``...

    >>> type_name([1]), type_name(None), type_name(True)
    ('a list', 'null', 'a boolean')
    """
    if v is None:
        return "null"
    names = {bool: "a boolean", int: "a number", float: "a number", str: "a text", list: "a list", dict: "an object"}
    return names.get(type(v), type(v).__name__)


class Fields:
    """Typed, range-checked access to the fields of one JSON object.

    >>> f = Fields({"fps": 30, "foot": "left"}, "take.json", ("footprints", 0))
    >>> f.number("fps", lo=0, hi=4800), f.text("foot", choices=("left", "right"))
    (30.0, 'left')
    >>> f.number("scale", lo=0, hi=10)
    Traceback (most recent call last):
    ...
    penwalk.errors.TakeFormatError: take.json: footprints[0].scale is missing

    Every error is a ``TakeFormatError`` naming the file and the field, with a hint.
    """

    def __init__(self, obj: Any, where: str, path: tuple[str | int, ...] = ()) -> None:
        self.where = where
        self.path = path
        if not isinstance(obj, dict):
            self._fail(path, f"must be an object, not {type_name(obj)}")
        self.obj: dict[str, Any] = obj

    def _fail(self, path: tuple[str | int, ...], reason: str) -> None:
        raise TakeFormatError(f"{self.where}: {field_name(path)} {reason}", hint=READ_HINT)

    def _get(self, key: str, default: Any) -> Any:
        if key in self.obj:
            return self.obj[key]
        if default is _MISSING:
            self._fail((*self.path, key), "is missing")
        return default

    def number(self, key: str, *, lo: float, hi: float, default: Any = _MISSING, above: bool = False) -> float:
        """A finite number in ``[lo, hi]`` (``(lo, hi]`` with ``above``)."""
        v = self._get(key, default)
        path = (*self.path, key)
        if isinstance(v, bool) or not isinstance(v, int | float):
            self._fail(path, f"must be a number, not {type_name(v)}")
        if not (lo < v <= hi if above else lo <= v <= hi):
            self._fail(path, f"is {v!r}; it must be {'above' if above else 'at least'} {lo:g} and at most {hi:g}")
        return float(v)

    def integer(self, key: str, *, lo: int, hi: int, default: Any = _MISSING) -> int:
        """A whole number in ``[lo, hi]``."""
        v = self._get(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            self._fail((*self.path, key), f"must be a whole number, not {type_name(v)}")
        if not lo <= v <= hi:
            self._fail((*self.path, key), f"is {v}; it must be between {lo} and {hi}")
        return int(v)

    def numbers(self, key: str, *, lo: float, hi: float) -> tuple[float, ...]:
        """A non-empty list of finite numbers in ``[lo, hi]``."""
        v = self._get(key, _MISSING)
        if not isinstance(v, list) or not v:
            self._fail((*self.path, key), f"must be a list of numbers, not {type_name(v)}")
        items = Fields(dict(enumerate(v)), self.where, (*self.path, key))
        return tuple(items.number(i, lo=lo, hi=hi) for i in range(len(v)))  # type: ignore[arg-type]

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        """``true`` or ``false``."""
        v = self._get(key, default)
        if not isinstance(v, bool):
            self._fail((*self.path, key), f"must be true or false, not {type_name(v)}")
        return v

    def text(self, key: str, *, choices: tuple[str, ...] | None = None, default: Any = _MISSING) -> str:
        """A string, one of ``choices`` if given."""
        v = self._get(key, default)
        if not isinstance(v, str):
            self._fail((*self.path, key), f"must be a text, not {type_name(v)}")
        if choices is not None and v not in choices:
            self._fail((*self.path, key), f"must be {' or '.join(map(repr, choices))}, not {shown_text(v)}")
        return v

    def object(self, key: str, default: Any = _MISSING) -> Fields:
        """A nested object's fields."""
        return Fields(self._get(key, default), self.where, (*self.path, key))

    def objects(self, key: str) -> list[Fields]:
        """A list of objects, each as its fields."""
        v = self._get(key, _MISSING)
        if not isinstance(v, list):
            self._fail((*self.path, key), f"must be a list, not {type_name(v)}")
        return [Fields(item, self.where, (*self.path, key, i)) for i, item in enumerate(v)]

    def scalars(self, key: str, default: Any = _MISSING) -> dict[str, Any]:
        """An object whose values are numbers, texts, booleans or null (e.g. parameters)."""
        sub = self.object(key, default)
        for k, v in sub.obj.items():
            if isinstance(v, dict | list):
                self._fail((*sub.path, k), f"must be a number, text, boolean or null, not {type_name(v)}")
        return dict(sub.obj)


def check_keyframes(data: Any, where: str) -> None:
    """Check the ranges of a keyframes JSON's numbers.

    ``params.fps`` in (0, ``MAX_FPS``], key times within +-``MAX_SECONDS``, every other
    key number within +-``MAX_KEY_VALUE``.  Types and order are checked by
    ``penwalk.motion.keyframes.animation_from_json``.

    Raises:
        TakeFormatError: naming the file and the field.
    """
    top = Fields(data, where)
    params = top.object("params", default={})
    if "fps" in params.obj:
        params.number("fps", lo=0, hi=MAX_FPS, above=True)
    tracks = data.get("tracks")
    if not isinstance(tracks, dict):
        return
    for name, track in tracks.items():
        keys = track.get("keys") if isinstance(track, dict) else None
        for i, key in enumerate(keys if isinstance(keys, list) else []):
            if not isinstance(key, dict):
                continue
            for field, value in key.items():
                limit = MAX_SECONDS if field == "t" else MAX_KEY_VALUE
                for j, v in enumerate(value if isinstance(value, list) else [value]):
                    if isinstance(v, int | float) and not isinstance(v, bool) and not -limit <= v <= limit:
                        path = ("tracks", name, "keys", i, field, *((j,) if isinstance(value, list) else ()))
                        raise TakeFormatError(f"{where}: {field_name(path)} is {v!r}; at most {limit:g} in magnitude",
                                              hint=READ_HINT)  # fmt: skip
