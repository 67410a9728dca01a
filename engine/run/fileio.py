"""Safe file output: every output of a run checked first, staged, then written all or none.

>>> import os, tempfile
>>> from penwalk.run.fileio import OutputPlan, atomic_write_text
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

The rules every verb that writes follows (checked up front, staged, committed all or none,
never replacing a file the run did not check): docs/outputs.md.
"""

from __future__ import annotations

import contextlib
import contextvars
import ctypes
import errno
import os
import re
import secrets
import shutil
import stat
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, NoReturn

from ..errors import OutputError
from ..formats.input_files import O_BINARY, O_CLOEXEC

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

# A run whose names were taken during it tries NAME-2, NAME-3, ... up to this.
MAX_OTHER_NAMES = 1000


def output_error(exc: OSError, what: str | os.PathLike[str]) -> OutputError:
    """The ``OutputError`` for an ``OSError`` raised while writing ``what``."""
    reason = exc.strerror or str(exc)
    hint = _WRITE_HINTS.get(exc.errno or 0, "check the path and the disk")
    return OutputError(f"cannot write {os.fspath(what)}: {reason}", hint=hint)


class OutputCollisionError(OutputError):
    """A file of the run appeared under its name during the run: nothing was replaced.

    Attributes:
        path: the file that appeared.
        written: the run's files, all under one other name (empty if none was free).
    """

    def __init__(self, message: str, *, path: Path, written: list[Path], hint: str) -> None:
        super().__init__(message, hint=hint)
        self.path = path
        self.written = written


def _umask() -> int:
    """The process's umask, read without changing it where the system allows (threads may be creating files)."""
    with contextlib.suppress(OSError, ValueError), open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    umask = os.umask(0o022)
    os.umask(umask)
    return umask


def _is_same_file(a: os.stat_result, b: os.stat_result) -> bool:
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def same_file(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """``a`` and ``b`` are one existing file (under any names: symlinks and hard links count)."""
    try:
        return _is_same_file(os.stat(a), os.stat(b))
    except OSError:
        return False


def _identity(path: Path) -> tuple[int, int] | None:
    """(device, inode) of the file at ``path`` itself (a symlink is not followed), or None."""
    try:
        st = os.lstat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def _load_renameat2() -> Callable[[bytes, bytes], int] | None:
    """Linux's ``renameat2`` (glibc >= 2.28), or None where there is none."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    at_fdcwd, rename_noreplace = -100, 1  # <fcntl.h>, <linux/fs.h>

    def noreplace(src: bytes, dst: bytes) -> int:
        if fn(at_fdcwd, src, at_fdcwd, dst, rename_noreplace) == 0:
            return 0
        return ctypes.get_errno()

    return noreplace


_RENAMEAT2 = _load_renameat2()
# errno of renameat2 meaning "not here": the file system (or kernel) lacks RENAME_NOREPLACE.
_NO_RENAMEAT2 = {errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP}


def rename_noreplace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
    """Move ``src`` to ``dst`` only if ``dst`` does not exist; never replaces anything.

    ``renameat2(RENAME_NOREPLACE)`` where Linux has it, else a hard link and an unlink
    (``link`` fails rather than replace a name); on a file system with neither (some
    FUSE/FAT mounts) the file is copied into a new file created exclusively.

    Raises:
        FileExistsError: ``dst`` exists (a file, a folder, a symlink: anything).
        OSError: the move failed otherwise.
    """
    if _RENAMEAT2 is not None:
        err = _RENAMEAT2(os.fsencode(src), os.fsencode(dst))
        if err == 0:
            return
        if err == errno.EEXIST:
            raise FileExistsError(err, os.strerror(err), os.fspath(dst))
        if err not in _NO_RENAMEAT2:
            raise OSError(err, os.strerror(err), os.fspath(dst))
    try:
        os.link(src, dst, follow_symlinks=False)
    except FileExistsError:
        raise
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EMLINK, errno.ENOSYS):
            raise
        _copy_exclusive(src, dst)
    os.unlink(src)


def _copy_exclusive(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
    """``src``'s bytes into a new file ``dst`` (``O_EXCL``); removed again if the copy fails."""
    fd = os.open(dst, os.O_WRONLY | os.O_CREAT | os.O_EXCL | O_CLOEXEC | O_BINARY, stat.S_IMODE(os.stat(src).st_mode))
    try:
        with os.fdopen(fd, "wb") as out, open(src, "rb") as inp:
            shutil.copyfileobj(inp, out)
            out.flush()
            os.fsync(out.fileno())
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(dst)
        raise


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


def other_name(path: Path, n: int, stem: Path | None = None) -> Path:
    """``path`` under the run's ``n``-th other name: ``walk.footprints.json`` -> ``walk-2.footprints.json``.

    A file named after the take's ``stem`` keeps its suffix after the stem; any other
    file gets the number before its first dot (``shot.png`` -> ``shot-2.png``).
    """
    name = path.name
    if stem is not None and path.parent == stem.parent and name.startswith(stem.name):
        return path.with_name(f"{stem.name}-{n}{name[len(stem.name):]}")
    match = re.match(r"(\.?[^.]*)(.*)", name)
    assert match is not None  # the pattern matches any string
    return path.with_name(f"{match[1]}-{n}{match[2]}")

class _Collision(Exception):
    """A name the commit was placing a file at is taken (internal to ``OutputPlan.commit``)."""

    def __init__(self, path: Path) -> None:
        super().__init__(os.fspath(path))
        self.path = path


class OutputPlan:
    """The files one run will write: checked up front, staged, committed all or none.

    Args:
        inputs: the run's input files; an output that is one of them is refused.
        force: existing regular files may be replaced (``--force``).
        stem: the take's stem (``-o``), so that a run whose names were taken keeps its
            files as ``STEM-2.*`` (``other_name``).

    Attributes:
        outputs: the planned targets in order.
        written: after a commit, the files now in place, in order (under the other
            name when the run's names were taken: see ``OutputCollisionError``).
        removed: after a commit, the stale files removed (see ``remove_if_stale``).
    """

    def __init__(self, *, inputs: Iterable[str | os.PathLike[str]] = (), force: bool = False,
                 stem: str | os.PathLike[str] | None = None) -> None:
        self.force = force
        self.stem = Path(stem) if stem is not None else None
        self.outputs: list[Path] = []
        self.written: list[Path] = []
        self.removed: list[Path] = []
        self._options: dict[Path, str] = {}
        self._inputs: list[tuple[str, os.stat_result]] = []
        for path in inputs:
            with contextlib.suppress(OSError):
                self._inputs.append((os.fspath(path), os.stat(path)))
        self._staged: list[tuple[Path, Path]] = []  # (temporary, target)
        self._in_place: list[Path] = []  # created directly at the target (a growing capture), or its temporary
        self._stale: list[Path] = []
        self._made_dirs: list[Path] = []
        # Files this run put in place itself (a growing capture, a Ctrl+S save): name -> (device, inode).
        # Only these may be replaced at commit without --force.
        self._mine: dict[Path, tuple[int, int]] = {}
        self._lock = threading.RLock()  # a Ctrl+S save (the engine's thread) and the final commit
        self._may_rename = True  # a checkpoint never moves the run to another name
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
        """With ``force``: remove these files at a successful commit unless the run wrote them.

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

        Raises:
            OutputError: the file cannot be created, or appeared since it was checked.
        """
        target = Path(path)
        self._planned(target)
        try:
            self._make_folder(target.parent)
            if not self.force or not os.path.lexists(target):
                fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL | O_CLOEXEC | O_BINARY, 0o666)
                self._in_place.append(target)
                self._mine[Path(os.path.abspath(target))] = os.fstat(fd).st_dev, os.fstat(fd).st_ino
                return fd, target
            fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        except FileExistsError:
            raise OutputError(f"{target} appeared after it was checked (another run writing that take?)",
                              hint="choose another name, or let that run finish first") from None
        except OSError as exc:
            raise output_error(exc, target) from None
        os.fchmod(fd, 0o666 & ~_umask())
        tmp = Path(tmp_name)
        self._staged.append((tmp, target))
        self._in_place.append(tmp)
        return fd, tmp

    @property
    def kept(self) -> list[Path]:
        """This run's growing files (``create_in_place``) on disk: kept whatever becomes of the run."""
        return [p for p in self._in_place if os.path.exists(p)]

    @contextlib.contextmanager
    def checkpoint(self) -> Iterator[OutputPlan]:
        """Write some of the planned files now (Ctrl+S during a take), by this plan's rules.

        The files written become the run's own: the final commit may replace them.  A
        name taken meanwhile by someone else is never replaced: the save fails with an
        ``OutputError`` and the final commit keeps the run under another name.
        """
        child = OutputPlan(force=self.force, stem=self.stem)
        child.outputs, child._options, child._inputs = self.outputs, self._options, self._inputs
        child._mine, child._lock, child._may_rename = self._mine, self._lock, False
        with self._lock, child:
            yield child

    # -- committing ---------------------------------------------------------------------

    def _is_mine(self, path: Path) -> bool:
        own = self._mine.get(Path(os.path.abspath(path)))
        return own is not None and own == _identity(path)

    def commit(self) -> list[Path]:
        """Put every staged file in place, remove the stale ones; returns the files written.

        Raises:
            OutputCollisionError: one of the names was taken during the run: nothing was
                replaced, the run's files are all under another name (or none is).
            OutputError: a file could not be put in place: every target is as it was.
        """
        with self._lock:
            if self.force:
                for _, target in self._staged:
                    with contextlib.suppress(FileNotFoundError):
                        if not stat.S_ISREG(os.lstat(target).st_mode):  # planted after the check: never replaced
                            self.abort()
                            raise OutputError(f"{target} is not a regular file (it appeared during the run)",
                                              hint="remove it and run again")
            growing = [t for t in self._in_place if all(t != tmp for tmp, _ in self._staged)]
            items: list[tuple[Path | None, Path]] = [*self._staged, *((None, t) for t in growing)]
            try:
                placed = self._place(items, None)
            except _Collision as taken:
                if not self._may_rename:
                    self.abort()
                    raise OutputError(f"{taken.path} appeared during the run (another run?); it was not replaced",
                                      hint="the take is saved under another name when it ends") from None
                self._commit_elsewhere(items, taken.path)
            self._done(placed)
            mine = {Path(os.path.abspath(p)) for _, p in items}
            for path in self._stale:
                if Path(os.path.abspath(path)) not in mine:
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(path)
                        self.removed.append(path)
            self.written = [p for p in self.outputs if Path(os.path.abspath(p)) in mine]
            return self.written

    def _commit_elsewhere(self, items: list[tuple[Path | None, Path]], taken: Path) -> NoReturn:
        """The run's names were taken: put the whole set under the first free other name; always raises."""
        for n in range(2, MAX_OTHER_NAMES + 1):
            if any(os.path.lexists(other_name(t, n, self.stem)) for _, t in items):
                continue
            try:
                placed = self._place(items, n)
            except _Collision:
                continue  # taken meanwhile: the files placed so far were moved back
            self._done(placed)
            # This run's earlier saves under the old names (Ctrl+S) must not stay beside another run's files.
            for _, target in items:
                if self._is_mine(target):
                    with contextlib.suppress(OSError):
                        os.unlink(target)
            moved = {Path(os.path.abspath(t)) for _, t in items}
            self.written = [other_name(p, n, self.stem) for p in self.outputs if Path(os.path.abspath(p)) in moved]
            where = _describe(self.written, other_name(self.stem, n, self.stem) if self.stem is not None else None)
            raise OutputCollisionError(f"{taken} appeared while this run was writing it (another run?); nothing was "
                                       f"replaced: this run's files are saved as {where}", path=taken,
                                       written=self.written, hint="compare the two takes and keep the one you want "
                                       "(docs/outputs.md)")
        self.abort()
        raise OutputCollisionError(f"{taken} appeared while this run was writing it, and so did every other name "
                                   f"up to -{MAX_OTHER_NAMES}; nothing was written", path=taken, written=[],
                                   hint="clear the folder of old takes, or write elsewhere")

    def _place(self, items: list[tuple[Path | None, Path]], n: int | None) -> list[_Placed]:
        """Each file at its target (or its ``n``-th other name); all of them, or none (then raises).

        A name that did not exist at the check is taken with a no-replace rename, so a
        file someone else put there meanwhile is never replaced (``_Collision``); with
        ``force`` or a file of this run (``_mine``) it is replaced atomically, the old
        file kept under a second name until every file is in place.
        """
        placed: list[_Placed] = []
        for src, target in items:
            dest = target if n is None else other_name(target, n, self.stem)
            if src is None and n is None:
                continue  # a growing file, already at its name
            origin = src if src is not None else target  # a growing file moves from its name
            aside = _Aside(False, None)
            try:
                if src is not None and (self.force or self._is_mine(dest)):
                    aside = _Aside.of(dest)
                    os.replace(origin, dest)
                else:
                    rename_noreplace(origin, dest)
            except FileExistsError:
                self._roll_back(placed)
                raise _Collision(dest) from None
            except OSError as exc:
                aside.drop()
                self._roll_back(placed)
                self.abort()
                raise output_error(exc, dest) from None
            except BaseException:  # interrupted (a signal turned into an exception): still all or none
                aside.drop()
                self._roll_back(placed)
                self.abort()
                raise
            placed.append(_Placed(origin, dest, aside, _identity(dest)))
        return placed

    def _done(self, placed: list[_Placed]) -> None:
        """Every file is in place: drop the second names, note the files as this run's own."""
        for p in placed:
            p.aside.drop()
            if p.ident is not None:
                self._mine[Path(os.path.abspath(p.dest))] = p.ident
        self._staged.clear()
        self._made_dirs.clear()

    def _roll_back(self, placed: list[_Placed]) -> None:
        """Undo the placing of files so far: each back where it was, every target as before.

        A file is moved back only while its name still holds it (nothing of anyone else's
        is moved or removed), and never onto a name that is taken: a growing capture is
        never thrown away.
        """
        for p in reversed(placed):
            with contextlib.suppress(OSError):
                if p.aside.existed and p.aside.path is None:
                    continue  # the file system has no hard links, so the old file is gone; keep the new one
                if p.ident is not None and _identity(p.dest) == p.ident:
                    rename_noreplace(p.dest, p.origin)
                if p.aside.path is not None:
                    os.replace(p.aside.path, p.dest)
                    p.aside.path = None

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


def _describe(paths: list[Path], stem: Path | None) -> str:
    """``t-2.*`` for the files named after ``stem``, plus every other one by name."""
    named = [p for p in paths if stem is not None and p.parent == stem.parent and p.name.startswith(stem.name)]
    parts = [f"{stem}.*"] if named and stem is not None else []
    return " and ".join([*parts, *(str(p) for p in paths if p not in named)])


@dataclass
class _Placed:
    """A file the commit put in place: where it was, where it is (its identity there), the old file's second name."""

    origin: Path
    dest: Path
    aside: _Aside
    ident: tuple[int, int] | None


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
