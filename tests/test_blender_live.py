"""The live link in real Blender: ``penwalk replay --blender`` streams a walk into a headless bpy running the listener.

Blender runs ``engine/blender_addon/headless.py`` (the add-on zip installed, its Connect
panel's listener started) in the Blender venv's Python.  ``bpy`` as a module runs no event
loop, so that script calls the timer the panel registers (``live.tick``) as Blender's loop
would: again after the interval it returns.  penwalk runs as a separate process, as a user
runs it.  The take's files are compared with a replay without ``--blender``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from polling import wait_until
from test_blender_addon import BLENDER_PYTHON, require_blender

from penwalk.blender_addon.bundle import build_zip
from penwalk.cli.main import main as cli_main
from penwalk.formats import livelink as wire
from penwalk.run.blender_link import link_for_session
from penwalk.run.pipeline import TakeConfig, TakeSession
from penwalk.tablets import tablet_by_model
from penwalk.take.footprints import Footprint

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
DRIVER = ROOT / "engine" / "blender_addon" / "headless.py"
TAKE_FILES = (".footprints.json", ".hid", ".keyframes.json", ".glb", ".ms")
START_S = 120.0  # bpy's start and the add-on's install, on a busy machine


class Blender:
    """A headless Blender listening for penwalk (``headless.py``), driven through files in its run folder."""

    def __init__(self, d: Path, *extra: str) -> None:
        self.run = d / "run"
        self.run.mkdir(parents=True)
        build_zip(d / "penwalk_blender.zip")
        env = {**os.environ, "HOME": str(d / "home")}
        self.proc = subprocess.Popen([str(BLENDER_PYTHON), str(DRIVER), "--zip", str(d / "penwalk_blender.zip"),
                                      "--dir", str(self.run), *extra], env=env, cwd=d,  # fmt: skip
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        wait_until(lambda: (self.run / "address").exists() or self.proc.poll() is not None,
                   "Blender to listen", timeout_s=START_S, poll_s=0.05)
        assert self.proc.poll() is None, self.failure()
        self.address = (self.run / "address").read_text()

    def failure(self) -> str:
        error = self.run / "error"
        return error.read_text() if error.exists() else (self.proc.stdout.read() if self.proc.stdout else "")

    def progress(self) -> dict:
        path = self.run / "progress.json"
        return json.loads(path.read_text()) if path.exists() else {"takes": {}, "notes": []}

    def wait_take(self, name: str, state: str) -> dict:
        """Wait until the take's collection is in ``state``; its progress entry."""
        wait_until(lambda: self.progress()["takes"].get(f"penwalk {name}", {}).get("state") == state
                   or self.proc.poll() is not None, f"take {name} {state} in Blender", timeout_s=60, poll_s=0.02)
        assert self.proc.poll() is None, self.failure()
        return self.progress()["takes"][f"penwalk {name}"]

    def dump(self, imports: list[Path]) -> dict:
        out = self.run / "dump-out.json"
        (self.run / "dump.json.tmp").write_text(json.dumps({"out": str(out), "import": [str(p) for p in imports]}))
        os.replace(self.run / "dump.json.tmp", self.run / "dump.json")
        wait_until(lambda: out.exists() or self.proc.poll() is not None, "Blender's dump", timeout_s=60, poll_s=0.02)
        assert self.proc.poll() is None, self.failure()
        data = json.loads(out.read_text())
        out.unlink()
        return data

    def stop(self) -> None:
        if self.proc.poll() is None:
            (self.run / "stop").touch()
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc.stdout:
            self.proc.stdout.close()


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    """A short simulated walk and its take replayed without --blender (the reference files)."""
    d = tmp_path_factory.mktemp("walk")
    assert cli_main(["simulate", "-o", str(d / "walk.hid"), "--steps", "6", "--no-pause"]) == 0
    (d / "ref").mkdir()
    assert cli_main(["replay", str(d / "walk.hid"), "-o", str(d / "ref" / "walk"), "--no-window"]) == 0
    return d


@pytest.fixture(scope="module")
def blender(tmp_path_factory):
    require_blender()
    b = Blender(tmp_path_factory.mktemp("blender"))
    yield b
    b.stop()


def replay(walk: Path, folder: str, option: str, *extra: str, take: str = "walk") -> subprocess.CompletedProcess:
    """``penwalk replay walk.hid -o FOLDER/TAKE --blender OPTION`` as its own process (recorded speed)."""
    (walk / folder).mkdir()
    return subprocess.run([sys.executable, "-m", "penwalk", "replay", str(walk / "walk.hid"), "-o",
                           str(walk / folder / take), "--no-window", "--blender", option, *extra],
                          capture_output=True, text=True, timeout=300)  # fmt: skip


def assert_same_take(walk: Path, folder: str) -> None:
    """The take's files are the reference's: the link changes nothing (the keyframes name their folder)."""
    for suffix in TAKE_FILES:
        mine, ref = (walk / folder / f"walk{suffix}").read_bytes(), (walk / "ref" / f"walk{suffix}").read_bytes()
        if suffix == ".keyframes.json":
            mine_json, ref_json = json.loads(mine), json.loads(ref)
            assert mine_json.pop("source") == {"take": f"{walk / folder / 'walk'}"}
            assert ref_json.pop("source") == {"take": f"{walk / 'ref' / 'walk'}"}
            assert mine_json == ref_json  # bytes-ok: one code path on one machine, every value as written
        else:
            assert mine == ref, suffix  # bytes-ok: one code path on one machine; the link changes no byte


def flood(address: wire.Address, stop: threading.Event) -> int:
    """Hostile clients without the token: junk, oversized frames, wrong versions, many connections; how many ran."""
    n = 0
    attacks = [b"GET / HTTP/1.1\r\n\r\n", struct.pack(">I", wire.MAX_MESSAGE_BYTES * 4),
               struct.pack(">I", 22) + b'{"v":9,"type":"hello"}',
               wire.encode({"type": "hello", "token": "x" * 24, "take": "evil", "fps": 30, "start_frame": 1,
                            "params": {}}) * 500, b""]  # fmt: skip
    while not stop.is_set():
        with contextlib.suppress(OSError), socket.create_connection((address.host, address.port), timeout=2) as s:
            s.sendall(attacks[n % len(attacks)])
        n += 1
    return n


def assert_scene_is_the_import(live: dict, imported: dict, footprints: list[dict]) -> None:
    """The live take's collection (Blender's dump) is the import's: keys, recorded properties, a marker a footprint."""
    assert live["live"] == "ended" and live["rig"] and imported["rig"]
    # the keys: every F-curve of the three empties, point for point, handles and all
    assert set(live["tracks"]) == {"left_foot", "right_foot", "pelvis"}
    for name, curves in imported["tracks"].items():
        assert [c[:2] for c in live["tracks"][name]] == [c[:2] for c in curves], name
        assert curves and all(c[2] for c in curves)
        for mine, theirs in zip(live["tracks"][name], curves, strict=True):
            assert len(mine[2]) == len(theirs[2]), (name, mine[:2])
            for a, b in zip(mine[2], theirs[2], strict=True):
                assert a[3:] == b[3:]  # interpolation and handle types
                for pa, pb in zip(a[:3], b[:3], strict=True):
                    assert pa == pytest.approx(pb, abs=1e-6)  # Blender stores float32 either way
    assert set(live["props"]) == set(imported["props"]) == {"penwalk_params", "penwalk_pauses", "penwalk_footsteps"}
    for key, value in imported["props"].items():
        assert json.loads(live["props"][key]) == json.loads(value), key  # the same values through JSON both ways
    assert live["unreachable"] == imported["unreachable"]
    assert_markers_on(live["markers"], footprints)


def assert_markers_on(markers: list, footprints: list[dict]) -> None:
    """A marker per footprint, by index, on its world pose."""
    assert [m[:2] for m in markers] == [[f["index"], f["foot"]] for f in footprints]
    for m, f in zip(markers, footprints, strict=True):
        assert m[2][:2] == pytest.approx([f["world"]["x"], f["world"]["y"]], abs=1e-4)


def test_a_replay_streams_the_walk_and_the_scene_equals_the_import(walk, blender):
    address = wire.parse_address(blender.address)
    stop = threading.Event()
    counted: list[int] = []
    flooder = threading.Thread(target=lambda: counted.append(flood(address, stop)))
    flooder.start()
    try:
        run = replay(walk, "live", blender.address)
    finally:
        stop.set()
        flooder.join()
    assert run.returncode == 0, run.stderr
    assert run.stderr.count("linked to Blender") == 1 and "lost" not in run.stderr, run.stderr
    assert_same_take(walk, "live")
    assert counted[0] > 5  # the flood ran during the take
    progress = blender.wait_take("walk", "ended")
    take = json.loads((walk / "live" / "walk.footprints.json").read_text())
    assert progress["markers"] == len(take["footprints"]) == 6
    scene = blender.dump([walk / "live" / "walk.keyframes.json"])
    live = scene["penwalk walk"]
    imported = next(v for k, v in scene.items() if k.startswith("penwalk walk.") and v.get("live") is None)
    assert_scene_is_the_import(live, imported, take["footprints"])
    notes = " ".join(blender.progress()["notes"])
    assert "refused" in notes  # the flood was turned away, and said so in the panel


def test_a_wrong_token_is_refused_and_the_take_goes_on(walk, blender):
    address = wire.parse_address(blender.address)
    wrong = wire.Address(address.host, address.port, "W" * 24)
    before = blender.progress()["takes"]
    run = replay(walk, "wrong", str(wrong))
    assert run.returncode == 0, run.stderr
    assert run.stderr.count("Blender refused the link (wrong token)") == 1, run.stderr
    assert_same_take(walk, "wrong")
    assert blender.progress()["takes"] == before  # nothing was added to the scene


def test_an_undo_in_penwalk_removes_the_marker_in_blender(blender):
    session = TakeSession(tablet_by_model("XD-0912-U"), TakeConfig(output="undo"))
    link = link_for_session(session, blender.address)
    for i in range(3):
        fp = Footprint(0, "left" if i % 2 == 0 else "right", 0.5 * i, 0.5 * i + 0.6, 150 + (4 if i % 2 else -4),
                       200 - 14 * i, 0.0, serial=1)  # fmt: skip
        session.take.add(fp)
        session.dispatch_event("on_footprint", fp)
    wait_until(lambda: blender.progress()["takes"].get("penwalk undo", {}).get("markers") == 3,
               "three markers in Blender", timeout_s=60, poll_s=0.02)
    session.undo()
    wait_until(lambda: blender.progress()["takes"]["penwalk undo"]["markers"] == 2, "the undone marker gone",
               timeout_s=60, poll_s=0.02)
    link.finish(session.take)
    link.close()
    blender.wait_take("undo", "ended")
    scene = blender.dump([])
    assert [m[0] for m in scene["penwalk undo"]["markers"]] == [0, 1]


def test_edits_during_the_take_reach_blender_and_its_end_equals_the_import(blender, tmp_path):
    """Edits in the window while the take runs (a delete and an insert that renumber it, a move, an undo)
    reach Blender's markers as they are made; at the end the scene equals importing the edited take's files."""
    from penwalk.take.edits import Edit

    session = TakeSession(tablet_by_model("XD-0912-U"), TakeConfig(output=str(tmp_path / "edited")))
    link = link_for_session(session, blender.address)
    for i in range(6):
        fp = Footprint(0, "left" if i % 2 == 0 else "right", 0.5 * i, 0.5 * i + 0.6, 150 + (4 if i % 2 else -4),
                       200 - 14 * i, 0.0, serial=1 if i % 2 == 0 else 2)  # fmt: skip
        session.take.add(fp)
        session.dispatch_event("on_footprint", fp)

    def in_step(what: str) -> None:
        wait_markers(blender, "edited", session, what)

    in_step("six markers")
    assert session.edit(Edit("delete", "right", 0.5)) is None  # what the window's Delete key sends
    in_step("the delete, the later markers renumbered")
    assert session.edit(Edit("insert", "right", 0.6, {"end": 0.9, "x_mm": 156.0, "y_mm": 190.0,
                                                       "heading_deg": 4.0})) is None  # fmt: skip
    in_step("the insert in the middle")
    assert session.edit(Edit("move", "left", 2.0, {"x_mm": 140.0, "y_mm": 150.0})) is None
    assert session.edit(Edit("turn", "right", 1.5, {"heading_deg": 20.0})) is None
    assert session.undo_edit()  # the turn taken back
    in_step("the move and the undone turn")
    take = end_and_import(blender, link, session, tmp_path / "edited")
    assert [f["start"] for f in take["footprints"]] == [0.0, 0.6, 1.0, 1.5, 2.0, 2.5]


def test_an_edit_in_the_window_during_a_browser_take_reaches_blender(blender, tmp_path):
    """A browser take in Chromium streamed to Blender; the window deletes a step (its Delete key) and
    inserts the closing step while the take runs: Blender's markers follow; its end equals importing the files."""
    import asyncio

    from test_web_edits import STEPS, _in_process_take, window_deletes
    from webpage import require_browser

    from penwalk.run.pipeline import run_take
    from penwalk.take.stance import closing_step
    from penwalk.view.editing import insert_edit
    from penwalk.web.browserwalk import open_page, plan_walk, walk_in_browser

    require_browser()

    def blender_shows(what: str) -> None:
        wait_markers(blender, "take", session, what)

    sock, server, source, session, config, spec = _in_process_take()
    link = link_for_session(session, blender.address)

    async def main() -> None:
        from playwright.async_api import async_playwright

        session.bind_engine_loop(asyncio.get_running_loop())
        take = asyncio.create_task(run_take(source, spec, config, session=session, save=False))
        await source.serving.wait()
        try:
            async with async_playwright() as p:
                browser, page, cdp = await open_page(p, server.url)
                try:
                    await walk_in_browser(page, cdp, plan_walk(STEPS, v0=0.85, step_v=0.12))
                    await asyncio.to_thread(blender_shows, "the walk's markers")
                    assert await asyncio.to_thread(window_deletes, session, session.take.footprints[1]) == STEPS - 1
                    closing = closing_step(session.take)  # what the window's C key inserts
                    assert closing is not None
                    assert await asyncio.to_thread(session.edit, insert_edit(closing)) is None
                    await asyncio.to_thread(blender_shows, "the delete and the insert, renumbered")
                finally:
                    await browser.close()
        finally:
            source.request_stop()
            await take

    try:
        asyncio.run(main())
    finally:
        sock.close()
    take = end_and_import(blender, link, session, tmp_path / "take")
    assert len(take["footprints"]) == STEPS and take["source"]["edits"]["applied"] == 2


def end_and_import(blender: Blender, link, session, stem: Path) -> dict:
    """End the linked take as the CLI does (its files first, then the link's end); check the scene is the import.

    Returns the take's footprints JSON.
    """
    from penwalk.run.record import save_checked_take

    save_checked_take(session.take, f"{stem}.footprints.json")
    assert cli_main(["export", f"{stem}.footprints.json", "--keyframes", f"{stem}.keyframes.json"]) == 0
    link.finish(session.take)
    link.close()
    blender.wait_take(stem.name, "ended")
    scene = blender.dump([Path(f"{stem}.keyframes.json")])
    imported = next(v for k, v in scene.items() if k.startswith(f"penwalk {stem.name}.") and v.get("live") is None)
    take = json.loads(Path(f"{stem}.footprints.json").read_text())
    assert_scene_is_the_import(scene[f"penwalk {stem.name}"], imported, take["footprints"])
    return take


def wait_markers(blender: Blender, name: str, session, what: str) -> None:
    """Wait until the live take's markers stand on the session's footprints, by index."""
    want = [f.to_json() for f in session.take.footprints]
    wait_until(lambda: _markers_match(blender.dump([]).get(f"penwalk {name}", {}).get("markers"), want), what,
               timeout_s=60, poll_s=0.1)


def _markers_match(markers: list | None, footprints: list[dict]) -> bool:
    try:
        assert_markers_on(markers or [], footprints)
    except AssertionError:
        return False
    return True


def test_a_killed_blender_leaves_the_take_as_it_would_be(walk, tmp_path):
    require_blender()
    b = Blender(tmp_path / "killed")
    try:
        (walk / "killed").mkdir()
        proc = subprocess.Popen([sys.executable, "-m", "penwalk", "replay", str(walk / "walk.hid"), "-o",
                                 str(walk / "killed" / "walk"), "--no-window", "--blender", b.address],
                                stderr=subprocess.PIPE, text=True)  # fmt: skip
        wait_until(lambda: b.progress()["takes"].get("penwalk walk", {}).get("markers", 0) >= 1,
                   "the first marker in Blender", timeout_s=60, poll_s=0.01)
        b.proc.kill()
        b.proc.wait()
        _, stderr = proc.communicate(timeout=300)
    finally:
        b.stop()
    assert proc.returncode == 0, stderr
    assert stderr.count("the Blender link was lost") == 1, stderr
    assert "files are unaffected" in stderr
    assert_same_take(walk, "killed")


def test_the_bench_row_times_every_footprint():
    """``penwalk bench``'s blender_live row: one latency per committed footprint (figures are the bench's)."""
    require_blender()
    from penwalk.benchmarks import BENCHMARKS
    from penwalk.benchmarks.blender_live import measure

    assert "penwalk.benchmarks.blender_live" in BENCHMARKS
    latencies = measure(BLENDER_PYTHON, 5)
    assert len(latencies) == 5 and all(t > 0 for t in latencies)


def test_your_own_armature_walks_the_live_take(walk, tmp_path):
    """Drive Armature on the live take as it appears (before any key): the armature walks as keys arrive,
    its ankles over the footprints at foot-flat, as when it drives an imported take (tests/test_blender_addon.py)."""
    require_blender()
    b = Blender(tmp_path / "drive", "--setup", str(ROOT / "tests" / "blender" / "live_drive.py"))
    try:
        # the take made for the armature's legs (tests/blender/check_drive.py's Mixamo: 0.81 m, hips 0.18 m)
        run = replay(walk, "drive", b.address, "--leg-length", "0.81", "--hip-width", "0.18", take="hero")
        assert run.returncode == 0, run.stderr
        b.wait_take("hero", "ended")
        report = b.dump([])["setup"]
    finally:
        b.stop()
    assert report["drive"] == ["FINISHED"] and report["warning"] == ""
    assert report["state_when_driven"] == "linked" and report["markers_when_driven"] == 0
    assert len(report["feet"]) == 6
    for foot, marker, ankle in report["feet"]:
        assert math.dist(ankle, (marker[0], marker[1], report["ankle_height_m"])) < 0.01, (foot, marker, ankle)
