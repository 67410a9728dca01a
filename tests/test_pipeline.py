"""The take pipeline end to end: sources -> consumer -> segmenter -> files, and bad input."""

import asyncio
import json
import signal
import socket
import time

import numpy as np
import pytest
from polling import signal_once_fed

from penwalk.cli.main import main
from penwalk.devices import encode
from penwalk.errors import HandlerError
from penwalk.run.pipeline import TakeConfig, TakeSession, run_take, segment_capture
from penwalk.sources import FdSource, MemoryReplaySource, parse_speed
from penwalk.tablets import tablet_by_model
from penwalk.take.checks import check_take
from penwalk.take.footprints import load_take

SPEC = tablet_by_model("XD-0912-U")


def test_replay_writes_the_take_and_its_own_capture_replays_identically(capture, tmp_path):
    assert main(["replay", str(capture), "-o", str(tmp_path / "one"), "--no-window"]) == 0
    # bytes-ok: a capture copied (integer reports)
    assert (tmp_path / "one.hid").read_bytes() == capture.read_bytes()  # replay copies its input
    assert main(["replay", str(tmp_path / "one.hid"), "-o", str(tmp_path / "two"), "--no-window"]) == 0
    one = json.loads((tmp_path / "one.footprints.json").read_text())
    two = json.loads((tmp_path / "two.footprints.json").read_text())
    assert one["footprints"] == two["footprints"] and len(one["footprints"]) == 8
    assert one["format"] == "penwalk.footprints" and one["version"] == 1
    assert one["tablet"]["model"] == "XD-0912-U" and one["params"]["slide_threshold_mm"] == 5.0


def test_replay_options_reach_the_segmenter_and_the_take(capture, tmp_path):
    out = tmp_path / "opt"
    assert main(["replay", str(capture), "-o", str(out), "--no-window", "--scale", "50", "--fps", "24",
                 "--slide-threshold", "7.5", "--press-on", "0.1", "--press-off", "0.05",
                 "--footprints", str(tmp_path / "elsewhere.json")]) == 0
    take = load_take(tmp_path / "elsewhere.json")
    assert take.scale == 50 and take.fps == 24
    assert take.params["slide_threshold_mm"] == 7.5 and take.params["press_on"] == 0.1
    fp = take.footprints[0]
    assert fp.world.x == pytest.approx((fp.x_mm - 152.4) * 0.05)


def test_replay_at_realtime_takes_the_recorded_time(walk):
    short = walk.events[:400]  # about two seconds of reports
    t = time.monotonic()
    session = asyncio.run(run_take(MemoryReplaySource(short, speed=4.0), SPEC, TakeConfig()))
    elapsed = time.monotonic() - t
    assert session.samples_seen > 300
    assert elapsed >= short[-1][0] / 1e9 / 4.0 * 0.9  # paced, not flat out (a floor, not a timing bound)


@pytest.mark.slow
def test_quit_ends_a_realtime_replay_early_and_keeps_what_was_recorded(walk, tmp_path):
    cfg = TakeConfig(output=tmp_path / "quit")
    session = TakeSession(SPEC, cfg)

    async def go():
        asyncio.get_running_loop().call_later(1.5, session.request_quit)
        await run_take(MemoryReplaySource(walk.events, speed="realtime"), SPEC, cfg, session=session)

    asyncio.run(go())
    assert session.now < walk.events[-1][0] / 1e9  # stopped before the end
    saved = load_take(tmp_path / "quit.footprints.json")
    assert len(saved.footprints) == len(session.take.footprints)


def test_a_raising_handler_surfaces_after_the_batch_and_the_take_is_saved(walk, tmp_path):
    cfg = TakeConfig(output=tmp_path / "boom")
    session = TakeSession(SPEC, cfg)

    def explode(fp):
        raise RuntimeError("handler bug")

    session.push_handlers(on_footprint=explode)
    with pytest.raises(HandlerError, match="handler bug"):
        asyncio.run(run_take(MemoryReplaySource(walk.events), SPEC, cfg, session=session))
    assert load_take(tmp_path / "boom.footprints.json").footprints  # nothing recorded was lost


def test_corrupt_capture_exits_2_naming_the_line_and_writes_nothing(capture, tmp_path, capsys):
    lines = capture.read_text().splitlines(keepends=True)
    lines[40] = lines[40].replace(" 10 ", " 11 ", 1)  # the length no longer matches the bytes
    bad = tmp_path / "bad.hid"
    bad.write_text("".join(lines))
    assert main(["replay", str(bad), "-o", str(tmp_path / "out"), "--no-window"]) == 2
    err = capsys.readouterr().err
    assert "bad.hid:41:" in err and "hint:" in err
    assert not list(tmp_path.glob("out*"))


def test_a_capture_cut_mid_line_replays_up_to_its_last_whole_line(capture, tmp_path, capsys):
    data = capture.read_bytes()
    cut = tmp_path / "cut.hid"
    cut.write_bytes(data[: len(data) // 2 - 7])  # ends mid-line: a take that stopped mid-write
    whole = data[: len(data) // 2 - 7].rsplit(b"\n", 1)[0] + b"\n"
    assert main(["replay", str(cut), "-o", str(tmp_path / "out"), "--no-window"]) == 0
    err = capsys.readouterr().err
    n_whole = whole.count(b"\nE:")
    assert f"recovered the {n_whole} whole reports" in err
    # bytes-ok: a capture copied (integer reports)
    assert (tmp_path / "out.hid").read_bytes() == whole  # the take's capture: exactly what was replayed
    assert cut.read_bytes() == data[: len(data) // 2 - 7]  # bytes-ok: the input, untouched
    assert main(["export", str(cut), "--keyframes", str(tmp_path / "k.json")]) == 0
    assert "recovered" in capsys.readouterr().err


def test_garbage_reports_are_counted_and_the_walk_still_segments(walk, tmp_path):
    rng = np.random.default_rng(0)
    noisy = []
    for i, (t, r) in enumerate(walk.events):
        noisy.append((t, r))
        if i % 7 == 3:
            noisy.append((t + 1, bytes(rng.integers(0, 256, int(rng.integers(1, 20))).astype(np.uint8))))
    source = MemoryReplaySource(noisy)
    session = asyncio.run(run_take(source, SPEC, TakeConfig()))
    stats = source.decoder_stats()
    assert sum(v for k, v in stats.items() if k.startswith("err_")) > 100
    assert len(session.take.footprints) == 8


@pytest.mark.parametrize("args, option", [
    (["--scale", "0"], "--scale"),
    (["--slide-threshold", "-2"], "--slide-threshold"),
    (["--press-on", "1.5"], "--press-on"),
    (["--fps", "0"], "--fps"),
    (["--left-serial", "zz"], "--left-serial"),
    (["--speed", "fast"], "--speed"),
    (["--floorplan", "/nonexistent.png"], "--floorplan"),
])
def test_invalid_options_exit_2_with_the_option_named(capture, tmp_path, capsys, args, option):
    assert main(["replay", str(capture), "-o", str(tmp_path / "x"), "--no-window", *args]) == 2
    assert option in capsys.readouterr().err
    assert not list(tmp_path.glob("x*"))


def test_parse_speed():
    assert parse_speed("realtime") == 1.0 and parse_speed("max") == 0.0 and parse_speed("2.5") == 2.5


@pytest.mark.slow
def test_ctrl_c_finishes_the_files_and_exits_0(capture, tmp_path, monkeypatch, capsys):
    out = tmp_path / "int"
    total = sum(1 for line in capture.read_bytes().splitlines() if line.startswith(b"E:"))
    killer = signal_once_fed(monkeypatch, total // 3, signal.SIGINT)  # about a third of the walk, at recorded speed
    assert main(["replay", str(capture), "-o", str(out), "--no-window", "--speed", "realtime"]) == 0
    killer.join()
    assert "interrupted" in capsys.readouterr().err
    take = load_take(out.with_suffix(".footprints.json"))
    assert 0 < len(take.footprints) < 8


def test_segment_capture_matches_replay(capture, tmp_path):
    take = segment_capture(capture)
    check_take(take)  # the saved take is the checked one (its warnings and gaits)
    assert main(["replay", str(capture), "-o", str(tmp_path / "r"), "--no-window"]) == 0
    replayed = load_take(tmp_path / "r.footprints.json")
    assert [f.to_json() for f in take.footprints] == [f.to_json() for f in replayed.footprints]


def test_fd_source_on_a_socketpair_ends_on_eof_as_device_lost():
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    reports = [encode.enter(0, 0x852, 77)] + [encode.pen(0, 1000 + i, 2000, 500, 0, 20, 0) for i in range(50)]

    async def go():
        source = FdSource(ours.fileno())
        got = []
        async with source:
            asyncio.get_running_loop().call_later(0.05, lambda: ([theirs.send(r) for r in reports], theirs.close()))
            async for batch in source:
                got.append(batch)
        return source, np.concatenate(got)

    source, samples = asyncio.run(go())
    ours.close()
    assert len(samples) == 51 and source.lost and "closed" in source.lost
    assert samples["serial"][-1] == 77 and samples["x"][-1] == 1049


def test_pausing_keeps_the_pens_live_but_commits_no_footprint_that_touches_down_meanwhile(walk):
    from penwalk.devices.decode import ReferenceDecoder

    events = walk.events
    full = asyncio.run(run_take(MemoryReplaySource(events), SPEC, TakeConfig())).take
    times = [t for t, _ in events]
    samples = ReferenceDecoder().decode_many([r for _, r in events], times)
    pause_at, resume_at = times[-1] * 0.3 / 1e9, times[-1] * 0.6 / 1e9
    session = TakeSession(SPEC, TakeConfig())
    for i in range(0, len(samples), 50):  # small batches, so the toggles land mid-take
        chunk = samples[i : i + 50]
        t = chunk["t_ns"][0] / 1e9
        if session.recording and pause_at <= t < resume_at:
            session.toggle_recording()
        elif not session.recording and t >= resume_at:
            session.toggle_recording()
        session.feed(chunk, t0_ns=0)
    session.finish()
    kept = session.take.footprints
    ((a, b),) = session.take.source["paused"]
    assert a is not None and b is not None and a < b
    assert all(not (a <= f.start < b) for f in kept)
    assert len(kept) == sum(1 for f in full.footprints if not (a <= f.start < b))
    assert session.segmenter.counts["not_accepted"] == len(full.footprints) - len(kept) > 0
    assert session.pens  # the pens were still tracked while paused


def test_a_handler_registered_mid_take_hears_the_segmenter_s_events_from_then_on(walk):
    """The session forwards a segmenter event once it has a handler of that name (none: the segmenter has none)."""
    from penwalk.devices.decode import ReferenceDecoder

    samples = ReferenceDecoder().decode_many([r for _, r in walk.events], [t for t, _ in walk.events])
    half = len(samples) // 2
    session = TakeSession(SPEC, TakeConfig())
    session.feed(samples[:half], t0_ns=0)
    assert session.segmenter is not None and not any(session.segmenter._handlers.values())  # nobody listens
    downs, committed, strides = [], [], []
    session.push_handlers(on_foot_down=downs.append, on_stride_warning=lambda fp, *limits: strides.append(fp))
    session.push_handlers(on_footprint=committed.append, on_foot_down=downs.append)  # two of one name: one forwarder
    before = len(session.take.footprints)
    session.feed(samples[half:])
    session.finish()
    assert sorted(session.segmenter._handlers) == ["on_foot_down", "on_footprint"]
    assert all(len(handlers) == 1 for handlers in session.segmenter._handlers.values())
    assert committed == session.take.footprints[before:] and committed
    heard = downs[::2]
    assert heard == downs[1::2] and heard  # each down told to both its handlers
    listening = TakeSession(SPEC, TakeConfig())  # from the start: the same events, the first half's too
    all_downs: list = []
    listening.push_handlers(on_foot_down=all_downs.append)
    listening.feed(samples, t0_ns=0)
    listening.finish()
    assert heard == all_downs[-len(heard):] and len(heard) < len(all_downs)
    assert all(any(fp is c for c in committed) for fp in strides)


def test_full_frame_replay_keeps_every_sample_and_writes_the_sampled_exports(capture, tmp_path, walk):
    from penwalk.fullframe.samples import load_samples

    out = tmp_path / "ff"
    assert main(["replay", str(capture), "-o", str(out), "--no-window", "--full-frame"]) == 0
    table = load_samples(tmp_path / "ff.samples.npz")
    assert len(table.samples) == len(walk.events)  # one record per report of this clean walk
    assert table.tablet["model"] == "XD-0912-U"
    for suffix in (".fullframe.glb", ".fullframe.keyframes.json"):
        assert (tmp_path / f"ff{suffix}").stat().st_size > 0
    take = load_take(tmp_path / "ff.footprints.json")
    assert take.fps == 60  # full-frame's default frame rate


def _pen_records(serial, times_ms, kind=None):
    from penwalk import SAMPLE_DTYPE, Kind, ToolClass

    out = np.zeros(len(times_ms), SAMPLE_DTYPE)
    out["t_ns"] = np.asarray(times_ms, np.int64) * 1_000_000
    out["serial"], out["tool_id"], out["tool_class"] = serial, 0x852, int(ToolClass.PEN)
    out["kind"] = int(kind if kind is not None else Kind.PEN)
    out["x"], out["y"] = 10000, 10000
    return out


def test_status_counts_each_pens_data_reports_of_the_last_second_however_the_batches_are_cut():
    from penwalk import SAMPLE_DTYPE, Kind

    a, b = 0x1111_0001, 0x2222_0002
    parts = [_pen_records(a, [0], Kind.ENTER), _pen_records(b, [0], Kind.ENTER),
             _pen_records(a, range(5, 3000, 10)),  # A: 100 reports/s for 3 s
             _pen_records(b, range(5, 1200, 4)),  # B: 250/s, then it stops (still in range)
             _pen_records(a, [2999], Kind.EXIT)]
    arr = np.zeros(sum(map(len, parts)), SAMPLE_DTYPE)
    arr[:] = np.concatenate(parts)
    arr = arr[np.argsort(arr["t_ns"], kind="stable")]
    expected = None
    for cut in (len(arr), 1, 7, 333):
        session = TakeSession(SPEC, TakeConfig())
        assert session.reports_per_s() == {}
        for lo in range(0, len(arr), cut):
            session.feed(arr[lo : lo + cut].copy())
        rates = session.reports_per_s()
        # The last second is (1.999 s, 2.999 s]: 100 of A's reports (the exit does not count), none of B's.
        assert rates == {a: 100.0, b: 0.0}
        assert expected is None or session.status["reports_per_s"] == expected
        expected = session.status["reports_per_s"]
    assert sorted(expected.values()) == [0.0, 100.0]


@pytest.mark.parametrize("n", [1, 2, 7, 500])
def test_status_latency_is_the_99th_percentile_of_the_recent_batches(n):
    session = TakeSession(SPEC, TakeConfig(), live=True)
    for i in range(n):
        session.feed(_pen_records(0x1111_0001, [i]))
    p99 = session.status["latency_p99_ms"]  # asked first: the status counts in the batches noted since it settled
    latencies = list(session.live_status._latency_ms)
    assert len(latencies) == n
    assert p99 == pytest.approx(np.percentile(latencies, 99), rel=1e-12)


def test_a_take_leaves_the_processs_garbage_collector_alone(walk):
    """Library code changes no process-wide state (issue 21): during a live take and a replay the
    collector stays enabled, nothing is frozen, the thresholds stay; only penwalk record's live take
    tunes it (penwalk.cli._tuning, measured by penwalk bench --only latency)."""
    import gc

    before = gc.get_threshold()
    for live in (True, False):
        seen = []
        session = TakeSession(SPEC, TakeConfig(), live=live)
        session.push_handlers(on_foot_down=lambda fp, seen=seen: seen.append((gc.isenabled(), gc.get_freeze_count(),
                                                                               gc.get_threshold())))
        asyncio.run(run_take(MemoryReplaySource(walk.events[:300]), SPEC, TakeConfig(), session=session))
        assert seen and set(seen) == {(True, 0, before)}


def test_batch_work_collects_young_objects_seldom_and_gives_the_threshold_back(capture, tmp_path, monkeypatch):
    """A headless replay, a take's files and ``penwalk export`` collect young objects every
    ``BATCH_GC_YOUNG`` (a young collection every 700 walked the 2.5-hour take's footprints and keys
    over a thousand times: penwalk.cli._tuning); the process's own threshold is back afterwards."""
    import gc

    from penwalk.cli import _run, export
    from penwalk.cli._tuning import BATCH_GC_YOUNG

    before = gc.get_threshold()
    seen: dict[str, int] = {}

    def noting(name, fn):
        def noted(*args, **kwargs):
            seen[name] = gc.get_threshold()[0]
            return fn(*args, **kwargs)
        return noted

    monkeypatch.setattr(_run, "run_engine", noting("take", _run.run_engine))
    monkeypatch.setattr(_run, "finish_outputs", noting("files", _run.finish_outputs))
    monkeypatch.setattr(export, "export_take", noting("export", export.export_take))
    assert main(["replay", str(capture), "-o", str(tmp_path / "one"), "--no-window", "--speed", "max"]) == 0
    assert gc.get_threshold() == before
    assert main(["export", str(tmp_path / "one.footprints.json"), "--gltf", str(tmp_path / "two.glb")]) == 0
    assert seen == {"take": BATCH_GC_YOUNG, "files": BATCH_GC_YOUNG, "export": BATCH_GC_YOUNG}
    assert gc.get_threshold() == before


def test_the_command_freezes_what_is_left_so_the_exit_does_not_walk_it(monkeypatch):
    """``penwalk`` (the console script, ``python -m penwalk``) ends with the heap frozen: the
    interpreter's last collection does not walk a long take's caches; ``main`` itself does not."""
    import gc

    from penwalk.cli import main as cli_main

    monkeypatch.setattr(cli_main.sys, "argv", ["penwalk", "devices", "--udev-rule"])
    assert gc.get_freeze_count() == 0
    try:
        assert cli_main.command() == 0
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()
    assert main(["devices", "--udev-rule"]) == 0 and gc.get_freeze_count() == 0


def test_a_wake_while_the_consumer_is_busy_is_not_lost():
    """Each report is pushed while the consumer is suspended in its loop body; it must still come."""
    from penwalk.sources import CallbackSource

    reports = [encode.enter(0, 0x852, 0x1A2B3C4D)] + [encode.pen(0, 1000 + i, 2000, 500, 0, 30, 0)
                                                      for i in range(30)]
    got: list[int] = []

    async def go():
        loop = asyncio.get_running_loop()
        source = CallbackSource()
        source.push_report(1_000_000, reports[0])
        async with source:
            k = 1
            async for batch in source:
                got.extend(batch["x"].tolist())
                if k < len(reports):
                    await loop.run_in_executor(None, source.push_report, (k + 1) * 1_000_000, reports[k])
                    k += 1
                elif not source._done.is_set():
                    source.end()

    asyncio.run(asyncio.wait_for(go(), 30))
    assert len(got) == 31 and got[1:] == sorted(set(got[1:]))  # the enter, then every pen report in order


def test_a_replay_honours_the_pauses_marked_in_the_capture(walk, tmp_path):
    from penwalk.formats.hidrecord import CaptureReader, CaptureWriter, pause_comment, read_pause_spans

    source = tmp_path / "walk.hid"
    walk.write(source)
    header = CaptureReader(source).header
    end_s = walk.events[-1][0] / 1e9
    pause_at, resume_at = round(0.3 * end_s, 6), round(0.6 * end_s, 6)
    marked = tmp_path / "paused.hid"
    with CaptureWriter(marked, header.descriptor, header.name, header.bus, header.vendor_id,
                       header.product_id) as writer:
        for t_ns, report in walk.events:  # the comments go where a recorder would write them
            if pause_at is not None and t_ns / 1e9 > pause_at:
                writer.comment(pause_comment(True, pause_at))
                pause_at = None
            if resume_at is not None and t_ns / 1e9 > resume_at:
                writer.comment(pause_comment(False, resume_at))
                resume_at = None
            writer.write(t_ns, report)
    spans = read_pause_spans(marked)
    assert spans == [[round(0.3 * end_s, 6), round(0.6 * end_s, 6)]]
    assert main(["replay", str(marked), "-o", str(tmp_path / "p"), "--no-window"]) == 0
    assert main(["replay", str(source), "-o", str(tmp_path / "all"), "--no-window"]) == 0
    kept = load_take(tmp_path / "p.footprints.json")
    everything = load_take(tmp_path / "all.footprints.json")
    (a, b), = spans
    assert kept.source["paused"] == spans
    assert [f.start for f in kept.footprints] == [f.start for f in everything.footprints if not a <= f.start < b]
    assert len(kept.footprints) < len(everything.footprints)
    # and the take's own .hid (a copy of the input) replays to the same footprints again
    assert main(["replay", str(tmp_path / "p.hid"), "-o", str(tmp_path / "again"), "--no-window"]) == 0
    assert json.loads((tmp_path / "again.footprints.json").read_text())["footprints"] == \
        json.loads((tmp_path / "p.footprints.json").read_text())["footprints"]


def test_pause_toggles_are_marked_for_the_capture(walk):
    session = TakeSession(SPEC, TakeConfig())
    marks = []
    session.on_pause_change = lambda paused, t: marks.append((paused, t))
    session.now = 1.5
    session.toggle_recording()
    session.now = 2.25
    session.toggle_recording()
    assert marks == [(True, 1.5), (False, 2.25)]
    assert session.take.source["paused"] == [[1.5, 2.25]]


def test_the_native_build_runs_the_take_s_feed_compiled_and_the_pure_build_runs_livefeed_py():
    """One source, engine/run/livefeed.py (TakeSession.feed): compiled by Cython in the native build,
    imported as it is under PENWALK_PUREPYTHON=1 (even where the compiled module is installed beside it)."""
    import os

    from penwalk import _native
    from penwalk.run import livefeed

    assert TakeSession.feed is livefeed.LiveFeed.feed
    if os.environ.get("PENWALK_PUREPYTHON") == "1":
        assert not livefeed.COMPILED and livefeed.__file__.endswith(os.path.join("run", "livefeed.py"))
    elif _native.NATIVE:  # the extension is built: the feed is too (setup.py builds both)
        assert livefeed.COMPILED and not livefeed.__file__.endswith(".py")
        session = TakeSession(SPEC, TakeConfig(), live=True)
        with pytest.raises(TypeError):  # a C field (livefeed.pxd): an int, not any object
            session.samples_seen = "many"
