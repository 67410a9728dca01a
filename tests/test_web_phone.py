"""The page on phones and tablets, in a real headless Chromium with device emulation and DevTools touches.

Chromium's emulation (Playwright ``viewport``, ``device_scale_factor``, ``is_mobile``,
``has_touch``) of a phone held upright and sideways and of a tablet; the screenshots are
checked by pixels: how much of the screen the plan takes, the bar inside the screen with
every button whole, the plan drawn turned on an upright screen with a touch's world
position the same either way, and touches off the plan not made footprints.
"""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
from collections.abc import AsyncIterator, Awaitable, Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from webpage import RecordWeb, require_browser

from penwalk.view import palette
from penwalk.web import browserwalk
from penwalk.web.browserwalk import (
    PHONE_LANDSCAPE,
    PHONE_NARROW,
    PHONE_PORTRAIT,
    TABLET_LANDSCAPE,
    TABLET_PORTRAIT,
    Screen,
    launch,
    open_context,
    plan_point,
    plan_walk,
    play,
    touch_frames,
)

FLOOR = (200, 230, 200)  # the --floorplan image: one colour, so its pixels can be counted,
MARK = (30, 60, 200)  # but for a mark in its top left corner (a tenth of each side), which way it is drawn
BUTTON = (74, 77, 87)  # index.css #bar button: #4a4d57
WIDTH_MM, HEIGHT_MM = 304.8, 240.6  # the virtual tablet (docs/web.md)
# The plan's share of the screen: before the page knew phones, an upright 390 x 844 phone showed
# it as a band over 35 % of the screen; the tablet shape turned fills about 54 % of a phone and
# 85 % of an upright tablet (its width bounds it: the rest is the plan's aspect, not waste).
# A phone's notch and rounded corners (CSS px; an iPhone 12's safe area insets, upright and
# sideways), given to the page by DevTools' Emulation.setSafeAreaInsetsOverride.
NOTCH_UPRIGHT = {"top": 47, "bottom": 34, "left": 0, "right": 0}
NOTCH_SIDEWAYS = {"top": 0, "bottom": 21, "left": 47, "right": 47}
SCREENS = {  # name: (screen, plan turned, least share of the screen, safe area insets)
    "phone portrait": (PHONE_PORTRAIT, True, 0.50, None),
    "phone landscape": (PHONE_LANDSCAPE, False, 0.50, None),
    "phone portrait notch": (PHONE_PORTRAIT, True, 0.50, NOTCH_UPRIGHT),
    "phone landscape notch": (PHONE_LANDSCAPE, False, 0.45, NOTCH_SIDEWAYS),
    "phone 360 px": (PHONE_NARROW, True, 0.50, None),
    "600 px tablet portrait": (Screen(600, 960, 2.0, True), True, 0.70, None),  # the bar's widest wrapping width
    "tablet portrait": (TABLET_PORTRAIT, True, 0.80, None),
    "tablet landscape": (TABLET_LANDSCAPE, False, 0.70, None),
}

PAGE_STATE = """({plan: penwalk.plan, width: innerWidth, height: innerHeight, dpr: devicePixelRatio,
    bar: document.getElementById('bar').getBoundingClientRect().toJSON(),
    status: document.getElementById('status').getBoundingClientRect().toJSON(),
    buttons: [...document.querySelectorAll('#bar button')].map((b) => ({label: b.textContent,
        rect: b.getBoundingClientRect().toJSON(), cut: b.scrollWidth > b.clientWidth}))})"""


def _device(png: bytes, screen: Screen) -> tuple[Image.Image, float]:
    image = Image.open(io.BytesIO(png)).convert("RGB")
    assert image.size == (round(screen.width * screen.dpr), round(screen.height * screen.dpr))
    return image, screen.dpr


def _pixel(image: Image.Image, dpr: float, x: float, y: float) -> tuple[int, int, int]:
    """The pixel under the CSS point (x, y)."""
    return image.getpixel((int(x * dpr), int(y * dpr)))


def _inside(rect: dict[str, float], width: float, height: float) -> bool:
    return rect["left"] >= 0 and rect["top"] >= 0 and rect["right"] <= width and rect["bottom"] <= height


def _overlap(a: dict[str, float], plan: dict[str, float]) -> bool:
    return (a["left"] < plan["x"] + plan["w"] and plan["x"] < a["right"]
            and a["top"] < plan["y"] + plan["h"] and plan["y"] < a["bottom"])


async def _screens(url: str, shots: Path) -> dict[str, tuple[dict[str, Any], bytes]]:
    from playwright.async_api import async_playwright

    out = {}
    async with async_playwright() as p:
        browser = await launch(p)
        try:
            for name, (screen, _, _, insets) in SCREENS.items():
                context, page, cdp = await open_context(browser, url, screen)
                await page.wait_for_function("window.penwalk.floorplanLoaded")
                if insets is not None:
                    before = await page.evaluate("window.penwalk.drawnFrames")
                    await cdp.send("Emulation.setSafeAreaInsetsOverride", {"insets": insets})
                    await page.wait_for_function(f"window.penwalk.drawnFrames > {before}")  # laid out again
                    # ... clear of the insets (a draw may come between the two layouts of a change), and painted
                    t, b, left, r = (insets[k] for k in ("top", "bottom", "left", "right"))
                    await page.wait_for_function(
                        f"(p => p.y >= {t} && p.y + p.h <= innerHeight - {b} && p.x >= {left}"
                        f" && p.x + p.w <= innerWidth - {r})(window.penwalk.plan)")
                    await page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
                state = await page.evaluate(PAGE_STATE)
                png = await page.screenshot()
                (shots / f"{name.replace(' ', '-')}.png").write_bytes(png)
                out[name] = (state, png)
                await context.close()  # the performer leaves: the next device is not "busy"
        finally:
            await browser.close()
    return out


@pytest.mark.slow
def test_the_page_uses_phone_and_tablet_screens_and_its_bar_fits(tmp_path):
    require_browser()
    floorplan = Image.new("RGB", (400, 316), FLOOR)
    floorplan.paste(MARK, (0, 0, 40, 32))
    floorplan.save(tmp_path / "plan.png")
    run = RecordWeb(tmp_path / "s", "--floorplan", str(tmp_path / "plan.png"))
    try:
        seen = asyncio.run(asyncio.wait_for(_screens(run.url, tmp_path), 120))
    finally:
        run.kill()
    for name, (screen, rotated, least, insets) in SCREENS.items():
        state, png = seen[name]
        image, dpr = _device(png, screen)
        plan, width, height = state["plan"], state["width"], state["height"]
        assert (width, height, dpr) == (screen.width, screen.height, screen.dpr), name
        # upright screens turn the plan (its long side along the screen's), sideways ones do not
        assert plan["rotated"] is rotated, name
        long_side, short_side = (plan["h"], plan["w"]) if rotated else (plan["w"], plan["h"])
        assert long_side / short_side == pytest.approx(WIDTH_MM / HEIGHT_MM, rel=1e-6), name
        # the plan's share of the screen, counted in the screenshot: the floor plan's own pixels
        pixels = np.asarray(image)
        floor = float((np.all(pixels == FLOOR, axis=2) | np.all(pixels == MARK, axis=2)).mean())
        assert floor >= least, (name, floor)
        assert floor == pytest.approx(plan["w"] * plan["h"] / (width * height), abs=0.01), name
        # the bar: inside the screen, clear of the plan, every button whole (its label not cut)
        assert _inside(state["bar"], width, height) and _inside(state["status"], width, height), name
        # the plan and every button clear of a notch and the rounded corners
        inset = insets or dict.fromkeys(("top", "bottom", "left", "right"), 0)
        safe = {"left": inset["left"], "top": inset["top"], "right": width - inset["right"],
                "bottom": height - inset["bottom"]}
        assert safe["left"] <= plan["x"] and plan["x"] + plan["w"] <= safe["right"], name
        assert safe["top"] <= plan["y"] and plan["y"] + plan["h"] <= safe["bottom"], name
        for button in state["buttons"]:
            r = button["rect"]
            assert safe["left"] <= r["left"] and r["right"] <= safe["right"], (name, button)
            assert safe["top"] <= r["top"] and r["bottom"] <= safe["bottom"], (name, button)
        assert not _overlap(state["bar"], plan), name
        labels = [b["label"] for b in state["buttons"]]
        assert labels == ["Pause", "Undo", "Swap feet", "Save", "Finish", "Full screen", "Select", "Delete"], name
        for button in state["buttons"]:
            r = button["rect"]
            assert _inside(r, width, height) and not button["cut"], (name, button)
            mid_x, mid_y = (r["left"] + r["right"]) / 2, (r["top"] + r["bottom"]) / 2
            edges = [(mid_x, r["top"] + 3), (mid_x, r["bottom"] - 3), (r["left"] + 3, mid_y), (r["right"] - 3, mid_y)]
            assert [_pixel(image, dpr, x, y) for x, y in edges] == [BUTTON] * 4, (name, button)
        # the floor plan's corners are on the screen, uncovered; its top left one is the screen's top
        # right one where the plan is turned (plan_point, docs/web.md)
        assert _pixel(image, dpr, *plan_point(plan, 0.05, 0.05)) == MARK, name
        assert _pixel(image, dpr, *plan_point(plan, 0.05, 0.95)) == FLOOR, name
        assert _pixel(image, dpr, *plan_point(plan, 0.99, 0.01)) == FLOOR, name
        corner = (plan["x"] + plan["w"] - 3, plan["y"] + 3)  # the screen's top right corner of the plan
        assert _pixel(image, dpr, *corner) == (MARK if rotated else FLOOR), name


def _touch(x: float, y: float, *, to: tuple[float, float] | None = None, touch_id: int = 50,
           ms: int = 240) -> list[tuple[int, str, list[dict[str, Any]]]]:
    """DevTools frames of one finger: down at (x, y), moving on to ``to`` (or wobbling in place), up."""
    end = to or (x, y)
    frames = []
    for t in range(0, ms + 1, browserwalk.MOVE_MS):
        f = t / ms
        px, py = x + f * (end[0] - x) + (0.5 if not to and (t // browserwalk.MOVE_MS) % 2 else 0), y + f * (end[1] - y)
        kind = "touchStart" if t == 0 else "touchEnd" if t + browserwalk.MOVE_MS > ms else "touchMove"
        frames.append((t, kind, [{"x": px, "y": py, "id": touch_id}]))
    return frames


async def _turn_sideways(page: Any) -> dict[str, Any]:
    """Turn the phone sideways; the plan once the page has laid it out again and drawn it."""
    await page.set_viewport_size({"width": PHONE_LANDSCAPE.width, "height": PHONE_LANDSCAPE.height})
    return await _drawn_plan(page, False)


async def _finish(page: Any) -> None:
    """Tap Finish and wait for the take to end (the server goes away)."""
    await page.tap("#finish")
    await page.wait_for_function("window.penwalk.closed !== null")


def _take(stem: Path, scenario: Callable[[str], Awaitable[Any]]) -> tuple[int, str, Any]:
    """A ``record --web`` take played by ``scenario(url)``: its exit status, stderr, what the scenario returned."""
    run = RecordWeb(stem)
    try:
        result = asyncio.run(asyncio.wait_for(scenario(run.url), 120))
        status, err = run.finish()
    finally:
        run.kill()
    return status, err, result


def _logged_events(log: Path) -> list[list[Any]]:
    """Every pointer event the page sent, in the order the take's pointer log holds them."""
    return [ev for line in log.read_text().splitlines()[1:] for ev in json.loads(line).get("msg", {}).get("ev", [])]


async def _drawn_plan(page: Any, rotated: bool) -> dict[str, Any]:
    """The plan once the page has laid it out ``rotated`` (or not) and drawn it."""
    before = await page.evaluate("window.penwalk.drawnFrames")
    await page.wait_for_function(f"window.penwalk.plan.rotated === {json.dumps(rotated)}"
                                 f" && window.penwalk.drawnFrames > {before}")
    return await page.evaluate("window.penwalk.plan")


async def _walk(page: Any, cdp: Any, plan: dict[str, Any], u: float, v: float, committed: int) -> None:
    """Four steps toward the plan's top edge, the first at (u, v); wait for ``committed`` footprints.

    A take's first footprints are held until their foot steps again (docs/segmentation.md
    section 6), so the page sees the first two when the walk ends."""
    await play(cdp, touch_frames(plan_walk(4, u=u + 0.03, v0=v), plan))
    await page.wait_for_function(f"window.penwalk.footprints.length >= {committed}"
                                 f" && window.penwalk.roundTripsMs.length >= {committed}")


@contextlib.asynccontextmanager
async def _upright_phone(url: str) -> AsyncIterator[tuple[Any, Any]]:
    """The page on an upright phone (``PHONE_PORTRAIT``): its page and DevTools session; the browser closed after."""
    from playwright.async_api import async_playwright

    async with async_playwright() as p:
        browser = await launch(p)
        try:
            _, page, cdp = await open_context(browser, url, PHONE_PORTRAIT)
            yield page, cdp
        finally:
            await browser.close()


async def _turn_the_phone(url: str, u: float, v: float, shots: Path) -> dict[str, Any]:
    async with _upright_phone(url) as (page, cdp):
        upright = await page.evaluate("window.penwalk.plan")
        await _walk(page, cdp, upright, u, v, 2)
        upright_state = await page.evaluate("({footprints: penwalk.footprints, warnings: penwalk.warnings})")
        upright_png = await page.screenshot()
        (shots / "upright.png").write_bytes(upright_png)
        # a tap below the turned plan, between it and the bar: no footprint, and the page says so
        await play(cdp, _touch(upright["x"] + upright["w"] / 2, upright["y"] + upright["h"] + 20))
        await page.wait_for_function("window.penwalk.offPlan === 1 && window.penwalk.hint !== null")
        hint = await page.evaluate("[penwalk.hint, document.getElementById('hint').hidden,"
                                   " document.getElementById('hint').getBoundingClientRect().toJSON()]")
        (shots / "off-plan.png").write_bytes(await page.screenshot())
        # the phone turned sideways: the same walk from the same world point
        sideways = await _turn_sideways(page)
        await _walk(page, cdp, sideways, u, v, 6)
        sideways_state = await page.evaluate("({footprints: penwalk.footprints, warnings: penwalk.warnings})")
        sideways_png = await page.screenshot()
        (shots / "sideways.png").write_bytes(sideways_png)
        # a finger sliding off the plan's bottom edge: lifted at the edge, the page says so
        x, y = plan_point(sideways, 0.2, 0.99)  # 2.4 mm from the edge: less than a slide
        await play(cdp, _touch(x, y, to=(x, sideways["y"] + sideways["h"] + 10), touch_id=51, ms=320))
        await page.wait_for_function("window.penwalk.hint !== null && window.penwalk.hint.startsWith('Lifted')")
        # the bar's buttons answer a finger: Undo takes that footprint back, Pause pauses
        await page.tap("#undo")
        await page.tap("#pause")
        await page.wait_for_function("window.penwalk.recording === false")
        await _finish(page)
    return {"upright": (upright, upright_state, upright_png), "sideways": (sideways, sideways_state, sideways_png),
            "hint": hint}


def _colour(fp: dict[str, Any], warnings: dict[str, Any]) -> tuple[int, int, int]:
    if str(fp["index"]) in warnings:
        return palette.WARNING[:3]
    return (palette.LEFT if fp["foot"] == "left" else palette.RIGHT)[:3]


@pytest.mark.slow
def test_a_touch_is_the_same_world_point_upright_and_sideways_and_off_the_plan_is_no_footprint(tmp_path):
    require_browser()
    u, v = 0.3, 0.7
    status, err, seen = _take(tmp_path / "t", lambda url: _turn_the_phone(url, u, v, tmp_path))
    assert status == 0, err
    upright, upright_state, upright_png = seen["upright"]
    sideways, sideways_state, sideways_png = seen["sideways"]
    assert upright["rotated"] and not sideways["rotated"]
    fps = json.loads((tmp_path / "t.footprints.json").read_text())["footprints"]
    # two walks of four and the slide off the edge, undone by a tap on Undo; the tap off the plan is none
    assert len(fps) == 8
    actions = [json.loads(line).get("action") for line in (tmp_path / "t.pointer.jsonl").read_text().splitlines()]
    assert [a for a in actions if a] == ["undo", "pause", "finish"]
    first, again = fps[0], fps[4]  # each walk's first step, one upright, one sideways
    # the same plan point, whichever way the plan was drawn: within a CSS px of each drawing
    for fp, plan in ((first, upright), (again, sideways)):
        mm_per_px = WIDTH_MM / max(plan["w"], plan["h"])
        assert fp["x_mm"] == pytest.approx(u * WIDTH_MM, abs=mm_per_px + 0.3), fp
        assert fp["y_mm"] == pytest.approx(v * HEIGHT_MM, abs=mm_per_px + 0.3), fp
    assert (again["x_mm"], again["y_mm"]) == pytest.approx((first["x_mm"], first["y_mm"]), abs=2.0)
    # drawn there upright, on the turned plan: u runs down the screen, v from right to left
    image, dpr = _device(upright_png, PHONE_PORTRAIT)
    shown = {f["index"]: f for f in upright_state["footprints"]}
    x, y = plan_point(upright, first["x_mm"] / WIDTH_MM, first["y_mm"] / HEIGHT_MM)
    assert x < upright["x"] + upright["w"] / 2 and y < upright["y"] + upright["h"] / 2
    colour = _colour(shown[0], upright_state["warnings"])
    assert _pixel(image, dpr, x, y) == colour
    # its toes point along the walk, toward the plan's top edge: on a turned plan, across the screen
    across = [px for px in range(int(x) - 30, int(x) + 31) if _pixel(image, dpr, px, y) == colour]
    down = [py for py in range(int(y) - 30, int(y) + 31) if _pixel(image, dpr, x, py) == colour]
    assert len(across) > 1.5 * len(down)
    # sideways: the first walk's footprints redrawn where the second walk's first step is drawn over them
    image, dpr = _device(sideways_png, PHONE_LANDSCAPE)
    shown = {f["index"]: f for f in sideways_state["footprints"]}
    x, y = plan_point(sideways, again["x_mm"] / WIDTH_MM, again["y_mm"] / HEIGHT_MM)
    assert _pixel(image, dpr, x, y) == _colour(shown[4], sideways_state["warnings"])
    x, y = plan_point(sideways, fps[1]["x_mm"] / WIDTH_MM, fps[1]["y_mm"] / HEIGHT_MM)
    assert _pixel(image, dpr, x, y) == _colour(shown[1], sideways_state["warnings"])
    # the tap off the plan: the page said so, over the top of the screen, and sent nothing
    text, hidden, rect = seen["hint"]
    assert "no footprint" in text and not hidden and _inside(rect, PHONE_PORTRAIT.width, PHONE_PORTRAIT.height)
    events = _logged_events(tmp_path / "t.pointer.jsonl")
    assert [ev[0] for ev in events].count("down") == 9
    assert all(0 <= ev[4] <= 1 and 0 <= ev[5] <= 1 for ev in events)  # every position sent is on the plan
    # the slide off the edge ended at the edge: its lift is the last event, on the bottom edge
    assert events[-1][0] == "up" and events[-1][5] == 1.0


async def _pen_stroke(cdp: Any, plan: dict[str, Any], u: float, v: float, tilt: tuple[int, int]) -> None:
    """A pen hovering in, down at (u, v) for about 200 ms with a W3C tilt (screen axes), up, hovering off the plan."""
    x, y = plan_point(plan, u, v)
    pen = {"pointerType": "pen", "tiltX": tilt[0], "tiltY": tilt[1]}
    send = cdp.send
    await send("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": x, "y": y, **pen})
    frames = [(0, {"type": "mousePressed", "button": "left", "clickCount": 1, "force": 0.5})]
    frames += [(t, {"type": "mouseMoved", "button": "left", "buttons": 1, "force": 0.5})
               for t in range(browserwalk.MOVE_MS, 200, browserwalk.MOVE_MS)]
    frames += [(200, {"type": "mouseReleased", "button": "left", "clickCount": 1})]
    start = asyncio.get_running_loop().time()
    for t_ms, event in frames:
        delay = start + t_ms / 1000 - asyncio.get_running_loop().time()
        if delay > 0:
            await asyncio.sleep(delay)  # the stroke's own timing, not a wait for a result
        await send("Input.dispatchMouseEvent", {"x": x, "y": y, **pen, **event})
    off = (plan["x"] + plan["w"] / 2, plan["y"] + plan["h"] + 30)  # below the plan
    await send("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": off[0], "y": off[1], **pen})


async def _pen_both_ways(url: str) -> None:
    async with _upright_phone(url) as (page, cdp):
        upright = await page.evaluate("window.penwalk.plan")
        await _pen_stroke(cdp, upright, 0.3, 0.5, (30, 0))  # leaning toward the screen's right
        await page.wait_for_function("window.penwalk.sentEvents >= 5")
        sideways = await _turn_sideways(page)
        await _pen_stroke(cdp, sideways, 0.7, 0.5, (0, -30))  # leaning toward the screen's top
        await _finish(page)


@pytest.mark.slow
def test_a_pen_leans_the_same_way_on_the_turned_plan_and_hovering_off_it_is_out_of_range(tmp_path):
    """On the turned plan (its top edge the screen's right) a pen leaning right leans as one leaning up sideways.

    Both lean toward the plan's top edge: heading 0 (docs/segmentation.md section 6; leaning
    toward the plan's right would be -90)."""
    require_browser()
    status, err, _ = _take(tmp_path / "p", _pen_both_ways)
    assert status == 0, err
    fps = json.loads((tmp_path / "p.footprints.json").read_text())["footprints"]
    assert [round(fp["x_mm"] / WIDTH_MM, 2) for fp in fps] == [0.3, 0.7]
    assert [fp["heading_deg"] for fp in fps] == pytest.approx([0.0, 0.0], abs=1.0)  # their own tilt, the same lean
    pens = [ev for ev in _logged_events(tmp_path / "p.pointer.jsonl") if ev[2] == "pen"]
    downs = [ev for ev in pens if ev[0] == "down"]
    assert [(ev[7], ev[8]) for ev in downs] == [(0.0, -30.0), (0.0, -30.0)]  # tilt in the plan's axes
    # hovering off the plan below: out of range, on the plan's edge (u = 1 on the turned plan, v = 1 sideways)
    leaves = [ev for ev in pens if ev[0] == "leave"]
    assert [(ev[4], ev[5]) for ev in leaves] == [(1.0, 0.5), (0.5, 1.0)]
    assert all(0 <= ev[4] <= 1 and 0 <= ev[5] <= 1 for ev in pens)


async def _turn_under_a_finger(url: str, u: float, v: float) -> None:
    async with _upright_phone(url) as (page, cdp):
        upright = await page.evaluate("window.penwalk.plan")
        x, y = plan_point(upright, u, v)
        down = _touch(x, y, ms=160)[:-1]  # down and held (no touchEnd)
        await play(cdp, down)
        await page.wait_for_function("Object.keys(window.penwalk.contacts).length === 1")
        # the phone turns under the finger: the plan moves, the finger is lifted where it was
        await _turn_sideways(page)
        await page.wait_for_function("Object.keys(window.penwalk.contacts).length === 0")
        await play(cdp, [(0, "touchMove", [{"x": x + 40, "y": y, "id": 50}]),
                         (40, "touchEnd", [{"x": x + 40, "y": y, "id": 50}])])
        await _finish(page)


@pytest.mark.slow
def test_a_finger_down_while_the_phone_turns_is_lifted_where_it_was(tmp_path):
    require_browser()
    u, v = 0.6, 0.4
    status, err, _ = _take(tmp_path / "r", lambda url: _turn_under_a_finger(url, u, v))
    assert status == 0, err
    events = _logged_events(tmp_path / "r.pointer.jsonl")
    # down, its moves, then cancelled where it was; nothing of it after the turn
    assert events[0][0] == "down" and events[-1][0] == "cancel"
    assert {ev[0] for ev in events[1:-1]} <= {"move"}
    assert events[-1][4:6] == pytest.approx([u, v], abs=0.005)
    fps = json.loads((tmp_path / "r.footprints.json").read_text())["footprints"]
    assert [(round(fp["x_mm"] / WIDTH_MM, 2), round(fp["y_mm"] / HEIGHT_MM, 2)) for fp in fps] == [(u, v)]


NO_FULLSCREEN = "delete Element.prototype.requestFullscreen; delete Element.prototype.webkitRequestFullscreen;"
"""An init script: a browser without full screen for pages (an iPhone's Safari)."""


async def _full_screen(url: str) -> tuple[bool, str | None]:
    from playwright.async_api import async_playwright

    async with async_playwright() as p:
        browser = await launch(p)
        try:
            context, page, _ = await open_context(browser, url, PHONE_PORTRAIT)
            await page.tap("#fullscreen")
            await page.wait_for_function("document.fullscreenElement !== null")
            full = await page.evaluate("document.fullscreenElement === document.documentElement")
            await context.close()
            context, page, _ = await open_context(browser, url, PHONE_PORTRAIT, init_script=NO_FULLSCREEN)
            await page.tap("#fullscreen")
            await page.wait_for_function("window.penwalk.hint !== null")
            return full, await page.evaluate("window.penwalk.hint")
        finally:
            await browser.close()


@pytest.mark.slow
def test_full_screen_on_a_phone_or_where_there_is_none_the_page_says_what_to_do(tmp_path):
    require_browser()
    run = RecordWeb(tmp_path / "f")
    try:
        full, hint = asyncio.run(asyncio.wait_for(_full_screen(run.url), 60))
    finally:
        run.kill()
    assert full
    assert hint == "No full screen in this browser: add the page to the home screen"


async def _walk_twice(url: str, u: float, v: float) -> dict[str, Any]:
    """The same four steps walked twice on an upright phone: soles over soles, numbers that need room."""
    async with _upright_phone(url) as (page, cdp):
        plan = await page.evaluate("window.penwalk.plan")
        await _walk(page, cdp, plan, u, v, 2)
        await _walk(page, cdp, plan, u, v, 6)
        state = await page.evaluate("({numbers: penwalk.numbers, footprints: penwalk.footprints})")
        png = await page.screenshot()
        await _finish(page)
    return {"state": state, "png": png}


@pytest.mark.slow
def test_the_pages_numbers_never_cover_a_sole_or_each_other(tmp_path):
    # Issue 25.3 on the page as in the window (docs/window.md, "Footprint numbers"): a path walked
    # twice puts soles on soles; each number is beside its sole or left out, never over a sole
    # (no foot-coloured pixel inside its box) and never over another number.
    require_browser()
    status, err, seen = _take(tmp_path / "t", lambda url: _walk_twice(url, 0.3, 0.7))
    assert status == 0, err
    numbers = seen["state"]["numbers"]
    assert 2 <= len(numbers) <= len(seen["state"]["footprints"])
    for i, (_, *a) in enumerate(numbers):
        for _, *b in numbers[i + 1:]:
            assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1], (a, b)
    image, dpr = _device(seen["png"], PHONE_PORTRAIT)
    soles = {palette.LEFT[:3], palette.RIGHT[:3], palette.WARNING[:3]}
    for _, x0, y0, x1, y1 in numbers:
        inside = {_pixel(image, dpr, x, y) for x in np.arange(x0 + 1, x1 - 1, 0.5)
                  for y in np.arange(y0 + 1, y1 - 1, 0.5)}
        assert not inside & soles, (x0, y0, x1, y1)
