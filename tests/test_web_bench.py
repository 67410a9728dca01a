"""``penwalk bench``'s web rows measure a real take over loopback (figures are the bench's, not asserted)."""

from __future__ import annotations

from penwalk.benchmarks import BENCHMARKS
from penwalk.benchmarks.web import engine_latency


def test_the_web_bench_times_every_footprint_after_the_walking_direction_is_known():
    assert "penwalk.benchmarks.web" in BENCHMARKS
    steps = 10
    times = engine_latency(steps)
    # footprints 3.. are committed as their finger lifts: one event and one message back each
    assert len(times["engine"]) == len(times["round_trip"]) == steps - 3
    assert all(0 < e < r for e, r in zip(times["engine"], times["round_trip"], strict=True))
