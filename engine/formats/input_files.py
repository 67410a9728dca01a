"""Open the files penwalk reads: regular files only, every failure one clear error.

>>> from penwalk.formats.input_files import open_input
>>> from penwalk.errors import InputFileError
>>> try:
...     open_input("no-such-take.hid", "capture")
... except InputFileError as exc:
...     print(exc)
no-such-take.hid: no such capture file
>>> try:
...     open_input("/", "capture")
... except InputFileError as exc:
...     print(exc, "/", exc.exit_status)
/: is a directory, not a capture file / 2

Opened non-blocking and checked on the open descriptor (no FIFO, device or directory; no
race), every ``OSError`` one ``InputFileError``: docs/cli.md, "Option ranges" (input files).
"""

from __future__ import annotations

import errno
import os
import stat
from typing import BinaryIO, Final

from ..errors import InputFileError

# os.open flags that exist only on some systems (cited: Python's os module documentation, "open()
# flag constants": O_CLOEXEC and O_NONBLOCK are Unix only; O_BINARY and O_NOINHERIT Windows only).
# Windows needs O_BINARY for bytes to be written and read as given, O_NOINHERIT for close-on-exec.
O_CLOEXEC: Final = getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOINHERIT", 0)
O_NONBLOCK: Final = getattr(os, "O_NONBLOCK", 0)
O_BINARY: Final = getattr(os, "O_BINARY", 0)

_REASONS: Final = {
    errno.ENOENT: "no such {what} file",
    errno.EACCES: "permission denied (cannot read this {what} file)",
    errno.EPERM: "permission denied (cannot read this {what} file)",
    errno.EISDIR: "is a directory, not a {what} file",
    errno.ENAMETOOLONG: "file name too long",
    errno.ENOTDIR: "a part of the path is not a directory",
    errno.ELOOP: "too many levels of symbolic links",
    errno.EIO: "input/output error while reading the {what} file (a failing disk or device?)",
}


def input_error(path: str | os.PathLike[str], exc: OSError, what: str = "input") -> InputFileError:
    """The ``InputFileError`` for an ``OSError`` raised opening or reading ``path``."""
    template = _REASONS.get(exc.errno or 0)
    reason = template.format(what=what) if template else f"cannot read the {what} file: {exc.strerror or exc}"
    hint = "check the file's path"
    if exc.errno in (errno.EACCES, errno.EPERM):
        hint = "check the file's permissions (ls -l), or copy it somewhere readable"
    elif exc.errno == errno.EIO:
        hint = "copy the file to a healthy disk (ddrescue keeps what is readable) and retry"
    return InputFileError(os.fspath(path), reason, hint=hint)


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "is a directory"
    if stat.S_ISFIFO(mode):
        return "is a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "is a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "is a device node"
    return "is not a regular file"


def open_input(path: str | os.PathLike[str], what: str = "input") -> BinaryIO:
    """Open a regular file for binary reading.

    Args:
        path: the file.
        what: what the file is, for messages (``"capture"``, ``"floor plan"``...).

    Returns:
        The open file (blocking reads), positioned at its start.

    Raises:
        InputFileError: missing, not a regular file (refused without reading), or
            cannot be opened.
    """
    try:
        fd = os.open(path, os.O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_BINARY)
    except OSError as exc:
        raise input_error(path, exc, what) from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise InputFileError(os.fspath(path), f"{_kind(mode)}, not a {what} file",
                                 hint=f"give the path of a {what} file; copy a stream to a file first")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def check_input(path: str | os.PathLike[str], what: str = "input") -> None:
    """Raise ``InputFileError`` unless ``path`` is a regular file this process can open for reading."""
    open_input(path, what).close()


def read_input(path: str | os.PathLike[str], what: str = "input") -> bytes:
    """The whole content of a (small) regular file.

    Raises:
        InputFileError: as ``open_input``, or a read failed.
    """
    with open_input(path, what) as f:
        try:
            return f.read()
        except OSError as exc:
            raise input_error(path, exc, what) from None
