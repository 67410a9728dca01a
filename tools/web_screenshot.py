"""Make docs/web.png: the page in headless Chromium after a simulated two-finger walk.

Usage: .venv/bin/python tools/web_screenshot.py [OUT.png] [--phone]   (needs Debian's chromium and Playwright)
``--phone``: on an upright phone (390 x 844, Chromium's device emulation), for docs/web-phone.png.
"""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path

from penwalk.run.pipeline import TakeConfig, TakeSession, run_take
from penwalk.segment import SegmenterParams
from penwalk.sources.web import WebSource, virtual_tablet
from penwalk.web.browserwalk import DESKTOP, PHONE_PORTRAIT, Screen, launch, open_context, plan_walk, walk_in_browser
from penwalk.web.server import WebServer, bind_socket


async def main(out: Path, screen: Screen) -> None:
    """Walk eight steps on the page shown on ``screen`` and write its screenshot (CSS px) to ``out``."""
    from playwright.async_api import async_playwright

    spec = virtual_tablet()
    sock = bind_socket("127.0.0.1", 0)
    server = WebServer(sock, token="docs", page_config={"width_mm": spec.width_mm, "height_mm": spec.height_mm,
                                                         "scale": 25.0, "leg_length_m": 0.9})
    source = WebSource(spec, server=server)
    config = TakeConfig(params=SegmenterParams(feet="alternate"))
    session = TakeSession(spec, config, live=True)
    source.bind_session(session)
    take = asyncio.create_task(run_take(source, spec, config, session=session))
    await source.serving.wait()
    async with async_playwright() as p:
        browser = await launch(p)
        _, page, cdp = await open_context(browser, server.url, screen)
        await walk_in_browser(page, cdp, plan_walk(8, v0=0.85, step_v=0.09, lateral=0.035))
        out.write_bytes(await page.screenshot(scale="css"))
        await browser.close()
    source.request_stop()
    await take
    sock.close()


if __name__ == "__main__":
    phone = "--phone" in sys.argv[1:]
    paths = [a for a in sys.argv[1:] if a != "--phone"]
    default = "docs/web-phone.png" if phone else "docs/web.png"
    asyncio.run(main(Path(paths[0] if paths else default), PHONE_PORTRAIT if phone else Screen(DESKTOP.width, 720)))
