"""The add-on's live-link listener: penwalk's takes received on threads, handed to Blender's main thread (bpy-free).

>>> from penwalk.blender_addon.listener import Listener
>>> listener = Listener(port=0)
>>> listener.host, listener.port > 0, str(listener.address).startswith("127.0.0.1:")
('127.0.0.1', True, True)
>>> listener.take_events(), listener.close()
([], None)

Each connection gets a thread that reads frames (``formats.livelink``: bounded size and rate,
versioned), checks the hello's token and answers ``welcome`` or ``refused``; checked messages
go to a bounded inbox that Blender's main thread empties with ``take_events`` (never waiting).
Rules and reasons: docs/blender-live.md.
"""

from __future__ import annotations

import collections
import contextlib
import itertools
import math
import queue
import secrets
import socket
import threading
import time
from typing import Any, Final

try:  # inside penwalk_blender.zip: the vendored copy beside this file
    from . import livelink as wire  # type: ignore[attr-defined]  # the vendored copy exists only in the zip
except ImportError:  # inside the penwalk package
    from ..formats import livelink as wire

DEFAULT_HOST: Final = wire.DEFAULT_HOST  # loopback: only this machine's penwalk can link
INBOX_SIZE: Final = 2000  # messages waiting for the main thread; a full inbox holds the sender back (TCP)
MAX_CONNECTIONS: Final = 8  # one penwalk needs one; past this the oldest without the token is closed
NOTES: Final = 8  # what the panel shows of what happened
MAX_FPS: Final = 1000.0
TICK_S: Final = 0.05  # how often Blender's main thread empties the inbox (live.tick): 20 times a second


def check_hello(message: dict[str, Any], token: str) -> dict[str, Any]:
    """A hello's take name, frame rate, start frame and params, checked; raises ``LinkError`` saying what is wrong."""
    if message.get("type") != "hello":
        raise wire.LinkError("the first message must be a hello")
    if not wire.token_matches(message.get("token"), token):
        raise wire.LinkError("wrong token")
    name, fps, start, params = (message.get(k) for k in ("take", "fps", "start_frame", "params"))
    if not isinstance(name, str) or not 0 < len(name) <= 200:
        raise wire.LinkError("the hello's take must be a name of 1..200 characters")
    for what, value, lo, hi in (("fps", fps, 0.0, MAX_FPS), ("start_frame", start, -1e6, 1e6)):
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) \
                or not lo <= value <= hi or (what == "fps" and value <= 0):  # fmt: skip
            raise wire.LinkError(f"the hello's {what} must be a number in {lo:g}..{hi:g}")
    if not isinstance(params, dict):
        raise wire.LinkError("the hello's params must be an object")
    return {"take": name, "fps": float(message["fps"]), "start_frame": float(message["start_frame"]), "params": params}


class Listener:
    """Listens on ``host:port`` (0: any free port) for one penwalk at a time, with a token made here."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = 0, token: str | None = None) -> None:
        self.token = token or secrets.token_urlsafe(18)
        self._sock = socket.create_server((host, port))
        self.host, self.port = self._sock.getsockname()[:2]
        self.address = wire.Address(self.host, self.port, self.token)
        self.inbox: queue.Queue[tuple[str, int, Any]] = queue.Queue(INBOX_SIZE)
        self.notes: collections.deque[str] = collections.deque(maxlen=NOTES)
        self._closed = threading.Event()
        self._lock = threading.Lock()
        self._conns: set[socket.socket] = set()
        self._untrusted: list[socket.socket] = []  # connections that have not shown the token, oldest first
        self._ids = itertools.count(1)
        self._accepting = threading.Thread(target=self._accept, name="penwalk-live-accept", daemon=True)
        self._accepting.start()

    def _note(self, text: str) -> None:
        self.notes.append(f"{time.strftime('%H:%M:%S')} {text}")

    def close(self) -> None:
        """Stop listening and close every link."""
        self._closed.set()
        with contextlib.suppress(OSError):
            self._sock.shutdown(socket.SHUT_RDWR)
        self._sock.close()
        with self._lock:
            conns = list(self._conns)
        for conn in conns:
            with contextlib.suppress(OSError):
                conn.shutdown(socket.SHUT_RDWR)

    def take_events(self, limit: int = INBOX_SIZE) -> list[tuple[str, int, Any]]:
        """What arrived, in order, without waiting.

        Events: ``("linked", link, hello)``, ``("message", link, msg)``, ``("closed", link, reason)``.
        """
        out: list[tuple[str, int, Any]] = []
        with contextlib.suppress(queue.Empty):
            while len(out) < limit:
                out.append(self.inbox.get_nowait())
        return out

    def _accept(self) -> None:
        while not self._closed.is_set():
            try:
                conn, peer = self._sock.accept()
            except OSError:
                if self._closed.is_set():
                    return
                time.sleep(0.1)  # EMFILE and the like: let descriptors free up rather than spin
                continue
            with self._lock:
                evict = None
                if len(self._conns) >= MAX_CONNECTIONS and self._untrusted:
                    evict = self._untrusted.pop(0)  # the oldest without the token makes room: a flood never locks out
                full = len(self._conns) >= MAX_CONNECTIONS and evict is None
                if not full:
                    self._conns.add(conn)
                    self._untrusted.append(conn)
            if evict is not None:
                with contextlib.suppress(OSError):
                    evict.shutdown(socket.SHUT_RDWR)
            if full:
                self._note(f"closed a connection from {peer[0]}: {MAX_CONNECTIONS} links already open")
                conn.close()
                continue
            threading.Thread(target=self._serve, args=(conn, peer), name="penwalk-live-link", daemon=True).start()

    def _refuse(self, conn: socket.socket, peer: Any, reason: str) -> None:
        self._note(f"refused {peer[0]}: {reason}")
        with contextlib.suppress(OSError, wire.LinkError):
            conn.sendall(wire.encode({"type": "refused", "reason": reason}))

    def _serve(self, conn: socket.socket, peer: Any) -> None:
        link = next(self._ids)
        linked = False
        reason = "penwalk closed the link"
        try:
            conn.settimeout(wire.HELLO_TIMEOUT_S)
            reader = wire.Reader(wire.FROM_PENWALK)
            rate = wire.Rate(wire.RECEIVE_RATE_PER_S)
            hello_by = time.monotonic() + wire.HELLO_TIMEOUT_S  # a byte at a time does not keep a slot either
            while not self._closed.is_set():
                data = conn.recv(65536)
                if not data:
                    break
                if not linked and time.monotonic() > hello_by:
                    raise TimeoutError
                for message in reader.feed(data):
                    if not rate.take():
                        raise wire.LinkError(f"flood: more than {wire.RECEIVE_RATE_PER_S:g} messages a second")
                    if not linked:
                        hello = check_hello(message, self.token)
                        conn.sendall(wire.encode({"type": "welcome"}))
                        conn.settimeout(None)  # a take may pause for hours
                        linked = True
                        with self._lock:
                            if conn in self._untrusted:
                                self._untrusted.remove(conn)
                        self._note(f"linked: take {hello['take']} from {peer[0]}")
                        self._put(("linked", link, hello))
                    else:
                        self._put(("message", link, message))
        except TimeoutError:
            reason = "no hello in time"
            self._refuse(conn, peer, reason)
        except wire.LinkError as exc:
            reason = str(exc)
            self._refuse(conn, peer, reason)
        except OSError as exc:
            reason = f"the link broke ({exc.strerror or exc})"
        finally:
            with self._lock:
                self._conns.discard(conn)
                if conn in self._untrusted:
                    self._untrusted.remove(conn)
            conn.close()
            if linked:
                self._note(f"link {link} ended: {reason}")
                self._put(("closed", link, reason))

    def _put(self, event: tuple[str, int, Any]) -> None:
        """Into the inbox, waiting while it is full (the sender is held back); gives up when closed."""
        while not self._closed.is_set():
            try:
                self.inbox.put(event, timeout=0.5)
                return
            except queue.Full:
                continue


MAX_FOOTPRINTS: Final = 10_000_000
MAX_WORLD_M: Final = 1e7


def check_footprint(fp: Any) -> dict[str, Any]:
    """A footprint message's footprint, checked: index, foot, start, end and world pose; raises ``LinkError``."""
    if not isinstance(fp, dict):
        raise wire.LinkError("a footprint must be an object")
    index, foot, world = fp.get("index"), fp.get("foot"), fp.get("world")
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < MAX_FOOTPRINTS:
        raise wire.LinkError(f"a footprint's index must be 0..{MAX_FOOTPRINTS - 1}")
    if foot not in ("left", "right") or not isinstance(world, dict):
        raise wire.LinkError(f"footprint {index}: foot must be left or right, world an object")
    values = [fp.get("start"), fp.get("end"), world.get("x"), world.get("y"), world.get("heading_deg")]
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and abs(v) <= MAX_WORLD_M
               for v in values):  # fmt: skip
        raise wire.LinkError(f"footprint {index}: start, end, x, y and heading_deg must be finite numbers")
    return fp
