"""Footstep edits and the page, in a real headless Chromium: the window's edits reach it, its own Select and Delete.

An edit in the window during a browser take (a real headless window's click and Delete key; an
insert, a move and a reordering retime as its controls make them, from the window's thread)
shows on the page as it is made; the page's Select mode picks a footprint with a touch
and its Delete deletes it through the take's editor (``TAKE.edits.json``), never through the
pointer log, so a replay of the log does not delete it twice.  docs/edits.md, "On the page".
"""

from __future__ import annotations

import asyncio
import io
import json
import subprocess
import sys

import pytest
from PIL import Image
from webpage import RecordWeb, require_browser

from penwalk.sources.web import footprint_message
from penwalk.take.edits import Edit
from penwalk.view import palette
from penwalk.web.browserwalk import open_context, open_page, plan_point, plan_walk, walk_in_browser
from penwalk.web.messages import MessageError, parse_message

STEPS = 6
PAGE_FOOTPRINTS = "[...window.penwalk.footprints].sort((a, b) => a.index - b.index)"


@pytest.mark.parametrize(("message", "match"), [
    ({"op": "move", "foot": "left", "start": 1.0}, "op must be one of delete"),
    ({"op": "delete", "foot": "middle", "start": 1.0}, "foot must be left or right"),
    ({"op": "delete", "foot": "left", "start": -1.0}, "start -1 outside"),
    ({"op": "delete", "foot": "left", "start": "1.0"}, "start must be a finite number"),
    ({"op": "delete", "foot": "left"}, "start must be a finite number"),
])
def test_an_edit_message_is_checked_field_by_field(message, match):
    with pytest.raises(MessageError, match=match) as caught:
        parse_message(json.dumps({"type": "edit", "t": 1000.0, **message}))
    assert caught.value.code == 1008
    ok = parse_message(json.dumps({"type": "edit", "t": 1000.0, "op": "delete", "foot": "right", "start": 2.5}))
    assert ok == {"type": "edit", "t": 1000.0, "op": "delete", "foot": "right", "start": 2.5}


def _screen_xy(state: dict, fp: dict) -> tuple[int, int]:
    cfg = state["config"]
    x, y = plan_point(state["plan"], fp["x_mm"] / cfg["width_mm"], fp["y_mm"] / cfg["height_mm"])
    return round(x), round(y)


def _in_process_take():
    from penwalk.run.pipeline import TakeConfig, TakeSession
    from penwalk.segment import SegmenterParams
    from penwalk.sources.web import WebSource, virtual_tablet
    from penwalk.web.server import WebServer, bind_socket

    spec = virtual_tablet()
    sock = bind_socket("127.0.0.1", 0)
    server = WebServer(sock, token="edits", page_config={"width_mm": spec.width_mm, "height_mm": spec.height_mm,
                                                          "scale": 25.0, "leg_length_m": 2.0})  # fmt: skip
    source = WebSource(spec, server=server)
    config = TakeConfig(params=SegmenterParams(feet="alternate"), leg_length_m=2.0)  # no stride warnings: no red
    session = TakeSession(spec, config, live=True)
    source.bind_session(session)
    return sock, server, source, session, config, spec


def window_deletes(session, fp) -> int:
    """In a headless window on ``session`` (on this thread, the engine on its own): click ``fp``, press Delete.

    Returns the footprints the window's board shows afterwards.
    """
    pytest.importorskip("pyglet")
    from test_view_render import draw

    from penwalk.view.window import PenwalkWindow

    from pyglet.window import key, mouse  # isort: skip  # after penwalk.view.window has configured pyglet

    win = PenwalkWindow(session, width=800, height=600, headless=True)
    try:
        win.frame_take()
        draw(win)
        x, y = (round(v) for v in win.layout().to_screen(fp.x_mm, fp.y_mm))
        win.dispatch_event("on_mouse_press", x, y, mouse.LEFT, 0)
        win.dispatch_event("on_mouse_release", x, y, mouse.LEFT, 0)
        draw(win)  # the window's events are handled as it steps
        assert win.edits.selected is fp
        win.dispatch_event("on_key_press", key.DELETE, 0)
        draw(win)
        return len(win.scene.marks)
    finally:
        win.close()


async def _window_edits_on_the_page(tmp_path):
    from playwright.async_api import async_playwright

    from penwalk.run.pipeline import run_take

    sock, server, source, session, config, spec = _in_process_take()
    session.bind_engine_loop(asyncio.get_running_loop())  # the window edits from its own thread, as beside()
    take = asyncio.create_task(run_take(source, spec, config, session=session, save=False))
    await source.serving.wait()

    def window(edit: Edit) -> None:
        assert session.edit(edit) is None  # what penwalk.view.editing's controls call

    async def page_follows(page) -> list:
        expected = [footprint_message(fp) for fp in session.take.footprints]
        # Both sides through JavaScript's JSON (Python writes 40.0 where JavaScript writes 40).
        await page.wait_for_function(f"JSON.stringify({PAGE_FOOTPRINTS}) === JSON.stringify({json.dumps(expected)})",
                                     timeout=10_000)
        return expected

    try:
        async with async_playwright() as p:
            browser, page, _cdp = await open_page(p, server.url)
            try:
                await walk_in_browser(page, _cdp, plan_walk(STEPS, v0=0.85, step_v=0.12))
                await page_follows(page)
                fps = session.take.footprints
                gone, moved = fps[1], fps[3]
                gone_at = (gone.x_mm, gone.y_mm)
                # The window's own Delete: a real (headless) window, a click on the footprint, the Delete key.
                shown_in_window = await asyncio.to_thread(window_deletes, session, gone)
                assert shown_in_window == STEPS - 1 and session.editor.edits == [Edit("delete", gone.foot, gone.start)]
                other = "right" if fps[0].foot == "left" else "left"  # the foot down then would overlap itself
                await asyncio.to_thread(window, Edit("insert", other, fps[0].start + 0.05, {
                    "end": fps[0].start + 0.1, "x_mm": 40.0, "y_mm": 40.0, "heading_deg": 0.0}))
                await asyncio.to_thread(window, Edit("move", moved.foot, moved.start,
                                                     {"x_mm": 250.0, "y_mm": 60.0}))
                shown = await page_follows(page)
                assert [f["index"] for f in shown] == list(range(STEPS))  # one out, one in: renumbered twice
                state = await page.evaluate("({plan: penwalk.plan, config: penwalk.config})")
                image = Image.open(io.BytesIO(await page.screenshot())).convert("RGB")
                feet = {"left": palette.LEFT[:3], "right": palette.RIGHT[:3]}
                for fp in shown:
                    assert image.getpixel(_screen_xy(state, fp)) == feet[fp["foot"]], fp
                gone_xy = _screen_xy(state, {"x_mm": gone_at[0], "y_mm": gone_at[1]})
                assert image.getpixel(gone_xy) not in feet.values()  # its sole is gone from the plan
                # an undo in the window (Ctrl+Z) takes the move back there too
                assert await asyncio.to_thread(session.undo_edit)
                await page_follows(page)
                # a retime that puts a step after the other foot's next one: the two swap indices
                f, g = session.take.footprints[2], session.take.footprints[3]
                h = next(x for x in session.take.footprints[3:] if x.foot == f.foot)
                new_start = g.start + 0.02
                await asyncio.to_thread(window, Edit("retime", f.foot, f.start, {
                    "new_start": round(new_start, 6), "new_end": round(min(h.start - 0.01, new_start + 0.15), 6)}))
                assert session.take.footprints[3] is f and session.take.footprints[2] is g
                await page_follows(page)
                assert await asyncio.to_thread(session.undo_edit)
                await page_follows(page)
                # The page's own Select mode: a touch selects (and steps nowhere), Delete deletes.
                await page.click("#select")
                target = next(f for f in shown if f["index"] == 4)
                await page.mouse.click(*_screen_xy(state, target))
                await page.wait_for_function("window.penwalk.selected !== null")
                selected = await page.evaluate("window.penwalk.selected")
                assert selected == {"index": 4, "foot": target["foot"], "start": target["start"]}
                status = await page.evaluate("document.getElementById('status').textContent")
                assert status.startswith("step 5 selected"), status  # numbered from 1, as on the plan
                image = Image.open(io.BytesIO(await page.screenshot())).convert("RGB")
                x, y = _screen_xy(state, target)
                ring = 0.62 * max(18, 260 / 25.0 / state["config"]["width_mm"] * state["plan"]["w"])
                across = [image.getpixel((round(x + ring) + d, y)) for d in range(-2, 3)]  # the 3 px stroke
                assert palette.SELECTED[:3] in across, across  # the window's amber ring
                assert await page.evaluate("document.getElementById('delete').disabled") is False
                await page.click("#delete")
                await page.wait_for_function(f"window.penwalk.footprints.length === {STEPS - 1}")
                await page_follows(page)
                assert await page.evaluate("window.penwalk.selected") is None
                assert session.editor.edits[-1] == Edit("delete", target["foot"], target["start"])
                assert len(session.take.footprints) == STEPS - 1 and session.segmenter is not None
            finally:
                await browser.close()
    finally:
        source.request_stop()
        await take
        sock.close()


@pytest.mark.slow
def test_window_edits_during_a_browser_take_show_on_the_page_and_its_delete_edits_the_take(tmp_path):
    require_browser()
    asyncio.run(_window_edits_on_the_page(tmp_path))


async def _select_and_delete(url: str) -> list:
    from playwright.async_api import async_playwright

    from penwalk.web.browserwalk import PHONE_NARROW, launch

    async with async_playwright() as p:
        browser = await launch(p)
        try:
            _, page, cdp = await open_context(browser, url, PHONE_NARROW)
            await walk_in_browser(page, cdp, plan_walk(STEPS, v0=0.85, step_v=0.12))
            state = await page.evaluate(f"({{plan: penwalk.plan, config: penwalk.config, fps: {PAGE_FOOTPRINTS}}})")
            await page.tap("#select")
            second = state["fps"][1]
            x, y = _screen_xy(state, second)
            await cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": [{"x": x, "y": y}]})
            await cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
            await page.wait_for_function("window.penwalk.selected !== null")
            await page.tap("#delete")
            await page.wait_for_function(f"window.penwalk.footprints.length === {STEPS - 1}")
            await page.tap("#select")  # Select off: touches step again
            events = await page.evaluate("window.penwalk.sentEvents")
            await page.click("#finish")
            await page.wait_for_function("window.penwalk.closed !== null")
        finally:
            await browser.close()
    return [second, events]


@pytest.mark.slow
def test_the_page_deletes_a_selected_footprint_into_the_edits_file_and_the_log_replays_without_it(tmp_path):
    require_browser()
    run = RecordWeb(tmp_path / "walk")
    try:
        second, sent_events = asyncio.run(_select_and_delete(run.url))
        status, err = run.finish()
    finally:
        run.kill()
    assert status == 0, err
    data = json.loads((tmp_path / "walk.footprints.json").read_text())
    assert len(data["footprints"]) == STEPS - 1 and data["source"]["edits"]["applied"] == 1
    assert not any(f["foot"] == second["foot"] and abs(f["start"] - second["start"]) < 1e-3 for f in data["footprints"])
    edits = json.loads((tmp_path / "walk.edits.json").read_text())
    assert [(e["op"], e["foot"]) for e in edits["edits"]] == [("delete", second["foot"])]
    assert edits["edits"][0]["start"] == pytest.approx(second["start"], abs=1e-3)
    log = [json.loads(line) for line in (tmp_path / "walk.pointer.jsonl").read_text().splitlines()[1:]]
    assert not any(e.get("msg", {}).get("type") == "edit" for e in log)  # edits live in TAKE.edits.json
    # The touch in Select mode stepped nowhere: the log holds the walk's touches only.
    assert sum(len(e["msg"].get("ev", [])) for e in log if "msg" in e) == sent_events
    env = {"PENWALK_HEADLESS": "1", "PATH": "/usr/bin:/bin"}
    bare = subprocess.run([sys.executable, "-m", "penwalk", "replay", str(tmp_path / "walk.pointer.jsonl"),
                           "--no-window", "-o", str(tmp_path / "bare")], capture_output=True, text=True, env=env)
    assert bare.returncode == 0, bare.stderr
    assert len(json.loads((tmp_path / "bare.footprints.json").read_text())["footprints"]) == STEPS  # the log: no edit
    again = subprocess.run([sys.executable, "-m", "penwalk", "replay", str(tmp_path / "walk.pointer.jsonl"),
                            "--no-window", "-o", str(tmp_path / "walk"), "--force"], capture_output=True, text=True,
                           env=env)  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert "1 of 1 edits applied" in again.stderr  # the edit applied once, from TAKE.edits.json
    replayed = json.loads((tmp_path / "walk.footprints.json").read_text())
    assert json.dumps(replayed["footprints"]) == json.dumps(data["footprints"])  # bytes-ok: one path, one machine


def test_the_page_edit_goes_to_the_take_s_editor_is_never_logged_and_a_refusal_is_said():
    from penwalk.run.pipeline import TakeConfig, TakeSession
    from penwalk.sources.web import WebSource, virtual_tablet
    from penwalk.take.footprints import Footprint

    spec = virtual_tablet()
    session = TakeSession(spec, TakeConfig())
    for i in range(3):
        session.take.add(Footprint(0, "left" if i % 2 == 0 else "right", 0.5 * i, 0.5 * i + 0.4, 100.0 + 5 * i,
                                   100.0, 0.0, serial=1))  # fmt: skip

    class Log:
        def __init__(self):
            self.lines: list = []

        def write(self, entry):
            self.lines.append(entry)
            return True

    log = Log()
    source = WebSource(spec, log=log)
    told: list = []
    source.on_output = told.append
    source.bind_session(session)
    source.message(parse_message('{"type": "edit", "t": 1000, "op": "delete", "foot": "right", "start": 0.5}'), 1)
    assert [f.start for f in session.take.footprints] == [0.0, 1.0] and session.editor.edits[-1].op == "delete"
    assert told == [{"type": "removed", "index": 1}]  # the page hears the take's own event, renumbering after it
    source.message(parse_message('{"type": "edit", "t": 1001, "op": "delete", "foot": "right", "start": 9}'), 2)
    assert told[-1]["type"] == "edit_refused" and "no right footprint touches down" in told[-1]["reason"]
    assert log.lines == [] and source.messages == 0  # edits live in TAKE.edits.json, not in the pointer log
