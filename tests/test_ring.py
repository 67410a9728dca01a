"""The SPSC rings: order, content, drops (both builds), and a real two-thread run of >= 5 million samples (native)."""

import importlib
import os
import select

import numpy as np
import pytest
from builds import native_extension

from penwalk import _native
from penwalk._dtypes import SAMPLE_DTYPE
from penwalk.devices.decode import ReferenceDecoder

_intuos, NATIVE_SKIP = native_extension("ring")
needs_native = pytest.mark.skipif(NATIVE_SKIP is not None, reason=NATIVE_SKIP or "")
Ring = _intuos.Ring if _intuos is not None else None  # the native-only tests below
_bench = importlib.import_module("penwalk._bench") if _intuos is not None else None  # their producer thread


@pytest.fixture(params=[pytest.param("native", marks=needs_native), "python"])
def ring_class(request):
    """The ring a contract test runs on: the extension's, or the pure-Python twin."""
    return _intuos.Ring if request.param == "native" else _native.PyRing

N_TWO_THREAD = 5_000_000


def samples(start, n):
    out = np.zeros(n, SAMPLE_DTYPE)
    out["t_ns"] = np.arange(start, start + n)
    out["x"] = np.arange(start, start + n) % 977
    out["serial"] = 0xDEAD0000 + np.arange(start, start + n) % 65536
    return out


def test_capacity_is_rounded_up_to_a_power_of_two(ring_class):
    assert ring_class(1000).capacity == 1024
    assert ring_class(1024).capacity == 1024
    assert ring_class(1).capacity == 2
    for bad in (0, -4, 2**29):
        with pytest.raises(ValueError, match="capacity"):
            ring_class(bad)


@pytest.mark.parametrize("capacity", [1, 2, 3, 5, 7])
def test_small_and_odd_capacities_keep_order_across_wraparound(ring_class, capacity):
    # 2 slots are 96 bytes: the allocation is rounded up to whole cache lines (ext/ring.h).
    ring = ring_class(capacity)
    room = ring.capacity
    for start in range(0, 10 * room, room):
        assert ring.push(samples(start, room + 1)) == room  # one too many: dropped and counted
        assert list(ring.drain()["t_ns"]) == list(range(start, start + room))
    assert ring.stats()["dropped"] == 10


def test_push_and_drain_keep_order_and_content_across_wraparound(ring_class):
    ring = ring_class(8)
    got = []
    start = 0
    for batch in (3, 5, 2, 7, 1, 8, 6):
        assert ring.push(samples(start, batch)) == batch
        start += batch
        out = np.zeros(5, SAMPLE_DTYPE)
        while (n := ring.drain_into(out)) > 0:
            got.append(out[:n].copy())
    got = np.concatenate(got)
    assert got["t_ns"].tolist() == list(range(start))
    assert got["x"].tolist() == (np.arange(start) % 977).tolist()
    assert ring.stats() == {"written": start, "dropped": 0, "high_water": 8, "fill": 0, "capacity": 8}


def test_full_ring_drops_and_counts_without_blocking(ring_class):
    ring = ring_class(4)
    assert ring.push(samples(0, 3)) == 3
    assert ring.push(samples(3, 4)) == 1  # room for one: the rest is dropped, the call returns at once
    assert ring.push(samples(7, 2)) == 0
    st = ring.stats()
    assert (st["written"], st["dropped"], st["high_water"], st["fill"]) == (4, 5, 4, 4)
    assert len(ring) == ring.fill() == 4
    assert ring.drain()["t_ns"].tolist() == [0, 1, 2, 3]  # the oldest are kept, in order
    assert ring.push(samples(9, 1)) == 1 and ring.drain(10)["t_ns"].tolist() == [9]


def test_drain_limits_and_argument_checks(ring_class):
    ring = ring_class(16)
    ring.push(samples(0, 10))
    assert len(ring.drain(4)) == 4 and len(ring.drain(0)) == 0 and len(ring.drain()) == 6
    with pytest.raises(TypeError, match="SAMPLE_DTYPE"):
        ring.push(np.zeros(3, np.int64))
    with pytest.raises(TypeError, match="SAMPLE_DTYPE"):
        ring.drain_into(np.zeros(3, np.int64))
    ro = np.zeros(3, SAMPLE_DTYPE)
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="read-only"):
        ring.drain_into(ro)
    with pytest.raises(ValueError, match="max_n"):
        ring.drain(-1)


def _check_bench_content(chunk):
    """The benchmark producer's samples are a pure function of their index (t_ns)."""
    expected = _bench.bench_samples(0, 0)  # dtype only
    i = chunk["t_ns"].astype(np.uint64)
    assert (chunk["serial"] == (i * np.uint64(2654435761)).astype(np.uint32)).all()
    assert (chunk["x"] == (i % np.uint64(30480)).astype(np.int32)).all()
    assert (chunk["y"] == ((i // np.uint64(7)) % np.uint64(24060)).astype(np.int32)).all()
    assert (chunk["pressure"] == (i & np.uint64(1023)).astype(np.int16)).all()
    assert (chunk["channel"] == (i & np.uint64(1)).astype(np.uint8)).all()
    assert (chunk["kind"] == 3).all() and (chunk["tool_id"] == 0x852).all()
    assert expected.dtype == chunk.dtype


def _consume(ring, producer):
    """Drain concurrently until the producer is done and the ring empty; check as we go."""
    out = np.zeros(1 << 16, SAMPLE_DTYPE)
    last = -1
    total = 0
    while True:
        done = producer.done  # read before draining: anything pushed before `done` is then drained
        n = ring.drain_into(out)
        if n:
            chunk = out[:n]
            t = chunk["t_ns"]
            assert t[0] > last and (np.diff(t) > 0).all(), "samples out of order"
            _check_bench_content(chunk)
            last = int(t[-1])
            total += n
        elif done:
            return total, last


@needs_native
def test_two_threads_five_million_samples_no_loss_when_consumer_keeps_up():
    ring = Ring(1 << 16)
    # wait_when_full: the native producer waits for room instead of dropping, so the consumer
    # (Python, checking content as it drains) always "keeps up" and every sample must arrive.
    producer = _bench.Producer(ring, N_TWO_THREAD, wait_when_full=True)
    total, last = _consume(ring, producer)
    res = producer.join()
    assert total == N_TWO_THREAD and last == N_TWO_THREAD - 1
    assert res["pushed"] == N_TWO_THREAD and res["dropped"] == 0
    st = ring.stats()
    assert st["written"] == N_TWO_THREAD and st["dropped"] == 0 and st["fill"] == 0
    assert 0 < st["high_water"] <= ring.capacity


@needs_native
def test_two_threads_dropping_producer_loses_nothing_silently():
    ring = Ring(1 << 12)  # small: this producer never waits, so it overruns the consumer
    producer = _bench.Producer(ring, N_TWO_THREAD)
    total, _ = _consume(ring, producer)  # checks order (strictly increasing) and content
    res = producer.join()
    st = ring.stats()
    assert total == res["pushed"] == st["written"]
    assert total + st["dropped"] == N_TWO_THREAD and res["dropped"] == st["dropped"]


@needs_native
def test_ring_is_single_producer():
    ring = Ring(1 << 10)
    producer = _bench.Producer(ring, 1 << 20, wait_when_full=True)
    try:
        with pytest.raises(RuntimeError, match="single-producer"):
            ring.push(samples(0, 1))
    finally:
        while not producer.done:
            ring.drain()
        producer.join()
    ring.drain()  # the producer's last records may still fill the ring after its end was seen
    assert ring.push(samples(0, 1)) == 1  # released after join


def _reports(hexes):
    rows = np.zeros((len(hexes), 16), np.uint8)
    lengths = np.zeros(len(hexes), np.uint16)
    for i, h in enumerate(hexes):
        b = bytes.fromhex(h)
        rows[i, : len(b)] = np.frombuffer(b, np.uint8)
        lengths[i] = len(b)
    return rows, lengths


SEQ = [
    "02c28521234567800000",
    "02e027b01fb880166300",
    "0200",
    "02c38529abcdef100000",
    "02e127b01fb880166300",
    "02c291200c0ffee00000",
    "02f43b882efeaf67b928",
    "02800000000000000000",
]


@needs_native
def test_feed_reports_decodes_pushes_and_wakes():
    ring, dec = Ring(64), _intuos.Decoder()
    rows, lengths = _reports(SEQ)
    times = np.arange(len(SEQ), dtype=np.int64) * 5_000_000
    wake = os.eventfd(0, os.EFD_NONBLOCK)
    try:
        assert _intuos.feed_reports(ring, dec, rows, lengths, times, wake) == 8
        assert select.select([wake], [], [], 0)[0] == [wake] and os.eventfd_read(wake) == 1
    finally:
        os.close(wake)
    got = ring.drain()
    ref = ReferenceDecoder()
    expected = ref.decode_many([bytes.fromhex(h) for h in SEQ], times.tolist())
    assert got.tobytes() == expected.tobytes()  # bytes-ok: integer samples (no float field)
    assert dec.stats == ref.stats


@needs_native
def test_feed_reports_keeps_decoding_when_the_ring_is_full():
    ring, dec = Ring(2), _intuos.Decoder()
    rows, lengths = _reports(SEQ)
    assert _intuos.feed_reports(ring, dec, rows, lengths, np.zeros(len(SEQ), np.int64)) == 2
    assert ring.stats()["dropped"] == 6
    assert dec.stats["samples"] == 8  # the decoder saw every report: its state stays right


@needs_native
def test_ring_benchmark_accounts_for_every_sample():
    # The benchmark's own bookkeeping (it raises if received + dropped != offered, or order breaks).
    from penwalk.benchmarks import ring as bench

    waited = bench._two_threads(_intuos, 200_000, wait=True)
    assert waited["received"] == 200_000 and waited["dropped"] == 0
    flat = bench._two_threads(_intuos, 200_000, wait=False)
    assert flat["received"] + flat["dropped"] == 200_000
