"""A simulated walk of two fingers on the page, in a real Chromium (for the tests and ``penwalk bench``).

>>> from penwalk.web.browserwalk import plan_walk
>>> steps = plan_walk(4)
>>> [(s.foot, round(s.u, 2), round(s.v, 2), s.down_ms, s.up_ms) for s in steps[:2]]
[('left', 0.47, 0.8, 0, 320), ('right', 0.53, 0.72, 250, 570)]

``plan_walk`` lays out the steps (plan fractions and times); ``touch_frames`` turns them
into the DevTools ``Input.dispatchTouchEvent`` calls a touch screen would cause: a
``touchStart`` or ``touchMove`` lists every point that is down, a ``touchEnd`` only the
points that lift, and every touch has a new id (Chromium DevTools protocol, Input
domain; checked on Debian's chromium).  ``walk_in_browser`` plays them in real time
into a page opened with Playwright for Python, launched on the system's Chromium
(``executable_path``, no browser download).
"""

from __future__ import annotations

import asyncio
import shutil
import time
from dataclasses import dataclass
from typing import Any, Final

STEP_MS: Final = 250  # one step every 250 ms: 4 steps a second, a brisk walk of two fingers
CONTACT_MS: Final = 320  # each finger is down 320 ms: 70 ms of double support
MOVE_MS: Final = 40  # a touchMove of every point down this often (fingers are never quite still)
CHROMIUM_PATHS: Final = ("/usr/bin/chromium", "/usr/bin/chromium-browser")


@dataclass(frozen=True)
class Step:
    """One footprint of the simulated walk: which foot, where (plan fractions), when (ms)."""

    foot: str
    u: float
    v: float
    down_ms: int
    up_ms: int


def plan_walk(steps: int, *, u: float = 0.5, v0: float = 0.8, step_v: float = 0.08, lateral: float = 0.03,
              step_ms: int = STEP_MS, contact_ms: int = CONTACT_MS) -> list[Step]:
    """Steps toward the plan's top edge, the left foot (smaller x) first."""
    return [Step("left" if k % 2 == 0 else "right", u + (-lateral if k % 2 == 0 else lateral), v0 - k * step_v,
                 k * step_ms, k * step_ms + contact_ms) for k in range(steps)]


def plan_point(plan: dict[str, Any], u: float, v: float) -> tuple[float, float]:
    """Plan fractions ``(u, v)`` -> CSS px on the page, as the page draws its plan (``window.penwalk.plan``).

    Written again here from docs/web.md, not read from the page, so the tests check the page
    against it: a plan drawn ``rotated`` is turned a quarter turn clockwise (its top edge along the
    screen's right edge).

    >>> plan_point({"x": 10, "y": 20, "w": 300, "h": 400, "rotated": True}, 0.25, 0.0)
    (310.0, 120.0)
    """
    if plan.get("rotated"):
        return plan["x"] + (1 - v) * plan["w"], plan["y"] + u * plan["h"]
    return plan["x"] + u * plan["w"], plan["y"] + v * plan["h"]


def touch_frames(steps: list[Step], plan: dict[str, float]) -> list[tuple[int, str, list[dict[str, Any]]]]:
    """``(time_ms, type, touchPoints)`` for ``Input.dispatchTouchEvent``, in time order.

    Args:
        steps: from ``plan_walk``.
        plan: the plan's rectangle on the page in CSS px (``window.penwalk.plan``).
    """

    def point(k: int, t: int) -> dict[str, Any]:
        s = steps[k]
        wobble = 0.5 if (t // MOVE_MS) % 2 else 0.0  # sub-millimetre: moves, never a slide
        x, y = plan_point(plan, s.u, s.v)
        return {"x": x + wobble, "y": y, "id": k + 1}

    marks = sorted({s.down_ms for s in steps} | {s.up_ms for s in steps}
                   | set(range(0, max(s.up_ms for s in steps), MOVE_MS)))
    frames = []
    for t in marks:
        down_now = [k for k, s in enumerate(steps) if s.down_ms < t < s.up_ms]
        for k, s in enumerate(steps):
            if s.up_ms == t:
                frames.append((t, "touchEnd", [point(k, t)]))
        starting = [k for k, s in enumerate(steps) if s.down_ms == t]
        if starting:
            frames.append((t, "touchStart", [point(k, t) for k in sorted(down_now + starting)]))
        elif down_now:
            frames.append((t, "touchMove", [point(k, t) for k in down_now]))
    return frames


def find_chromium() -> str | None:
    """The system's Chromium (Debian package ``chromium``), or None."""
    for path in CHROMIUM_PATHS:
        if shutil.which(path):
            return path
    return shutil.which("chromium")


async def play(cdp: Any, frames: list[tuple[int, str, list[dict[str, Any]]]]) -> None:
    """Dispatch the frames at their times (relative to now), as a person's fingers would come."""
    start = time.monotonic()
    for t_ms, kind, points in frames:
        delay = start + t_ms / 1000 - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)  # the performance's own timing, not a wait for a result
        await cdp.send("Input.dispatchTouchEvent", {"type": kind, "touchPoints": points})


NO_WORKER_CANVAS: Final = "delete HTMLCanvasElement.prototype.transferControlToOffscreen;"
"""An init script for ``open_page``: the page then runs its link (link.js) on the main thread, as
in a browser that cannot hand a canvas to a worker."""


@dataclass(frozen=True)
class Screen:
    """A device the page is shown on, for Chromium's device emulation (CSS px, pixel ratio)."""

    width: int
    height: int
    dpr: float = 1.0
    mobile: bool = False  # a phone's or tablet's browser: the page's viewport meta applies


DESKTOP: Final = Screen(1024, 768)
PHONE_PORTRAIT: Final = Screen(390, 844, 3.0, True)  # a 6.1" phone (iPhone 12 to 14: 390 x 844 at 3x)
PHONE_LANDSCAPE: Final = Screen(844, 390, 3.0, True)
PHONE_NARROW: Final = Screen(360, 740, 3.0, True)  # the narrowest common Android width
TABLET_PORTRAIT: Final = Screen(820, 1180, 2.0, True)  # a 10.9" tablet (iPad Air: 820 x 1180 at 2x)
TABLET_LANDSCAPE: Final = Screen(1180, 820, 2.0, True)


async def open_context(browser: Any, url: str, screen: Screen = DESKTOP, *,
                       init_script: str | None = None) -> tuple[Any, Any, Any]:
    """``(context, page, cdp)``: ``url`` open on ``screen`` (a touch screen), once the page is ready.

    Ready: connected and its clock warm-up sent (as a performer sees "recording").
    ``init_script`` runs before the page's own.
    """
    context = await browser.new_context(viewport={"width": screen.width, "height": screen.height},
                                        device_scale_factor=screen.dpr, is_mobile=screen.mobile, has_touch=True)
    if init_script is not None:
        await context.add_init_script(init_script)
    page = await context.new_page()
    await page.goto(url)
    await page.wait_for_function("window.penwalk && window.penwalk.ready && window.penwalk.plan")
    cdp = await context.new_cdp_session(page)
    return context, page, cdp


async def launch(playwright: Any) -> Any:
    """The system Chromium, headless.

    With its default features and frame rate (only ``--no-sandbox``, for containers), so the
    timings are those of a Chromium on a device.
    """
    return await playwright.chromium.launch(executable_path=find_chromium(), args=["--no-sandbox"])


async def open_page(playwright: Any, url: str, *, width: int = 1024, height: int = 768,
                    init_script: str | None = None) -> tuple[Any, Any, Any]:
    """Launch the system Chromium headless on ``url``; ``(browser, page, cdp)`` once the page is ready."""
    browser = await launch(playwright)
    _, page, cdp = await open_context(browser, url, Screen(width, height), init_script=init_script)
    return browser, page, cdp


async def walk_in_browser(page: Any, cdp: Any, steps: list[Step]) -> None:
    """Play the walk on the page and wait until its footprints are all drawn."""
    plan = await page.evaluate("window.penwalk.plan")
    before = await page.evaluate("window.penwalk.footprints.length")
    await play(cdp, touch_frames(steps, plan))
    await page.wait_for_function(f"window.penwalk.footprints.length >= {before + len(steps)}", timeout=10_000)
