"""Benchmark: whole-pipeline replay of an evemu capture beside a hid-recorder capture.

>>> from penwalk.benchmarks.replay_formats import replay_rate
>>> from importlib import resources
>>> rate = replay_rate(resources.files("penwalk.data") / "touch-walk.evemu")
>>> rate["footprints"], rate["input_per_s"] > 0
(6, True)

Each capture goes through what ``penwalk replay --speed max`` runs: the format's
replay source (reader thread, decoder, ring), the consumer, the segmenter and the
take, flat out, with no window and no outputs.  The figure is input units per second
of wall time: evemu *events* (several per kernel frame) for evemu, *reports* for
hid-recorder, with samples per second beside them.  Inputs: simulated walks written
to a temporary directory (the hid-recorder one by ``penwalk.simulate``, the evemu ones
by ``penwalk.evsimulate``), repeated to reach a few seconds of work.  Run:
``python -m penwalk.benchmarks.replay_formats``.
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
    from ..pipeline import TakeConfig, run_take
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
        units = getattr(source, "events", 0) or getattr(source, "reports", 0)
        rate = {"format": fmt.name, "input": units, "input_per_s": units / dt,
                "samples_per_s": session.samples_seen / dt, "footprints": len(session.take.footprints)}  # fmt: skip
        if not best or rate["input_per_s"] > best["input_per_s"]:
            best = rate
    return best


def run(quick: bool = False) -> dict[str, Any]:
    """Write the simulated captures, replay each; the result dict."""
    from ..evsimulate import simulate_evdev_walk
    from ..simulate import simulate_walk

    steps = 20 if quick else 80
    repeats = 1 if quick else 3
    with tempfile.TemporaryDirectory(prefix="penwalk-bench-") as tmp:
        inputs = {
            "hid-recorder (Intuos2, two pens)": simulate_walk("straight", steps, 0).write(Path(tmp) / "walk.hid")[0],
            "evemu (touch screen, fingers)": simulate_evdev_walk("touch", steps, 0).write(Path(tmp) / "t.evemu")[0],
            "evemu (pen tablet, one pen)": simulate_evdev_walk("pen-evdev", steps, 0).write(Path(tmp) / "p.evemu")[0],
        }
        rates = {label: replay_rate(path, repeats) for label, path in inputs.items()}
    rows = [[label, r["input"], "events" if r["format"] == "evemu" else "reports", r["input_per_s"],
             r["samples_per_s"], r["footprints"]] for label, r in rates.items()]  # fmt: skip
    return {
        "name": "replay_formats",
        "title": "whole-pipeline replay (--speed max) by capture format",
        "columns": ["capture", "input", "unit", "input/s", "samples/s", "footprints"],
        "rows": rows,
        "rates": rates,
        "notes": [f"{steps}-step simulated walks; best of {repeats}; evemu input = kernel events, "
                  "hid-recorder input = reports"],  # fmt: skip
    }


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m penwalk.benchmarks.replay_formats [--quick]``."""
    return command_line(run, "penwalk replay benchmark by capture format", "shorter walks, one repeat", argv)


if __name__ == "__main__":
    sys.exit(main())
