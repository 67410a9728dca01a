"""The longest take (issue 20, outcome 5): ``record`` ends and saves there; longer inputs exit 2, nothing written.

Hand-made captures of every format, and a footprints file, whose times run past
``penwalk.take.span.MAX_TAKE_S``; ``record`` on the fake tablet with the limit lowered (the
reports are stamped as they arrive, so a real two-day take cannot be played).
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pytest
from fakehid import FakeHidapi, FakeIntuos2, play_reports
from test_web_source import SPEC, run_session, walk_messages

from penwalk.cli.main import main
from penwalk.devices import wacom as device
from penwalk.formats.pointerlog import PointerLogWriter
from penwalk.run import pipeline
from penwalk.run.pipeline import segment_capture
from penwalk.simulate.evdev import simulate_evdev_walk
from penwalk.simulate.intuos import simulate_walk
from penwalk.sources import open_capture
from penwalk.take.footprints import load_take, save_take
from penwalk.take.span import MAX_TAKE_S

PAST_S = round(MAX_TAKE_S) + 30  # a time just beyond the longest take (whole seconds)


def hid_capture(folder: Path) -> Path:
    path = folder / "walk.hid"
    simulate_walk(path="straight", steps=4, seed=5).write(path)
    return path


def evemu_capture(folder: Path) -> Path:
    path = folder / "walk.evemu"
    simulate_evdev_walk("touch", steps=4, seed=1).write(path)
    return path


def pointer_log(folder: Path) -> Path:
    path = folder / "walk.pointer.jsonl"
    with PointerLogWriter(path, tablet=SPEC.to_json(), feet="alternate") as log:
        run_session(walk_messages(4), log=log)
    return path


def extended(path: Path) -> Path:
    """The capture followed by its walk again, far past the longest take.

    hid-recorder and evemu: every event line again, ``PAST_S`` later; a pointer log: one
    more line that late (its page times are mapped onto the arrivals).
    """
    data = path.read_bytes()
    if path.suffix == ".jsonl":
        at = json.loads(data.rstrip(b"\n").rsplit(b"\n", 1)[1])["at"] + round(PAST_S * 1e9)
        more = json.dumps({"at": at, "close": "gone"}).encode() + b"\n"
    else:  # E: <sec>.<usec> <the rest>
        events = [line.split(b" ", 2) for line in data.splitlines() if line.startswith(b"E: ")]
        more = b"".join(b"E: %d.%s %s\n" % (int(sec) + PAST_S, usec, rest)
                        for _, (sec, usec), rest in ((e[0], e[1].split(b"."), e[2]) for e in events))
    longer = path.with_name("long-" + path.name)
    longer.write_bytes(data + more)
    return longer


def files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def refused(capsys, *texts: str) -> None:
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    errors = [line for line in err.splitlines() if line.startswith("penwalk: error:")]
    assert len(errors) == 1 and "\nhint: " in err, err
    for text in ("longer than the longest take", "48 h", *texts):
        assert text in errors[0], err


MAKERS = {"hid": hid_capture, "evemu": evemu_capture, "pointer": pointer_log}


@pytest.mark.parametrize("fmt", MAKERS)
def test_a_capture_longer_than_the_longest_take_is_refused_before_anything_is_written(tmp_path, capsys, fmt):
    path = MAKERS[fmt](tmp_path)
    assert open_capture(path).format.span(path) < 60  # the walk itself
    longer = extended(path)
    assert open_capture(path).format.span(longer) > MAX_TAKE_S  # read from the file's tail
    before = files(tmp_path)
    for argv in (["replay", str(longer), "-o", str(tmp_path / "t"), "--no-window"],
                 ["replay", str(longer), "-o", str(tmp_path / "t"), "--no-window", "--speed", "realtime"],
                 ["export", str(longer)],
                 ["export", str(longer), "--full-frame"]):
        assert main(argv) == 2, argv
        refused(capsys, longer.name)
        assert files(tmp_path) == before, argv
    # The walk alone replays.
    assert main(["replay", str(path), "-o", str(tmp_path / "ok"), "--no-window"]) == 0


@pytest.mark.parametrize("fmt", ["hid", "evemu"])
def test_a_long_capture_whose_tail_hides_its_last_event_is_refused_by_the_take(tmp_path, capsys, fmt):
    """Over a megabyte of comments after the late event: the up-front read misses it, the take refuses it."""
    longer = extended(MAKERS[fmt](tmp_path))
    longer.write_bytes(longer.read_bytes() + b"# a comment line of a hand-made capture\n" * 40_000)
    assert open_capture(longer).format.span(longer) == 0  # no event in the tail read up front
    before = files(tmp_path)
    assert main(["replay", str(longer), "-o", str(tmp_path / "t"), "--no-window"]) == 2
    refused(capsys, longer.name)
    assert files(tmp_path) == before


def test_a_footprints_file_longer_than_the_longest_take_is_refused_by_export(tmp_path, capsys):
    save_take(segment_capture(hid_capture(tmp_path)), tmp_path / "ok.footprints.json")
    doc = json.loads((tmp_path / "ok.footprints.json").read_text())
    last = doc["footprints"][-1]  # edited as text: the take's own checks of a two-day gap are not what is tested
    last["start"], last["end"] = last["start"] + MAX_TAKE_S, last["end"] + MAX_TAKE_S
    path = tmp_path / "long.footprints.json"
    path.write_text(json.dumps(doc))
    assert load_take(path).footprints[-1].end > MAX_TAKE_S
    before = files(tmp_path)
    for argv in (["export", str(path)], ["export", str(path), "--gltf", str(tmp_path / "t.gltf")]):
        assert main(argv) == 2
        refused(capsys, path.name)
        assert files(tmp_path) == before
    assert main(["export", str(tmp_path / "ok.footprints.json")]) == 0


def test_record_ends_and_saves_a_take_at_the_longest_take(tmp_path, capsys, monkeypatch):
    # The limit lowered to a walk's length: a take ends 0.4 s before 1.2 s of reports.
    monkeypatch.setattr(pipeline, "MAX_TAKE_S", 1.2)
    monkeypatch.setattr(pipeline, "RECORD_END_MARGIN_S", 0.4)
    tablet = FakeIntuos2(b"/dev/fakehidraw0")
    monkeypatch.setattr(device, "_backend", lambda platform=None: FakeHidapi(tablet))
    walk = simulate_walk(path="straight", steps=6, seed=11, pause=False, step_time_s=1.0)
    player, played = play_reports(tablet, walk.events, unplug=False)
    out = tmp_path / "t"
    result: list[int] = []
    recorder = threading.Thread(target=lambda: result.append(
        main(["record", "-o", str(out), "--no-window", "--duration", "60"])))  # --duration: a hang guard only
    recorder.start()
    recorder.join(timeout=60)
    assert result == [0], capsys.readouterr().err
    err = capsys.readouterr().err
    assert "the take reached the longest a take may be" in err and "Traceback" not in err, err
    take = load_take(out.with_suffix(".footprints.json"))
    assert 0.8 <= take.duration <= 1.2, take.duration
    capture = out.with_suffix(".hid")
    assert open_capture(capture).format.span(capture) <= 1.2  # within the limit: it replays
    assert main(["replay", str(capture), "-o", str(tmp_path / "again"), "--no-window"]) == 0
    assert len(load_take(tmp_path / "again.footprints.json").footprints) == len(take.footprints)
    played.wait(timeout=60)
    player.join(timeout=60)
