r"""The pointer log ``TAKE.pointer.jsonl``, read and written: every message of a browser take.

>>> import io
>>> from penwalk.formats.pointerlog import PointerLogWriter, read_pointer_log
>>> buf = io.StringIO()
>>> log = PointerLogWriter(buf, tablet={"model": "XD-0912-U", "x_max": 30480, "y_max": 24060})
>>> log.write({"at": 5_100_000, "msg": {"type": "ping", "t": 1000.0, "id": 1}})  # in the log
True
>>> header, entries = read_pointer_log(io.StringIO(buf.getvalue()))
>>> header["version"], [sorted(e) for e in entries]
(1, [['at', 'msg']])

The format, what reading checks, a full disk: docs/web.md, "TAKE.pointer.jsonl".
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from typing import IO, Any, Final

from .. import tablets
from ..errors import CaptureFormatError
from ..web.clock import PageClock
from ..web.messages import MessageError, validate
from . import input_files, jsonfile
from .guarded import GuardedWriter

FORMAT: Final = "penwalk.pointer"
VERSION: Final = 1
ACTIONS: Final = frozenset({"pause", "resume", "undo", "swap", "finish"})


def _dump(obj: dict[str, Any]) -> str:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False) + "\n"


class PointerLogWriter:
    """Writes a pointer log line by line; on a failed write it keeps its whole lines and stops.

    Args:
        target: a path (created exclusively: an existing file is never overwritten), a
            ``GuardedWriter`` on the open file (a live take's, so a full disk is caught),
            or a text stream.
        tablet: the virtual tablet's JSON (``TabletSpec.to_json()``) for the header.
        feet: the feet mode the take was segmented with (``--feet``), for replays.

    Attributes:
        lines: lines in the log (the header included).
        messages: ``msg`` lines in the log.
        dropped: entries not written after the log stopped (the one that failed included).

    Raises:
        FileExistsError: the path exists.
    """

    def __init__(self, target: str | os.PathLike[str] | GuardedWriter | IO[str], *, tablet: dict[str, Any],
                 feet: str | None = None) -> None:
        self._text: IO[str] | None = None
        self._sink: GuardedWriter | None = None
        if isinstance(target, GuardedWriter):
            self._sink = target
            self.path = target.name
        elif hasattr(target, "write"):
            self._text = target  # type: ignore[assignment]
            self.path = str(getattr(target, "name", "<stream>"))
        else:
            self.path = os.fspath(target)
            flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | input_files.O_CLOEXEC | input_files.O_BINARY
            fd = os.open(self.path, flags, 0o666)
            self._sink = GuardedWriter(fd, self.path)
        self.lines = 0
        self.messages = 0
        self.dropped = 0
        self._kept_bytes = 0  # the file's length up to its last whole line
        header: dict[str, Any] = {"format": FORMAT, "version": VERSION, "tablet": tablet}
        if feet is not None:
            header["feet"] = feet
        self.write(header)

    @property
    def error(self) -> OSError | None:
        """The write error that stopped the log, or None."""
        return self._sink.error if self._sink is not None else None

    def write(self, entry: dict[str, Any]) -> bool:
        """Append one line, handed to the OS at once; whether it is in the log (False once it stopped)."""
        line = _dump(entry)
        if self._text is not None:
            self._text.write(line)
            self._text.flush()
        else:
            sink = self._sink
            assert sink is not None
            if sink.error is not None:
                self.dropped += 1
                return False
            data = line.encode()
            sink.write(data)
            sink.flush()
            if sink.error is not None:
                # Not a piece of a line: the log ends with its last whole line, which the take decoded.
                with contextlib.suppress(OSError):
                    os.ftruncate(sink.fileno(), self._kept_bytes)
                self.dropped += 1
                return False
            self._kept_bytes += len(data)
        self.lines += 1
        self.messages += "msg" in entry
        return True

    def close(self) -> None:
        """Flush, fsync and close (a stream given by the caller is only flushed); idempotent."""
        if self._sink is not None:
            self._sink.close()
        elif self._text is not None and not self._text.closed:
            self._text.flush()

    def __enter__(self) -> PointerLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


LINE_HINT: Final = "the log is damaged or was not written by penwalk; repair or delete that line (docs/web.md)"


def _check_entry(entry: Any) -> dict[str, Any]:
    """One line after the header, validated; raises ValueError with the reason."""
    if not isinstance(entry, dict):
        raise ValueError("a line must be a JSON object")
    at = entry.get("at")
    if isinstance(at, bool) or not isinstance(at, int) or not 0 <= at < 2**63:
        raise ValueError("'at' must be a non-negative integer (ns)")
    keys = set(entry) - {"at"}
    if "msg" in keys and keys == {"msg"}:
        try:
            msg = validate(entry["msg"])
        except MessageError as exc:
            raise ValueError(f"message: {exc}") from None
        if msg["type"] == "edit":  # never logged: a page's footstep edits live in TAKE.edits.json
            raise ValueError("a footstep edit is not a pointer log's (edits live in TAKE.edits.json)")
        extra = set(entry["msg"]) - set(msg)
        if extra:  # the writer logs a message as validated: exactly its schema's fields
            raise ValueError(f"message: unknown field {jsonfile.shown_text(str(min(extra)))}")
        return {"at": at, "msg": msg}
    if keys == {"open"} and isinstance(entry["open"], dict):
        return _checked_values(entry)
    if keys == {"close"} and isinstance(entry["close"], str):
        return _checked_values(entry)
    if keys == {"action", "after"}:
        after = entry["after"]
        if not isinstance(entry["action"], str) or entry["action"] not in ACTIONS:
            raise ValueError(f"unknown action {jsonfile.shown_value(entry['action'])}")
        if isinstance(after, bool) or not isinstance(after, int) or not 0 <= after < 2**63:
            raise ValueError("'after' must be a non-negative integer")
        return entry
    raise ValueError("expected 'at' with one of msg, open, close, or action + after")


def _checked_values(entry: dict[str, Any]) -> dict[str, Any]:
    """``entry`` if its free-form values (``open``'s hello, ``close``'s reason) are within JSON's limits."""
    try:
        return jsonfile.check_document(entry, "")  # type: ignore[no-any-return]
    except ValueError as exc:  # jsonfile's TakeFormatError
        raise ValueError(str(exc).removeprefix(": ")) from None


def _parse_line(raw: bytes | str) -> Any:
    """One line's JSON value; ValueError says why it is not one (not UTF-8, not JSON, too deep)."""
    if isinstance(raw, bytes):
        try:
            raw = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"not UTF-8 text (byte {exc.start + 1} of the line is {raw[exc.start]:#04x}; "
                             "RFC 8259 section 8.1)") from None
    try:
        # NaN / Infinity are refused (parse_constant); numbers beyond a field's range by the schema.
        return json.loads(raw, parse_constant=_no_constant)
    except RecursionError:  # the C scanner's own guard against deep nesting
        raise ValueError(f"malformed JSON: nested deeper than {jsonfile.MAX_DEPTH} levels") from None
    except ValueError as exc:  # JSONDecodeError, or an integer of more digits than int() takes
        raise ValueError(f"malformed JSON: {jsonfile.one_line(str(exc), 120)}") from None


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number (RFC 8259 section 6)")


def _header(first: bytes | str, name: str) -> dict[str, Any]:
    """The header line, checked; the tablet by ``penwalk.tablets.check_tablet_json``."""
    try:
        header = _parse_line(first)
    except ValueError as exc:
        raise CaptureFormatError(name, 1, f"header: {exc}", hint=LINE_HINT) from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise CaptureFormatError(name, 1, f"not a {FORMAT} log (the first line must be its header)")
    try:
        jsonfile.check_document(header, "")
    except ValueError as exc:  # jsonfile's TakeFormatError
        raise CaptureFormatError(name, 1, f"header: {str(exc).removeprefix(': ')}", hint=LINE_HINT) from None
    if header.get("version") != VERSION:
        raise CaptureFormatError(name, 1, f"version {jsonfile.shown_value(header.get('version'))} is not {VERSION}",
                                 hint="this penwalk reads pointer logs of version 1")  # fmt: skip
    if "tablet" not in header:
        raise CaptureFormatError(name, 1, "the header has no tablet", hint=LINE_HINT)
    try:
        tablets.check_tablet_json(header["tablet"])
    except ValueError as exc:
        raise CaptureFormatError(name, 1, f"header: {exc}", hint=LINE_HINT) from None
    feet = header.get("feet", "alternate")  # a browser take's own mode, checked where it is used
    if not isinstance(feet, str):
        raise CaptureFormatError(name, 1, f"header: feet must be a feet mode's name, not "
                                 f"{jsonfile.shown_value(feet)}", hint=LINE_HINT)  # fmt: skip
    return header


def read_pointer_log(source: str | os.PathLike[str] | IO[str] | IO[bytes], *,
                     where: str | None = None) -> tuple[dict[str, Any], Iterator[dict[str, Any]]]:
    """The header and a streaming iterator of the validated entries.

    Every line is checked as the network's messages are (``penwalk.web.messages``) and
    more: UTF-8, strict JSON (no NaN, nothing nested deeper than JSON's limits), the
    header's ``tablet`` (``penwalk.tablets.check_tablet_json``) and each
    connection's page clock (``penwalk.web.clock.PageClock``).

    Args:
        source: a path (opened as ``penwalk.formats.input_files.open_input`` does: a regular
            file only) or an open text or binary stream (left open).
        where: the file's name in messages (default: the path, or the stream's name).

    Raises:
        CaptureFormatError: a malformed header (here) or line (while iterating), naming
            the file and line.
        InputFileError: the file cannot be opened or read.
    """
    if hasattr(source, "read"):
        f: IO[Any] = source  # type: ignore[assignment]
        name = where or str(getattr(source, "name", "<stream>"))
        owns = False
    else:
        f = input_files.open_input(source, "pointer log")
        name = where or jsonfile.one_line(os.fspath(source))
        owns = True
    try:
        header = _header(_read(f, name, 1, f.readline), name)
    except BaseException:
        if owns:
            f.close()
        raise

    def entries() -> Iterator[dict[str, Any]]:
        clock = PageClock()
        lines = iter(f)
        number = 1
        try:
            while True:
                number += 1
                line = _read(f, name, number, lambda: next(lines, None))
                if line is None:
                    return
                newline = "\n" if isinstance(line, str) else b"\n"
                if not line.endswith(newline):
                    try:
                        _parse_line(line)
                    except ValueError:
                        return  # cut off mid-write by a crash: the lines before it are the take
                if not line.strip():
                    continue
                try:
                    entry = _check_entry(_parse_line(line))
                    if "open" in entry:
                        clock.restart()
                    elif "msg" in entry:
                        clock.check(entry["msg"], entry["at"], number)
                except ValueError as exc:
                    raise CaptureFormatError(name, number, str(exc), hint=LINE_HINT) from None
                yield entry
        finally:
            if owns:
                f.close()

    return header, entries()


def _read(f: IO[Any], name: str, number: int, read: Any) -> Any:
    """``read()`` (one line), with a failed read or a text stream's decoding error as the line's error."""
    try:
        return read()
    except UnicodeDecodeError as exc:  # a text stream decodes as it reads
        raise CaptureFormatError(name, number, f"not UTF-8 text ({exc.reason}; RFC 8259 section 8.1)",
                                 hint=LINE_HINT) from None
    except OSError as exc:
        raise input_files.input_error(name, exc, "pointer log") from None


def read_pointer_log_header(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The header of a pointer log (its first line only), checked as ``read_pointer_log`` does.

    Raises:
        CaptureFormatError: a malformed header.
        InputFileError: the file cannot be opened or read.
    """
    where = jsonfile.one_line(os.fspath(path))
    with input_files.open_input(path, "pointer log") as f:
        return _header(_read(f, where, 1, f.readline), where)


def is_pointer_log(path: str | os.PathLike[str]) -> bool:
    """Whether the file is a pointer log, told by its content (the header line), not its name."""
    try:
        with open(path, "rb") as f:
            head = f.read(256)
    except OSError:
        return False
    text = head.lstrip().decode("utf-8", "replace")
    return text.startswith("{") and f'"format":"{FORMAT}"' in text.replace(" ", "")


__all__ = ["FORMAT", "VERSION", "PointerLogWriter", "is_pointer_log", "read_pointer_log", "read_pointer_log_header"]
