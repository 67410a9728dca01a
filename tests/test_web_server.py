"""The page's server: token on every request, Host and Origin, one performer, limits, nothing else served."""

from __future__ import annotations

import asyncio
import contextlib
import errno
import io
import json
import os
import socket
import time

import aiohttp
import pytest
from yarl import URL

from penwalk.run.pipeline import TakeConfig, TakeSession, run_take
from penwalk.segment import SegmenterParams
from penwalk.sources.web import WebSource, virtual_tablet
from penwalk.web.guard import ConnectionLimits, ServerLog
from penwalk.web.messages import MAX_MESSAGE_BYTES
from penwalk.web.server import CLOSE_BUSY, CLOSE_TAKEN_OVER, FRAME_CAP_BYTES, WebServer, bind_socket

TOKEN = "t0ken-for-tests"
SPEC = virtual_tablet()
DEADLINE_S = 10.0  # a test that waits this long has failed


class Live:
    """A running take with its server on loopback, and an HTTP client."""

    def __init__(self, server, source, session, http):
        self.server, self.source, self.session, self.http = server, source, session, http
        self.base = f"http://127.0.0.1:{server.port}"

    async def get(self, path, *, token=TOKEN, headers=None, **kw):
        url = URL(self.base + path, encoded=True)
        if token is not None:
            url = url.update_query(token=token)
        async with self.http.get(url, headers=headers, allow_redirects=False, **kw) as r:
            return r.status, await r.read(), r

    async def ws(self, *, token=TOKEN, origin="same", takeover=False, hello=True):
        query = {"token": token} if token is not None else {}
        if takeover:
            query["takeover"] = "1"
        headers = {} if origin is None else {"Origin": self.base if origin == "same" else origin}
        ws = await self.http.ws_connect(URL(self.base + "/ws").with_query(query), headers=headers,
                                        autoclose=False)
        if hello:
            await ws.send_json({"type": "hello", "v": 1, "t": page_now(), "ua": "test"})
        return ws


def page_now():
    return time.time() * 1000.0


async def until(predicate, what):
    """Return once ``predicate()`` holds (the server runs on this loop); fail after DEADLINE_S."""
    deadline = time.monotonic() + DEADLINE_S
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        await asyncio.sleep(0.001)


async def receive_type(ws, kind):
    """The next message of ``kind`` (others skipped); fails after DEADLINE_S."""
    async with asyncio.timeout(DEADLINE_S):
        while True:
            msg = await ws.receive()
            if msg.type != aiohttp.WSMsgType.TEXT:
                raise AssertionError(f"connection ended ({msg.type}, {ws.close_code}) before a {kind!r} message")
            data = json.loads(msg.data)
            if data["type"] == kind:
                return data


async def closed(ws):
    """The close code and reason the server sent."""
    async with asyncio.timeout(DEADLINE_S):
        while True:
            msg = await ws.receive()
            if msg.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED, aiohttp.WSMsgType.CLOSING):
                code = ws.close_code
                await ws.close()  # answer the close, as a browser does
                return code, msg.extra or ""


async def step(ws, pid, u, v, *, contact_s=0.06):
    """One footprint by a finger: down, held, up (really held: the page clock is real time)."""
    t = page_now()
    await ws.send_json({"type": "pointers", "t": t, "ev": [["down", pid, "touch", t, u, v, 0.5, 0, 0]]})
    await asyncio.sleep(contact_s)  # the finger's own time on the floor, not a wait for a result
    t = page_now()
    await ws.send_json({"type": "pointers", "t": t, "ev": [["up", pid, "touch", t, u, v, 0.0, 0, 0]]})


@contextlib.asynccontextmanager
async def live_take(floorplan=None, *, sock=None, **server_options):
    sock = sock or bind_socket("127.0.0.1", 0)
    server = WebServer(sock, token=TOKEN, floorplan=floorplan,
                       page_config={"width_mm": SPEC.width_mm, "height_mm": SPEC.height_mm, "scale": 25.0},
                       **server_options)
    source = WebSource(SPEC)
    config = TakeConfig(params=SegmenterParams(feet="alternate", min_contact_s=0.03))
    session = TakeSession(SPEC, config, live=True)
    source.bind_session(session)
    await server.start(source)  # what WebSource.__aenter__ does with its server
    task = asyncio.create_task(run_take(source, SPEC, config, session=session))
    try:
        async with aiohttp.ClientSession() as http:
            yield Live(server, source, session, http)
    finally:
        await server.stop()
        source.request_stop()
        await task
        sock.close()


def run(coro):
    asyncio.run(asyncio.wait_for(coro, 60))


# -- HTTP: the token, the Host, and nothing but the page and the plan ---------------------------


def test_every_request_needs_the_token_else_403_and_nothing_else():
    async def check(live):
        for path in ("/", "/index.js", "/index.css", "/link.js", "/floorplan", "/ws", "/no-such-page",
                     "/../etc/passwd"):
            for token in (None, "", "wrong", TOKEN + "x"):
                status, body, _ = await live.get(path, token=token)
                assert (status, body) == (403, b"forbidden\n"), (path, token)
        status, body, r = await live.get("/")
        assert status == 200 and b"<canvas" in body
        assert r.cookies["penwalk_token"].value == TOKEN and r.cookies["penwalk_token"]["httponly"]
        # the page's own requests carry the cookie instead of the query
        status, body, r = await live.get("/index.js", token=None, headers={"Cookie": f"penwalk_token={TOKEN}"})
        assert status == 200 and b"getCoalescedEvents" in body and "javascript" in r.headers["Content-Type"]
        status, body, r = await live.get("/link.js", token=None, headers={"Cookie": f"penwalk_token={TOKEN}"})
        assert status == 200 and b"WebSocket" in body and "javascript" in r.headers["Content-Type"]
        assert live.server.refused["token"] == 32

    async def main():
        async with live_take() as live:
            await check(live)

    run(main())


def test_no_path_outside_the_page_and_the_floor_plan_is_served(tmp_path):
    plan = tmp_path / "plan.png"
    plan.write_bytes(b"\x89PNG\r\n\x1a\n" + b"plan" * 10)

    async def main():
        async with live_take(floorplan=plan) as live:
            status, body, r = await live.get("/floorplan")
            # bytes-ok: the floor plan served as it is
            assert (status, body, r.headers["Content-Type"]) == (200, plan.read_bytes(), "image/png")
            for path in ("/../pyproject.toml", "/%2e%2e/%2e%2e/etc/passwd", "/index.js/../../server.py",
                         "/page/index.html", "/web/server.py", "/floorplan/../../plan.png", "/..%2fplan.png",
                         "/static/../../etc/passwd", "//etc/passwd", "/index.html"):
                status, body, _ = await live.get(path)
                assert status == 404, path
                assert b"import" not in body and b"root:" not in body and b"plan" not in body

    run(main())


def test_without_a_floor_plan_the_plan_is_404_and_the_page_draws_the_grid():
    async def main():
        async with live_take() as live:
            status, _, _ = await live.get("/floorplan")
            assert status == 404
            ws = await live.ws()
            welcome = await receive_type(ws, "welcome")
            assert welcome["floorplan"] is False and welcome["width_mm"] == 304.8

    run(main())


def test_a_host_this_server_is_not_gets_403():  # DNS rebinding: another name resolving to 127.0.0.1
    async def main():
        async with live_take() as live:
            status, body, _ = await live.get("/", headers={"Host": f"evil.example:{live.server.port}"})
            assert (status, body) == (403, b"forbidden\n")
            status, body, _ = await live.get("/", headers={"Host": f"localhost:{live.server.port}"})
            assert status == 200, (body, live.server.refused)

    run(main())


# -- the WebSocket ------------------------------------------------------------------------------


def test_the_websocket_needs_the_token_and_its_own_origin():
    async def main():
        async with live_take() as live:
            for kwargs in ({"token": None}, {"token": "wrong"}, {"origin": None},
                           {"origin": "http://evil.example"}, {"origin": f"http://localhost:{live.server.port}"}):
                with pytest.raises(aiohttp.WSServerHandshakeError) as info:
                    await live.ws(hello=False, **kwargs)
                assert info.value.status == 403, kwargs
            assert live.server.refused["origin"] == 3
            ws = await live.ws()
            assert (await receive_type(ws, "welcome"))["v"] == 1
            await ws.close()

    run(main())


def test_footprints_come_back_to_the_page_and_a_reconnecting_page_gets_them_all():
    async def main():
        async with live_take() as live:
            ws = await live.ws()
            await receive_type(ws, "welcome")
            for k in range(3):
                await step(ws, k + 1, 0.47 if k % 2 == 0 else 0.53, 0.8 - 0.08 * k)
            fp = (await receive_type(ws, "footprint"))["fp"]
            assert fp["index"] == 0 and fp["foot"] in ("left", "right")
            await ws.close()
            again = await live.ws()
            welcome = await receive_type(again, "welcome")
            assert [f["index"] for f in welcome["footprints"]] == [f.index for f in live.session.take.footprints]
            await again.close()

    run(main())


def test_one_performer_a_second_device_is_busy_and_takes_over_only_when_asked():
    async def main():
        async with live_take() as live:
            first = await live.ws()
            await receive_type(first, "welcome")
            t = page_now()
            await first.send_json({"type": "pointers", "t": t, "ev": [["down", 1, "touch", t, 0.5, 0.5, 0.5, 0, 0]]})
            second = await live.ws()
            busy = await receive_type(second, "busy")
            assert "another device" in busy["reason"]
            assert (await closed(second))[0] == CLOSE_BUSY
            third = await live.ws(takeover=True)
            assert (await receive_type(third, "welcome"))["v"] == 1
            code, reason = await closed(first)
            assert (code, reason) == (CLOSE_TAKEN_OVER, "taken over by another device")
            await until(lambda: live.source.decoder.pointers_down == 0, "the first device's finger lifted")
            await third.close()

    run(main())


@pytest.mark.parametrize(("payload", "code", "reason"), [
    ("x" * (MAX_MESSAGE_BYTES + 1), 1009, f"message of {MAX_MESSAGE_BYTES + 1} bytes (at most {MAX_MESSAGE_BYTES})"),
    ("x" * (FRAME_CAP_BYTES + 1), 1009, ""),  # not even read: aiohttp's cap
    ("{not json", 1007, "malformed JSON"),
    ('{"type": "pointers", "t": 1e12, "ev": [["down", 1, "touch", 1e12, 7, 0.5, 0.5, 0, 0]]}', 1008, "x 7 outside"),
    ('{"type": "pointers", "t": 1e12, "ev": [["down", 1, "touch", 1e12, 0.5, 0.5, 0.5, 0, 95]]}', 1008, "tiltY 95"),
    ('{"type": "pointers", "t": 1e12, "ev": [["down", 1, "touch", 1e12, NaN, 0.5, 0.5, 0, 0]]}', 1007,
     "malformed JSON"),
    ('{"type": "control", "t": 1e12, "action": "format-disk"}', 1008, "action must be"),
    ('{"type": "hello", "v": 1, "t": 1e12, "ua": "again"}', 1008, "hello sent twice"),
    # a page time far ahead of the page's own clock would stamp the take's later samples in the past
    ('{"type": "ping", "t": 9e13, "id": 1}', 1008, "ahead of its arrival on the page's clock"),
    (b"\x00\x01binary", 1003, "binary"),
])
@pytest.mark.slow
def test_a_bad_message_closes_that_connection_with_a_reason_and_the_take_goes_on(payload, code, reason):
    async def main():
        async with live_take() as live:
            ws = await live.ws()
            await receive_type(ws, "welcome")
            await step(ws, 1, 0.47, 0.8)  # a footprint before the bad message
            t = page_now()  # and a finger down when it comes
            await ws.send_json({"type": "pointers", "t": t, "ev": [["down", 2, "touch", t, 0.53, 0.72, 0.5, 0, 0]]})
            await until(lambda: live.source.decoder.events == 3, "the step and the finger down")
            events = live.source.decoder.events
            await (ws.send_bytes(payload) if isinstance(payload, bytes) else ws.send_str(payload))
            got_code, got_reason = await closed(ws)
            assert got_code == code and reason in got_reason
            assert live.source.decoder.events == events  # nothing of the bad message reached the take
            await until(lambda: live.source.decoder.pointers_down == 0, "the finger that was down lifted")
            again = await live.ws()  # the page may reconnect and walk on
            await receive_type(again, "welcome")
            await step(again, 3, 0.47, 0.64)
            await again.close()
        # the interrupted finger's last known time was its touch-down: too short for a footprint
        assert len(live.session.take.footprints) == 2

    run(main())


def test_the_first_message_must_be_hello():
    async def main():
        async with live_take() as live:
            ws = await live.ws(hello=False)
            await ws.send_json({"type": "ping", "t": page_now(), "id": 1})
            assert await closed(ws) == (1008, "the first message must be hello")

    run(main())


def test_a_flood_beyond_the_rate_limit_closes_the_connection():
    async def main():
        async with live_take() as live:
            ws = await live.ws()
            await receive_type(ws, "welcome")
            t = page_now()
            for i in range(1000):  # a page at 240 Hz sends 240 a second; this is 1000 at once
                await ws.send_json({"type": "ping", "t": t, "id": i})
            code, reason = await closed(ws)
            assert code == 1008 and "rate limit" in reason
            assert live.source.messages < 400

    run(main())


# -- clients without the token: caps, room for the token, accept errors (loopback only) ----------


async def idle(port, source="127.0.0.1"):
    """A client that connects and says nothing."""
    return await asyncio.open_connection("127.0.0.1", port, local_addr=(source, 0))


async def closed_by_server(reader):
    async with asyncio.timeout(DEADLINE_S):
        return await reader.read() == b""


def test_over_a_cap_the_oldest_idle_client_makes_room_and_the_token_always_gets_in():
    limits = ConnectionLimits(total=6, untrusted=4, per_peer=2)
    out = io.StringIO()

    async def main():
        async with live_take(limits=limits, log=ServerLog(out)) as live:
            port, guard = live.server.port, live.server.guard
            first = await idle(port)
            await until(lambda: guard.connections == 1, "the first idle client accepted")
            second = await idle(port)
            await until(lambda: guard.connections == 2, "the second idle client accepted")
            third = await idle(port)  # a third from the same address: the oldest goes
            assert await closed_by_server(first[0])
            others = [await idle(port, f"127.0.0.{k}") for k in (2, 3)]  # 4 untrusted in all now
            await until(lambda: guard.accepted == 5 and guard.connections == 4, "five accepted, four kept")
            # the performer, from the flood's own address: its page and its WebSocket are served
            status, body, _ = await live.get("/")
            assert status == 200 and b"<canvas" in body
            ws = await live.ws()
            assert (await receive_type(ws, "welcome"))["v"] == 1
            assert guard.evicted["per address"] >= 1
            # the trusted WebSocket is never closed to make room, however many idle clients come
            before = guard.accepted
            crowd = [await idle(port, f"127.0.0.{k}") for k in range(4, 12)]
            await until(lambda: guard.accepted == before + 8, "the crowd accepted")
            await ws.send_json({"type": "ping", "t": page_now(), "id": 7})
            assert (await receive_type(ws, "pong"))["id"] == 7
            await ws.close()
            for _, writer in [second, third, *others, *crowd]:
                writer.close()

    run(main())
    said = out.getvalue().splitlines()
    made_room = "127.0.0.1 holds more than 2 connections without the token: its oldest make room for new ones"
    assert "penwalk: web: " + made_room in said
    assert all(line.startswith("penwalk: web: ") for line in said)


def test_when_every_slot_holds_the_token_a_new_connection_is_closed_at_once():
    limits = ConnectionLimits(total=2, untrusted=1, per_peer=1)

    async def main():
        async with live_take(limits=limits, log=ServerLog(io.StringIO())) as live:
            guard, port = live.server.guard, live.server.port
            ws = await live.ws()
            await receive_type(ws, "welcome")
            reader, writer = await asyncio.open_connection("127.0.0.1", port)  # a keep-alive page request
            writer.write(f"GET /index.css?token={TOKEN} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
            assert (await reader.readline()).startswith(b"HTTP/1.1 200 ")
            assert guard.connections == 2 and guard.untrusted_connections == 0
            late, late_writer = await idle(port)
            assert await closed_by_server(late)
            assert guard.refused == 1 and guard.connections == 2
            for w in (writer, late_writer):
                w.close()
            await ws.close()

    run(main())


class FullTable(socket.socket):
    """A listening socket whose first accepts fail as on a full descriptor table."""

    failures = 3

    def accept(self):
        if self.failures:
            self.failures -= 1
            raise OSError(errno.EMFILE, os.strerror(errno.EMFILE))
        return super().accept()


def test_accept_errors_pause_accepting_and_are_said_once():
    sock = FullTable(socket.AF_INET, socket.SOCK_STREAM)
    sock.bind(("127.0.0.1", 0))
    sock.listen(16)
    sock.setblocking(False)
    out = io.StringIO()
    log = ServerLog(out)

    async def main():
        async with live_take(sock=sock, log=log) as live:
            status, _, _ = await live.get("/")  # served once accepting works again
            assert status == 200

    run(main())
    said = out.getvalue().splitlines()
    assert log.counts["accept failed: EMFILE"] == 3
    assert said[0] == ("penwalk: web: cannot accept connections (Too many open files, EMFILE): pausing 1 s; "
                       "0 connections open")
    assert said[1:] == ["penwalk: web: 2 more: accept failed: EMFILE"]  # at the end, the count


def test_the_server_log_says_each_kind_once_per_interval_then_the_count():
    now = [0.0]
    out = io.StringIO()
    log = ServerLog(out, clock=lambda: now[0])
    for _ in range(5):
        log.report("a", "thing a\nover two lines")
    log.report("b", "thing b")
    now[0] = 31.0
    log.report("a", "thing a again")
    log.report("a", "thing a once more")
    log.close()
    assert out.getvalue().splitlines() == [
        "penwalk: web: thing a over two lines", "penwalk: web: thing b",
        "penwalk: web: thing a again (and 4 more like it since)", "penwalk: web: 1 more: a"]
    assert log.counts == {"a": 7, "b": 1}


def test_the_loops_errors_about_this_servers_connections_are_one_line_and_others_go_on_as_before():
    out = io.StringIO()
    foreign = []

    async def main():
        loop = asyncio.get_running_loop()
        loop.set_exception_handler(lambda _loop, context: foreign.append(context["message"]))
        async with live_take(log=ServerLog(out)) as live:
            ws = await live.ws()
            await receive_type(ws, "welcome")
            handler = next(iter(live.server._runner.server.connections))  # the WebSocket's
            for _ in range(3):
                loop.call_exception_handler({"message": "Fatal error on transport", "protocol": handler,
                                             "exception": ValueError("broken\npipe")})
            loop.call_exception_handler({"message": "someone else's", "exception": ValueError("x")})
            await ws.close()
        loop.call_exception_handler({"message": "after the take"})  # the previous handler is back

    run(main())
    said = out.getvalue().splitlines()
    assert said[0] == "penwalk: web: Fatal error on transport: ValueError: broken pipe"
    assert said[1:] == ["penwalk: web: 2 more: Fatal error on transport: ValueError"]
    assert foreign == ["someone else's", "after the take"]
