"""A replay stopped early saves a capture holding exactly what it replayed, for every capture format.

Issue 20, outcome 4: replaying the take's copy of its capture gives the interrupted take's
footprints (same count, times within 1 us, positions within 1 um).  Stopped in process at
a fixed point (a stop request once the take was fed N samples, from its feed), and in a real
``penwalk replay --speed realtime`` subprocess sent SIGTERM, SIGHUP or SIGINT once it has
committed footprints.
"""

from __future__ import annotations

import asyncio
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from polling import WAIT_S, wait_until
from test_web_source import SPEC, run_session, walk_messages

from penwalk.formats.pointerlog import PointerLogWriter
from penwalk.run.pipeline import TakeConfig, TakeSession, replay_capture, run_take
from penwalk.segment import SegmenterParams
from penwalk.simulate.evdev import simulate_evdev_walk
from penwalk.simulate.intuos import simulate_walk
from penwalk.sources import CaptureReplaySource, EvemuReplaySource, open_capture
from penwalk.sources.web import PointerLogReplaySource
from penwalk.take.footprints import load_take

FORMATS = ("hid", "touch.evemu", "pen.evemu", "pointer.jsonl")
TIME_TOL_S = 1e-6
POSITION_TOL_MM = 1e-3


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    """A walk of several steps in each capture format (the pointer log from a live browser take)."""
    folder = tmp_path_factory.mktemp("inputs")
    paths = {"hid": folder / "walk.hid", "touch.evemu": folder / "touch.evemu", "pen.evemu": folder / "pen.evemu",
             "pointer.jsonl": folder / "walk.pointer.jsonl"}
    simulate_walk(path="curve", steps=8, seed=4).write(paths["hid"])
    simulate_evdev_walk("touch", steps=8, seed=2).write(paths["touch.evemu"])
    simulate_evdev_walk("pen-evdev", steps=8, seed=3).write(paths["pen.evemu"])
    with PointerLogWriter(paths["pointer.jsonl"], tablet=SPEC.to_json(), feet="alternate") as log:
        run_session(walk_messages(8), log=log)
    return paths


def full_take(path: Path):
    """The take of a whole replay of ``path`` (the route ``export`` takes)."""
    return replay_capture(path, TakeConfig(params=SegmenterParams(feet="auto"))).take


def small_source(path: Path, speed: str | float):
    """A replay source of ``path`` with a small ring, so the consumer sees many batches flat out too."""
    kind = open_capture(path).format.name
    make = {"hid-recorder": CaptureReplaySource, "evemu": EvemuReplaySource, "pointer-log": PointerLogReplaySource}
    return make[kind](path, speed=speed, capacity=64, batch=16)


def interrupted_take(path: Path, out: Path, stop_after: int, speed: str | float) -> TakeSession:
    """Replay ``path`` into the take ``out``, asking it to stop once it was fed ``stop_after`` samples."""
    capture = open_capture(path)
    params = SegmenterParams(feet=capture.feet_for("auto"))
    config = TakeConfig(output=out, params=params, paused=capture.paused, capture_copy_from=path,
                        capture_suffix=capture.format.suffix)
    source = small_source(path, speed)
    session = TakeSession(capture.spec, config)
    bind = getattr(source, "bind_session", None)
    if bind is not None:
        bind(session)
    feed = session.feed

    def feed_then_stop(batch, **kwargs):
        feed(batch, **kwargs)
        if session.samples_seen >= stop_after and not session.quit_requested:
            session.request_quit()

    session.feed = feed_then_stop  # type: ignore[method-assign]
    asyncio.run(run_take(source, capture.spec, config, session=session))
    return session


def assert_same_footprints(got, want) -> None:
    assert len(got) == len(want)
    for a, b in zip(got, want, strict=True):
        assert a.foot == b.foot
        assert abs(a.start - b.start) <= TIME_TOL_S and abs(a.end - b.end) <= TIME_TOL_S, (a, b)
        assert abs(a.x_mm - b.x_mm) <= POSITION_TOL_MM and abs(a.y_mm - b.y_mm) <= POSITION_TOL_MM, (a, b)


def copy_of(out: Path, path: Path) -> Path:
    return Path(f"{out}{open_capture(path).format.suffix}")


def assert_a_cut_copy(copy: Path, original: Path) -> None:
    """The copy is a shorter prefix of the original, cut at a line's end."""
    data, whole = copy.read_bytes(), original.read_bytes()
    assert whole.startswith(data) and data.endswith(b"\n") and len(data) < len(whole)


@pytest.mark.parametrize("speed", ["max", 20.0])
@pytest.mark.parametrize("fmt", FORMATS)
def test_a_replay_stopped_after_some_batches_saves_exactly_what_it_fed(inputs, tmp_path, monkeypatch, fmt, speed):
    # Small units, so a replay flat out is stopped inside the walk: a run of reports, of evemu frames.
    monkeypatch.setattr("penwalk.sources.replay.REPLAY_CHUNK", 16)
    monkeypatch.setattr("penwalk.sources.evemu.CHUNK_EVENTS", 48)
    path = inputs[fmt]
    whole = replay_capture(path, TakeConfig(params=SegmenterParams(feet="auto")))
    assert len(whole.take.footprints) >= 6
    for part in (0.05, 0.3, 0.5):
        out = tmp_path / f"t{round(part * 100)}"
        session = interrupted_take(path, out, round(part * whole.samples_seen), speed)
        take = session.take
        assert len(take.footprints) < len(whole.take.footprints), "the replay was not stopped inside the walk"
        copy = copy_of(out, path)
        assert_a_cut_copy(copy, path)
        assert_same_footprints(load_take(out.with_suffix(".footprints.json")).footprints, take.footprints)
        assert_same_footprints(full_take(copy).footprints, take.footprints)
        assert full_take(copy).duration == pytest.approx(take.duration, abs=TIME_TOL_S)


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_replay_stopped_before_it_fed_anything_saves_the_header_alone(inputs, tmp_path, fmt):
    path = inputs[fmt]
    capture = open_capture(path)
    out = tmp_path / "t"
    config = TakeConfig(output=out, params=SegmenterParams(feet=capture.feet_for("auto")),
                        capture_copy_from=path, capture_suffix=capture.format.suffix)
    source = small_source(path, "max")
    source.request_stop()  # a signal before the take started consuming (penwalk.cli._run)
    session = asyncio.run(run_take(source, capture.spec, config))
    assert session.samples_seen == 0
    copy = copy_of(out, path)
    assert_a_cut_copy(copy, path)
    assert open_capture(copy).format is capture.format  # still a capture of that format: its header
    assert not full_take(copy).footprints


def test_a_whole_replay_copies_the_whole_input(inputs, tmp_path):
    for fmt, path in inputs.items():
        out = tmp_path / fmt.replace(".", "-")
        interrupted_take(path, out, stop_after=10**9, speed="max")  # never asked to stop
        assert copy_of(out, path).read_bytes() == path.read_bytes(), fmt  # bytes-ok: a capture's copy of itself


# -- a real process, a real signal ------------------------------------------------------------------

# ``penwalk replay`` with a line on stderr each time the take's footprint count grows: what the test
# waits for before it signals (the replay itself says nothing until it ends).
_TRACED_REPLAY = """
import sys
from penwalk.cli.main import main
from penwalk.run.pipeline import TakeSession

feed = TakeSession.feed
def traced(self, batch, **kwargs):
    before = len(self.take.footprints)
    feed(self, batch, **kwargs)
    if len(self.take.footprints) != before:
        print(f"test: {len(self.take.footprints)} footprints", file=sys.stderr, flush=True)
TakeSession.feed = traced
sys.exit(main(sys.argv[1:]))
"""


def stderr_lines(proc: subprocess.Popen) -> queue.Queue:
    """The process's stderr lines as they come (a thread reads them: the test waits with a deadline)."""
    lines: queue.Queue = queue.Queue()

    def read() -> None:
        for line in proc.stderr:  # type: ignore[union-attr]
            lines.put(line)
        lines.put(None)

    threading.Thread(target=read, daemon=True).start()
    return lines


@pytest.mark.parametrize("signum, status", [(signal.SIGTERM, 143), (signal.SIGHUP, 129), (signal.SIGINT, 0)])
@pytest.mark.parametrize("fmt", ["hid", "touch.evemu", "pointer.jsonl"])
def test_a_signalled_replay_process_saves_exactly_what_it_replayed(inputs, tmp_path, fmt, signum, status):
    path = inputs[fmt]
    whole = full_take(path).footprints
    out = tmp_path / "t"
    proc = subprocess.Popen([sys.executable, "-c", _TRACED_REPLAY, "replay", str(path), "-o", str(out),
                             "--no-window", "--speed", "realtime"], stderr=subprocess.PIPE, text=True)
    try:
        lines, seen = stderr_lines(proc), []

        def two_footprints() -> bool:
            while not lines.empty():
                seen.append(lines.get())
            counts = [int(line.split()[1]) for line in seen if line and line.startswith("test: ")]
            return None in seen or max(counts, default=0) >= 2

        wait_until(two_footprints, "the replay to commit its second footprint", timeout_s=6 * WAIT_S)
        assert None not in seen, "".join(line for line in seen if line)
        proc.send_signal(signum)
        assert proc.wait(timeout=6 * WAIT_S) == status
        wait_until(lambda: None in seen or (seen.append(lines.get()) or False), "stderr to end")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = "".join(line for line in seen if line)
    assert f"interrupted ({signal.Signals(signum).name})" in err and "Traceback" not in err, err
    take = load_take(out.with_suffix(".footprints.json"))
    assert 2 <= len(take.footprints) < len(whole), err
    copy = copy_of(out, path)
    assert_a_cut_copy(copy, path)
    assert_same_footprints(full_take(copy).footprints, take.footprints)
