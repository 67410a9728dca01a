"""Benchmark: ring throughput, a native producer thread against a Python consumer (docs/performance.md).

>>> from penwalk.benchmarks.ring import run
>>> result = run(quick=True)  # doctest: +SKIP
>>> result["dropped"]["threads_paced"]  # doctest: +SKIP
0

A native producer thread (``penwalk._bench.Producer``) against this thread's drain; the rows and
the target: docs/performance.md, "How the ring benchmark measures".
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np

from .._dtypes import SAMPLE_DTYPE
from . import NATIVE_MISSING, command_line, native_extension
from .table import targets_note

RING_CAPACITY = 1 << 20  # 48 MiB: 100 ms at 10 M samples/s, longer than a scheduler stall here
DRAIN_BATCH = 1 << 15
PACED_RATE = 12_000_000.0  # offered load; the target is >= 10 M/s with zero loss
TARGET_RATE = 10_000_000.0


def _two_threads(intuos: Any, n: int, *, wait: bool, rate: float = 0.0) -> dict[str, Any]:
    """Run one producer thread against this thread's drain loop; throughput and losses."""
    from .. import _bench  # built beside the native extension

    ring = intuos.Ring(RING_CAPACITY)
    out = np.empty(DRAIN_BATCH, SAMPLE_DTYPE)
    t0 = time.perf_counter()
    producer = _bench.Producer(ring, n, wait_when_full=wait, rate=rate)
    received, last, in_order = 0, -1, True
    t_ns = out["t_ns"]
    while True:
        done = producer.done  # read before draining: all it pushed is then in the ring
        got = ring.drain_into(out)
        if got:
            # O(1) checks per batch so the consumer measures the ring, not NumPy (the
            # tests check every sample): batches follow each other, and without drops
            # a batch is exactly the next `got` indices.
            first, end = int(t_ns[0]), int(t_ns[got - 1])
            in_order &= first > last and (end - first == got - 1 if wait else end - first >= got - 1)
            last = end
            received += got
        elif done:
            break
    seconds = time.perf_counter() - t0
    res = producer.join()
    st = ring.stats()
    if received != res["pushed"] or received + st["dropped"] != n or not in_order:
        raise AssertionError(f"ring benchmark lost track: received {received}, stats {st}, producer {res}")
    return {
        "samples": n,
        "received": received,
        "dropped": st["dropped"],
        "seconds": seconds,
        "rate": received / seconds,
        "producer_rate": n / res["seconds"] if res["seconds"] else 0.0,
        "high_water": st["high_water"],
    }


def _same_thread(intuos: Any, n: int) -> dict[str, Any]:
    ring = intuos.Ring(RING_CAPACITY)
    batch = np.zeros(4096, SAMPLE_DTYPE)
    out = np.empty(4096, SAMPLE_DTYPE)
    t0 = time.perf_counter()
    moved = 0
    while moved < n:
        ring.push(batch)
        moved += ring.drain_into(out)
    seconds = time.perf_counter() - t0
    return {
        "samples": moved,
        "received": moved,
        "dropped": ring.stats()["dropped"],
        "seconds": seconds,
        "rate": moved / seconds,
        "producer_rate": moved / seconds,
        "high_water": ring.stats()["high_water"],
    }


def run(quick: bool = False) -> dict[str, Any]:
    """Measure the four configurations; the result dict (title, columns, rows, figures, targets)."""
    intuos = native_extension()
    columns = ["configuration", "samples", "received/s", "offered/s", "dropped", "high water"]
    if intuos is None:
        return {
            "name": "ring",
            "title": "ring: samples/s",
            "columns": columns,
            "rows": [],
            "samples_per_s": {},
            "targets": {},
            "notes": [NATIVE_MISSING],
        }
    n = 2_000_000 if quick else 20_000_000
    runs = {
        "same_thread": ("same thread, push then drain", _same_thread(intuos, n)),
        "threads_wait": ("two threads, producer waits", _two_threads(intuos, n, wait=True)),
        "threads_flat_out": ("two threads, flat out (drops)", _two_threads(intuos, n, wait=False)),
        "threads_paced": (
            f"two threads, paced at {PACED_RATE / 1e6:g} M/s",
            _two_threads(intuos, n // 2, wait=False, rate=PACED_RATE),
        ),
    }
    rows = [
        [label, r["samples"], r["rate"], r["producer_rate"], r["dropped"], r["high_water"]]
        for label, r in runs.values()
    ]
    paced = runs["threads_paced"][1]
    targets = {
        "ring_10M_per_s_zero_loss": paced["producer_rate"] >= TARGET_RATE and paced["dropped"] == 0,
        "producer_waits_ge_10M_per_s": runs["threads_wait"][1]["rate"] >= 1e7,
    }
    notes = [
        f"ring of {RING_CAPACITY} samples, drained in batches of {DRAIN_BATCH}; one sample per push",
        "received/s: samples drained / consumer wall time (incl. thread start); offered/s: producer's own clock",
        targets_note(targets),
    ]
    return {
        "name": "ring",
        "title": "ring: producer thread -> consumer drain",
        "columns": columns,
        "rows": rows,
        "samples_per_s": {k: r["rate"] for k, (_, r) in runs.items()},
        "offered_per_s": {k: r["producer_rate"] for k, (_, r) in runs.items()},
        "dropped": {k: r["dropped"] for k, (_, r) in runs.items()},
        "targets": targets,
        "notes": notes,
    }


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m penwalk.benchmarks.ring [--quick]``."""
    return command_line(run, "penwalk ring benchmark", "fewer samples", argv)


if __name__ == "__main__":
    sys.exit(main())
