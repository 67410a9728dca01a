"""Segmenter throughput: samples/s for several batch sizes, side by side in one run.

Run: ``.venv/bin/python benchmarks/bench_segment.py [--samples N] [--steps N]``.  Two
inputs: a dense synthetic two-pen walk built with NumPy (interleaved records as on the
wire, 0.6 s contacts, tilt noise, a slide every tenth step: about 70 samples per
footprint, the hard case), and a realistic one, the simulator's tour walk decoded
(about 115 samples per footprint).  Decoding is not timed: the figures measure the
segmenter alone (best of three).  Batch 65536 is what a replay at max speed
feeds; batches of 1-2 are what the live consumer sees at 200 reports/s.  Batches of
up to 32 records go record by record (``penwalk.segment._ONE_BY_ONE``), larger ones
through the vectorised path: the 32 and 64 rows show the two sides of that limit.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from penwalk import SAMPLE_DTYPE, Kind, Take, ToolClass
from penwalk.segment import Segmenter, SegmenterParams

SERIALS = (0x1111_0001, 0x2222_0002)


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
    out["t_ns"] = i * 5_000_000 + rng.integers(0, 200_000, n)
    out["t_ns"] = np.maximum.accumulate(out["t_ns"])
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
    out["tilt_y"] = -30 + rng.integers(-4, 5, n)  # leaning toward the top edge, the walking direction
    out["distance"] = np.where(contact, 0, 8)
    enters = np.zeros(2, SAMPLE_DTYPE)
    enters["serial"], enters["channel"], enters["kind"] = SERIALS, (0, 1), Kind.ENTER
    enters["tool_id"], enters["tool_class"] = 0x852, ToolClass.PEN
    return np.concatenate([enters, out])


def run(samples: np.ndarray, batch: int) -> tuple[float, int]:
    """Seconds to segment ``samples`` in batches of ``batch``, and the footprint count."""
    seg = Segmenter(Take.new("XD-0912-U"), SegmenterParams(), t0_ns=0)
    t = time.perf_counter()
    for a in range(0, len(samples), batch):
        seg.feed(samples[a : a + batch])
    seg.finish(int(samples["t_ns"][-1]))
    return time.perf_counter() - t, len(seg.take.footprints)


def simulated_walk(steps: int) -> np.ndarray:
    """A realistic walk: ``penwalk.simulate`` tour path, decoded by ``penwalk.Decoder``."""
    import penwalk
    from penwalk.simulate import simulate_walk

    walk = simulate_walk(path="tour", steps=steps, seed=1)
    return penwalk.Decoder().decode_many([r for _, r in walk.events], [t for t, _ in walk.events])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=400_000)
    ap.add_argument("--steps", type=int, default=2000, help="steps of the simulated tour walk")
    args = ap.parse_args()
    print(f"{'input':>10} {'batch':>8} {'samples':>9} {'seconds':>9} {'samples/s':>12} {'footprints':>11}")
    for name, samples in (("synthetic", synthetic_walk(args.samples)), ("simulated", simulated_walk(args.steps))):
        for batch in (65536, 4096, 256, 64, 32, 16, 2, 1):
            n = len(samples) if batch >= 16 else min(len(samples), 40_000)
            secs, fps = min(run(samples[:n], batch) for _ in range(3))
            print(f"{name:>10} {batch:>8} {n:>9} {secs:>9.3f} {n / secs:>12,.0f} {fps:>11}")


if __name__ == "__main__":
    main()
