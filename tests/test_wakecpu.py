"""The live wake in one native call (``Reader.wake_take``) and ``Ring.take`` handing its small arrays out again.

Real descriptors throughout: a ``SOCK_SEQPACKET`` socketpair stands in for hidraw (it keeps
report boundaries the same way), and the reader's wake eventfd is a real eventfd.
"""

from __future__ import annotations

import asyncio
import os
import select
import socket
import time

import numpy as np
import pytest
from builds import native_extension
from polling import WAIT_S, wait_until
from test_ring import samples

from penwalk._dtypes import SAMPLE_DTYPE
from penwalk.devices import encode
from penwalk.sources import FdSource

_intuos, NATIVE_SKIP = native_extension("reader")
needs_native = pytest.mark.skipif(NATIVE_SKIP is not None, reason=NATIVE_SKIP or "")

SERIAL = 0x12345678
PEN_ID = 0x852


def _readable(fd: int) -> bool:
    return bool(select.select([fd], [], [], 0)[0])


@needs_native
def test_wake_take_stamps_reads_the_eventfd_and_drains_what_the_reader_published():
    tablet, ours = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    ring = _intuos.Ring(64)
    wake_fd = os.eventfd(0, os.EFD_NONBLOCK | os.EFD_CLOEXEC)
    reader = _intuos.Reader(ours.fileno(), ring, wake_fd=wake_fd)
    try:
        with reader:
            assert reader.wake_ns == 0 and not reader.ended
            tablet.send(encode.enter(0, PEN_ID, SERIAL))
            tablet.send(encode.pen(0, 1000, 2000, 300, 0, 30, 0))
            wait_until(lambda: reader.stats()["reads"] == 2 and _readable(wake_fd), "both reports published")
            before = time.monotonic_ns()
            batch = reader.wake_take(16)
            assert before <= reader.wake_ns <= time.monotonic_ns()
            assert not _readable(wake_fd)  # acknowledged: the loop would not wake again for it
            assert not reader.ended
            assert batch is not None and batch.dtype == SAMPLE_DTYPE
            assert batch["serial"].tolist() == [SERIAL, SERIAL]
            assert batch["x"].tolist()[-1] == 1000
            assert reader.wake_take(16) is None  # a wake with nothing published (nothing to read either)
            tablet.close()  # unplugged: the reader ends and wakes the consumer once more
            wait_until(lambda: reader.state == "device_lost" and _readable(wake_fd), "the reader ended")
            assert reader.wake_take(16) is None
            assert reader.ended and not _readable(wake_fd)
    finally:
        ours.close()
        os.close(wake_fd)


@needs_native
def test_a_batch_kept_is_never_handed_out_again():
    ring = _intuos.Ring(64)
    ring.push(samples(1, 1))
    kept = ring.take(8)
    ring.push(samples(2, 2))
    pair = ring.take(8)
    view = pair["t_ns"]  # a view keeps its array as surely as the array itself
    del pair
    seen = set()
    takes = 3 * 4096  # longer than the ring's queue of small arrays: each is tried again
    for i in range(takes):
        ring.push(samples(100 + i, 1))
        batch = ring.take(8)
        assert batch["t_ns"].tolist() == [100 + i]
        seen.add(id(batch))
        del batch
    assert kept["t_ns"].tolist() == [1]
    assert view.tolist() == [2, 3]
    # The arrays let go were handed out again, not made anew each time (the two still held
    # cost a new array each time they come up for reuse).
    assert len(seen) < takes // 20


@needs_native
def test_an_array_let_go_read_only_or_reshaped_comes_back_as_a_plain_batch():
    ring = _intuos.Ring(64)
    ring.push(samples(0, 1))
    first = ring.take(8)
    first.flags.writeable = False
    del first
    ring.push(samples(5, 1))
    again = ring.take(8)
    assert again.flags.writeable and again["t_ns"].tolist() == [5]
    again.shape = (1, 1)  # ndarray allows it in place: such an array is not handed out as a batch
    del again
    for i in range(3):
        ring.push(samples(10 + i, 1))
        batch = ring.take(8)
        assert batch.shape == (1,) and batch.dtype == SAMPLE_DTYPE and batch.flags.writeable
        assert batch["t_ns"].tolist() == [10 + i]
    ring.push(samples(20, 3))
    assert ring.take(8)["t_ns"].tolist() == [20, 21, 22]


def test_the_live_consumer_drains_every_report_and_sees_the_end():
    """``consume_each`` on an ``FdSource``: the native one-call wake (or the pure-Python route)."""
    tablet, ours = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    reports = [encode.enter(0, PEN_ID, SERIAL)] + [encode.pen(0, 1000 + i, 2000, 300, 0, 30, 0) for i in range(50)]
    got: list[np.ndarray] = []

    async def take() -> FdSource:
        async with FdSource(ours.fileno()) as source:
            consumer = asyncio.create_task(source.consume_each(got.append))
            for report in reports:
                tablet.send(report)
            tablet.close()  # unplugged: consume_each ends after the last report
            await asyncio.wait_for(consumer, WAIT_S)
        return source

    source = _run_closing(take, ours)
    records = np.concatenate(got)
    assert source.lost == "device closed (unplugged?)"
    assert source.drained == len(records) == source.stats()["written"]
    pen = records[records["x"] > 0]
    assert pen["x"].tolist() == [1000 + i for i in range(50)]
    assert source.wake_ns > 0


def _run_closing(take, ours: socket.socket) -> FdSource:
    """Run the coroutine function ``take`` to its end, then close our end of the tablet's socket."""
    try:
        return asyncio.run(take())
    finally:
        ours.close()


async def _until(predicate, what: str) -> None:
    """``polling.wait_until`` on the running loop (the consumer runs while this waits)."""
    deadline = time.monotonic() + WAIT_S
    while not predicate():
        assert time.monotonic() < deadline, f"timed out after {WAIT_S:g} s waiting for {what}"
        await asyncio.sleep(0.001)


def test_the_device_service_runs_on_the_wakes_that_need_it():
    """The native reader runs the service only when it lost the mode or wants a reply; the pure one on every wake."""
    tablet, ours = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    calls: list[bool] = []

    def service(source: FdSource) -> None:
        calls.append(source.reader.take_mode_lost())

    async def take() -> FdSource:
        async with FdSource(ours.fileno(), service=service) as source:
            done = asyncio.create_task(source.consume_each(lambda batch: None))
            tablet.send(encode.enter(0, PEN_ID, SERIAL))
            for i in range(5):
                tablet.send(encode.pen(0, 1000 + i, 2000, 300, 0, 30, 0))
            await _until(lambda: source.drained >= 6, "the pen's samples drained")
            tablet.send(encode.boot_mouse())  # the tablet fell back to boot-mouse mode
            await _until(lambda: True in calls, "the service told of the mode lost")
            tablet.close()
            await asyncio.wait_for(done, WAIT_S)
        return source

    source = _run_closing(take, ours)
    if NATIVE_SKIP is None:
        assert calls == [True]  # one wake needed it; the pen's wakes ran no Python for it
    else:
        assert True in calls and len(calls) > 1  # the pure-Python reader: every wake
    assert source.lost == "device closed (unplugged?)"
