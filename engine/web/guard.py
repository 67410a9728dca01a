"""The page server's connections: admitted, capped and timed out, so no client without the token costs the performer.

>>> from penwalk.web.guard import ConnectionLimits
>>> limits = ConnectionLimits.for_fd_limit(256, in_use=30)   # RLIMIT_NOFILE 256, 30 descriptors open
>>> limits.total, limits.untrusted, limits.per_peer
(162, 154, 40)
>>> ConnectionLimits.for_fd_limit(20_000, in_use=30).total   # never more than MAX_CONNECTIONS
1024

``ConnectionGuard`` owns the server's accept path (idle time-outs, caps below the descriptor
limit, a slot for the token, accept errors); ``ServerLog`` says what happened on stderr at
most once per ``LOG_INTERVAL_S`` per kind, never a traceback.  The rules: docs/web.md,
"Clients without the token".
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import logging
import os
import socket
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final, TextIO

from aiohttp import web

IDLE_TIMEOUT_S: Final = 5.0
ACCEPT_PAUSE_S: Final = 1.0
ACCEPT_BATCH: Final = 8  # accepts per wake: the loop reads the connections' requests in between
RESERVED_FDS: Final = 64  # descriptors kept for the take's own files (Save, the exports, the window)
MAX_CONNECTIONS: Final = 1024  # one performer's page needs a handful
TRUSTED_RESERVE: Final = 8  # slots untrusted connections never fill: the page, its files, the WebSocket
LOG_INTERVAL_S: Final = 30.0
_WINDOWS_FD_LIMIT: Final = 512  # _getmaxstdio()'s default (Microsoft C runtime docs): where there is no rlimit
# accept(2), Linux: these are network errors of the pending connection, "treat them like EAGAIN by retrying".
_RETRY_ACCEPT: Final = frozenset({errno.ENETDOWN, errno.EPROTO, errno.ENOPROTOOPT, errno.EHOSTDOWN,
                                  errno.EHOSTUNREACH, errno.EOPNOTSUPP, errno.ENETUNREACH, errno.ECONNABORTED}
                                 | ({errno.ENONET} if hasattr(errno, "ENONET") else set()))


@dataclass(frozen=True)
class ConnectionLimits:
    """How many connections the server keeps: in all, not yet trusted, untrusted from one address."""

    total: int
    untrusted: int
    per_peer: int

    @classmethod
    def for_fd_limit(cls, fd_limit: int, *, in_use: int) -> ConnectionLimits:
        """The limits for a process that may open ``fd_limit`` descriptors and has ``in_use`` open."""
        total = max(4, min(MAX_CONNECTIONS, fd_limit - in_use - RESERVED_FDS))
        untrusted = max(2, total - min(TRUSTED_RESERVE, total // 4))
        # A connection is heard about three loop wakes after its accept: the per-address cap
        # must let more than that many accepts by before a new one is the oldest there.
        return cls(total=total, untrusted=untrusted, per_peer=max(min(4 * ACCEPT_BATCH, untrusted), total // 4))

    @classmethod
    def from_rlimit(cls) -> ConnectionLimits:
        """The limits for this process now (``RLIMIT_NOFILE``'s soft limit, the descriptors open)."""
        try:
            import resource  # POSIX only
        except ImportError:  # Windows: no RLIMIT_NOFILE; its C runtime's default stdio limit
            return cls.for_fd_limit(_WINDOWS_FD_LIMIT, in_use=_open_descriptors())
        soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
        if soft == resource.RLIM_INFINITY:
            soft = 1 << 20
        return cls.for_fd_limit(soft, in_use=_open_descriptors())


def _open_descriptors() -> int:
    for folder in ("/proc/self/fd", "/dev/fd"):
        with contextlib.suppress(OSError):
            return len(os.listdir(folder))
    return RESERVED_FDS  # unknown: assume as many again as the reserve


class ServerLog:
    """One line per kind of event on ``out`` (stderr), at most one per ``LOG_INTERVAL_S`` per kind.

    Attributes:
        counts: how often each kind happened (said or not).
    """

    def __init__(self, out: TextIO | None = None, *, clock: Callable[[], float] = time.monotonic) -> None:
        self._out = out
        self._clock = clock
        self.counts: dict[str, int] = {}
        self._said_at: dict[str, float] = {}
        self._unsaid: dict[str, int] = {}

    def report(self, kind: str, text: str) -> None:
        """``kind`` happened (``text`` says it, one line); said now unless said within the interval."""
        self.counts[kind] = self.counts.get(kind, 0) + 1
        now = self._clock()
        said = self._said_at.get(kind)
        if said is not None and now - said < LOG_INTERVAL_S:
            self._unsaid[kind] = self._unsaid.get(kind, 0) + 1
            return
        more = self._unsaid.pop(kind, 0)
        self._said_at[kind] = now
        self._say(text + (f" (and {more} more like it since)" if more else ""))

    def close(self) -> None:
        """Say how many of each kind were not said since its last line."""
        for kind, more in self._unsaid.items():
            self._say(f"{more} more: {kind}")
        self._unsaid.clear()

    def _say(self, text: str) -> None:
        out = self._out if self._out is not None else sys.stderr
        print("penwalk: web: " + " ".join(text.split()), file=out, flush=True)

    def logger(self) -> logging.Logger:
        """A logger for aiohttp's request handlers: each record one line here, no traceback."""
        log = logging.Logger("penwalk.web.aiohttp", logging.INFO)  # not in the logging tree: nothing else sees it
        log.propagate = False
        log.addHandler(_OneLine(self))
        return log


class _OneLine(logging.Handler):
    def __init__(self, log: ServerLog) -> None:
        super().__init__(logging.INFO)
        self._log = log

    def emit(self, record: logging.LogRecord) -> None:
        exc = record.exc_info[1] if record.exc_info else None
        text = record.getMessage()
        kind = str(record.msg)
        if exc is not None:
            text += f": {type(exc).__name__}: {exc}"
            kind += f": {type(exc).__name__}"
        self._log.report(kind, text)


class _Entry:
    """One accepted connection: its address, its socket, then its transport; whether it is trusted."""

    __slots__ = ("peer", "conn", "transport", "trusted", "heard", "gone")

    def __init__(self, peer: str, conn: socket.socket) -> None:
        self.peer = peer
        self.conn: socket.socket | None = conn
        self.transport: asyncio.Transport | None = None
        self.trusted = False
        self.heard = False  # it has sent something (the performer's page sends its request at once)
        self.gone = False


class _Untrusted:
    """Untrusted connections, oldest first: the silent ones, and those that have begun a request."""

    __slots__ = ("silent", "heard")

    def __init__(self) -> None:
        self.silent: dict[_Entry, None] = {}
        self.heard: dict[_Entry, None] = {}

    def __len__(self) -> int:
        return len(self.silent) + len(self.heard)

    def add(self, entry: _Entry) -> None:
        (self.heard if entry.heard else self.silent)[entry] = None

    def discard(self, entry: _Entry) -> None:
        self.silent.pop(entry, None)
        self.heard.pop(entry, None)

    def oldest(self) -> _Entry | None:
        """The connection to close first: the oldest silent one, else the oldest that spoke."""
        for group in (self.silent, self.heard):
            if group:
                return next(iter(group))
        return None


class GuardedHandler(web.RequestHandler):
    """aiohttp's request handler, telling the guard what it hears and when its connection ends."""

    __slots__ = ("_guard", "_entry")

    def __init__(self, guard: ConnectionGuard, entry: _Entry, manager: web.Server, **kwargs: Any) -> None:
        self._guard = guard
        self._entry = entry
        super().__init__(manager, **kwargs)

    def data_received(self, data: bytes) -> None:
        """The first bytes of a connection make it one that has begun a request."""
        if not self._entry.heard:
            self._guard.heard(self._entry)
        super().data_received(data)

    def connection_lost(self, exc: BaseException | None) -> None:
        """The guard counts the connection no more."""
        self._guard.forget(self._entry)
        super().connection_lost(exc)


class ConnectionGuard:
    """The accept path of one listening socket, with the caps and timeouts of the module docstring.

    Args:
        sock: the listening socket (non-blocking).
        log: where events are said.
        limits: the caps (default: ``ConnectionLimits.from_rlimit()`` when ``start`` runs).

    Attributes:
        evicted: connections closed to make room, by cap (``"per address"``, ``"in all"``).
        refused: connections closed at once because every slot was trusted.
    """

    def __init__(self, sock: socket.socket, log: ServerLog, limits: ConnectionLimits | None = None) -> None:
        self.sock = sock
        self.log = log
        self.limits = limits
        self.evicted: dict[str, int] = {"per address": 0, "in all": 0}
        self.refused = 0
        self.accepted = 0
        self._total = 0
        self._untrusted = _Untrusted()
        self._by_peer: dict[str, _Untrusted] = {}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._make: Callable[[_Entry], web.RequestHandler] | None = None
        self._resume: asyncio.TimerHandle | None = None
        self._pending: set[asyncio.Task[None]] = set()
        self._previous_handler: Any = None

    @property
    def connections(self) -> int:
        """Connections open now (accepted and not yet closed)."""
        return self._total

    @property
    def untrusted_connections(self) -> int:
        """Connections open now that have not shown the token."""
        return len(self._untrusted)

    def start(self, server: web.Server, **handler_kwargs: Any) -> None:
        """Accept on the running loop; each connection gets a ``GuardedHandler`` of ``server``."""
        loop = asyncio.get_running_loop()
        self._loop = loop
        if self.limits is None:
            self.limits = ConnectionLimits.from_rlimit()
        kwargs = {"keepalive_timeout": IDLE_TIMEOUT_S, "access_log": None, "logger": self.log.logger(),
                  **handler_kwargs}
        self._make = lambda entry: GuardedHandler(self, entry, server, loop=loop, **kwargs)
        self._previous_handler = loop.get_exception_handler()
        loop.set_exception_handler(self._loop_exception)
        loop.add_reader(self.sock.fileno(), self._accept)

    def stop(self) -> None:
        """Stop accepting (the connections are aiohttp's to close); idempotent."""
        loop = self._loop
        if loop is None:
            return
        self._loop = None
        if self._resume is not None:
            self._resume.cancel()
        loop.remove_reader(self.sock.fileno())
        for task in self._pending:
            task.cancel()
        if loop.get_exception_handler() == self._loop_exception:
            loop.set_exception_handler(self._previous_handler)

    # -- accepting ------------------------------------------------------------------------

    def _accept(self) -> None:
        for _ in range(ACCEPT_BATCH):
            try:
                conn, address = self.sock.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                if exc.errno in _RETRY_ACCEPT:
                    continue  # that connection failed, not the socket
                self._pause(exc)
                return
            conn.setblocking(False)
            self.accepted += 1
            self._admit(conn, str(address[0]))

    def _pause(self, exc: OSError) -> None:
        """Accepting fails (out of descriptors...): pause, say so once, try again."""
        loop = self._loop
        assert loop is not None
        name = errno.errorcode.get(exc.errno or 0, str(exc.errno))
        self.log.report(f"accept failed: {name}", f"cannot accept connections ({exc.strerror}, {name}): "
                        f"pausing {ACCEPT_PAUSE_S:g} s; {self._total} connections open")
        loop.remove_reader(self.sock.fileno())
        self._resume = loop.call_later(ACCEPT_PAUSE_S, self._resume_accepting)

    def _resume_accepting(self) -> None:
        self._resume = None
        if self._loop is not None:
            self._loop.add_reader(self.sock.fileno(), self._accept)

    def _admit(self, conn: socket.socket, peer: str) -> None:
        limits = self.limits
        assert limits is not None and self._make is not None and self._loop is not None
        same = self._by_peer.get(peer)
        if same is not None and len(same) >= limits.per_peer:
            self._evict(same.oldest(), "per address")
        if len(self._untrusted) >= limits.untrusted:
            self._evict(self._untrusted.oldest(), "in all")
        if self._total >= limits.total:
            conn.close()
            self.refused += 1
            self.log.report("refused", f"refused a connection from {peer}: all {limits.total} connections "
                            "are the performer's")
            return
        entry = _Entry(peer, conn)
        self._total += 1
        self._untrusted.add(entry)
        self._by_peer.setdefault(peer, _Untrusted()).add(entry)
        task = self._loop.create_task(self._connect(entry))
        self._pending.add(task)
        task.add_done_callback(self._pending.discard)

    async def _connect(self, entry: _Entry) -> None:
        """Hand the socket to aiohttp (its transport and request handler)."""
        conn, loop, make = entry.conn, self._loop, self._make
        if conn is None or loop is None or make is None or entry.gone:
            return  # closed to make room before it was even handed over
        entry.conn = None  # from here on the transport owns the socket (and closes it if this fails)
        try:
            transport, _ = await loop.connect_accepted_socket(lambda: make(entry), conn)
        except asyncio.CancelledError:
            self.forget(entry)
            raise
        except Exception as exc:  # noqa: BLE001 - said in one line; that connection is closed
            self.forget(entry)
            conn.close()
            self.log.report(f"connection failed: {type(exc).__name__}",
                            f"could not serve a connection from {entry.peer}: {type(exc).__name__}: {exc}")
            return
        entry.transport = transport
        if entry.gone:  # closed to make room while it was being handed over
            transport.abort()

    # -- the connections' states -----------------------------------------------------------

    def heard(self, entry: _Entry) -> None:
        """The connection sent its first bytes: closed to make room only after the silent ones."""
        entry.heard = True
        if not entry.trusted and not entry.gone:
            self._untrusted.discard(entry)
            self._untrusted.add(entry)
            same = self._by_peer[entry.peer]
            same.discard(entry)
            same.add(entry)

    def trust(self, protocol: Any) -> None:
        """A request on this connection carried the token: it is never closed to make room."""
        entry = getattr(protocol, "_entry", None) if isinstance(protocol, GuardedHandler) else None
        if entry is None or entry.trusted or entry.gone:
            return
        entry.trusted = True
        self._untrusted.discard(entry)
        self._discard_peer(entry)

    def forget(self, entry: _Entry) -> None:
        """The connection is closed."""
        if entry.gone:
            return
        entry.gone = True
        self._total -= 1
        self._untrusted.discard(entry)
        self._discard_peer(entry)

    def _discard_peer(self, entry: _Entry) -> None:
        same = self._by_peer.get(entry.peer)
        if same is not None:
            same.discard(entry)
            if not same:
                del self._by_peer[entry.peer]

    def _evict(self, entry: _Entry | None, cap: str) -> None:
        if entry is None:
            return
        self.evicted[cap] += 1
        limits = self.limits
        assert limits is not None
        if cap == "per address":
            text = (f"{entry.peer} holds more than {limits.per_peer} connections without the token: "
                    "its oldest make room for new ones")
        else:
            text = (f"more than {limits.untrusted} connections without the token: the oldest make room "
                    f"for new ones (the first from {entry.peer})")
        self.log.report(f"evicted: {cap}", text)
        self._close(entry)

    def _close(self, entry: _Entry) -> None:
        self.forget(entry)
        if entry.transport is not None:
            entry.transport.abort()  # at once: its descriptor is what the next connection needs
        elif entry.conn is not None:
            entry.conn.close()
            entry.conn = None

    # -- the loop's errors about this server -------------------------------------------------

    def _loop_exception(self, loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        protocol = context.get("protocol")
        transport = context.get("transport")
        if transport is not None and protocol is None:
            with contextlib.suppress(AttributeError, NotImplementedError):
                protocol = transport.get_protocol()
        if isinstance(protocol, GuardedHandler):
            exc = context.get("exception")
            kind = f"{context.get('message')}: {type(exc).__name__}" if exc is not None else str(context.get("message"))
            self.log.report(kind, f"{context.get('message')}" + (f": {type(exc).__name__}: {exc}" if exc else ""))
            return
        if self._previous_handler is not None:
            self._previous_handler(loop, context)
        else:
            loop.default_exception_handler(context)


__all__ = ["ACCEPT_PAUSE_S", "IDLE_TIMEOUT_S", "ConnectionGuard", "ConnectionLimits", "GuardedHandler", "ServerLog"]
