"""`penwalk record` on a fake tablet: hidapi is faked, everything after the fd is real.

The fake Intuos2 (tests/fakehid.py) hands the recorder one end of a SOCK_SEQPACKET
socketpair; a thread plays a simulated two-pen walk into the other end in real time
(four times faster), then unplugs the tablet.  The native reader thread, the capture
tee, the asyncio consumer, the segmenter and the take files are the real code.
"""

import json
import threading
import time

import pytest
from fakehid import FakeHidapi, FakeIntuos2

from penwalk import device
from penwalk.cli.main import main
from penwalk.footprints import load_take
from penwalk.simulate import simulate_walk

SPEEDUP = 4.0


def _player(tablet: FakeIntuos2, events, done: threading.Event, *, unplug: bool = True, wait_for_fd: bool = True):
    def play():
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:  # wait until the recorder reads (its fd, or its hid handle)
            if (tablet._sockets if wait_for_fd else tablet.mode == 2 and tablet._handles):
                break
            time.sleep(0.005)
        time.sleep(0.05)
        start = time.monotonic()
        for t_ns, report in events:
            delay = start + t_ns / 1e9 / SPEEDUP - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            tablet.emit(report)
        time.sleep(0.1)
        if unplug:
            tablet.unplug()
        done.set()

    thread = threading.Thread(target=play, daemon=True)
    thread.start()
    return thread


@pytest.fixture
def fake_tablet(monkeypatch):
    tablet = FakeIntuos2(b"/dev/fakehidraw0")
    backend = FakeHidapi(tablet)
    monkeypatch.setattr(device, "_backend", lambda platform=None: backend)
    return tablet


@pytest.mark.parametrize("path", ["native", "hidapi"])
def test_record_until_unplug_saves_everything_and_replays_identically(fake_tablet, tmp_path, capsys, path):
    walk = simulate_walk(path="straight", steps=4, seed=11, pause=False, step_time_s=1.0)
    done = threading.Event()
    player = _player(fake_tablet, walk.events, done, wait_for_fd=path == "native")
    out = tmp_path / "take"
    status = main(["record", "-o", str(out), "--no-window", *(["--hidapi"] if path == "hidapi" else [])])
    player.join()
    err = capsys.readouterr().err
    assert status == 1  # the tablet went away: a failure, but the take is saved
    assert "device was lost" in err and "everything recorded so far is saved" in err
    assert fake_tablet.set_features[0] == b"\x02\x02"  # the mode switch happened
    take = load_take(out.with_suffix(".footprints.json"))
    assert [f.foot for f in take.footprints] == [f["foot"] for f in walk.truth["footprints"]]
    for fp, want in zip(take.footprints, walk.truth["footprints"], strict=True):
        assert abs(fp.x_mm - want["median_x_mm"]) < 1.0 and abs(fp.y_mm - want["median_y_mm"]) < 1.0
    # The capture holds every report, with the real descriptor, and replays to the same take.
    hid = out.with_suffix(".hid").read_text()
    assert hid.count("\nE: ") == len(walk.events)
    assert "R: 154 05 01 09 02" in hid and "N: Tablet XD-0912-U" in hid and "I: 3 056a 0043" in hid
    assert main(["replay", str(out.with_suffix(".hid")), "-o", str(tmp_path / "again"), "--no-window"]) == 0
    again = json.loads((tmp_path / "again.footprints.json").read_text())["footprints"]
    assert again == json.loads(out.with_suffix(".footprints.json").read_text())["footprints"]


def test_record_duration_stops_cleanly(fake_tablet, tmp_path, capsys):
    walk = simulate_walk(path="straight", steps=2, seed=3, pause=False)
    done = threading.Event()
    _player(fake_tablet, walk.events[:50], done, unplug=False)
    out = tmp_path / "short"
    assert main(["record", "-o", str(out), "--no-window", "--duration", "0.6"]) == 0
    assert out.with_suffix(".hid").exists() and out.with_suffix(".footprints.json").exists()
    assert "device was lost" not in capsys.readouterr().err


def test_record_without_a_tablet_says_so(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(device, "_backend", lambda platform=None: FakeHidapi())
    monkeypatch.setattr("penwalk.cli._evdevcli.list_evdev_devices", lambda: [])  # nor an evdev pen / touch node
    assert main(["record", "-o", str(tmp_path / "t"), "--no-window"]) == 1
    err = capsys.readouterr().err
    assert "penwalk: error:" in err and "hint:" in err
    assert not (tmp_path / "t.hid").exists()


def test_record_rejects_bad_options(fake_tablet, tmp_path, capsys):
    assert main(["record", "-o", str(tmp_path / "t"), "--no-window", "--duration", "-1"]) == 2
    assert "--duration" in capsys.readouterr().err
    assert main(["record", "-o", str(tmp_path / "t"), "--no-window", "--press-on", "0.01",
                 "--press-off", "0.5"]) == 2
    assert "--press-off" in capsys.readouterr().err
