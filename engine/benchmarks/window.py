"""Benchmark: the window's frame time with 10 000 footprints on screen, headless (docs/performance.md).

>>> from penwalk.benchmarks.window import percentile
>>> percentile([1.0, 2.0, 3.0, 4.0], 50)
2.5

The scene, the frame loop and every row (frames, board cache, commit and build per footprint,
preview, timer lag): docs/performance.md, "How the window benchmark measures".
"""

from __future__ import annotations

import argparse
import asyncio
import math
import random
import statistics
import time
from typing import Any

from ..view import glsetup
from .table import targets_note

FRAME_MEAN_TARGET_MS = 8.0  # issue 13: 10 000 footprints, headless (llvmpipe), frame mean

def percentile(values: list[float], q: float) -> float:
    """The q-th percentile (linear interpolation between closest ranks)."""
    xs = sorted(values)
    if not xs:
        return math.nan
    pos = (len(xs) - 1) * q / 100.0
    lo, hi = math.floor(pos), math.ceil(pos)
    return xs[lo] + (xs[hi] - xs[lo]) * (pos - lo)


def _footprints(n: int, width_mm: float, height_mm: float, seed: int = 5) -> list[Any]:
    """``n`` footprints walking back and forth across the area (a long take)."""
    from ..take.footprints import Foot, Footprint

    rng = random.Random(seed)
    out = []
    for i in range(n):
        foot: Foot = "left" if i % 2 == 0 else "right"
        x = 10.0 + (i * 7.3) % (width_mm - 20.0)
        y = 10.0 + ((i * 7.3) // (width_mm - 20.0) * 11.0) % (height_mm - 20.0) + (3.0 if foot == "left" else -3.0)
        out.append(Footprint(i, foot, i * 0.5, i * 0.5 + 0.65, x, y, rng.uniform(-180.0, 180.0), serial=i % 2 + 1))
    return out


def _move_pens(session: Any, i: int) -> None:
    a = i / 30.0
    session.set_pen(1, x_mm=150 + 80 * math.cos(a), y_mm=120 + 60 * math.sin(a), t=session.now)
    session.set_pen(2, x_mm=150 + 80 * math.cos(a + 0.4), y_mm=120 + 60 * math.sin(a + 0.4), t=session.now)
    session.now += 1 / 60


async def _loop_lag(samples: int, window: Any = None, session: Any = None) -> list[float]:
    """Lateness (ms) of a 1 ms asyncio sleep, ``samples`` times, optionally beside ``run_window``."""
    from ..view.window import run_window

    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    task = None
    if window is not None:
        async def pens() -> None:
            i = 0
            while not stop.is_set():
                _move_pens(session, i)
                i += 1
                await asyncio.sleep(1 / 60)

        task = asyncio.gather(run_window(window, stop), pens())
    lags = []
    for _ in range(samples):
        t = loop.time()
        await asyncio.sleep(0.001)
        lags.append((loop.time() - t - 0.001) * 1000)
    stop.set()
    if task is not None:
        await task
    return lags


def run(quick: bool = False, *, footprints: int = 10_000, size: tuple[int, int] = (1024, 768)) -> dict[str, Any]:
    """Measure; returns the figures (see the module docstring) and the table's rows."""
    glsetup.configure(True)
    from pyglet import gl

    from ..view.plan import demo_floorplan_path
    from ..view.session import StaticSession
    from ..view.tone import CountingTone
    from ..view.window import PenwalkWindow

    frames = 60 if quick else 300
    session = StaticSession()
    win = PenwalkWindow(session, floorplan=demo_floorplan_path(), width=size[0], height=size[1], headless=True,
                        tone=CountingTone())
    try:
        fps = _footprints(footprints, session.tablet.width_mm, session.tablet.height_mm)
        t0 = time.perf_counter()
        for fp in fps:
            session.add_footprint(fp)
        commit_s = time.perf_counter() - t0
        win.window.switch_to()
        t0 = time.perf_counter()
        win.scene.apply_events(None)
        build_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        win.scene.marks.flush()
        gl.glFinish()
        first_flush_s = time.perf_counter() - t0
        session.set_pen(1, foot="left", state="IN_CONTACT", pressure=0.6, tilt_x=20, tilt_y=30)
        session.set_pen(2, foot="right", state="IN_RANGE", distance=12, tilt_x=-15, tilt_y=25)
        times = []
        for i in range(frames + 5):
            _move_pens(session, i)
            t0 = time.perf_counter()
            win.step()
            gl.glFinish()
            if i >= 5:  # the first frames warm pyglet's caches
                times.append(time.perf_counter() - t0)
        uncached = []
        marks = win.scene.marks
        marks.cached = False  # the same frames, the floor and every footprint shape drawn in each
        try:
            for i in range(3 if quick else 10):
                _move_pens(session, i)
                t0 = time.perf_counter()
                win.step()
                gl.glFinish()
                uncached.append(time.perf_counter() - t0)
        finally:
            marks.cached = True
        session.undo()
        t0 = time.perf_counter()
        win.scene.apply_events(None)
        marks.flush()
        gl.glFinish()
        rebuild_s = time.perf_counter() - t0
        if len(marks) != footprints - 1:
            raise RuntimeError(f"undo left {len(marks)} footprints on screen, not {footprints - 1}")
        win.preview.toggle()
        preview = []
        for i in range(frames // 2 + 5):
            _move_pens(session, i)
            t0 = time.perf_counter()
            win.step()
            gl.glFinish()
            if i >= 5:
                preview.append(time.perf_counter() - t0)
        syntheses = win.preview.model.syntheses
        from ..take.footprints import Footprint

        t_next = session.now
        session.add_footprint(Footprint(0, "left", t_next, t_next + 0.65, 150.0, 120.0, 0.0, serial=1))
        t0 = time.perf_counter()
        win.step()
        gl.glFinish()
        preview_commit_s = time.perf_counter() - t0
        if win.preview.model.syntheses != syntheses + 1:
            raise RuntimeError("the 3D preview did not re-synthesise after a new footprint")
        win.preview.toggle()
        lag_samples = 300 if quick else 1500
        idle = asyncio.run(_loop_lag(lag_samples))
        busy = asyncio.run(_loop_lag(lag_samples, win, session))  # run_window closes the window at the end
    finally:
        win.close()
    ms = [t * 1000 for t in times]
    uncached_ms = [t * 1000 for t in uncached]
    r: dict[str, Any] = {
        "footprints": footprints,
        "frames": len(ms),
        "window": f"{size[0]}x{size[1]}",
        "frame_mean_ms": statistics.fmean(ms),
        "frame_p99_ms": percentile(ms, 99),
        "frame_max_ms": max(ms),
        "uncached_frame_mean_ms": statistics.fmean(uncached) * 1000,
        "commit_us_per_footprint": commit_s / footprints * 1e6,
        "build_us_per_footprint": build_s / footprints * 1e6,
        "first_flush_ms": first_flush_s * 1000,
        "rebuild_ms": rebuild_s * 1000,
        "preview_mean_ms": statistics.fmean(preview) * 1000,
        "preview_p99_ms": percentile([t * 1000 for t in preview], 99),
        "preview_commit_ms": preview_commit_s * 1000,
        "lag_p99_ms": percentile(busy, 99),
        "lag_idle_p99_ms": percentile(idle, 99),
        "target_ms": FRAME_MEAN_TARGET_MS,
    }
    r["targets"] = {f"frame mean<={FRAME_MEAN_TARGET_MS:g}ms": r["frame_mean_ms"] <= FRAME_MEAN_TARGET_MS}
    r["title"] = (f"window: {footprints} footprints on screen, {r['window']} headless, {len(ms)} frames "
                  f"(target: frame mean <= {FRAME_MEAN_TARGET_MS:g} ms)")
    r["columns"] = ["measure", "mean ms", "p99 ms", "max ms"]
    r["rows"] = [
        ["frame (board texture blitted, 1 batch draw)", r["frame_mean_ms"], r["frame_p99_ms"], r["frame_max_ms"]],
        ["same frame without the board cache", r["uncached_frame_mean_ms"], percentile(uncached_ms, 99),
         max(uncached_ms)],
        ["first flush into the board", r["first_flush_ms"], None, None],
        ["board rebuild after an undo", r["rebuild_ms"], None, None],
        ["frame with the 3D preview (V)", r["preview_mean_ms"], r["preview_p99_ms"], max(preview) * 1000],
        ["3D preview frame after a footprint", r["preview_commit_ms"], None, None],
        ["asyncio lag, window running", percentile(busy, 50), r["lag_p99_ms"], max(busy)],
        ["asyncio lag, no window", percentile(idle, 50), r["lag_idle_p99_ms"], max(idle)],
    ]
    r["notes"] = [f"per footprint: engine-side event {r['commit_us_per_footprint']:.1f} us, "
                  f"window-side shapes {r['build_us_per_footprint']:.0f} us (next frame)",
                  "asyncio lag rows show p50 in the mean column", targets_note(r["targets"])]
    return r


def print_table(r: dict[str, Any]) -> None:
    """Print the result as one fixed-width table."""
    from .table import format_result

    print(format_result(r))


def main() -> int:
    """Command line: ``python -m penwalk.benchmarks.window [--quick] [--footprints N]``."""
    parser = argparse.ArgumentParser(description="penwalk window frame-time benchmark")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--footprints", type=int, default=10_000)
    args = parser.parse_args()
    print_table(run(args.quick, footprints=args.footprints))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
