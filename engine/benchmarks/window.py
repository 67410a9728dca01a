"""Benchmark: the window's frame time with 10 000 footprints on screen, headless (SPEC section 9).

>>> from penwalk.benchmarks.window import percentile
>>> percentile([1.0, 2.0, 3.0, 4.0], 50)
2.5

``run(quick)`` opens a headless 1024x768 window on a ``StaticSession`` with the
demo floor plan, commits ``footprints`` footprints through the session's events
(as the engine does), then steps frames while two live pens move and the timeline
scrolls.  Each frame is ``window.step()`` (events, one batched draw, flip) followed
by ``glFinish()``, so the time includes the rasterizer's work (Mesa llvmpipe here).
Side by side, the same footprints drawn directly from their shapes every frame (no
cached texture) show what the cache saves.  Figures (milliseconds):

* ``frame_mean_ms`` / ``frame_p99_ms`` -- steady frames with everything on screen;
* ``direct_mean_ms`` -- one draw of all footprint shapes, as a frame would cost uncached;
* ``commit_us_per_footprint`` -- the engine's side: ``add_footprint`` with the window's
  handler (it only notes the event);
* ``build_us_per_footprint`` -- the window's side: building a footprint's shapes;
* ``first_flush_ms`` -- drawing all new footprints into the texture once;
* ``rebuild_ms`` -- an undo: the texture redrawn from all footprints.

Run: ``python -m penwalk.benchmarks.window [--quick]``.
"""

from __future__ import annotations

import argparse
import math
import random
import statistics
import time
from typing import Any

from ..view import glsetup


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
    from ..footprints import Footprint

    rng = random.Random(seed)
    out = []
    for i in range(n):
        foot = "left" if i % 2 == 0 else "right"
        x = 10.0 + (i * 7.3) % (width_mm - 20.0)
        y = 10.0 + ((i * 7.3) // (width_mm - 20.0) * 11.0) % (height_mm - 20.0) + (3.0 if foot == "left" else -3.0)
        out.append(Footprint(i, foot, i * 0.5, i * 0.5 + 0.65, x, y, rng.uniform(-180.0, 180.0), serial=i % 2 + 1))
    return out


def run(quick: bool = False, *, footprints: int = 10_000, size: tuple[int, int] = (1024, 768)) -> dict[str, Any]:
    """Measure; returns the figures (see the module docstring) and prints a table."""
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
            a = i / 30.0
            session.set_pen(1, x_mm=150 + 80 * math.cos(a), y_mm=120 + 60 * math.sin(a), t=session.now)
            session.set_pen(2, x_mm=150 + 80 * math.cos(a + 0.4), y_mm=120 + 60 * math.sin(a + 0.4), t=session.now)
            session.now += 1 / 60
            t0 = time.perf_counter()
            win.step()
            gl.glFinish()
            if i >= 5:  # the first frames warm pyglet's caches
                times.append(time.perf_counter() - t0)
        direct = []
        marks = win.scene.marks
        for _ in range(3 if quick else 10):
            win.window.switch_to()
            t0 = time.perf_counter()
            marks.draw_board()  # the floor and every footprint shape, as an uncached frame would draw them
            gl.glFinish()
            direct.append(time.perf_counter() - t0)
        last = session.take.footprints[-1]
        session.undo()
        t0 = time.perf_counter()
        marks.flush()
        gl.glFinish()
        rebuild_s = time.perf_counter() - t0
        assert len(marks) == footprints - 1 and last not in session.take.footprints
    finally:
        win.close()
    ms = [t * 1000 for t in times]
    result = {
        "footprints": footprints,
        "frames": len(ms),
        "window": f"{size[0]}x{size[1]}",
        "frame_mean_ms": statistics.fmean(ms),
        "frame_p99_ms": percentile(ms, 99),
        "frame_max_ms": max(ms),
        "direct_mean_ms": statistics.fmean(direct) * 1000,
        "commit_us_per_footprint": commit_s / footprints * 1e6,
        "build_us_per_footprint": build_s / footprints * 1e6,
        "first_flush_ms": first_flush_s * 1000,
        "rebuild_ms": rebuild_s * 1000,
        "target_ms": 16.0,
    }
    print_table(result)
    return result


def print_table(r: dict[str, Any]) -> None:
    """The figures as one fixed-width table."""
    rows = [
        ("frame (cached footprints)", f"{r['frame_mean_ms']:8.2f}", f"{r['frame_p99_ms']:8.2f}", f"{r['frame_max_ms']:8.2f}"),
        ("direct draw of all shapes", f"{r['direct_mean_ms']:8.2f}", "", ""),
        ("first flush into texture", f"{r['first_flush_ms']:8.2f}", "", ""),
        ("rebuild after undo", f"{r['rebuild_ms']:8.2f}", "", ""),
    ]
    print(f"window: {r['footprints']} footprints, {r['window']}, {r['frames']} frames, headless; "
          f"engine-side commit {r['commit_us_per_footprint']:.1f} us/footprint, "
          f"window-side build {r['build_us_per_footprint']:.0f} us/footprint")
    print(f"{'':28}{'mean ms':>8}{'p99 ms':>9}{'max ms':>9}")
    for name, *vals in rows:
        print(f"{name:28}" + "".join(f"{v:>9}" if i else f"{v:>8}" for i, v in enumerate(vals)))


def main() -> int:
    """Command line: ``python -m penwalk.benchmarks.window [--quick] [--footprints N]``."""
    parser = argparse.ArgumentParser(description="penwalk window frame-time benchmark")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--footprints", type=int, default=10_000)
    args = parser.parse_args()
    run(args.quick, footprints=args.footprints)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
