"""The page in a real headless Chromium: a two-finger walk by DevTools touch events, Finish, the take."""

from __future__ import annotations

import asyncio
import io
import json
import subprocess
import sys

import pytest
from PIL import Image
from webpage import RecordWeb, require_browser

from penwalk.view import palette
from penwalk.web.browserwalk import open_page, plan_walk, walk_in_browser

STEPS = 6


def _page_events(log_path):
    """(type, pointerId, page time ms) of every down / up in the pointer log."""
    out = []
    for line in log_path.read_text().splitlines()[1:]:
        entry = json.loads(line)
        for ev in entry.get("msg", {}).get("ev", []):
            if ev[0] in ("down", "up"):
                out.append((ev[0], ev[1], ev[3]))
    return out


async def _walk_and_finish(url: str, shot_path):
    from playwright.async_api import async_playwright

    async with async_playwright() as p:
        browser, page, cdp = await open_page(p, url)
        try:
            await walk_in_browser(page, cdp, plan_walk(STEPS))
            await page.wait_for_function("window.penwalk.drawnFrames > 0")
            # A frame drawn after the last footprint arrived (the page counts its round trips).
            await page.wait_for_function(f"window.penwalk.roundTripsMs.length >= {STEPS}")
            state = await page.evaluate("({plan: window.penwalk.plan, footprints: window.penwalk.footprints,"
                                        " config: window.penwalk.config})")
            png = await page.screenshot()
            shot_path.write_bytes(png)
            await page.click("#finish")
            await page.wait_for_function("window.penwalk.closed !== null")
            closed = await page.evaluate("window.penwalk.closed")
        finally:
            await browser.close()
    return state, png, closed


def test_two_finger_walk_in_chromium(tmp_path):
    require_browser()
    take = tmp_path / "walk"
    run = RecordWeb(take)
    try:
        state, png, closed = asyncio.run(_walk_and_finish(run.url, tmp_path / "page.png"))
        status, err = run.finish()
    finally:
        run.kill()
    assert status == 0, err
    assert closed["code"] == 1001  # the take is finished: the server went away cleanly
    data = json.loads((tmp_path / "walk.footprints.json").read_text())
    fps = data["footprints"]
    steps = plan_walk(STEPS)
    # count and order
    assert [fp["index"] for fp in fps] == list(range(STEPS))
    assert all(a["start"] < b["start"] for a, b in zip(fps, fps[1:], strict=False))
    # alternation, the first foot left of the walking direction (toward the top edge)
    assert [fp["foot"] for fp in fps] == [s.foot for s in steps]
    # positions: where the fingers were, in tablet mm of the virtual tablet
    w, h = data["tablet"]["width_mm"], data["tablet"]["height_mm"]
    plan = state["plan"]
    for fp, s in zip(fps, steps, strict=True):
        # the dispatched point is rounded to a CSS px by the browser: within one px of the plan
        assert fp["x_mm"] == pytest.approx(s.u * w, abs=w / plan["w"] + 0.3)
        assert fp["y_mm"] == pytest.approx(s.v * h, abs=h / plan["h"] + 0.3)
    # timing: the page's own event times (in the pointer log), mapped onto the take's clock
    events = _page_events(tmp_path / "walk.pointer.jsonl")
    downs = [t for kind, _, t in events if kind == "down"]
    ups = [t for kind, _, t in events if kind == "up"]
    assert len(downs) == len(ups) == STEPS
    for fp, down, up in zip(fps, downs, ups, strict=True):
        # within the clock-offset bound on loopback (2 ms), and the footprints' 6-digit rounding
        assert fp["start"] == pytest.approx((down - downs[0]) / 1000, abs=0.002)
        assert fp["end"] == pytest.approx((up - downs[0]) / 1000, abs=0.002)
    # double support, as walked: each foot lands before the other lifts (DevTools may play late, never reordered)
    assert all(b["start"] < a["end"] for a, b in zip(fps, fps[1:], strict=False))
    # the page got the same footprints back
    assert [(f["index"], f["foot"]) for f in state["footprints"]] == [(f["index"], f["foot"]) for f in fps]
    # ... and drew them: the sole's centre has the foot's colour, the paper between them is paper
    image = Image.open(io.BytesIO(png)).convert("RGB")
    for fp in fps:
        x = plan["x"] + fp["x_mm"] / w * plan["w"]
        y = plan["y"] + fp["y_mm"] / h * plan["h"]
        expected = (palette.LEFT if fp["foot"] == "left" else palette.RIGHT)[:3]
        assert image.getpixel((round(x), round(y))) == expected, fp
    far = (round(plan["x"] + 0.1 * plan["w"]), round(plan["y"] + 0.1 * plan["h"]))
    assert image.getpixel(far) in (palette.PAPER[:3], palette.GRID[:3], palette.GRID_MAJOR[:3])
    # the pointer log replays to byte-identical footprints
    replay = subprocess.run([sys.executable, "-m", "penwalk", "replay", str(tmp_path / "walk.pointer.jsonl"),
                             "--no-window", "-o", str(tmp_path / "again")], capture_output=True, text=True,
                            env={"PENWALK_HEADLESS": "1", "PATH": "/usr/bin:/bin"})
    assert replay.returncode == 0, replay.stderr
    again = json.loads((tmp_path / "again.footprints.json").read_text())
    assert json.dumps(again["footprints"]) == json.dumps(fps)
