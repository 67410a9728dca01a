"""The live link without Blender: the wire format's bounds, the listener's guards, the sender, the CLI's checks.

The add-on's listener (``penwalk.blender_addon.listener``) is bpy-free: it runs here as it
runs inside Blender.  tests/test_blender_live.py runs the whole link in real bpy.
"""

from __future__ import annotations

import io
import json
import socket
import struct

import pytest
from polling import wait_until

from penwalk.blender_addon import listener as listener_mod
from penwalk.blender_addon.listener import Listener, check_footprint, check_hello
from penwalk.cli.main import main as cli_main
from penwalk.formats import livelink as wire
from penwalk.run import blender_link
from penwalk.run.blender_link import BlenderLink
from penwalk.run.pipeline import TakeConfig, TakeSession
from penwalk.tablets import tablet_by_model
from penwalk.take.footprints import Footprint

TOKEN = "Zm9vYmFyYmF6cXV1eDEy"


# --- the wire format ---------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["", "127.0.0.1", "127.0.0.1:9123", "127.0.0.1:0:" + TOKEN,
                                  "127.0.0.1:65536:" + TOKEN, "127.0.0.1:x:" + TOKEN, "127.0.0.1:9123:short",
                                  "::1:9123:" + TOKEN, "127.0.0.1:9123:" + "a" * 15 + "!", ":9123:" + TOKEN])
def test_bad_addresses_are_refused(text):
    with pytest.raises(wire.LinkError):
        wire.parse_address(text)


def test_an_address_without_a_host_is_loopback():
    assert wire.parse_address(f"9123:{TOKEN}") == wire.Address("127.0.0.1", 9123, TOKEN)


def test_addresses_round_trip_ipv6_in_brackets():
    address = wire.parse_address(f"[::1]:9123:{TOKEN}")
    assert (address.host, address.port, address.token) == ("::1", 9123, TOKEN)
    assert str(address) == f"[::1]:9123:{TOKEN}"


def test_a_frame_over_the_bound_fails_before_it_is_buffered():
    with pytest.raises(wire.LinkError, match="over"):
        wire.Reader().feed(struct.pack(">I", wire.MAX_MESSAGE_BYTES + 1))
    with pytest.raises(wire.LinkError, match="over"):
        wire.encode({"type": "keys", "keys": ["x" * wire.MAX_MESSAGE_BYTES]})


@pytest.mark.parametrize(("body", "match"), [(b'{"v": 2, "type": "hello"}', "version"),
                                             (b'{"type": "hello"}', "version"),
                                             (b'{"v": 1, "type": "format_disk"}', "unknown message type"),
                                             (b'[1, 2]', "object"), (b'{"v": 1, "t": NaN}', "JSON"),
                                             (b"\xff\xfe", "UTF-8"), (b"[" * 100_000, "JSON")])
def test_unknown_versions_and_bad_messages_are_refused(body, match):
    with pytest.raises(wire.LinkError, match=match):
        wire.Reader().feed(struct.pack(">I", len(body)) + body)


def test_frames_split_anywhere_come_out_whole():
    stream = wire.encode({"type": "pause", "paused": True, "t": 1.0}) + wire.encode({"type": "end"})
    reader = wire.Reader()
    got = [m for i in range(len(stream)) for m in reader.feed(stream[i : i + 1])]
    assert [m["type"] for m in got] == ["pause", "end"]


def test_the_rate_bucket_lets_a_burst_through_then_the_rate():
    now = [0.0]
    rate = wire.Rate(10.0, burst=3, clock=lambda: now[0])
    assert [rate.take() for _ in range(4)] == [True, True, True, False]
    assert rate.wait_s() == pytest.approx(0.1)
    now[0] += 0.1
    assert rate.take() and not rate.take()


def test_keys_diff_and_apply_agree():
    sent = [{"t": 0}, {"t": 1}, {"t": 2}]
    for now in ([{"t": 0}, {"t": 1}, {"t": 2}, {"t": 3}], [{"t": 0}], [], [{"t": 9}], sent):
        keep, new = wire.keys_diff(sent, now)
        assert wire.apply_keys(sent, keep, new) == now
    for keep, new in ((4, []), (-1, []), (True, []), (0, [1]), (0, [{}] * (wire.KEYS_PER_MESSAGE + 1))):
        with pytest.raises(wire.LinkError):
            wire.apply_keys(sent, keep, new)


def test_hello_and_footprint_checks():
    hello = {"type": "hello", "token": TOKEN, "take": "walk", "fps": 30.0, "start_frame": 1.0, "params": {}}
    assert check_hello(hello, TOKEN)["take"] == "walk"
    for bad in ({"token": "x" * 20}, {"fps": 0}, {"fps": float("inf")}, {"take": ""}, {"params": []},
                {"start_frame": True}, {"type": "keys"}):
        with pytest.raises(wire.LinkError):
            check_hello({**hello, **bad}, TOKEN)
    fp = {"index": 0, "foot": "left", "start": 0.0, "end": 0.5, "world": {"x": 0.0, "y": 0.0, "heading_deg": 0.0}}
    assert check_footprint(fp) is fp
    for bad in ({"index": -1}, {"index": 1.5}, {"foot": "middle"}, {"start": float("nan")}, {"world": None},
                {"end": "1"}):
        with pytest.raises(wire.LinkError):
            check_footprint({**fp, **bad})


# --- the listener (as inside Blender) ----------------------------------------------------------


def _client(listener: Listener) -> socket.socket:
    sock = socket.create_connection((listener.host, listener.port), timeout=10)
    return sock


def _replies(sock: socket.socket) -> list[dict]:
    """What the listener answered before it closed the connection."""
    data = b""
    try:
        while chunk := sock.recv(65536):
            data += chunk
    except ConnectionResetError:  # closed with our data unread: TCP resets, and may drop what it answered
        pass
    return wire.Reader(wire.FROM_BLENDER).feed(data)


def _hello(token: str = TOKEN) -> bytes:
    return wire.encode({"type": "hello", "token": token, "take": "walk", "fps": 30.0, "start_frame": 1.0,
                        "params": {}})  # fmt: skip


@pytest.fixture
def listener():
    lst = Listener(token=TOKEN)
    yield lst
    lst.close()


def test_the_listener_binds_loopback_and_shows_its_token(listener):
    assert listener.host == "127.0.0.1"
    assert wire.parse_address(str(listener.address)) == listener.address
    assert wire.TOKEN_RE.fullmatch(Listener().token)  # a made token is one the option accepts


@pytest.mark.parametrize(("frames", "reason"), [
    (_hello("wrong" * 4), "wrong token"),
    (struct.pack(">I", wire.MAX_MESSAGE_BYTES + 1), "over"),
    (struct.pack(">I", 22) + b'{"v":7,"type":"hello"}', "message version '7' is not 1"),
    (wire.encode({"type": "keys", "track": "pelvis", "keep": 0, "keys": []}), "first message must be a hello"),
])  # fmt: skip
def test_the_listener_refuses_what_is_not_penwalk_with_its_token(listener, frames, reason):
    with _client(listener) as sock:
        sock.sendall(frames)
        replies = _replies(sock)
    assert replies[0]["type"] == "refused" and reason in replies[0]["reason"]
    assert listener.take_events() == []  # nothing reached Blender's main thread
    wait_until(lambda: any(reason in n for n in listener.notes), "the panel's note of the refusal")


def test_the_listener_closes_a_flood_even_with_the_token(listener):
    with _client(listener) as sock:
        sock.sendall(_hello() + wire.encode({"type": "pause", "paused": True, "t": 0.0}) * 1000)
        replies = _replies(sock)
    # What reached us before the reset (the listener closes with the flood unread) is its answer's start.
    assert [r["type"] for r in replies] == ["welcome", "refused"][: len(replies)]
    events: list = []
    wait_until(lambda: events.extend(listener.take_events()) or (events and events[-1][0] == "closed"),
               "the link's end at the main thread")
    assert events[0][0] == "linked" and "flood" in events[-1][2]
    assert len(events) - 2 <= wire.RATE_BURST  # what came within the bound, then nothing


def test_the_listener_closes_a_connection_without_a_hello_in_time(listener, monkeypatch):
    monkeypatch.setattr(wire, "HELLO_TIMEOUT_S", 0.2)
    with _client(listener) as sock:
        replies = _replies(sock)
    assert replies == [{"v": 1, "type": "refused", "reason": "no hello in time"}]


def test_idle_connections_never_lock_penwalk_out(listener):
    idle = [_client(listener) for _ in range(listener_mod.MAX_CONNECTIONS + 3)]
    try:
        with _client(listener) as sock:
            sock.sendall(_hello())
            reader = wire.Reader(wire.FROM_BLENDER)
            got: list[dict] = []
            wait_until(lambda: got.extend(reader.feed(sock.recv(4096))) or got, "the listener's answer")
        assert got[0]["type"] == "welcome"
    finally:
        for sock in idle:
            sock.close()


# --- the sender: a Blender slow, gone or refusing never holds the take -------------------------


def _session() -> TakeSession:
    return TakeSession(tablet_by_model("XD-0912-U"), TakeConfig(output="walk"))


def _commit(session: TakeSession, i: int) -> Footprint:
    foot = "left" if i % 2 == 0 else "right"
    fp = Footprint(0, foot, 0.5 * i, 0.5 * i + 0.6, 150 + (4 if i % 2 else -4), 200 - 14 * i, 0.0, serial=1)
    session.take.add(fp)
    session.dispatch_event("on_footprint", fp)
    return fp


def test_a_blender_that_never_answers_is_said_once_and_the_take_goes_on(monkeypatch):
    monkeypatch.setattr(blender_link, "QUEUE_SIZE", 4)
    server = socket.create_server(("127.0.0.1", 0))  # accepts (the kernel's backlog) and never answers the hello
    out = io.StringIO()
    try:
        session = _session()
        address = wire.Address("127.0.0.1", server.getsockname()[1], TOKEN)
        link = BlenderLink(address, take_name="walk", params=None, out=out)
        link.attach(session)
        for i in range(50):
            _commit(session, i)  # returns at once: the take's thread only queues
        session.raise_deferred()  # no handler raised
        assert len(session.take.footprints) == 50
        link.finish(session.take)
        link.close(timeout=0.5)
    finally:
        server.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 1 and "fell behind" in lines[0] and "files are unaffected" in lines[0], lines
    assert link.state == "failed"


def test_a_blender_that_is_gone_is_said_once():
    free = socket.create_server(("127.0.0.1", 0))
    port = free.getsockname()[1]
    free.close()  # nothing listens there now
    out = io.StringIO()
    session = _session()
    link = BlenderLink(wire.Address("127.0.0.1", port, TOKEN), take_name="walk", params=None, out=out)
    link.attach(session)
    for i in range(5):
        _commit(session, i)
    wait_until(lambda: link.state == "failed", "the link to give up")
    link.finish(session.take)
    link.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 1 and lines[0].startswith("penwalk: cannot link to Blender at 127.0.0.1:"), lines


def test_the_link_sends_footprints_undo_pause_and_the_keys_of_the_take(listener):
    out = io.StringIO()
    session = _session()
    link = blender_link.link_for_session(session, str(listener.address), out=out)
    events: list = []

    def seen(kind: str, index: int) -> bool:
        events.extend(listener.take_events())
        return any(k == "message" and m["type"] == kind and (m.get("fp") or m).get("index") == index
                   for k, _, m in events)

    for i in range(4):
        _commit(session, i)
    wait_until(lambda: seen("footprint", 3), "footprint 3 at the listener")
    session.toggle_recording()
    session.undo()  # the last footprint goes: Blender removes its marker
    wait_until(lambda: seen("removed", 3), "the undo at the listener")
    link.finish(session.take)
    link.close()
    wait_until(lambda: events.extend(listener.take_events()) or events[-1][0] == "closed",
               "the whole take at the listener")
    messages = [m for kind, _, m in events if kind == "message"]
    assert events[0][0] == "linked" and events[0][2]["take"] == "walk"
    committed = [m["fp"]["index"] for m in messages if m["type"] == "footprint"]
    assert sorted(set(committed)) == [0, 1, 2, 3]
    assert {"type": "removed", "index": 3, "v": 1} in messages
    assert any(m["type"] == "pause" and m["paused"] for m in messages)
    assert messages[-1]["type"] == "end" and messages[-1]["footprints"] == 3
    from penwalk.motion import keyframes as kf
    from penwalk.take.checks import motion_params

    keys: dict[str, list] = {name: [] for name in kf.TRACK_NAMES}
    for m in messages:
        if m["type"] == "keys":
            keys[m["track"]] = wire.apply_keys(keys[m["track"]], m["keep"], m["keys"])
    anim = kf.synthesize(session.take, motion_params(session.take, 30.0))
    for name in kf.TRACK_NAMES:
        assert keys[name] == [k.to_json() for k in anim.tracks[name].keys]  # JSON keeps every float
    assert out.getvalue().splitlines() == [f"penwalk: linked to Blender at 127.0.0.1:{listener.port}"]


def test_edits_that_renumber_the_take_reach_the_listener_marker_for_marker(listener):
    """A delete, an insert and a retime that reorders renumber the take: Blender's markers, by index, follow."""
    from penwalk.run.blender_link import footprint_snapshot
    from penwalk.take.edits import Edit

    session = _session()
    link = blender_link.link_for_session(session, str(listener.address), out=io.StringIO())
    markers: dict[int, dict] = {}  # what the add-on keeps (live.LiveTake: a marker per index)
    events: list = []

    def shown() -> list:
        for kind, _, m in listener.take_events():
            events.append((kind, m))
            if kind == "message" and m["type"] == "footprint":
                markers[m["fp"]["index"]] = m["fp"]
            elif kind == "message" and m["type"] == "removed":
                markers.pop(m["index"], None)
        return [markers[i] for i in sorted(markers)]

    def in_step(what: str) -> None:
        wait_until(lambda: shown() == [footprint_snapshot(fp) for fp in session.take.footprints], what)
        assert link.state == "linked", link.problem

    for i in range(6):
        _commit(session, i)
    in_step("six markers")
    assert session.edit(Edit("delete", "right", 0.5)) is None
    in_step("the delete of step 2, the later ones renumbered")
    assert session.edit(Edit("insert", "right", 0.25, {"end": 0.4, "x_mm": 160.0, "y_mm": 199.0,
                                                        "heading_deg": 3.0})) is None
    in_step("the insert before step 2")
    assert session.edit(Edit("retime", "left", 0.0, {"new_start": 0.3, "new_end": 0.9})) is None
    assert session.take.footprints[0].start == 0.25  # the retimed step went later in the take's order
    in_step("the retime that reordered the take")
    assert session.undo_edit() and session.undo_edit() and session.undo_edit()
    in_step("three undos")
    link.finish(session.take)
    link.close()
    wait_until(lambda: shown() is not None and events[-1][0] == "closed", "the take's end at the listener")
    assert len(markers) == 6 and [m for kind, m in events if kind == "message"][-1]["footprints"] == 6


# --- the command line: checked before anything is written -------------------------------------


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    d = tmp_path_factory.mktemp("capture")
    assert cli_main(["simulate", "-o", str(d / "walk.hid"), "--steps", "4", "--no-pause"]) == 0
    return d / "walk.hid"


@pytest.mark.parametrize("option", ["nonsense", "127.0.0.1:9123", f"127.0.0.1:99999:{TOKEN}", "127.0.0.1:9:tok"])
def test_a_bad_blender_option_is_one_line_and_a_hint(tmp_path, capsys, capture, option):
    assert cli_main(["replay", str(capture), "-o", str(tmp_path / "t"), "--no-window", "--blender", option]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and err[0].startswith("penwalk: error: --blender") and err[1].startswith("hint: ")
    assert list(tmp_path.iterdir()) == []


def test_record_checks_the_blender_option_before_it_opens_anything(tmp_path, capsys):
    assert cli_main(["record", "-o", str(tmp_path / "t"), "--blender", "nope"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("penwalk: error: --blender") and err[1].startswith("hint: ")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("speed", ["max", "2", "0.5"])
def test_replay_streams_to_blender_at_recorded_speed_only(tmp_path, capsys, capture, speed):
    status = cli_main(["replay", str(capture), "-o", str(tmp_path / "t"), "--no-window", "--speed", speed,
                       "--blender", f"127.0.0.1:9123:{TOKEN}"])  # fmt: skip
    assert status == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"penwalk: error: --blender streams a replay at --speed realtime only, not {speed}",
                   "hint: leave --speed out or give --speed realtime with --blender"]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("verb", ["record", "replay"])
def test_help_cites_the_docs(capsys, verb):
    with pytest.raises(SystemExit):
        cli_main([verb, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--blender HOST:PORT:TOKEN" in text and "docs/blender-live.md" in text



def test_during_a_long_take_only_the_tail_is_sent_again_and_the_end_is_exact(listener):
    """Keys are made again from a few footprints before a change on (the link's cost per footprint stays flat):
    close to the whole take's synthesis meanwhile, and exactly its keys (the file's) at the end."""
    from penwalk.motion import keyframes as kf
    from penwalk.take.checks import motion_params

    session = _session()
    link = blender_link.link_for_session(session, str(listener.address), out=io.StringIO())
    events: list = []
    keys: dict[str, list] = {name: [] for name in kf.TRACK_NAMES}
    sent_per_sync: list[int] = []

    def received() -> list[dict]:
        for kind, _, m in listener.take_events():
            if kind != "message":
                continue  # the hello, and the end of the link (its reason)
            events.append(m)
            if m["type"] == "keys":
                keys[m["track"]] = wire.apply_keys(keys[m["track"]], m["keep"], m["keys"])
                if m["track"] == "pelvis":
                    sent_per_sync.append(len(m["keys"]))
        return events

    def synced(index: int) -> bool:
        msgs = received()
        at = next((i for i, m in enumerate(msgs) if m["type"] == "footprint" and m["fp"]["index"] == index), None)
        return at is not None and any(m["type"] == "keys" and m["track"] == "pelvis" for m in msgs[at:])

    n = 3 * blender_link.TAIL_FOOTPRINTS
    for i in range(n):
        _commit(session, i)
        wait_until(lambda i=i: synced(i), f"footprint {i} and its keys at the listener")
        whole = kf.synthesize(session.take, motion_params(session.take, 30.0))
        mine = kf.animation_from_json({"tracks": {name: {"keys": keys[name]} for name in kf.TRACK_NAMES}})
        for frame in range(int(whole.end_s * 30) + 1):  # what Blender shows at every frame, within 5 mm
            for name in kf.TRACK_NAMES:
                got, want = kf.evaluate(mine.tracks[name], frame / 30), kf.evaluate(whole.tracks[name], frame / 30)
                assert got[:3] == pytest.approx(want[:3], abs=0.005), (i, name, frame)
                assert got[3] == pytest.approx(want[3], abs=0.5), (i, name, frame)
    pelvis_keys = len(keys["pelvis"])
    assert max(sent_per_sync[-blender_link.TAIL_FOOTPRINTS :]) < pelvis_keys / 2  # the tail, not the take
    link.finish(session.take)
    link.close()
    wait_until(lambda: received() and events[-1]["type"] == "end", "the take's end at the listener")
    whole = kf.synthesize(session.take, motion_params(session.take, 30.0))
    for name in kf.TRACK_NAMES:
        assert keys[name] == [k.to_json() for k in whole.tracks[name].keys]  # the file's keys, every float


@pytest.mark.slow
def test_record_streams_a_take_walked_on_the_page(tmp_path, listener):
    """``record --web --blender``: a live take's footprints reach the listener as they are walked, then its end."""
    from test_web_cli import record_four_steps

    code, status, err = record_four_steps(tmp_path / "w", "--blender", str(listener.address))
    assert code == 1001 and status == 0, err
    assert err.count("linked to Blender") == 1, err
    events: list = []
    wait_until(lambda: events.extend(listener.take_events()) or (events and events[-1][0] == "closed"),
               "the take's end at the listener")
    take = json.loads((tmp_path / "w.footprints.json").read_text())
    messages = [m for kind, _, m in events if kind == "message"]
    assert events[0][2]["take"] == "w"
    assert sorted({m["fp"]["index"] for m in messages if m["type"] == "footprint"}) == list(range(4))
    assert messages[-1]["type"] == "end" and messages[-1]["footprints"] == len(take["footprints"]) == 4
