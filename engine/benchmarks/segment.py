"""Benchmark: the segmenter alone, samples/s by batch size, and the whole pipeline it sits in.

>>> from penwalk.benchmarks.segment import synthetic_walk, segment_seconds
>>> samples = synthetic_walk(2000)
>>> seconds, cpu_seconds, footprints = segment_seconds(samples, 4096)
>>> footprints > 5
True

The two inputs, the batch sizes and the whole-pipeline replay beside its source alone:
docs/performance.md, "How the segmenter and replay benchmark measures".
"""

from __future__ import annotations

import asyncio
import os
import tempfile
import time
from typing import Any, Final

import numpy as np

from .._dtypes import SAMPLE_DTYPE, Kind, ToolClass
from ..run.pipeline import TakeConfig, TakeSession, run_take
from ..sources import CaptureReplaySource

SERIALS: Final = (0x1111_0001, 0x2222_0002)
BATCHES: Final = (65536, 4096, 256, 64, 32, 16, 2, 1)
SMALL_BATCH_SAMPLES: Final = 40_000  # batches of a few records are slow to feed: fewer samples for them


def synthetic_walk(n: int, seed: int = 0) -> np.ndarray:
    """``n`` interleaved records of two pens stepping (100 records per step cycle per pen)."""
    rng = np.random.default_rng(seed)
    out = np.zeros(n, SAMPLE_DTYPE)
    i = np.arange(n)
    pen = i % 2
    k = i // 2  # record number of that pen
    phase = (k + 50 * pen) % 100  # the pens alternate: one steps while the other swings
    step = (k + 50 * pen) // 100
    contact = phase < 60
    out["t_ns"] = np.maximum.accumulate(i * 5_000_000 + rng.integers(0, 200_000, n))
    out["serial"] = np.take(SERIALS, pen)
    out["tool_id"] = 0x852
    out["tool_class"] = ToolClass.PEN
    out["kind"] = Kind.PEN
    out["channel"] = pen
    out["proximity"] = 1
    x = 14000 + 2000 * pen + rng.integers(-30, 30, n)
    y = 20000 - (step * 700) % 16000 + rng.integers(-30, 30, n)
    sliding = contact & (step % 10 == 9)
    y = np.where(sliding, y - phase * 40, y)  # 24 mm over the contact: several slide pieces
    out["x"], out["y"] = x, y
    out["pressure"] = np.where(contact, 400 + rng.integers(-50, 50, n), 0)
    out["tilt_x"] = rng.integers(-4, 5, n)
    out["tilt_y"] = -30 + rng.integers(-4, 5, n)  # pen tops lean toward the top edge (toes forward)
    out["distance"] = np.where(contact, 0, 8)
    enters = np.zeros(2, SAMPLE_DTYPE)
    enters["serial"], enters["channel"], enters["kind"] = SERIALS, (0, 1), Kind.ENTER
    enters["tool_id"], enters["tool_class"] = 0x852, ToolClass.PEN
    walk = np.zeros(n + 2, SAMPLE_DTYPE)  # SAMPLE_DTYPE itself, as a source's batches (a concatenate packs it)
    np.concatenate([enters, out], out=walk)
    return walk


def simulated_walk(steps: int) -> np.ndarray:
    """A realistic walk: the simulator's tour path, decoded by the engine's decoder."""
    from .._native import make_decoder
    from ..simulate.intuos import simulate_walk

    walk = simulate_walk(path="tour", steps=steps, seed=1)
    return make_decoder().decode_many([r for _, r in walk.events], [t for t, _ in walk.events])


def segment_seconds(samples: np.ndarray, batch: int) -> tuple[float, float, int]:
    """Seconds to segment ``samples`` in batches of ``batch``: wall clock, this thread's CPU, footprints."""
    from ..segment import Segmenter, SegmenterParams
    from ..take.footprints import Take

    seg = Segmenter(Take.new("XD-0912-U"), SegmenterParams(), t0_ns=0)
    t, cpu = time.perf_counter(), time.thread_time()
    for a in range(0, len(samples), batch):
        seg.feed(samples[a : a + batch])
    seg.finish(int(samples["t_ns"][-1]))
    return time.perf_counter() - t, time.thread_time() - cpu, len(seg.take.footprints)


REPLAY_TARGET_SAMPLES_PER_S = 1.4e6  # issue 13: the whole pipeline at --speed max, segmentation included


REPLAY_REPEATS: Final = 3  # each replay row is the best of this many
LIVE_BATCH: Final = 16  # records per batch of the short replay's second row (a live consumer's drains)


def _replay_seconds(path: str, *, batch: int | None = None) -> tuple[float, TakeSession]:
    """Seconds to replay ``path`` flat out through a whole take, and the finished session.

    ``batch=None``: ``penwalk.run.pipeline.replay_capture``, the route ``penwalk replay --speed max``
    and ``segment_capture`` take (format by content, pause spans, ``CaptureReplaySource`` and its
    ring batches, the consumer, ``TakeSession``); else the same source with the consumer's
    batches held to ``batch`` records.
    """
    from ..run.pipeline import replay_capture
    from ..sources import open_capture

    t = time.perf_counter()
    if batch is None:
        session = replay_capture(path, TakeConfig())
    else:
        spec = open_capture(path).spec
        session = asyncio.run(run_take(CaptureReplaySource(path, speed="max", batch=batch), spec, TakeConfig()))
    return time.perf_counter() - t, session


def measure_replay(seconds: float, short_seconds: float) -> dict[str, Any]:
    """Whole-pipeline replay throughput of simulated captures.

    One of about ``seconds`` replayed the way ``penwalk replay`` takes it, and one of about
    ``short_seconds`` replayed that way and in batches of ``LIVE_BATCH`` records; each row the
    best of ``REPLAY_REPEATS`` replays.
    """
    from ..simulate.intuos import simulate_walk
    from .replay_formats import source_rate

    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, length in (("long", seconds), ("short", short_seconds)):
            walk = simulate_walk(path="tour", steps=max(4, int(length / 0.55)), seed=7)
            path = os.path.join(tmp, f"{name}.hid")
            walk.write(path)
            routes: list[tuple[str, int | None]] = [("batched (penwalk replay)", None)]
            if name == "short":
                routes.append((f"batches of {LIVE_BATCH} records", LIVE_BATCH))
            for route, batch in routes:
                # Best of 3, as every other row: one replay of this length takes a few tenths of a
                # second, and on this shared VM the same replay ranges over nearly 2x run to run.
                runs = [_replay_seconds(path, batch=batch) for _ in range(REPLAY_REPEATS)]
                elapsed, session = min(runs, key=lambda run: run[0])
                rows.append({
                    "route": route,
                    "capture_s": walk.events[-1][0] / 1e9,
                    "samples": session.samples_seen,
                    "footprints": len(session.take.footprints),
                    "seconds": elapsed,
                    "samples_per_s": session.samples_seen / elapsed,
                })
            if name == "long":
                # The same source with nothing behind its consumer: the part of the replay's
                # time that reading, parsing, decoding and the ring take (best of 3).
                alone = source_rate(path, repeats=3)
                rows.append({"route": "source alone (no segmenter)", "capture_s": walk.events[-1][0] / 1e9,
                             "samples": alone["samples"], "footprints": "", "seconds": alone["seconds"],
                             "samples_per_s": alone["samples_per_s"]})  # fmt: skip
    return {**rows[0], "routes": rows}


def run(quick: bool = False) -> dict[str, Any]:
    """Segment both inputs at every batch size; the result dict (rows and ``rates``)."""
    from ..segment import NATIVE

    inputs = (("synthetic", synthetic_walk(100_000 if quick else 400_000)),
              ("simulated", simulated_walk(300 if quick else 2000)))
    batches = (65536, 64, 32, 1) if quick else BATCHES
    repeats = 1 if quick else 3
    rows: list[list[Any]] = []
    rates: dict[str, dict[int, float]] = {}
    for name, samples in inputs:
        for batch in batches:
            n = len(samples) if batch >= 16 else min(len(samples), SMALL_BATCH_SAMPLES)
            runs = [segment_seconds(samples[:n], batch) for _ in range(repeats)]
            secs, cpu_secs, footprints = min(r[0] for r in runs), min(r[1] for r in runs), runs[0][2]
            rates.setdefault(name, {})[batch] = n / secs
            rows.append([name, batch, n, secs, n / secs, n / cpu_secs, footprints])
    from .table import format_table, targets_note

    replay = measure_replay(120.0 if quick else 1800.0, 20.0 if quick else 120.0)
    targets = {"replay>=1.4M/s": replay["samples_per_s"] >= REPLAY_TARGET_SAMPLES_PER_S}
    return {
        "title": "Segmenter alone: samples/s by batch size (record by record, "
                 + ("compiled by Cython)" if NATIVE else "run as Python: PENWALK_PUREPYTHON=1 or not built)"),
        "columns": ["input", "batch", "samples", "seconds", "samples/s", "samples/CPU s", "footprints"],
        "rows": rows,
        "rates": {name: {str(b): r for b, r in by.items()} for name, by in rates.items()},
        "notes": [f"best of {repeats}; decoding not timed; the same footprints whatever the batch size "
                  "(tests/test_segment_live.py); samples/CPU s: per CPU second of the segmenting thread",
                  *format_table(
                      "whole pipeline at --speed max, segmentation included (measure_replay: a simulated "
                      f"tour capture, best of {REPLAY_REPEATS}; the first row is penwalk replay's own route)",
                      ["route", "capture s", "samples", "footprints", "seconds", "samples/s"],
                      [[r["route"], round(r["capture_s"]), r["samples"], r["footprints"], r["seconds"],
                        r["samples_per_s"]] for r in replay["routes"]],
                  ).splitlines(),
                  f"whole pipeline: {replay['samples_per_s']:.3g} samples/s; " + targets_note(targets)],
        "replay": replay,
        "targets": targets,
    }


def main(argv: list[str] | None = None) -> int:
    """``python -m penwalk.benchmarks.segment [--quick]``."""
    from . import command_line

    return command_line(run, __doc__.splitlines()[0], "smaller inputs, four batch sizes, one repeat", argv)


if __name__ == "__main__":
    raise SystemExit(main())
