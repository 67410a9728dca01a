"""One exception tree for penwalk; each class is also the builtin it resembles.

>>> from penwalk.errors import CaptureFormatError, PenwalkError
>>> err = CaptureFormatError("walk.hid", 12, "length 10 but 9 bytes follow")
>>> str(err)
'walk.hid:12: length 10 but 9 bytes follow'
>>> isinstance(err, (PenwalkError, ValueError))
True

Catch ``PenwalkError`` for anything penwalk raises on purpose; the CLI turns it
into a one-line reason plus ``hint`` and a non-zero exit status.
"""

from __future__ import annotations


class PenwalkError(Exception):
    """Root of every error penwalk raises on purpose.

    Attributes:
        hint: one line telling the user what to do about it (may be empty).
        exit_status: the CLI's exit status for this error.
    """

    hint: str = ""
    exit_status: int = 1

    def __init__(self, message: str, *, hint: str = "") -> None:
        super().__init__(message)
        if hint:
            self.hint = hint


class DeviceNotFoundError(PenwalkError, LookupError):
    """No supported tablet (or not the node asked for)."""

    hint = "connect a Wacom Intuos/Intuos2, check `penwalk devices`, or try `penwalk demo`"


class DevicePermissionError(PenwalkError, PermissionError):
    """The tablet's node exists but this user may not open it."""


class DeviceDisconnectedError(PenwalkError, ConnectionError):
    """The tablet went away (unplug or read error) during a take."""


class ModeSwitchError(PenwalkError, OSError):
    """The tablet did not confirm Wacom mode after the retries."""


class CaptureFormatError(PenwalkError, ValueError):
    """A capture file is malformed; names the file and line.

    Attributes:
        path: the file.
        line: 1-based line number (0 when the whole file is at fault).
    """

    exit_status = 2

    def __init__(self, path: object, line: int, reason: str, *, hint: str = "") -> None:
        self.path = str(path)
        self.line = line
        self.reason = reason
        where = f"{self.path}:{line}" if line else self.path
        super().__init__(f"{where}: {reason}", hint=hint or "the capture is damaged; re-record or repair that line")


class InputFileError(PenwalkError, OSError):
    """An input file cannot be read: missing, not a regular file, unreadable, or a read failed.

    Attributes:
        path: the file as given.
    """

    exit_status = 2

    def __init__(self, path: object, reason: str, *, hint: str = "") -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}", hint=hint or "check the file's path")


class UnsupportedTabletError(PenwalkError, LookupError):
    """A capture (or device) of a tablet penwalk does not know how to read."""

    exit_status = 2


class ParameterError(PenwalkError, ValueError):
    """An invalid option or parameter value."""

    hint = "see `penwalk VERB --help` for the options and their ranges"
    exit_status = 2


class OutputError(PenwalkError, OSError):
    """An output cannot or may not be written (exists, is an input, not a regular file, disk full...)."""

    exit_status = 2


class TakeFormatError(PenwalkError, ValueError):
    """A footprints / keyframes JSON file is not what penwalk wrote."""

    hint = "give a file penwalk wrote (re-export or re-record it if it was edited or damaged)"
    exit_status = 2


class HandlerError(PenwalkError, RuntimeError):
    """An event handler raised; chained to the original exception."""
