"""Page messages -> samples -> footprints: units, contact, pressure, tilt, the clock, controls, the log."""

from __future__ import annotations

import asyncio
import io
import json
import random

import numpy as np
import pytest

from penwalk._dtypes import SAMPLE_DTYPE, Kind
from penwalk.formats.pointerlog import PointerLogWriter, is_pointer_log, read_pointer_log
from penwalk.run.pipeline import TakeConfig, TakeSession, run_take, segment_capture
from penwalk.segment import SegmenterParams
from penwalk.sources.web import PointerDecoder, PointerLogReplaySource, WebSource, virtual_tablet
from penwalk.take.heading import tilt_heading
from penwalk.web.clock import ClockOffset
from penwalk.web.messages import MessageError, validate

MS = 1_000_000
SPEC = virtual_tablet()
BASE_NS = 7_000_000 * MS  # the engine's monotonic clock is far from the page's epoch milliseconds
PAGE0 = 1_797_000_000_000.0  # the page's clock: ms since 1970 (timeOrigin-based)


def pointers(t, *events):
    return {"type": "pointers", "t": t, "ev": [list(e) for e in events]}


def decode_one(decoder, msg, delay_ms=0.5):
    return decoder.decode(msg, BASE_NS + round((msg["t"] - PAGE0 + delay_ms) * MS))


# -- units and contact -----------------------------------------------------------------------


def test_position_is_plan_fraction_times_the_virtual_tablet_in_counts():
    d = PointerDecoder(SPEC)
    r = decode_one(d, pointers(PAGE0, ("down", 1, "touch", PAGE0, 0.25, 0.75, 0.5, 0, 0)))
    assert (SPEC.width_mm, SPEC.height_mm) == (304.8, 240.6)  # the default tablet's area
    assert r["kind"].tolist() == [Kind.ENTER, Kind.PEN]
    assert r["x"].tolist() == [7620, 7620] and r["y"].tolist() == [18045, 18045]  # 100 counts/mm, y toward the user
    r = decode_one(d, pointers(PAGE0 + 16, ("move", 1, "touch", PAGE0 + 16, 1.2, -0.1, 0.5, 0, 0)))
    assert (int(r["x"][0]), int(r["y"][0])) == (SPEC.x_max, 0)  # beyond the plan: at its edge


def test_touch_contact_is_down_to_up_at_full_pressure_whatever_the_touch_reports():
    d = PointerDecoder(SPEC)
    a = decode_one(d, pointers(PAGE0, ("down", 4, "touch", PAGE0, 0.5, 0.5, 0.5, 0, 0)))
    b = decode_one(d, pointers(PAGE0 + 16, ("move", 4, "touch", PAGE0 + 16, 0.5, 0.5, 0.13, 0, 0)))
    c = decode_one(d, pointers(PAGE0 + 300, ("up", 4, "touch", PAGE0 + 300, 0.5, 0.5, 0.0, 0, 0)))
    rec = np.concatenate([a, b, c])
    assert rec["kind"].tolist() == [Kind.ENTER, Kind.PEN, Kind.PEN, Kind.PEN, Kind.EXIT]
    assert rec["pressure"].tolist() == [0, 1023, 1023, 0, 0]  # down, move, then lifted at the up
    # in contact until the up: the lifting record ends it (docs/segmentation.md section 3)
    assert (rec["t_ns"][3] - rec["t_ns"][1]) == 300 * MS
    assert len(set(rec["serial"].tolist())) == 1


def test_each_touch_is_a_tool_of_its_own_even_when_the_browser_reuses_its_pointer_id():
    d = PointerDecoder(SPEC)
    serials = []
    for k in range(3):
        t = PAGE0 + 400 * k
        for kind, dt in (("down", 0), ("up", 200)):
            r = decode_one(d, pointers(t + dt, (kind, 1, "touch", t + dt, 0.5, 0.5, 0.5, 0, 0)))
            serials += r["serial"].tolist()
    assert sorted(set(serials)) == [1, 2, 3]


def test_a_tools_samples_never_share_a_time_and_the_stream_never_goes_back():
    d = PointerDecoder(SPEC)
    same = PAGE0 + 5
    r = decode_one(d, pointers(same, ("down", 1, "pen", PAGE0, 0.5, 0.5, 0.4, 0, 0),
                               ("move", 1, "pen", same, 0.5, 0.5, 0.4, 0, 0),
                               ("move", 1, "pen", same, 0.51, 0.5, 0.4, 0, 0),  # two coalesced samples, one time
                               ("down", 2, "touch", PAGE0 + 1, 0.2, 0.5, 0.5, 0, 0)))
    pen = r[(r["serial"] == 1) & (r["kind"] == Kind.PEN)]["t_ns"]
    assert np.all(np.diff(pen) > 0) and int(pen[-1] - pen[-2]) == 1000
    assert np.all(np.diff(r["t_ns"]) >= 0)


def test_a_hovering_mouse_and_stray_moves_are_no_contact():
    d = PointerDecoder(SPEC)
    assert len(decode_one(d, pointers(PAGE0, ("move", 1, "mouse", PAGE0, 0.5, 0.5, 0.0, 0, 0)))) == 0
    assert len(decode_one(d, pointers(PAGE0 + 1, ("up", 9, "touch", PAGE0 + 1, 0.5, 0.5, 0.0, 0, 0)))) == 0


def test_disconnect_lifts_what_is_down_at_its_last_time():
    d = PointerDecoder(SPEC)
    decode_one(d, pointers(PAGE0, ("down", 1, "touch", PAGE0, 0.5, 0.5, 0.5, 0, 0)))
    r = decode_one(d, pointers(PAGE0 + 50, ("move", 1, "touch", PAGE0 + 50, 0.6, 0.5, 0.5, 0, 0)))
    lifted = d.disconnect()
    assert lifted["kind"].tolist() == [Kind.PEN, Kind.EXIT]
    assert lifted["pressure"].tolist() == [0, 0]
    assert lifted["t_ns"].tolist() == [r["t_ns"][0] + 1000] * 2 and d.pointers_down == 0


# -- pens: pressure where real, tilt ------------------------------------------------------------


def test_pen_pressure_thresholds_apply_only_once_the_pen_reports_real_pressure():
    d = PointerDecoder(SPEC)
    placeholder = decode_one(d, pointers(PAGE0, ("down", 2, "pen", PAGE0, 0.5, 0.5, 0.5, 0, 0)))
    assert placeholder["pressure"].tolist() == [0, 1023]  # enter, then 0.5 = "no sensor": contact by down
    real = decode_one(d, pointers(PAGE0 + 10, ("move", 2, "pen", PAGE0 + 10, 0.5, 0.5, 0.03, 0, 0),
                                  ("move", 2, "pen", PAGE0 + 20, 0.5, 0.5, 0.3, 0, 0)))
    assert real["pressure"].tolist() == [31, 307]  # round(p * 1023): the segmenter's thresholds decide
    hover = decode_one(d, pointers(PAGE0 + 30, ("up", 2, "pen", PAGE0 + 30, 0.5, 0.5, 0.0, 0, 0),
                                   ("move", 2, "pen", PAGE0 + 40, 0.5, 0.5, 0.0, 0, 0)))
    assert hover["kind"].tolist() == [Kind.PEN, Kind.PEN] and hover["pressure"].tolist() == [0, 0]  # in range
    left = decode_one(d, pointers(PAGE0 + 50, ("leave", 2, "pen", PAGE0 + 50, 0.5, 0.5, 0.0, 0, 0)))
    assert left["kind"].tolist() == [Kind.EXIT]


def test_pen_tilt_keeps_the_w3c_sign_which_is_the_kernels():
    # W3C Pointer Events 3 (tiltX/tiltY): positive tiltX = the pen's top toward +x (right),
    # positive tiltY = toward the user.  libinput's tablet-support docs: positive tilt y = the
    # tool's top toward the bottom of the tablet (the user), positive x = toward the right,
    # the kernel's ABS_TILT_X/Y as the Intuos decoder reports them.  Hand-made events:
    d = PointerDecoder(SPEC)
    cases = {  # (tiltX, tiltY) -> the records' (tilt_x, tilt_y)
        (0, -30): (0, -30),  # the top leans toward the top edge (away from the user)
        (25, 0): (25, 0),  # the top leans right
        (-90, 90): (-64, 63),  # clamped to the Intuos range (about one unit per degree)
    }
    for k, ((tx, ty), want) in enumerate(cases.items()):
        t = PAGE0 + 100 * k
        r = decode_one(d, pointers(t, ("down", 10 + k, "pen", t, 0.5, 0.5, 0.4, tx, ty)))
        assert (int(r["tilt_x"][-1]), int(r["tilt_y"][-1])) == want


def test_a_pen_footprint_heading_is_the_segmenters_tilt_heading_of_its_samples():
    events = []
    for i in range(20):
        t = PAGE0 + 10 * i
        kind = "down" if i == 0 else "up" if i == 19 else "move"
        events.append((t, (kind, 3, "pen", t, 0.5, 0.5, 0.0 if kind == "up" else 0.6, 20, -30)))
    take = run_messages([pointers(t, ev) for t, ev in events])
    (fp,) = take.footprints
    assert fp.heading_deg == pytest.approx(tilt_heading(np.array([20] * 18), np.array([-30] * 18)))


# -- the clock ---------------------------------------------------------------------------------


def test_clock_offset_is_the_minimum_of_arrival_minus_page_time_over_its_window():
    clock = ClockOffset(window_ns=1000 * MS)
    for page_ms, delay_ms in ((0, 5), (100, 2), (200, 9), (300, 3)):
        clock.observe(page_ms * MS, BASE_NS + (page_ms + delay_ms) * MS)
    assert clock.offset_ns == BASE_NS + 2 * MS
    clock.observe(1200 * MS, BASE_NS + 1204 * MS)  # the 2 ms message left the window (1 s)
    assert clock.offset_ns == BASE_NS + 3 * MS  # the 3 ms one (arrived at 303) is still inside
    clock.observe(1400 * MS, BASE_NS + 1406 * MS)
    assert clock.offset_ns == BASE_NS + 4 * MS


def test_mapped_times_never_go_backwards_when_the_estimate_drops():
    clock = ClockOffset()
    clock.observe(0, BASE_NS + 10 * MS)
    first = clock.to_engine(5 * MS)
    clock.observe(20 * MS, BASE_NS + 21 * MS)  # a faster message: the estimate drops 9 ms
    assert clock.to_engine(6 * MS) == first  # not before what was handed out
    assert clock.to_engine(30 * MS) == BASE_NS + 31 * MS


def test_a_new_connection_estimates_the_pages_clock_afresh_and_times_never_go_back():
    clock = ClockOffset()
    clock.observe(0, BASE_NS + 10 * MS)
    handed = clock.to_engine(100 * MS)
    clock.restart()  # a reconnecting page, whose clock may be another
    clock.observe(10**9 * MS, BASE_NS + 300 * MS)
    assert clock.to_engine(10**9 * MS + 5 * MS) == BASE_NS + 305 * MS > handed
    clock.restart()
    clock.observe(0, BASE_NS + 10 * MS)  # a clock far behind the last: held at what was handed out
    assert clock.to_engine(5 * MS) == BASE_NS + 305 * MS


def test_a_message_from_no_clock_of_its_page_is_refused_live_and_nothing_of_it_is_taken():
    source = WebSource(SPEC)
    at = lambda page_ms: BASE_NS + round((page_ms - PAGE0 + 0.5) * MS)  # noqa: E731 - its arrival
    source.connect(at(PAGE0), {"ua": "test"})
    source.message(validate({"type": "hello", "v": 1, "t": PAGE0, "ua": "test"}), at(PAGE0))
    lies = validate({"type": "ping", "t": PAGE0 + 10**9, "id": 1})  # a ping stamped 11 days ahead
    with pytest.raises(MessageError, match="ahead of its arrival on the page's clock"):
        source.message(lies, at(PAGE0 + 20))
    assert source.messages == 1 and source.decoder.clock.offset_ns == at(PAGE0) - round(PAGE0 * MS)
    source.connect(at(PAGE0 + 10**9), {"ua": "test"})  # a new connection is a new page clock
    source.message(lies, at(PAGE0 + 10**9))
    assert source.messages == 2


def test_footprint_times_are_the_pages_not_the_networks():
    rng = random.Random(5)
    msgs = walk_messages(6)
    # the network delays every message by 0.2 .. 25 ms, at random; the first ones are the fastest
    delays = [0.2] * 3 + [rng.uniform(0.2, 25.0) for _ in msgs[3:]]
    take = run_messages(msgs, delays)
    downs = [ev[3] for m in msgs for ev in m["ev"] if ev[0] == "down"]
    ups = [ev[3] for m in msgs for ev in m["ev"] if ev[0] == "up"]
    assert [fp.start for fp in take.footprints] == pytest.approx([(t - downs[0]) / 1000 for t in downs], abs=1e-6)
    assert [fp.end for fp in take.footprints] == pytest.approx([(t - downs[0]) / 1000 for t in ups], abs=1e-6)


# -- a whole take from messages ------------------------------------------------------------------


def walk_messages(steps, *, step_ms=250.0, contact_ms=320.0, v0=0.8, step_v=0.08, lateral=0.03, frame_ms=16.0):
    """Per-frame messages of a two-finger walk toward the top edge, left finger first."""
    timeline = []
    for k in range(steps):
        u, v = 0.5 + (-lateral if k % 2 == 0 else lateral), v0 - k * step_v
        down, up = PAGE0 + k * step_ms, PAGE0 + k * step_ms + contact_ms
        timeline.append((down, ("down", k + 1, "touch", down, u, v, 0.5, 0, 0)))
        t = down + frame_ms / 2
        while t < up:
            timeline.append((t, ("move", k + 1, "touch", t, u, v, 0.5, 0, 0)))
            t += frame_ms / 2
        timeline.append((up, ("up", k + 1, "touch", up, u, v, 0.0, 0, 0)))
    timeline.sort(key=lambda e: e[0])
    msgs, frame, end = [], [], PAGE0 + frame_ms
    for t, ev in timeline:
        while t >= end:
            if frame:
                msgs.append(pointers(end, *frame))
            frame, end = [], end + frame_ms
        frame.append(ev)
    msgs.append(pointers(end, *frame))
    return msgs


def run_messages(msgs, delays_ms=None, **kwargs):
    """The take of ``run_session``."""
    return run_session(msgs, delays_ms, **kwargs).take


def run_session(msgs, delays_ms=None, *, log=None, controls=(), params=None, full_frame=False):
    """Feed messages (arrival = page time + delay) through WebSource and a TakeSession; the session."""
    delays_ms = delays_ms or [0.5] * len(msgs)
    controls = dict(controls)  # message index -> control action sent after it

    async def take():
        source = WebSource(SPEC, log=log)
        config = TakeConfig(params=params or SegmenterParams(feet="alternate"), full_frame=full_frame)
        session = TakeSession(SPEC, config, live=False)
        source.bind_session(session)
        task = asyncio.create_task(run_take(source, SPEC, config, session=session))
        source.connect(BASE_NS, {"ua": "test"})
        for i, (msg, delay) in enumerate(zip(msgs, delays_ms, strict=True)):
            arrival = BASE_NS + round((msg["t"] - PAGE0 + delay) * MS)
            source.message(msg, arrival)
            if i in controls:
                source.message({"type": "control", "t": msg["t"], "action": controls[i]}, arrival)
            await asyncio.sleep(0)  # the consumer runs between messages, as on the live loop
        source.disconnect(BASE_NS + round((msgs[-1]["t"] - PAGE0 + 1) * MS), "done")
        source.request_stop()
        return await task

    return asyncio.run(take())


def test_fingers_alternate_feet_and_land_where_they_touched():
    take = run_messages(walk_messages(6))
    assert [fp.foot for fp in take.footprints] == ["left", "right"] * 3
    for k, fp in enumerate(take.footprints):
        assert fp.x_mm == pytest.approx((0.5 + (-0.03 if k % 2 == 0 else 0.03)) * 304.8, abs=0.01)
        assert fp.y_mm == pytest.approx((0.8 - 0.08 * k) * 240.6, abs=0.01)
        assert fp.heading_deg == pytest.approx(0.0, abs=1e-6) or k < 2  # travel of the same foot: straight on


def test_a_tap_shorter_than_30_ms_is_no_footprint():
    msgs = [pointers(PAGE0, ("down", 1, "touch", PAGE0, 0.5, 0.5, 0.5, 0, 0)),
            pointers(PAGE0 + 20, ("up", 1, "touch", PAGE0 + 20, 0.5, 0.5, 0.0, 0, 0))]
    assert run_messages(msgs).footprints == []


def test_a_finger_sliding_more_than_the_slide_threshold_makes_a_second_footprint():
    evs = [("down", 1, "touch", PAGE0, 0.5, 0.5, 0.5, 0, 0)]
    for i in range(1, 30):  # 0.002 of 304.8 mm a step: 17.7 mm over the contact
        evs.append(("move", 1, "touch", PAGE0 + 10 * i, 0.5 + 0.002 * i, 0.5, 0.5, 0, 0))
    evs.append(("up", 1, "touch", PAGE0 + 300, 0.558, 0.5, 0.0, 0, 0))
    take = run_messages([pointers(ev[3], ev) for ev in evs])
    assert len(take.footprints) >= 3 and all(fp.slide for fp in take.footprints[1:])
    assert len({fp.foot for fp in take.footprints}) == 1  # slide pieces keep their foot


def test_controls_take_effect_after_the_samples_before_them_and_replay_identically(tmp_path):
    msgs = walk_messages(8)
    ups = [i for i, m in enumerate(msgs) if any(ev[0] == "up" for ev in m["ev"])]
    controls = {ups[2]: "undo", ups[4]: "swap", ups[5]: "pause", ups[6]: "pause"}
    path = tmp_path / "walk.pointer.jsonl"
    with PointerLogWriter(path, tablet=SPEC.to_json(), feet="alternate") as log:
        live = run_messages(msgs, log=log, controls=controls)
    assert len(live.footprints) < 8  # one undone, one touched down while paused
    again = segment_capture(path)  # the one capture entry point, for a browser take too
    assert json.dumps([fp.to_json() for fp in again.footprints]) == json.dumps([fp.to_json() for fp in live.footprints])
    assert again.source["capture"] == str(path)
    actions = [e for e in map(json.loads, path.read_text().splitlines()) if "action" in e]
    assert [a["action"] for a in actions] == ["undo", "swap", "pause", "resume"]


# -- the pointer log -----------------------------------------------------------------------------


def test_pointer_log_is_one_json_object_a_line_flushed_as_written(tmp_path):
    path = tmp_path / "t.pointer.jsonl"
    log = PointerLogWriter(path, tablet=SPEC.to_json())
    log.write({"at": 1, "msg": pointers(PAGE0)})
    # line buffered: already in the file while the writer is open (a crash loses nothing)
    lines = path.read_text().splitlines()
    assert json.loads(lines[0])["format"] == "penwalk.pointer" and json.loads(lines[1])["at"] == 1
    log.close()
    with pytest.raises(FileExistsError):  # a take is never overwritten
        PointerLogWriter(path, tablet=SPEC.to_json())
    assert is_pointer_log(path)


def test_pointer_log_is_told_by_content_not_name(tmp_path):
    named = tmp_path / "looks.pointer.jsonl"
    named.write_text("D: 0\n")
    assert not is_pointer_log(named)
    other = tmp_path / "capture.hid"
    PointerLogWriter(other, tablet=SPEC.to_json()).close()
    assert is_pointer_log(other)


@pytest.mark.parametrize(("line", "reason"), [
    ('{"at": 1, "msg": {"type": "pointers", "t": 1.0, "ev": [["jump", 1, "touch", 1.0, 0, 0, 0, 0, 0]]}}', "type"),
    ('{"at": -1, "close": "x"}', "'at'"),
    ("not json", "JSON"),
    ('{"at": 1, "action": "explode", "after": 0}', "unknown action"),
    ('{"at": 1, "msg": {"type": "edit", "t": 1.0, "op": "delete", "foot": "left", "start": 0.5}}', "TAKE.edits.json"),
])
def test_a_bad_pointer_log_line_names_file_and_line(tmp_path, line, reason):
    from penwalk.errors import CaptureFormatError

    buf = io.StringIO()
    PointerLogWriter(buf, tablet=SPEC.to_json()).write({"at": 0, "open": {"ua": ""}})
    path = tmp_path / "bad.pointer.jsonl"
    path.write_text(buf.getvalue() + line + "\n")
    header, entries = read_pointer_log(path)
    with pytest.raises(CaptureFormatError, match=reason) as info:
        list(entries)
    assert ":3:" in str(info.value)


@pytest.mark.parametrize("feet", ["bogus", 7])
def test_a_pointer_log_of_an_unknown_feet_mode_is_refused_on_its_header_line(tmp_path, feet):
    from penwalk.errors import CaptureFormatError
    from penwalk.sources.formats import open_capture

    path = tmp_path / "feet.pointer.jsonl"
    PointerLogWriter(path, tablet=SPEC.to_json(), feet=feet).close()
    with pytest.raises(CaptureFormatError, match="header: feet must be") as info:
        open_capture(path)  # checked where the feet mode is used, naming the header's line
    assert f"{path}:1:" in str(info.value)


def test_a_last_line_cut_off_by_a_crash_is_dropped(tmp_path):
    path = tmp_path / "crash.pointer.jsonl"
    buf = io.StringIO()
    log = PointerLogWriter(buf, tablet=SPEC.to_json())
    log.write({"at": 5, "open": {"ua": ""}})
    path.write_text(buf.getvalue() + '{"at": 6, "msg": {"type": "poi')
    _, entries = read_pointer_log(path)
    assert [sorted(e) for e in entries] == [["at", "open"]]


def test_replay_source_reproduces_the_live_samples_byte_for_byte(tmp_path):
    rng = random.Random(11)
    msgs = walk_messages(4)
    path = tmp_path / "w.pointer.jsonl"
    with PointerLogWriter(path, tablet=SPEC.to_json()) as log:
        live = run_session(msgs, [rng.uniform(0.2, 8.0) for _ in msgs], log=log, full_frame=True)

    async def samples():
        out = []
        async with PointerLogReplaySource(path) as source:
            async for batch in source:
                out.append(batch)
        # into a SAMPLE_DTYPE array: a plain concatenate would pack the records (no padding)
        return np.concatenate(out, out=np.zeros(sum(map(len, out)), SAMPLE_DTYPE))

    replayed = asyncio.run(samples())
    assert len(live.take.footprints) == 4
    assert replayed.tobytes() == live.samples().tobytes()  # bytes-ok: integer samples (no float field)
