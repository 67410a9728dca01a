r"""``TAKE.pointer.jsonl``: every message of a browser take, as it arrived (docs/web.md).

>>> import io, json
>>> from penwalk.web.pointerlog import PointerLogWriter, read_pointer_log
>>> buf = io.StringIO()
>>> log = PointerLogWriter(buf, tablet={"model": "XD-0912-U"})
>>> log.write({"at": 5_000_000, "open": {"ua": "test"}})
>>> log.write({"at": 5_100_000, "msg": {"type": "ping", "t": 1000.0, "id": 1}})
>>> print(buf.getvalue(), end="")
{"format":"penwalk.pointer","version":1,"tablet":{"model":"XD-0912-U"}}
{"at":5000000,"open":{"ua":"test"}}
{"at":5100000,"msg":{"type":"ping","t":1000.0,"id":1}}
>>> header, entries = read_pointer_log(io.StringIO(buf.getvalue()))
>>> header["version"], [sorted(e) for e in entries]
(1, [['at', 'open'], ['at', 'msg']])

One JSON object a line.  The first is the header (``format`` ``"penwalk.pointer"``,
``version``, the virtual ``tablet``, and ``feet``: the feet mode of the take, which a
replay uses unless told otherwise); every other line has ``at``, the arrival time on
the engine's ``CLOCK_MONOTONIC`` (ns), and one of:

* ``open``: a performer's connection was accepted (its ``hello``: ``{"ua": ...}``);
* ``msg``: one accepted message, as validated (``penwalk.web.messages``);
* ``close``: the connection ended (why); its pointers still down were lifted;
* ``action``: a control took effect (``pause``, ``resume``, ``undo``, ``swap``,
  ``finish``) after ``after`` samples had been delivered, so a replay applies it at
  the same place in the stream.

Lines are written as they happen, each flushed to the OS at once (so at least once a
second; a crash loses nothing written), and the file is fsynced on close.  Reading
validates every line again (a file is as untrusted as the network); a malformed line
raises ``CaptureFormatError`` naming file and line, except a last line cut off
without its newline (a crash mid-write), which is dropped.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from typing import IO, Any, Final

from ..errors import CaptureFormatError
from .messages import MessageError, validate

FORMAT: Final = "penwalk.pointer"
VERSION: Final = 1
ACTIONS: Final = frozenset({"pause", "resume", "undo", "swap", "finish"})


def _dump(obj: dict[str, Any]) -> str:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False) + "\n"


class PointerLogWriter:
    """Writes a pointer log line by line.

    Args:
        target: a path (created exclusively: an existing file is never overwritten) or a
            text stream.
        tablet: the virtual tablet's JSON (``TabletSpec.to_json()``) for the header.
        feet: the feet mode the take was segmented with (``--feet``), for replays.

    Raises:
        FileExistsError: the path exists.
    """

    def __init__(self, target: str | os.PathLike[str] | IO[str], *, tablet: dict[str, Any],
                 feet: str | None = None) -> None:
        if hasattr(target, "write"):
            self._file: IO[str] = target  # type: ignore[assignment]
            self._owns = False
            self.path = str(getattr(target, "name", "<stream>"))
        else:
            # "x": O_CREAT | O_EXCL; line buffering: each line reaches the OS as written.
            self._file = open(target, "x", encoding="utf-8", buffering=1)  # noqa: SIM115 - closed by close()
            self._owns = True
            self.path = os.fspath(target)
        self.lines = 0
        header: dict[str, Any] = {"format": FORMAT, "version": VERSION, "tablet": tablet}
        if feet is not None:
            header["feet"] = feet
        self.write(header)

    def write(self, entry: dict[str, Any]) -> None:
        """Append one line (flushed to the OS: line buffered)."""
        self._file.write(_dump(entry))
        self.lines += 1

    def close(self) -> None:
        """Flush, fsync and close (a stream given by the caller is only flushed)."""
        if self._file.closed:
            return
        self._file.flush()
        if self._owns:
            os.fsync(self._file.fileno())
            self._file.close()

    def __enter__(self) -> PointerLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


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
            return {"at": at, "msg": validate(entry["msg"])}
        except MessageError as exc:
            raise ValueError(f"message: {exc}") from None
    if keys == {"open"} and isinstance(entry["open"], dict):
        return entry
    if keys == {"close"} and isinstance(entry["close"], str):
        return entry
    if keys == {"action", "after"}:
        after = entry["after"]
        if entry["action"] not in ACTIONS:
            raise ValueError(f"unknown action {json.dumps(entry['action'])}")
        if isinstance(after, bool) or not isinstance(after, int) or after < 0:
            raise ValueError("'after' must be a non-negative integer")
        return entry
    raise ValueError("expected 'at' with one of msg, open, close, or action + after")


def read_pointer_log(source: str | os.PathLike[str] | IO[str]) -> tuple[dict[str, Any], Iterator[dict[str, Any]]]:
    """The header and a streaming iterator of the validated entries.

    Raises:
        CaptureFormatError: a malformed header (here) or line (while iterating).
    """
    if hasattr(source, "read"):
        f: IO[str] = source  # type: ignore[assignment]
        name = str(getattr(source, "name", "<stream>"))
        owns = False
    else:
        f = open(source, encoding="utf-8", newline="")  # noqa: SIM115 - closed by the iterator
        name = os.fspath(source)
        owns = True
    try:
        first = f.readline()
        try:
            header = json.loads(first)
        except ValueError:
            header = None
        if not isinstance(header, dict) or header.get("format") != FORMAT:
            raise CaptureFormatError(name, 1, f"not a {FORMAT} log (the first line must be its header)")
        if header.get("version") != VERSION:
            raise CaptureFormatError(name, 1, f"version {header.get('version')!r} is not {VERSION}")
        if not isinstance(header.get("tablet"), dict):
            raise CaptureFormatError(name, 1, "the header has no tablet")
    except BaseException:
        if owns:
            f.close()
        raise

    def entries() -> Iterator[dict[str, Any]]:
        try:
            for number, line in enumerate(f, start=2):
                if not line.endswith("\n"):
                    try:
                        json.loads(line)
                    except ValueError:
                        return  # cut off mid-write by a crash: the lines before it are the take
                if not line.strip():
                    continue
                try:
                    entry = json.loads(line)
                except ValueError as exc:
                    raise CaptureFormatError(name, number, f"malformed JSON: {exc}") from None
                try:
                    entry = _check_entry(entry)
                except ValueError as exc:
                    raise CaptureFormatError(name, number, str(exc)) from None
                yield entry
        finally:
            if owns:
                f.close()

    return header, entries()


def is_pointer_log(path: str | os.PathLike[str]) -> bool:
    """Whether the file is a pointer log, told by its content (the header line), not its name."""
    try:
        with open(path, "rb") as f:
            head = f.read(256)
    except OSError:
        return False
    text = head.lstrip().decode("utf-8", "replace")
    return text.startswith("{") and f'"format":"{FORMAT}"' in text.replace(" ", "")


__all__ = ["FORMAT", "VERSION", "PointerLogWriter", "is_pointer_log", "read_pointer_log"]
