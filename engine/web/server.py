"""The page's server: aiohttp on the engine's own asyncio loop, one performer, a per-take token.

>>> from penwalk.web.server import WebServer, bind_socket
>>> sock = bind_socket("127.0.0.1", 0)            # bound before any file is written
>>> server = WebServer(sock, token="s3cret", page_config={"width_mm": 304.8, "height_mm": 240.6})
>>> server.url.startswith("http://127.0.0.1:") and server.url.endswith("/?token=s3cret")
True
>>> sock.close()

Routes (the page, ``/floorplan``, the performer's ``/ws``; no directory route), the token,
Origin and Host checks, one performer, message limits and clients without the token:
docs/web.md, "Messages" and "Security".
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import mimetypes
import socket
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Final

from aiohttp import WSMsgType, web

from .guard import ConnectionGuard, ConnectionLimits, ServerLog
from .messages import CLOSE_POLICY, MAX_MESSAGE_BYTES, PROTOCOL_VERSION, MessageError, RateLimit, parse_message

TOKEN_COOKIE: Final = "penwalk_token"
CLOSE_BUSY: Final = 4409  # RFC 6455 7.4.2: 4000-4999 are for applications
CLOSE_TAKEN_OVER: Final = 4001
CLOSE_FINISHED: Final = 1001  # going away: the take is over
PAGE_FILES: Final = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.js": ("index.js", "text/javascript; charset=utf-8"),
    "/index.css": ("index.css", "text/css; charset=utf-8"),
    "/link.js": ("link.js", "text/javascript; charset=utf-8"),
}
FRAME_CAP_BYTES: Final = 16 * MAX_MESSAGE_BYTES
"""aiohttp's own cap (its ``max_msg_size``: close 1009 without a reason); up to it, a message
over ``MAX_MESSAGE_BYTES`` is refused by ``parse_message`` with 1009 and the reason."""
LISTEN_BACKLOG: Final = 128  # connections the kernel completes before they are accepted (aiohttp's own default)
CLOSE_FLUSH_S: Final = 1.0  # at most this long for queued messages to leave before a close
_NO_STORE: Final = {"Cache-Control": "no-store", "X-Content-Type-Options": "nosniff", "Referrer-Policy": "no-referrer"}
_MAX_REASON: Final = 120  # a close frame's reason is at most 123 bytes (RFC 6455 5.5.1)


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port`` (0 = any free port), bound now.

    Raises:
        OSError: the address cannot be bound (in use, not an address of this machine).
    """
    infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    family, kind, proto, _, address = infos[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
        sock.listen(LISTEN_BACKLOG)
        sock.setblocking(False)
    except BaseException:
        sock.close()
        raise
    return sock


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def lan_addresses() -> list[str]:
    """The IPv4 addresses of this machine other than loopback (where a phone can reach it)."""
    found: set[str] = set()
    with contextlib.suppress(OSError):
        for info in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET):
            found.add(str(info[4][0]))
    with contextlib.suppress(OSError, ImportError):
        import fcntl
        import struct

        siocgifaddr = 0x8915  # linux/sockios.h SIOCGIFADDR
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _, name in socket.if_nameindex():
                with contextlib.suppress(OSError):
                    req = struct.pack("256s", name.encode()[:15])
                    found.add(socket.inet_ntoa(fcntl.ioctl(s.fileno(), siocgifaddr, req)[20:24]))
    return sorted(a for a in found if not ipaddress.ip_address(a).is_loopback)


@dataclass(eq=False)  # hashed by identity: kept in a set
class _Connection:
    ws: web.WebSocketResponse
    outbox: asyncio.Queue[str] = field(default_factory=asyncio.Queue)
    ended: bool = False
    writer: asyncio.Task[None] | None = None


class WebServer:
    """The page, the floor plan and the performer's WebSocket, for one take.

    Args:
        sock: the listening socket (``bind_socket``), so a busy port fails before the take.
        token: the take's random access token.
        floorplan: the ``--floorplan`` image, or None (the page draws the metre grid).
        page_config: what the page needs to draw (``width_mm``, ``height_mm``, ``scale``,
            ``leg_length_m``), sent in the ``welcome`` message.
        limits: the connection caps (default: from ``RLIMIT_NOFILE`` when the server starts).
        log: where the server's events are said (default: stderr).
    """

    def __init__(self, sock: socket.socket, *, token: str, floorplan: str | Path | None = None,
                 page_config: dict[str, Any] | None = None, limits: ConnectionLimits | None = None,
                 log: ServerLog | None = None) -> None:
        self.sock = sock
        self.token = token
        self.floorplan = Path(floorplan) if floorplan is not None else None
        self.page_config = dict(page_config or {})
        host, port = sock.getsockname()[:2]
        self.port = int(port)
        self.bound_host = str(host)
        wildcard = ipaddress.ip_address(self.bound_host).is_unspecified
        self.lan = lan_addresses() if wildcard else ([] if is_loopback(self.bound_host) else [self.bound_host])
        names = {self.bound_host, f"[{self.bound_host}]"} | set(self.lan)
        if is_loopback(self.bound_host) or wildcard:
            names |= {"localhost", "127.0.0.1", "[::1]"}
        self.allowed_hosts = frozenset(names)
        self.source: Any = None
        self._runner: web.AppRunner | None = None
        self._performer: _Connection | None = None
        self._connections: set[_Connection] = set()
        self.refused: dict[str, int] = {"token": 0, "host": 0, "origin": 0, "busy": 0}
        self.closed_reasons: list[tuple[int, str]] = []
        self.log = log or ServerLog()
        self.guard = ConnectionGuard(sock, self.log, limits)
        self._files: dict[str, bytes] = {}

    # -- addresses ------------------------------------------------------------------------

    def url_for(self, host: str) -> str:
        """The page's URL on ``host``, with the token."""
        shown = f"[{host}]" if ":" in host else host
        return f"http://{shown}:{self.port}/?token={self.token}"

    @property
    def url(self) -> str:
        """The URL to open (the first LAN address when bound to all of them)."""
        host = self.bound_host
        if ipaddress.ip_address(host).is_unspecified:
            host = self.lan[0] if self.lan else "127.0.0.1"
        return self.url_for(host)

    # -- lifecycle (on the engine's loop) -----------------------------------------------

    async def start(self, source: Any) -> dict[str, Any]:
        """Serve on the running loop, feeding ``source`` (a ``penwalk.sources.web.WebSource``)."""
        self.source = source
        source.on_output = self.send
        page = resources.files(__package__) / "page"
        self._files = {path: (page / name).read_bytes() for path, (name, _) in PAGE_FILES.items()}
        if self.floorplan is not None:
            try:
                plan = await asyncio.get_running_loop().run_in_executor(None, self.floorplan.read_bytes)
            except OSError as exc:
                self.log.report("floorplan", f"cannot read the floor plan {self.floorplan} ({exc.strerror}): "
                                "the page draws the metre grid")
            else:
                self._files["/floorplan"] = plan
        app = web.Application(middlewares=[self._guard], client_max_size=MAX_MESSAGE_BYTES)
        app.router.add_get("/", self._page)
        app.router.add_get("/index.js", self._page)
        app.router.add_get("/index.css", self._page)
        app.router.add_get("/link.js", self._page)
        app.router.add_get("/floorplan", self._floorplan)
        app.router.add_get("/ws", self._websocket)
        self._runner = web.AppRunner(app, handle_signals=False, shutdown_timeout=1.0)
        await self._runner.setup()
        assert self._runner.server is not None  # made by setup
        self.guard.start(self._runner.server)
        return {"url": self.url, "port": self.port}

    async def stop(self) -> None:
        """Tell the performer the take is over, close every connection, stop serving."""
        self.guard.stop()
        for conn in list(self._connections):
            self._queue(conn, {"type": "finished"})
            await self._close(conn, CLOSE_FINISHED, "the take is finished")
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None
        self.log.close()

    # -- HTTP -------------------------------------------------------------------------------

    @web.middleware
    async def _guard(self, request: web.Request, handler: Any) -> web.StreamResponse:
        """403 and nothing else (the connection closed) without the token or on a Host this server is not."""
        given = request.query.get("token") or request.cookies.get(TOKEN_COOKIE) or ""
        if not hmac.compare_digest(given.encode(), self.token.encode()):
            return self._forbidden("token")
        if not self.serves_host(request.host):
            return self._forbidden("host")
        self.guard.trust(request.protocol)
        return await handler(request)

    def _forbidden(self, why: str) -> web.Response:
        self.refused[why] += 1
        response = web.Response(status=403, text="forbidden\n", headers=_NO_STORE)
        response.force_close()  # a client without the token holds no connection
        return response

    def serves_host(self, host: str) -> bool:
        """Whether a request's ``Host`` names this server: one of its names, and its port.

        >>> server = WebServer(bind_socket("127.0.0.1", 0), token="t")
        >>> [server.serves_host(h.format(server.port)) for h in ("127.0.0.1:{}", "localhost:{}", "[::1]:{}")]
        [True, True, True]
        >>> [server.serves_host(h) for h in ("127.0.0.1:evil", "127.0.0.1", "evil.example:80", "127.0.0.1:+80")]
        [False, False, False, False]
        >>> server.sock.close()
        """
        name, port = host, ""
        if host.startswith("["):
            end = host.find("]") + 1
            name, rest = host[:end], host[end:]
            if rest:
                if not rest.startswith(":"):
                    return False
                port = rest[1:]
        elif ":" in host:
            name, port = host.rsplit(":", 1)
        if port == "":
            port = "80"  # RFC 9110 7.2: no port in Host is the scheme's default
        return name in self.allowed_hosts and port.isascii() and port.isdigit() and int(port) == self.port

    async def _page(self, request: web.Request) -> web.Response:
        _, content_type = PAGE_FILES[request.path]
        response = web.Response(body=self._files[request.path], headers={**_NO_STORE, "Content-Type": content_type})
        if request.path == "/":
            # The page's own requests (script, style, plan, WebSocket) then carry the token.
            response.set_cookie(TOKEN_COOKIE, self.token, httponly=True, samesite="Strict", path="/")
        return response

    async def _floorplan(self, request: web.Request) -> web.Response:
        body = self._files.get("/floorplan")
        if body is None:
            raise web.HTTPNotFound(text="no floor plan: the page draws the metre grid\n")
        assert self.floorplan is not None  # read at start
        content_type = mimetypes.guess_type(self.floorplan.name)[0] or "application/octet-stream"
        return web.Response(body=body, headers={**_NO_STORE, "Content-Type": content_type})

    # -- the performer's WebSocket -------------------------------------------------------

    async def _websocket(self, request: web.Request) -> web.StreamResponse:
        if request.headers.get("Origin") != f"http://{request.host}":
            self.refused["origin"] += 1
            return web.Response(status=403, text="forbidden\n", headers=_NO_STORE)
        ws = web.WebSocketResponse(max_msg_size=FRAME_CAP_BYTES, heartbeat=None, compress=False)
        await ws.prepare(request)
        conn = _Connection(ws)
        self._connections.add(conn)
        conn.writer = asyncio.get_running_loop().create_task(self._write(conn))
        try:
            current = self._performer
            if current is not None and not current.ended:
                if request.query.get("takeover") != "1":
                    self.refused["busy"] += 1
                    self._queue(conn, {"type": "busy", "reason": "another device is performing this take"})
                    await self._close(conn, CLOSE_BUSY, "busy: another device is performing")
                    return ws
                self._end(current, "taken over by another device")
                await self._close(current, CLOSE_TAKEN_OVER, "taken over by another device")
            await self._receive(conn)
        finally:
            self._end(conn, "connection closed")
            self._connections.discard(conn)
            if conn.writer is not None:
                conn.writer.cancel()
        return ws

    async def _receive(self, conn: _Connection) -> None:
        ws, limit, greeted = conn.ws, RateLimit(), False
        self._performer = conn
        async for frame in ws:
            arrival = time.monotonic_ns()
            if frame.type != WSMsgType.TEXT:
                if frame.type == WSMsgType.BINARY:
                    await self._close(conn, 1003, "binary messages are not accepted")
                break  # ERROR (e.g. too big: aiohttp closes with 1009) or CLOSE
            if not limit.allow(arrival):
                await self._close(conn, CLOSE_POLICY, "rate limit: too many messages per second")
                break
            try:
                msg = parse_message(frame.data)
                if not greeted and msg["type"] != "hello":
                    raise MessageError("the first message must be hello")
            except MessageError as exc:
                await self._close(conn, exc.code, str(exc))
                break
            if msg["type"] == "hello":
                if greeted:
                    await self._close(conn, CLOSE_POLICY, "hello sent twice")
                    break
                greeted = True
                self.source.connect(arrival, {"ua": msg["ua"]})
                if not await self._take(conn, msg, arrival):
                    break
                self._queue(conn, {"type": "welcome", "v": PROTOCOL_VERSION, **self.page_config,
                                   "floorplan": self.floorplan is not None, **self.source.welcome()})
                continue
            if not await self._take(conn, msg, arrival):
                break
            if msg["type"] == "ping":
                self._queue(conn, {"type": "pong", "id": msg["id"], "t": msg["t"]})

    async def _take(self, conn: _Connection, msg: dict[str, Any], arrival: int) -> bool:
        """Hand a checked message to the take; a refused one (its time runs ahead) closes the connection."""
        try:
            self.source.message(msg, arrival)
        except MessageError as exc:
            await self._close(conn, exc.code, str(exc))
            return False
        return True

    def _end(self, conn: _Connection, reason: str) -> None:
        """The connection is no longer the performer's: lift its pointers (once)."""
        if conn.ended:
            return
        conn.ended = True
        if self._performer is conn:
            self._performer = None
            self.source.disconnect(time.monotonic_ns(), reason)

    async def _close(self, conn: _Connection, code: int, reason: str) -> None:
        self.closed_reasons.append((code, reason))
        self._end(conn, reason)  # its pointers are lifted now, not when the page answers the close
        if conn.writer is not None and not conn.writer.done():
            # What was queued for the page (busy, finished) goes out before the close frame.
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(conn.outbox.join(), CLOSE_FLUSH_S)
        with contextlib.suppress(ConnectionError, RuntimeError):
            await conn.ws.close(code=code, message=reason.encode()[:_MAX_REASON])

    # -- outbound ---------------------------------------------------------------------------

    def _queue(self, conn: _Connection, payload: dict[str, Any]) -> None:
        conn.outbox.put_nowait(json.dumps(payload, separators=(",", ":")))

    def send(self, payload: dict[str, Any]) -> None:
        """Send to the performer's page (from the engine's handlers; never blocks)."""
        conn = self._performer
        if conn is not None and not conn.ended:
            self._queue(conn, payload)

    async def _write(self, conn: _Connection) -> None:
        """One writer per connection, so messages leave in the order they were queued."""
        with contextlib.suppress(ConnectionError, RuntimeError):
            while True:
                text = await conn.outbox.get()
                try:
                    if not conn.ws.closed:
                        await conn.ws.send_str(text)
                finally:
                    conn.outbox.task_done()
