"""Benchmark: full-frame synthesis and export of a long take (docs/fullframe.md, issue 6).

>>> from penwalk.benchmarks.fullframe import make_take
>>> take, table, seconds = make_take(20.0)
>>> seconds >= 20.0, len(table.samples) > 3000, len(take.footprints) > 20
(True, True, True)

A simulated ten-minute tour replayed in full-frame mode, then synthesis and each export timed
(best of ``REPEATS``; wall and CPU seconds): docs/fullframe.md section 6.
"""

from __future__ import annotations

import asyncio
import math
import os
import sys
import tempfile
import time
from typing import Any

from ..fullframe.samples import SampleTable
from ..fullframe.synthesis import FullFrameParams, synthesize_fullframe, write_fullframe_exports
from ..take.footprints import Take
from . import command_line

FPS = 60.0
STEP_TIME_S = 0.6  # the tour gait: one footprint every 0.6 s
REPEATS = 3


def make_take(duration_s: float, seed: int = 11) -> tuple[Take, SampleTable, float]:
    """A simulated full-frame take of at least ``duration_s``: (take, samples, its duration)."""
    from ..run.pipeline import TakeConfig, run_take
    from ..simulate.intuos import simulate_walk
    from ..sources import MemoryReplaySource

    steps = max(2, math.ceil(duration_s / STEP_TIME_S))
    walk = simulate_walk("tour", steps=steps, seed=seed)
    config = TakeConfig(full_frame=True, fps=FPS)
    session = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, config))
    return session.take, SampleTable(session.samples(), int(session.t0_ns or 0)), session.take.duration


def _timed(fn: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _timed_cpu(fn: Any) -> tuple[tuple[float, float], Any]:
    """``fn()`` timed: ((wall seconds, process CPU seconds), its result)."""
    cpu0 = time.process_time()
    wall_s, out = _timed(fn)
    return (wall_s, time.process_time() - cpu0), out


def _steps(table: SampleTable, take: Take, params: FullFrameParams,
           stem: str) -> tuple[dict[str, tuple[float, float]], int]:  # fmt: skip
    """Synthesis, .glb and keyframes JSON timed one by one: ((wall, CPU) seconds per step, frames per track)."""
    from ..export.gltf import write_gltf
    from ..export.keyframes_json import write_keyframes

    synth_s, anim = _timed_cpu(lambda: synthesize_fullframe(table, take, params))
    glb_s, _ = _timed_cpu(lambda: write_gltf(anim, stem + ".glb", sampled=True))
    json_s, _ = _timed_cpu(lambda: write_keyframes(anim, stem + ".keyframes.json"))
    steps = {"synthesis": synth_s, "glTF .glb (LINEAR)": glb_s, "keyframes JSON": json_s}
    return steps, len(anim.tracks["left_foot"].keys)


def run(quick: bool = False) -> dict[str, Any]:
    """Time synthesis and exports of a 10-minute (quick: 1-minute) full-frame take."""
    target_s = 60.0 if quick else 600.0
    prep_s, (take, table, duration) = _timed(lambda: make_take(target_s))
    params = FullFrameParams(fps=FPS)
    repeats = 1 if quick else REPEATS
    rows: list[list[Any]] = []
    figures: dict[str, float] = {}
    cpu: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="penwalk-bench-") as folder:
        stem = os.path.join(folder, "take")
        for _ in range(repeats):
            # The animation of the separate steps is gone before the whole export is timed:
            # one alive at a time, as in ``penwalk replay``.
            steps, frames = _steps(table, take, params, stem)
            steps["write_fullframe_exports"], written = _timed_cpu(
                lambda: write_fullframe_exports(table, take, stem, FPS)
            )
            for label, (wall_s, cpu_s) in steps.items():
                figures[label] = min(figures.get(label, math.inf), wall_s)
                cpu[label] = min(cpu.get(label, math.inf), cpu_s)
        sizes = {os.path.basename(p): os.path.getsize(p) for p in written}
    for label, seconds in figures.items():
        rows.append([label, seconds, cpu[label], frames / seconds, seconds / duration * 60.0])
    notes = [
        f"take: {duration:.0f} s simulated tour walk, {len(take.footprints)} footprints, "
        f"{len(table.samples)} samples, {frames} frames per track at {FPS:g} fps (made in {prep_s:.1f} s); "
        f"best of {repeats}",
        "files: " + ", ".join(f"{name} {size / 1e6:.1f} MB" for name, size in sizes.items()),
    ]
    return {
        "name": "fullframe",
        "title": f"full-frame synthesis and export of a {duration / 60:.0f}-minute take",
        "columns": ["step", "seconds", "CPU seconds", "frames/s", "s per take minute"],
        "rows": rows,
        "take_s": duration,
        "samples": int(len(table.samples)),
        "frames": frames,
        "seconds": figures,
        "cpu_seconds": cpu,
        "file_bytes": sizes,
        "notes": notes,
    }


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m penwalk.benchmarks.fullframe [--quick]``."""
    return command_line(run, "penwalk full-frame benchmark", "a 1-minute take instead of 10 minutes", argv)


if __name__ == "__main__":
    sys.exit(main())
