"""The consumer's wake where there is no eventfd: a pipe (macOS), a socket pair on a selector loop (Windows).

``os.eventfd`` is taken away (monkeypatch) as it is missing there; a replay at a recorded speed
must then be woken while it plays by its producer's writes (the native build's C
``feed_reports`` and the pure build's ``os.write`` alike), as the eventfd wakes it.  The native
reader stays Linux's (it reads the eventfd itself) and says so.
"""

import asyncio
import errno
import os
import socket
import sys

import pytest
from webtouches import four_touch_take

from penwalk.cli.main import main
from penwalk.run.engine_loop import new_engine_loop, run_engine
from penwalk.run.pipeline import TakeConfig, TakeSession, run_take
from penwalk.simulate.intuos import simulate_walk
from penwalk.sources import FdSource, MemoryReplaySource, base
from penwalk.sources.base import WAKE_WORD, make_wake
from penwalk.take.footprints import load_take


@pytest.fixture
def no_eventfd(monkeypatch):
    for name in ("eventfd", "eventfd_read", "eventfd_write"):
        monkeypatch.delattr(os, name, raising=False)


def _drain(source, route):
    """Drain ``source``; for each batch, whether its producer was still running when it came."""

    async def run():
        running = []

        def note(batch):
            running.append(not source._producer_done())

        async with source:
            if route == "batches":
                async for batch in source:
                    note(batch)
            else:
                await source.consume_each(note)
        return running

    return asyncio.run(run())


@pytest.fixture
def windows(no_eventfd, monkeypatch):
    """Where pipes cannot be selected and the default loop has no add_reader: Windows.

    Its os module has no O_CLOEXEC, O_NONBLOCK or pipe2 either (Python's os documentation, "open()
    flag constants"): a route that still names one of them fails here.
    """
    monkeypatch.setattr(sys, "platform", "win32")
    for name in ("O_CLOEXEC", "O_NONBLOCK", "pipe2"):
        monkeypatch.delattr(os, name, raising=False)


def test_without_an_eventfd_the_wake_is_a_non_blocking_pipe(no_eventfd):
    wake = make_wake()
    try:
        assert wake.kind == "pipe" and wake.write_fd != wake.watch_fd
        assert not os.get_blocking(wake.write_fd) and not os.get_blocking(wake.watch_fd)
    finally:
        wake.close()


def test_on_windows_the_wake_is_a_non_blocking_socket_pair(windows):
    wake = make_wake()
    try:
        assert wake.kind == "socket" and wake.write_fd != wake.watch_fd
        with pytest.raises(BlockingIOError):
            wake.read()  # nothing written yet: non-blocking
        wake.write(), wake.write()
        assert wake.read() == WAKE_WORD * 2  # one read acknowledges every pending wake
    finally:
        wake.close()


@pytest.mark.parametrize("wake", ["pipe", "socket"])
@pytest.mark.parametrize("route", ["batches", "consume_each"])
def test_a_replay_is_woken_through_the_pipe_while_it_plays(no_eventfd, monkeypatch, route, wake):
    if wake == "socket":
        monkeypatch.setattr(sys, "platform", "win32")
    walk = simulate_walk(path="straight", steps=4, seed=3)
    source = MemoryReplaySource(walk.events, speed=8.0)  # about half a second: many wakes while it plays
    assert source._wake.kind == wake and source.wake_fd != source._watch_fd
    running = _drain(source, route)
    # Batches came while the producer was still running: its writes to the pipe woke the consumer
    # (without them only the end, whose wake comes after the last push, would).
    assert sum(running) >= 2 and source.stats()["dropped"] == 0
    assert source.wake_fd == -1  # closed


def test_a_take_replayed_on_the_pipe_has_the_footprints_of_one_on_the_eventfd(monkeypatch):
    walk = simulate_walk(path="turn", steps=6, seed=4)

    def footprints():
        session = asyncio.run(run_take(MemoryReplaySource(walk.events, capacity=1024), walk.spec, TakeConfig(),
                                       save=False))
        return [(fp.foot, fp.start, fp.end, fp.x_mm, fp.y_mm, fp.heading_deg) for fp in session.take.footprints]

    on_eventfd = footprints()
    for name in ("eventfd", "eventfd_read", "eventfd_write"):
        monkeypatch.delattr(os, name)
    on_pipe = footprints()
    assert len(on_pipe) == len(on_eventfd) >= 5
    for a, b in zip(on_pipe, on_eventfd, strict=True):
        assert a[0] == b[0] and a[1:] == pytest.approx(b[1:], abs=1e-9)  # one code path: equal up to rounding


def test_on_windows_the_engine_runs_on_a_selector_loop(windows, monkeypatch):
    made = _count_selector_loops(monkeypatch)
    loop, wake = new_engine_loop(), make_wake()
    try:
        assert made == [loop]
        loop.add_reader(wake.watch_fd, print)  # what Windows' default (Proactor) loop cannot
        assert loop.remove_reader(wake.watch_fd)
    finally:
        loop.close(), wake.close()


def _count_selector_loops(monkeypatch):
    made = []

    class Counted(asyncio.SelectorEventLoop):
        def __init__(self):
            super().__init__()
            made.append(self)

    monkeypatch.setattr(asyncio, "SelectorEventLoop", Counted)
    return made


def test_on_windows_a_replay_an_export_and_a_browser_take_run_on_the_socket_wake(windows, monkeypatch, tmp_path):
    made = _count_selector_loops(monkeypatch)
    kinds = []
    real_make_wake = base.make_wake
    monkeypatch.setattr(base, "make_wake", lambda: kinds.append(real_make_wake()) or kinds[-1])
    walk = simulate_walk(path="straight", steps=4, seed=5)
    capture = tmp_path / "walk.hid"
    walk.write(capture)
    take, glb = tmp_path / "take", tmp_path / "again.glb"
    assert main(["replay", str(capture), "-o", str(take), "--speed", "max", "--no-window"]) == 0
    assert main(["export", str(capture), "--gltf", str(glb)]) == 0  # a capture: replayed (replay_capture)
    assert len(load_take(str(take) + ".footprints.json").footprints) == 4 and glb.stat().st_size > 0
    assert len(made) == 2 and [w.kind for w in kinds] == ["socket"] * 2

    # The browser route: a page's touches through the web source and a take.
    session = run_engine(four_touch_take())
    assert len(session.take.footprints) == 4 and len(made) == 3 and kinds[-1].kind == "socket"


def test_on_windows_the_window_s_engine_thread_consumes_on_the_socket_wake(no_eventfd, monkeypatch):
    from penwalk.view.beside import run_take_beside_window
    from penwalk.view.window import PenwalkWindow  # pyglet, as this machine's (it picks its GL by the platform)

    monkeypatch.setattr(sys, "platform", "win32")
    made = _count_selector_loops(monkeypatch)
    walk = simulate_walk(path="straight", steps=4, seed=6)
    alone = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, TakeConfig(), save=False)).take
    source = MemoryReplaySource(walk.events, speed="max")
    assert source._wake.kind == "socket"
    session = TakeSession(walk.spec, TakeConfig())
    run_take_beside_window(source, walk.spec, TakeConfig(), session=session, save=False,
                           make_window=lambda s: PenwalkWindow(s, width=160, height=120, headless=True))
    assert len(made) == 1 and made[0].is_closed()  # the engine thread's loop
    assert [f.to_json() for f in session.take.footprints] == [f.to_json() for f in alone.footprints]


def test_the_native_reader_says_it_needs_linux(no_eventfd):
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    try:
        with pytest.raises(OSError, match="needs Linux") as raised:
            FdSource(ours.fileno())
        assert raised.value.errno == errno.ENOSYS
    finally:
        ours.close(), theirs.close()
