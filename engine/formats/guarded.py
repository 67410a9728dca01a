r"""A capture file written as the take goes, which stops instead of raising when the disk fills.

>>> import os, tempfile
>>> from penwalk.formats.guarded import GuardedWriter
>>> fd = os.open(os.path.join(tempfile.mkdtemp(), "c.hid"), os.O_WRONLY | os.O_CREAT | os.O_EXCL)
>>> sink = GuardedWriter(fd, "c.hid")
>>> sink.write(b"D: 0\n"), sink.close(), sink.error, sink.bytes_written
(5, None, None, 5)
"""

from __future__ import annotations

import os
from collections.abc import Callable


class GuardedWriter:
    """A binary file on a raw descriptor that stops, instead of raising, when the disk is full.

    ``penwalk record`` writes its capture through one: a take must go on (its footprints
    are in memory) when the disk fills up.  Writes are buffered; ``flush`` hands them to
    ``write`` (``os.write``), and the first ``OSError`` (ENOSPC, EDQUOT, EIO...) is kept
    in ``error``: what fitted stays in the file (its last line may be cut, which
    readers recover), later writes are counted and dropped.

    Args:
        fd: the open descriptor (closed by ``close``).
        name: the file's name, for messages.
        write: the system call (tests pass a fake that raises ENOSPC).
        on_error: told the error once, when it happens (to say so at once).

    Attributes:
        error: the write error that stopped the file, or None.
        bytes_written: bytes the file holds.
        bytes_dropped: bytes given after the error.
    """

    def __init__(self, fd: int, name: str, *, write: Callable[[int, memoryview], int] = os.write,
                 on_error: Callable[[OSError], None] | None = None) -> None:
        self._fd = fd
        self._on_error = on_error
        self.name = name
        self._write = write
        self._buffer = bytearray()
        self.error: OSError | None = None
        self.bytes_written = 0
        self.bytes_dropped = 0
        self.closed = False

    def write(self, data: bytes) -> int:
        """Buffer ``data`` (dropped once the file has failed)."""
        if self.error is not None:
            self.bytes_dropped += len(data)
        else:
            self._buffer += data
            if len(self._buffer) >= 1 << 16:
                self.flush()
        return len(data)

    def flush(self) -> None:
        """Write the buffer out; on the first error keep it in ``error`` and stop."""
        data = bytes(self._buffer)  # a copy: an error's traceback may keep views of it alive
        del self._buffer[:]
        done = 0
        try:
            while done < len(data) and self.error is None:
                done += self._write(self._fd, memoryview(data)[done:])
        except OSError as exc:
            self.error = exc
            self.bytes_dropped += len(data) - done
        finally:
            self.bytes_written += done
        if self.error is not None and self._on_error is not None:
            on_error, self._on_error = self._on_error, None
            on_error(self.error)

    def fileno(self) -> int:
        """The descriptor."""
        return self._fd

    def close(self) -> None:
        """Flush, fsync (errors kept in ``error``) and close the descriptor; idempotent."""
        if self.closed:
            return
        self.closed = True
        try:
            self.flush()
            if self.error is None:
                try:
                    os.fsync(self._fd)
                except OSError as exc:
                    self.error = exc
                    if self._on_error is not None:
                        self._on_error(exc)
        finally:
            os.close(self._fd)
