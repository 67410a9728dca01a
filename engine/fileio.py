"""Safe file output: every output of a run checked first, staged, then written all or none.

>>> import os, tempfile
>>> from penwalk.fileio import OutputPlan, atomic_write_text
>>> folder = tempfile.mkdtemp()
>>> plan = OutputPlan()
>>> fp = plan.add(os.path.join(folder, "walk.footprints.json"), "-o")
>>> ms = plan.add(os.path.join(folder, "walk.ms"), "--maxscript")
>>> with plan:                                   # writers inside use atomic_open as usual
...     atomic_write_text(fp, "{}")
...     os.path.exists(fp)                      # staged: nothing is in place yet
...     atomic_write_text(ms, "-- script")
False
>>> sorted(os.listdir(folder))                  # both renamed into place together
['walk.footprints.json', 'walk.ms']
>>> OutputPlan().add(fp, "-o")
Traceback (most recent call last):
...
penwalk.errors.OutputError: -o ...walk.footprints.json already exists

The rules (what every verb that writes files follows):

* **Checked before anything is written** (``OutputPlan.add``): a path may not be empty
  or end in a separator, may not be an input of the run (same file: ``os.path.samefile``
  semantics, so symlinks, hard links and other spellings count), may not be a
  directory, a symlink or any other file that is not a regular file, and may not
  exist at all unless the run was given ``force`` (``--force``); its folder must be
  creatable and writable.  Every refusal is an ``OutputError`` (exit status 2).
* **Staged**: inside ``with plan:`` every ``atomic_open`` of the run writes a
  temporary file created exclusively (``mkstemp``: ``O_CREAT | O_EXCL``, so a planted
  symlink is never followed) in the target's folder.
* **All or none**: when the block ends normally the temporary files are renamed onto
  their targets one after the other (``os.replace``, atomic each), the files they
  replace kept under a second name until the last rename succeeded: if one fails,
  the targets renamed so far are put back as they were; when the block raises (an
  error, Ctrl-C, a signal turned into an exception) every temporary file is removed,
  folders the run created are removed again, and no target changes.
* Outside a plan, ``atomic_open`` is a plan of one file that may replace its target
  (the library's behaviour: ``save_take(take, path)`` overwrites).

A reader never sees a half-written output: either the old file or the new one.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import os
import secrets
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import IO

from .errors import OutputError

# The plan whose `with` block is running in this context (atomic_open stages into it).
_ACTIVE: contextvars.ContextVar[OutputPlan | None] = contextvars.ContextVar("penwalk_output_plan", default=None)

# errno values that mean "the output cannot be written", with the hint for each.
_WRITE_HINTS = {
    errno.ENOSPC: "free some space on that disk, or write elsewhere",
    errno.EDQUOT: "free some of your disk quota, or write elsewhere",
    errno.EFBIG: "the file is too large for that file system; write elsewhere",
    errno.EROFS: "that file system is read-only; write elsewhere",
    errno.EACCES: "you may not write there; choose another folder",
    errno.EPERM: "you may not write there; choose another folder",
}


def output_error(exc: OSError, what: str | os.PathLike[str]) -> OutputError:
    """The ``OutputError`` for an ``OSError`` raised while writing ``what``."""
    reason = exc.strerror or str(exc)
    hint = _WRITE_HINTS.get(exc.errno or 0, "check the path and the disk")
    return OutputError(f"cannot write {os.fspath(what)}: {reason}", hint=hint)


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _is_same_file(a: os.stat_result, b: os.stat_result) -> bool:
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def check_output_name(text: str | os.PathLike[str], option: str) -> Path:
    """A path given for an output option, refused when it is empty or names a folder.

    A trailing separator means a folder (``-o sub/``), which is not a file name: the
    option needs a name inside it.

    Raises:
        OutputError: the path is empty, ends in a separator, or ends in ``.``/``..``.
    """
    raw = os.fspath(text)
    if not raw:
        raise OutputError(f"{option} is empty", hint=f"give {option} a file name")
    seps = (os.sep, os.altsep) if os.altsep else (os.sep,)
    name = os.path.basename(raw)
    if raw.endswith(seps) or name in ("", ".", ".."):
        raise OutputError(f"{option} {raw!r} names a folder, not a file",
                          hint=f"give a name inside it, e.g. {option} {os.path.join(raw, 'walk')}")
    return Path(raw)


class OutputPlan:
    """The files one run will write: checked up front, staged, committed all or none.

    Args:
        inputs: the run's input files; an output that is one of them is refused.
        force: existing regular files may be replaced (``--force``).

    Attributes:
        outputs: the planned targets in order.
        written: after a commit, the targets now in place, in order.
        removed: after a commit, the stale files removed (see ``remove_if_stale``).
    """

    def __init__(self, *, inputs: Iterable[str | os.PathLike[str]] = (), force: bool = False) -> None:
        self.force = force
        self.outputs: list[Path] = []
        self.written: list[Path] = []
        self.removed: list[Path] = []
        self._options: dict[Path, str] = {}
        self._inputs: list[tuple[str, os.stat_result]] = []
        for path in inputs:
            with contextlib.suppress(OSError):
                self._inputs.append((os.fspath(path), os.stat(path)))
        self._staged: list[tuple[Path, Path]] = []  # (temporary, target)
        self._in_place: list[Path] = []  # created directly at the target (a growing capture)
        self._stale: list[Path] = []
        self._made_dirs: list[Path] = []
        self._token: contextvars.Token | None = None

    # -- checking -----------------------------------------------------------------------

    def add(self, path: str | os.PathLike[str], option: str = "output") -> Path:
        """Check one output and plan it; returns its path.

        Raises:
            OutputError: the path may not be written (see the module's rules).
        """
        target = check_output_name(path, option)
        key = Path(os.path.abspath(target))
        if key in self._options:
            raise OutputError(f"{option} {target} is also {self._options[key]}: one file cannot be two outputs",
                              hint="give each output its own name")
        self._check_target(target, option)
        self._check_folder(target.parent, option)
        self._options[key] = option
        self.outputs.append(target)
        return target

    def _check_target(self, target: Path, option: str) -> None:
        try:
            st = os.lstat(target)
        except FileNotFoundError:
            return
        except NotADirectoryError:
            raise OutputError(f"{option} {target}: a part of the path is a file, not a folder",
                              hint="choose another folder") from None
        except OSError as exc:
            raise output_error(exc, target) from None
        try:
            followed: os.stat_result | None = os.stat(target)
        except OSError:  # a dangling symlink: refused below
            followed = None
        for name, st_in in self._inputs:
            if followed is not None and _is_same_file(followed, st_in):
                raise OutputError(f"{option} {target} would overwrite the input {name}",
                                  hint="write the output under another name")
        if stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{option} {target} is a directory", hint=f"give {option} a file name inside it")
        if not stat.S_ISREG(st.st_mode):
            kind = "a symlink" if stat.S_ISLNK(st.st_mode) else "not a regular file"
            raise OutputError(f"{option} {target} is {kind}; penwalk replaces only regular files",
                              hint="remove it or choose another name")
        if not self.force:
            raise OutputError(f"{option} {target} already exists",
                              hint="add --force to replace it, or choose another name")

    def _check_folder(self, folder: Path, option: str) -> None:
        """The nearest existing ancestor must be a folder this user may write in."""
        folder = Path(os.path.abspath(folder))
        while True:
            try:
                st = os.stat(folder)
            except FileNotFoundError:
                folder = folder.parent
                continue
            except OSError as exc:
                raise output_error(exc, folder) from None
            break
        if not stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{option}: {folder} is a file, not a folder", hint="choose another folder")
        if not os.access(folder, os.W_OK | os.X_OK):
            read_only = False
            with contextlib.suppress(OSError):
                read_only = bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
            reason = "the file system is read-only" if read_only else "permission denied"
            raise OutputError(f"{option}: cannot write in {folder}: {reason}",
                              hint="choose a folder you may write in")

    def remove_if_stale(self, paths: Iterable[str | os.PathLike[str]]) -> None:
        """With ``force``: remove these files at commit unless the run wrote them.

        A take replaced as a whole must not keep the old take's exports beside the new
        footprints (they would be out of step).  Non-regular files are refused by ``add``
        and never removed here.
        """
        if not self.force:
            return
        for path in paths:
            p = Path(path)
            with contextlib.suppress(OSError):
                if stat.S_ISREG(os.lstat(p).st_mode):
                    self._stale.append(p)

    # -- staging ------------------------------------------------------------------------

    def __enter__(self) -> OutputPlan:
        self._token = _ACTIVE.set(self)
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if self._token is not None:
            _ACTIVE.reset(self._token)
            self._token = None
        if exc_type is None:
            self.commit()
        else:
            self.abort()

    def _make_folder(self, folder: Path) -> None:
        missing = []
        p = Path(os.path.abspath(folder))
        while not p.exists():
            missing.append(p)
            p = p.parent
        for p in reversed(missing):
            os.mkdir(p)
            self._made_dirs.append(p)

    def _planned(self, target: Path) -> None:
        if Path(os.path.abspath(target)) not in self._options:
            self.add(target)  # a file a writer adds (a .gltf's side-car .bin): same rules

    @contextlib.contextmanager
    def open(self, path: str | os.PathLike[str], mode: str = "w", **kwargs) -> Iterator[IO]:
        """Write one planned output into an exclusive temporary file beside it.

        The temporary file is renamed onto the target at ``commit``; if the block
        raises it is removed at once.
        """
        if mode not in ("w", "wb"):
            raise ValueError(f"atomic_open mode must be 'w' or 'wb', not {mode!r}")
        target = Path(path)
        self._planned(target)
        try:
            self._make_folder(target.parent)
            fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        except OSError as exc:
            raise output_error(exc, target) from None
        tmp = Path(tmp_name)
        # mkstemp creates 0600; outputs are ordinary files, so honour the umask like open() does.
        os.fchmod(fd, 0o666 & ~_umask())
        if "b" not in mode:
            kwargs.setdefault("encoding", "utf-8")
            kwargs.setdefault("newline", "\n")
        try:
            try:
                with os.fdopen(fd, mode, **kwargs) as f:
                    yield f
                    f.flush()
                    os.fsync(f.fileno())
            except OSError as exc:
                if isinstance(exc, OutputError):
                    raise
                raise output_error(exc, target) from exc
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            raise
        self._staged.append((tmp, target))

    def create_in_place(self, path: str | os.PathLike[str]) -> tuple[int, Path]:
        """Open a planned output for a file that grows during the run (a take's capture).

        A target that does not exist is created exclusively at its own name (so a
        crash keeps what was written); one that exists (``force``) is staged beside it
        and replaces it at ``commit``.  Either way the file is kept if the run fails
        (a capture is never thrown away).

        Returns:
            ``(fd, where)``: the open descriptor (``O_WRONLY``) and the file it writes.
        """
        target = Path(path)
        self._planned(target)
        try:
            self._make_folder(target.parent)
            if not os.path.lexists(target):
                fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
                self._in_place.append(target)
                return fd, target
            fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        except OSError as exc:
            raise output_error(exc, target) from None
        os.fchmod(fd, 0o666 & ~_umask())
        tmp = Path(tmp_name)
        self._staged.append((tmp, target))
        self._in_place.append(tmp)
        return fd, tmp

    def commit(self) -> list[Path]:
        """Rename every staged file onto its target, remove the stale ones; returns the targets."""
        for _, target in self._staged:
            with contextlib.suppress(FileNotFoundError):
                st = os.lstat(target)
                if not stat.S_ISREG(st.st_mode):  # planted after the check: still never replaced
                    self.abort()
                    raise OutputError(f"{target} is not a regular file (it appeared during the run)",
                                      hint="remove it and run again")
        written = [target for target in self._in_place if all(target != tmp for tmp, _ in self._staged)]
        # The old files stay reachable (hard links beside them) until every rename has
        # succeeded: a rename that fails puts them all back, and a crash in between
        # leaves each one under a hidden ``.NAME.*.old`` name instead of losing it.
        renamed: list[tuple[Path, Path, _Aside]] = []
        for tmp, target in self._staged:
            aside = _Aside.of(target)
            try:
                os.replace(tmp, target)
            except OSError as exc:
                aside.drop()
                self._roll_back(renamed)
                raise output_error(exc, target) from None
            renamed.append((tmp, target, aside))
            written.append(target)
        for _, _, aside in renamed:
            aside.drop()
        mine = set(map(os.path.abspath, written))
        for path in self._stale:
            if os.path.abspath(path) not in mine:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(path)
                    self.removed.append(path)
        self._staged.clear()
        self._made_dirs.clear()
        self.written = [p for p in self.outputs if os.path.abspath(p) in mine]
        return self.written

    def _roll_back(self, renamed: list[tuple[Path, Path, _Aside]]) -> None:
        """Undo a commit that failed part way: every target as it was, no temporary file left.

        A growing capture staged beside its old file goes back to its temporary name
        (and is kept, as ``abort`` keeps it): a recording is never thrown away.
        """
        for tmp, target, aside in reversed(renamed):
            with contextlib.suppress(OSError):
                if tmp in self._in_place:
                    os.replace(target, tmp)
                if aside.path is not None:
                    os.replace(aside.path, target)
                elif not aside.existed and tmp not in self._in_place:
                    os.unlink(target)
                # else: the file system has no hard links, so the old file is gone; keep the new one
        self.abort()

    def abort(self) -> None:
        """Remove every staged temporary file and the folders this run made; no target changes.

        A growing file (``create_in_place``) is kept: it holds a recording.
        """
        keep = set(self._in_place)
        for tmp, _ in self._staged:
            if tmp not in keep:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)
        self._staged = [(tmp, target) for tmp, target in self._staged if tmp in keep]
        for folder in reversed(self._made_dirs):
            with contextlib.suppress(OSError):  # not empty: something of ours is kept there
                os.rmdir(folder)
        self._made_dirs.clear()


class _Aside:
    """A target's old file under a second name (a hard link) while the commit runs."""

    def __init__(self, existed: bool, path: Path | None) -> None:
        self.existed = existed  # the target was there before the commit
        self.path = path  # its second name; None if it had none, or hard links are not possible

    @classmethod
    def of(cls, target: Path) -> _Aside:
        """Give an existing ``target`` a hidden second name beside it (created exclusively)."""
        if not os.path.lexists(target):
            return cls(False, None)
        for _ in range(100):
            aside = target.with_name(f".{target.name}.{secrets.token_hex(4)}.old")
            try:
                os.link(target, aside, follow_symlinks=False)  # fails rather than replace a name
                return cls(True, aside)
            except FileExistsError:
                continue
            except OSError:  # no hard links here (some FUSE/FAT mounts): a plain os.replace
                break
        return cls(True, None)

    def drop(self) -> None:
        """The second name is no longer needed."""
        if self.path is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.path)
            self.path = None


def active_plan() -> OutputPlan | None:
    """The plan whose ``with`` block is running in this context, if any."""
    return _ACTIVE.get()


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file that replaces ``path`` only if the block (and its plan) succeeds.

    Inside ``with plan:`` the file is staged into that plan; otherwise it is a plan of
    its own that may replace ``path``.

    Args:
        path: the final file.
        mode: ``"w"`` (text, UTF-8 unless ``encoding`` is given) or ``"wb"``.
        **kwargs: passed to ``open``.

    Yields:
        The open temporary file.
    """
    plan = _ACTIVE.get()
    if plan is not None:
        with plan.open(path, mode, **kwargs) as f:
            yield f
        return
    with OutputPlan(force=True) as single, single.open(path, mode, **kwargs) as f:
        yield f


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_open(path, "w") as f:
        f.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, "wb") as f:
        f.write(data)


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
