"""The browser path's latency: a page's message to the footprint event, and to the footprint drawn.

>>> from penwalk.benchmarks.web import percentiles
>>> percentiles([1.0, 2.0, 3.0, 4.0])
(2.5, 3.97)

The engine rows (an aiohttp client on loopback) and the page rows (headless Chromium's own
``performance`` times): docs/web.md, "How the browser latency is measured".
"""

from __future__ import annotations

import asyncio
import json
import multiprocessing
import time
from typing import Any

import numpy as np

from .table import targets_note

TARGET_P50_MS = 5.0


def percentiles(values: list[float]) -> tuple[float, float]:
    """(p50, p99) in the unit given, by NumPy's default (linear) rule."""
    a = np.asarray(values, float)
    return float(np.percentile(a, 50)), round(float(np.percentile(a, 99)), 6)


def _client(port: int, token: str, steps: int, out: Any) -> None:
    """The page's stand-in, in a process of its own: walk, note send and receive times."""
    import aiohttp

    async def walk() -> dict[str, Any]:
        sent: dict[int, int] = {}  # footprint-ending step -> send time of its up
        back: dict[int, int] = {}
        base = f"http://127.0.0.1:{port}"
        async with aiohttp.ClientSession() as http, http.ws_connect(f"{base}/ws?token={token}",
                                                                     headers={"Origin": base}) as ws:
            await ws.send_json({"type": "hello", "v": 1, "t": time.time() * 1000, "ua": "bench"})

            async def receive() -> None:
                async for msg in ws:
                    data = json.loads(msg.data)
                    if data["type"] == "footprint":
                        back[data["fp"]["index"]] = time.monotonic_ns()

            reader = asyncio.create_task(receive())
            for _ in range(10):  # the page's clock warm-up
                await ws.send_json({"type": "ping", "t": time.time() * 1000, "id": 0})
                await asyncio.sleep(0.01)
            for k in range(steps):
                u, v = 0.5 + (0.03 if k % 2 else -0.03), 0.9 - 0.8 * k / steps  # walking toward the top
                t = time.time() * 1000
                await ws.send_json({"type": "pointers", "t": t, "ev": [["down", k + 1, "touch", t, u, v, 0.5, 0, 0]]})
                await asyncio.sleep(0.04)  # the finger's time on the floor
                t = time.time() * 1000
                sent[k] = time.monotonic_ns()
                await ws.send_json({"type": "pointers", "t": t, "ev": [["up", k + 1, "touch", t, u, v, 0.0, 0, 0]]})
                await asyncio.sleep(0.01)
            await ws.send_json({"type": "control", "t": time.time() * 1000, "action": "finish"})
            await reader
        return {"sent": sent, "back": back}

    out.put(asyncio.run(walk()))


def engine_latency(steps: int) -> dict[str, list[float]]:
    """Ms from the client's send to the engine's footprint event, and to the client's receipt."""
    from ..run.pipeline import TakeConfig, TakeSession, run_take
    from ..segment import SegmenterParams
    from ..sources.web import WebSource, virtual_tablet
    from ..web.server import WebServer, bind_socket

    spec = virtual_tablet()
    sock = bind_socket("127.0.0.1", 0)
    token = "bench"
    server = WebServer(sock, token=token, page_config={"width_mm": spec.width_mm, "height_mm": spec.height_mm})
    source = WebSource(spec, server=server)
    config = TakeConfig(params=SegmenterParams(feet="alternate"))
    session = TakeSession(spec, config, live=True)
    source.bind_session(session)
    events: dict[int, int] = {}
    session.push_handlers(on_footprint=lambda fp: events.setdefault(fp.index, time.monotonic_ns()))
    queue: Any = multiprocessing.get_context("spawn").Queue()
    client = multiprocessing.get_context("spawn").Process(target=_client, args=(server.port, token, steps, queue))
    client.start()
    asyncio.run(run_take(source, spec, config, session=session))
    result = queue.get(timeout=60)
    client.join(timeout=60)
    sock.close()
    sent, back = result["sent"], result["back"]
    # A footprint is committed when its own finger lifts (alternate feet; the first ones wait
    # for the walking direction), so only footprints with index == step are timed.
    return {
        "engine": [(events[k] - sent[k]) / 1e6 for k in sent if k in events and k >= 3],
        "round_trip": [(back[k] - sent[k]) / 1e6 for k in sent if k in back and k >= 3],
    }


def page_round_trip(steps: int, *, init_script: str | None = None) -> list[list[float]] | None:
    """The page's own lift sent -> footprint received, -> drawn, and pointerup -> drawn, in Chromium (ms).

    None without Chromium or Playwright.  ``init_script``: see ``browserwalk.open_page``.
    """
    from ..web.browserwalk import find_chromium

    try:
        from playwright.async_api import async_playwright
    except ImportError:
        return None
    if find_chromium() is None:
        return None
    from ..run.pipeline import TakeConfig, TakeSession, run_take
    from ..segment import SegmenterParams
    from ..sources.web import WebSource, virtual_tablet
    from ..web.browserwalk import open_page, plan_walk, walk_in_browser
    from ..web.server import WebServer, bind_socket

    spec = virtual_tablet()
    sock = bind_socket("127.0.0.1", 0)
    server = WebServer(sock, token="bench", page_config={"width_mm": spec.width_mm, "height_mm": spec.height_mm,
                                                          "scale": 25.0, "leg_length_m": 0.9})
    source = WebSource(spec, server=server)
    config = TakeConfig(params=SegmenterParams(feet="alternate"))
    session = TakeSession(spec, config, live=True)
    source.bind_session(session)

    async def main() -> list[list[float]]:
        take = asyncio.create_task(run_take(source, spec, config, session=session))
        await source.serving.wait()  # run_take enters the source: the server starts
        async with async_playwright() as p:
            browser, page, cdp = await open_page(p, server.url, init_script=init_script)
            try:
                await walk_in_browser(page, cdp, plan_walk(steps, v0=0.9, step_v=0.8 / steps))
                times = await page.evaluate("[window.penwalk.arrivalsMs, window.penwalk.roundTripsMs,"
                                            " window.penwalk.liftToDrawnMs]")
            finally:
                await browser.close()
        source.request_stop()
        await take
        return [[float(t) for t in ts] for ts in times]

    try:
        return asyncio.run(main())
    finally:
        sock.close()


def run(quick: bool = False) -> dict[str, Any]:
    """Both measurements; the result dict (title, columns, rows, notes)."""
    steps = 40 if quick else 200
    engine = engine_latency(steps)
    rows = []
    figures: dict[str, Any] = {}
    for key, label in (("engine", "message -> footprint event (engine, loopback)"),
                       ("round_trip", "message -> footprint message back (loopback)")):
        p50, p99 = percentiles(engine[key])
        rows.append([label, len(engine[key]), p50, p99])
        figures[key] = {"n": len(engine[key]), "p50_ms": p50, "p99_ms": p99}
    notes = []
    page_steps = 12 if quick else 40
    page = page_round_trip(page_steps)
    if page:
        from ..web.browserwalk import NO_WORKER_CANVAS

        measured = [("page_received", "page: lift sent -> footprint received (Chromium)", page[0]),
                    ("page", "page: lift sent -> footprint drawn (Chromium)", page[1]),
                    ("page_lift", "page: pointerup -> footprint drawn (Chromium)", page[2])]
        main_thread = page_round_trip(page_steps, init_script=NO_WORKER_CANVAS)
        if main_thread:
            measured.append(("page_main_thread", "page, link on the main thread: lift sent -> drawn", main_thread[1]))
        for key, label, values in measured:
            p50, p99 = percentiles(values)
            rows.append([label, len(values), p50, p99])
            figures[key] = {"n": len(values), "p50_ms": p50, "p99_ms": p99}
        figures["targets"] = {"page_p50_under_5_ms": figures["page"]["p50_ms"] < TARGET_P50_MS}
        notes.append(targets_note(figures["targets"]))
    else:
        notes.append("page row skipped: no Chromium / Playwright (tools/setup-dev.sh installs them)")
    return {"name": "web", "title": "web: browser latency, ms", "columns": ["path", "n", "p50 ms", "p99 ms"],
            "rows": rows, "notes": notes, **figures}


if __name__ == "__main__":
    from . import command_line

    raise SystemExit(command_line(run, "Browser path latency.", "fewer steps"))
