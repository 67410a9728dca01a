"""Benchmark: whole-pipeline replay of each capture format, beside its replay source alone.

>>> from penwalk.benchmarks.replay_formats import replay_rate, source_rate
>>> from importlib import resources
>>> rate = replay_rate(resources.files("penwalk.data") / "touch-walk.evemu")
>>> rate["footprints"], rate["input_per_s"] > 0
(6, True)
>>> alone = source_rate(resources.files("penwalk.data") / "demo.hid")
>>> alone["samples"] > 0 and alone["samples_per_s"] > 0
True

What runs, the units per format and the source alone beside it: docs/performance.md,
"How the replay-by-format benchmark measures".
"""

from __future__ import annotations

import asyncio
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from . import command_line


def replay_rate(path: str | os.PathLike[str], repeats: int = 1) -> dict[str, Any]:
    """Replay a capture flat out ``repeats`` times; the best rate (input units/s and samples/s)."""
    from ..run.pipeline import TakeConfig, run_take
    from ..segment import SegmenterParams
    from ..sources import open_capture

    capture = open_capture(path)
    fmt = capture.format
    best: dict[str, Any] = {}
    for _ in range(repeats):
        source = capture.source(speed="max")
        t0 = time.perf_counter()
        session = asyncio.run(run_take(source, capture.spec, TakeConfig(params=SegmenterParams(feet="auto"))))
        dt = time.perf_counter() - t0
        units = getattr(source, "events", 0) or getattr(source, "reports", 0) or getattr(source, "messages", 0)
        rate = {"format": fmt.name, "input": units, "input_per_s": units / dt,
                "samples_per_s": session.samples_seen / dt, "footprints": len(session.take.footprints)}  # fmt: skip
        if not best or rate["input_per_s"] > best["input_per_s"]:
            best = rate
    return best


async def _drain_into_nothing(source: Any) -> int:
    """Samples of every batch ``source`` yields until it ends (the batches are dropped)."""
    n = 0
    async with source:
        async for batch in source:
            n += len(batch)
    return n


def source_rate(path: str | os.PathLike[str], repeats: int = 1) -> dict[str, Any]:
    """The capture's replay source alone, drained flat out ``repeats`` times; the best rate.

    What ``penwalk replay --speed max`` opens (``open_capture(path).source(speed="max")``:
    reading, parsing, decoding, the ring and the consumer's batches), with nothing
    behind the consumer.  Wall time and the process's CPU time (both threads) are kept
    apart: on a machine shared with other work the CPU figure is the steadier one.
    """
    from ..sources import open_capture

    capture = open_capture(path)
    best: dict[str, Any] = {}
    for _ in range(repeats):
        source = capture.source(speed="max")
        t0, c0 = time.perf_counter(), time.process_time()
        samples = asyncio.run(_drain_into_nothing(source))
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
        rate = {"format": capture.format.name, "samples": samples, "seconds": dt, "cpu_s": cpu,
                "samples_per_s": samples / dt, "samples_per_cpu_s": samples / cpu if cpu > 0 else float("inf")}
        if not best or rate["samples_per_s"] > best["samples_per_s"]:
            best = rate
    return best


def pointer_log_walk(path: str | os.PathLike[str], steps: int) -> Path:
    """Write a browser take's pointer log: two fingers walking, a move every 8 ms of each contact.

    The messages are what the page sends (docs/web.md: one ``pointers`` message a frame,
    here one event each); the arrival times step with the page's.
    """
    from ..formats.pointerlog import PointerLogWriter
    from ..sources.web import virtual_tablet

    page0, at0 = 1_797_000_000_000.0, 7_000_000_000_000  # the page's clock (ms), the engine's (ns)
    with PointerLogWriter(path, tablet=virtual_tablet().to_json(), feet="alternate") as log:
        for k in range(steps):
            u, v = 0.5 + (-0.03 if k % 2 == 0 else 0.03), 0.9 - 0.8 * k / max(steps, 1)
            down = page0 + 250.0 * k
            for i in range(41):  # 320 ms of contact
                t = down + 8.0 * i
                kind = "down" if i == 0 else "up" if i == 40 else "move"
                event = [kind, k + 1, "touch", t, u, v, 0.0 if kind == "up" else 0.5, 0, 0]
                log.write({"at": at0 + round((t - page0) * 1e6), "msg": {"type": "pointers", "t": t, "ev": [event]}})
    return Path(path)


def run(quick: bool = False) -> dict[str, Any]:
    """Write the simulated captures, replay each, then drain its source alone; the result dict."""
    from ..simulate.evdev import simulate_evdev_walk
    from ..simulate.intuos import simulate_walk

    steps = 20 if quick else 80
    repeats = 1 if quick else 3
    with tempfile.TemporaryDirectory(prefix="penwalk-bench-") as tmp:
        inputs = {
            "hid-recorder (Intuos2, two pens)": simulate_walk("straight", steps, 0).write(Path(tmp) / "walk.hid")[0],
            "evemu (touch screen, fingers)": simulate_evdev_walk("touch", steps, 0).write(Path(tmp) / "t.evemu")[0],
            "evemu (pen tablet, one pen)": simulate_evdev_walk("pen-evdev", steps, 0).write(Path(tmp) / "p.evemu")[0],
            "pointer-log (browser, fingers)": pointer_log_walk(Path(tmp) / "w.pointer.jsonl", steps),
        }
        rates = {label: replay_rate(path, repeats) for label, path in inputs.items()}
        alone = {label: source_rate(path, repeats) for label, path in inputs.items()}
    units = {"evemu": "events", "pointer-log": "messages"}
    rows = [[label, r["input"], units.get(r["format"], "reports"), r["input_per_s"], r["samples_per_s"],
             r["footprints"], alone[label]["samples_per_s"], alone[label]["samples_per_cpu_s"]]
            for label, r in rates.items()]  # fmt: skip
    return {
        "name": "replay_formats",
        "title": "whole-pipeline replay (--speed max) by capture format, and its replay source alone",
        "columns": ["capture", "input", "unit", "input/s", "samples/s", "footprints", "source alone samples/s",
                    "source alone samples/CPU s"],  # fmt: skip
        "rows": rows,
        "rates": rates,
        "source_alone": alone,
        "notes": [f"{steps}-step simulated walks; best of {repeats}; evemu input = kernel events, "
                  "hid-recorder input = reports, pointer-log input = messages; source alone = the format's "
                  "replay source drained into nothing (no segmenter)"],  # fmt: skip
    }


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m penwalk.benchmarks.replay_formats [--quick]``."""
    return command_line(run, "penwalk replay benchmark by capture format", "shorter walks, one repeat", argv)


if __name__ == "__main__":
    sys.exit(main())
