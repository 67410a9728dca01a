"""``penwalk record --web``: the URL, the QR code, the ways a take ends, refusals; replay and export of its log."""

from __future__ import annotations

import asyncio
import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request

import aiohttp
import pytest
import segno
from test_web_source import SPEC, run_messages, walk_messages
from webpage import RecordWeb

from penwalk.cli._web import announce
from penwalk.formats.pointerlog import PointerLogWriter
from penwalk.take.checks import check_take


def _penwalk(*args, **kw):
    env = dict(os.environ, PENWALK_HEADLESS="1")
    return subprocess.run([sys.executable, "-m", "penwalk", *args], capture_output=True, text=True, env=env,
                          timeout=120, **kw)


def test_announce_prints_the_url_and_on_a_lan_the_addresses_and_a_qr_code():
    url = "http://192.168.1.20:8765/?token=abc"
    out = io.StringIO()
    announce(url, [url, "http://10.0.0.5:8765/?token=abc"], out)
    lines = out.getvalue().splitlines()
    assert lines[0] == f"penwalk: open {url} on the touch device"
    assert f"penwalk:   on this network: {url}" in lines
    assert "penwalk:   on this network: http://10.0.0.5:8765/?token=abc" in lines
    qr = lines[lines.index("penwalk: or scan this code with the phone or tablet's camera:") + 1:]
    size = segno.make(url, error="m").symbol_size()[0]  # modules with the quiet zone
    assert len(qr) == (size + 1) // 2  # two module rows a text line (compact)
    assert all(set(row) <= set(" █▀▄") for row in qr) and any("█" in row for row in qr)
    loopback = io.StringIO()
    announce("http://127.0.0.1:8765/?token=abc", [], loopback)
    assert loopback.getvalue() == "penwalk: open http://127.0.0.1:8765/?token=abc on the touch device\n"


@pytest.mark.slow
def test_record_web_serves_on_loopback_with_the_token_and_duration_ends_the_take(tmp_path):
    run = RecordWeb(tmp_path / "t", "--duration", "3")
    try:
        assert run.url.startswith("http://127.0.0.1:") and "?token=" in run.url
        with urllib.request.urlopen(run.url, timeout=10) as r:
            assert r.status == 200 and b"<canvas" in r.read()
        with pytest.raises(urllib.error.HTTPError) as info:
            urllib.request.urlopen(run.url.split("?")[0], timeout=10)
        assert info.value.code == 403
        status, err = run.finish()
    finally:
        run.kill()
    assert status == 0, err
    assert (tmp_path / "t.footprints.json").exists() and (tmp_path / "t.pointer.jsonl").exists()
    assert "wrote" in err and "t.pointer.jsonl" in err


def test_ctrl_c_ends_the_take_and_writes_the_files(tmp_path):
    run = RecordWeb(tmp_path / "c")
    try:
        with urllib.request.urlopen(run.url, timeout=10) as r:  # serving: the engine's loop runs
            assert r.status == 200
        run.proc.send_signal(signal.SIGINT)
        status, err = run.finish()
    finally:
        run.kill()
    assert status == 0, err
    assert json.loads((tmp_path / "c.footprints.json").read_text())["footprints"] == []


async def walk_the_page(url, msgs, *, finish=True):
    """A performer's page: hello, the walk at its own pace, then Finish (the server ends the take) or
    leave once the engine has answered a ping (so it has handled the walk); every message it got."""
    base = url.split("/?")[0]
    got = []
    async with aiohttp.ClientSession() as http:
        async with http.ws_connect(url.replace("/?", "/ws?"), headers={"Origin": base}) as ws:
            shift = time.time() * 1000 - msgs[0]["t"]  # the page's clock now, with the walk's spacing
            await ws.send_json({"type": "hello", "v": 1, "t": msgs[0]["t"] + shift, "ua": "test"})
            start = time.monotonic()
            for m in msgs:
                due = start + (m["t"] - msgs[0]["t"]) / 1000
                await asyncio.sleep(max(0.0, due - time.monotonic()))  # the walk's own pace
                await ws.send_json({"type": "pointers", "t": m["t"] + shift,
                                    "ev": [[*e[:3], e[3] + shift, *e[4:]] for e in m["ev"]]})
            last = {"type": "control", "action": "finish"} if finish else {"type": "ping", "id": 1}
            await ws.send_json({**last, "t": msgs[-1]["t"] + shift})
            async for frame in ws:  # until the server closes (the take is finished) or the pong
                got.append(json.loads(frame.data))
                if got[-1]["type"] == "pong":
                    break
            return ws.close_code, got


def record_four_steps(stem, *options):
    """``record --web`` with ``options``, four steps walked on its page, Finish: (close code, exit status, stderr)."""
    run = RecordWeb(stem, *options)
    try:
        code, _ = asyncio.run(asyncio.wait_for(walk_the_page(run.url, walk_messages(4)), 60))
        status, err = run.finish()
    finally:
        run.kill()
    return code, status, err


@pytest.mark.slow
def test_the_pages_finish_button_ends_the_take(tmp_path):
    code, status, err = record_four_steps(tmp_path / "f", "--full-frame", "--screenshot", str(tmp_path / "f.png"))
    assert code == 1001 and status == 0, err
    data = json.loads((tmp_path / "f.footprints.json").read_text())
    assert [fp["foot"] for fp in data["footprints"]] == ["left", "right", "left", "right"]
    assert data["params"]["feet"] == "alternate"
    for suffix in (".glb", ".keyframes.json", ".ms", ".samples.npz", ".fullframe.glb", ".png"):
        assert (tmp_path / f"f{suffix}").exists()
    log = (tmp_path / "f.pointer.jsonl").read_text().splitlines()
    assert json.loads(log[0])["feet"] == "alternate"
    assert [e["action"] for e in map(json.loads, log[1:]) if "action" in e] == ["finish"]


def test_an_existing_pointer_log_is_never_overwritten(tmp_path):
    (tmp_path / "old.pointer.jsonl").write_text("precious\n")
    r = _penwalk("record", "--web", "--no-window", "--port", "0", "-o", str(tmp_path / "old"))
    assert r.returncode == 2 and r.stderr.startswith("penwalk: error: ") and "hint: " in r.stderr
    assert "exists" in r.stderr and "Traceback" not in r.stderr
    assert (tmp_path / "old.pointer.jsonl").read_text() == "precious\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.pointer.jsonl"]


def test_a_busy_port_is_refused_before_any_file_is_written(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        r = _penwalk("record", "--web", "--no-window", "--port", str(port), "-o", str(tmp_path / "t"))
    assert r.returncode == 2 and f"--port {port}" in r.stderr and "hint: " in r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("args", "what"), [
    (["--feet", "serial"], "--feet serial"),
    (["--port", "70000"], "--port"),
    (["--duration", "0"], "--duration"),
])
def test_bad_web_options_are_one_line_errors(tmp_path, args, what):
    r = _penwalk("record", "--web", "--no-window", "-o", str(tmp_path / "t"), *args)
    assert r.returncode == 2 and r.stderr.startswith(f"penwalk: error: {what}") and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_replay_and_export_accept_a_pointer_log_told_by_its_content(tmp_path):
    log_path = tmp_path / "walk.data"  # not the usual name: the content tells
    with PointerLogWriter(log_path, tablet=SPEC.to_json(), feet="alternate") as log:
        live = run_messages(walk_messages(4), log=log)
    r = _penwalk("replay", str(log_path), "--no-window", "-o", str(tmp_path / "again"))
    assert r.returncode == 0, r.stderr
    again = json.loads((tmp_path / "again.footprints.json").read_text())["footprints"]
    check_take(live)  # the saved take is the checked one (its warnings and gaits)
    assert json.dumps(again) == json.dumps([fp.to_json() for fp in live.footprints])
    r = _penwalk("export", str(log_path), "--keyframes", str(tmp_path / "k.json"))
    assert r.returncode == 0, r.stderr
    keys = json.loads((tmp_path / "k.json").read_text())
    assert keys["source"]["capture"] == str(log_path) and keys["tracks"]  # the browser take, animated


TESTS = os.path.dirname(os.path.abspath(__file__))  # the child imports tests/fakedisk.py from here

# The child's disk: `room` bytes for the pointer log, then ENOSPC (faked at the file boundary,
# penwalk.cli._web.log_write; the rest is the real CLI, server and take).
SMALL_DISK = """
import sys
sys.path.insert(0, {tests!r})
from fakedisk import small_disk
import penwalk.cli._web as web
web.log_write = small_disk({room})
from penwalk.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.slow
def test_a_full_disk_stops_the_log_not_the_take_and_the_kept_log_replays_to_the_same_footprints(tmp_path):
    msgs = walk_messages(6)
    run = RecordWeb(tmp_path / "t", program=("-c", SMALL_DISK.format(room=6000, tests=TESTS)))

    async def walk_leave_and_come_back():
        _, got = await walk_the_page(run.url, msgs, finish=False)
        # the page reconnects (takeover: the first connection may not be seen closed yet) and walks on
        code, again = await walk_the_page(run.url + "&takeover=1", walk_messages(2))
        return code, got, again

    try:
        code, got, again = asyncio.run(asyncio.wait_for(walk_leave_and_come_back(), 60))
        status, err = run.finish()
    finally:
        run.kill()
    assert code == 1001 and status == 2, err
    assert "Traceback" not in err
    assert "the pointer log stops here; the take goes on in memory" in err  # said at once
    log_path = tmp_path / "t.pointer.jsonl"
    data = log_path.read_bytes()
    assert 0 < len(data) <= 6000 and data.endswith(b"\n")  # whole lines only
    kept = [json.loads(line) for line in data.decode().splitlines()]
    n_msgs = sum("msg" in e for e in kept)
    assert 0 < n_msgs < len(msgs)
    error = [line for line in err.splitlines() if line.startswith("penwalk: error: ")]
    assert len(error) == 1 and "No space left on device" in error[0], err
    assert f"holds only its first {n_msgs} messages" in error[0] and "hint: " in err
    # the page was told, at once, what the log kept
    stopped = [m for m in got if m["type"] == "log_stopped"]
    assert stopped == [{"type": "log_stopped", "reason": "No space left on device", "messages": n_msgs}]
    # ... and a page that reconnects is told in its welcome, and walks on
    assert again[0]["type"] == "welcome" and again[0]["log_stopped"] == {"reason": "No space left on device",
                                                                          "messages": n_msgs}
    assert not [m for m in again if m["type"] == "log_stopped"]  # said once
    # the take went on in memory: every footprint, of both pages
    live = json.loads((tmp_path / "t.footprints.json").read_text())["footprints"]
    assert [fp["foot"] for fp in live] == ["left", "right"] * 4
    # the log holds only what the take decoded: its replay gives the footprints up to there, the
    # ones lifted in it as the take made them; a finger still down where the log ends ends there
    # (as a tablet's capture cut by a full disk replays)
    r = _penwalk("replay", str(log_path), "--no-window", "-o", str(tmp_path / "again"))
    assert r.returncode == 0, r.stderr
    again = json.loads((tmp_path / "again.footprints.json").read_text())["footprints"]
    events = [ev for e in kept if "msg" in e and e["msg"]["type"] == "pointers" for ev in e["msg"]["ev"]]
    lifts = sum(ev[0] == "up" for ev in events)
    down_at_end = sum(ev[0] == "down" for ev in events) - lifts
    # (a finger down for less than a footprint's 30 ms where the log ends is none)
    assert 0 < lifts < 6 and lifts <= len(again) <= lifts + down_at_end
    assert json.dumps(again[:lifts]) == json.dumps(live[:lifts])
    for cut, whole in zip(again[lifts:], live[lifts:], strict=False):
        assert (cut["index"], cut["foot"], cut["start"]) == (whole["index"], whole["foot"], whole["start"])
        assert cut["end"] < whole["end"]
