"""Footstep edits made in the window, through the files (issue 25 outcome 4, window and files together).

The window edits a real replayed take with synthetic mouse and key events; Ctrl+S (or the
take's end) saves ``TAKE.edits.json`` beside it by the take's ``OutputPlan``, and
``penwalk export`` of the capture applies that file to give the footprints the window
showed; the capture is never touched.  Edits made while a take runs (the engine on its
own thread beside the window) land in the take without stopping it.
"""

from __future__ import annotations

import asyncio
import json

import pytest

from penwalk.cli.main import main
from penwalk.run.fileio import OutputPlan
from penwalk.run.pipeline import TakeConfig, TakeSession, run_take
from penwalk.run.record import write_take_files
from penwalk.simulate.intuos import simulate_walk
from penwalk.sources import MemoryReplaySource
from penwalk.take.edits import Edit, load_edits
from penwalk.take.footprints import load_take
from penwalk.view.beside import run_take_beside_window
from penwalk.view.session import StaticSession
from penwalk.view.tone import CountingTone
from penwalk.view.window import PenwalkWindow

from pyglet.window import key, mouse  # isort: skip  # only after penwalk.view.window has configured pyglet (headless)


def handle(window):
    """Handle the window's queued events and draw a frame."""
    window.window.switch_to()
    window.window.dispatch_events()
    window.draw()


def move_by_mouse(window, fp, dx, dy):
    """Drag ``fp`` by (dx, dy) pixels with the mouse, as a user does."""
    x, y = (round(v) for v in window.layout().to_screen(fp.x_mm, fp.y_mm))
    window.dispatch_event("on_mouse_press", x, y, mouse.LEFT, 0)
    window.dispatch_event("on_mouse_drag", x + dx, y + dy, dx, dy, mouse.LEFT, 0)
    window.dispatch_event("on_mouse_release", x + dx, y + dy, mouse.LEFT, 0)
    handle(window)


def retime_by_mouse(window, fp, dx):
    """Drag ``fp``'s bar on the gait timeline by ``dx`` pixels."""
    timeline = window.scene.timeline
    row, axis = timeline.rows[fp.foot], timeline.axis(window.session.now)
    x, y = round(axis.x((fp.start + fp.end) / 2)), round(row.y + row.height / 2)
    window.dispatch_event("on_mouse_press", x, y, mouse.LEFT, 0)
    window.dispatch_event("on_mouse_drag", x + dx, y, dx, 0, mouse.LEFT, 0)
    window.dispatch_event("on_mouse_release", x + dx, y, mouse.LEFT, 0)
    handle(window)


def edit_in_window(window):
    """Move the second footprint, retime the third, delete the fourth, turn the sixth, add the closing step."""
    take = window.session.take
    move_by_mouse(window, take.footprints[1], 25, -15)
    retime_by_mouse(window, take.footprints[2], -4)
    window.edits.select(take.footprints[3])
    window.dispatch_event("on_key_press", key.DELETE, 0)
    handle(window)
    window.edits.select(take.footprints[5])
    window.dispatch_event("on_key_press", key.R, 0)
    window.dispatch_event("on_key_press", key.C, 0)
    handle(window)


def footsteps(path):
    return json.loads(path.read_text())["footsteps"]


def same_footsteps(a, b):
    """Keyframe footsteps equal within float tolerance (two routes to the same take)."""
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.keys() == y.keys()
        for k in x:
            assert x[k] == (pytest.approx(y[k], abs=1e-6) if isinstance(y[k], float) else y[k]), k


@pytest.fixture
def walk(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    simulate_walk(path="straight", steps=8, seed=3).write(tmp_path / "walk.hid")
    assert main(["replay", "walk.hid", "--no-window"]) == 0
    return tmp_path


def test_ctrl_s_saves_the_edits_beside_the_take_and_export_of_the_capture_applies_them(walk, capsys):
    capture = (walk / "walk.hid").read_bytes()
    session = StaticSession(load_take(walk / "walk.footprints.json"), save_path=str(walk / "walk.footprints.json"))
    window = PenwalkWindow(session, width=800, height=600, headless=True, tone=CountingTone())
    try:
        window.frame_take()
        handle(window)
        edit_in_window(window)
        assert [e.op for e in session.editor.edits] == ["move", "retime", "delete", "turn", "insert"]
        window.dispatch_event("on_key_press", key.S, key.MOD_CTRL)
        handle(window)
    finally:
        window.close()
    saved = load_edits(walk / "walk.edits.json")
    assert saved == session.editor.edits
    assert json.loads((walk / "walk.edits.json").read_text())["format"] == "penwalk.edits"
    saved_take = load_take(walk / "walk.footprints.json")
    assert saved_take.source["edits"] == {"file": "walk.edits.json", "applied": 5, "unmatched": 0}

    capsys.readouterr()
    assert main(["export", "walk.hid", "--keyframes", "from_capture.json"]) == 0
    assert "5 of 5 edits applied" in capsys.readouterr().err
    assert main(["export", "walk.footprints.json", "--keyframes", "from_window.json"]) == 0
    assert "edits applied" not in capsys.readouterr().err  # the saved take has them already
    assert main(["export", "walk.hid", "--keyframes", "plain.json", "--no-edits"]) == 0
    same_footsteps(footsteps(walk / "from_capture.json"), footsteps(walk / "from_window.json"))
    assert footsteps(walk / "from_capture.json") != footsteps(walk / "plain.json")
    assert (walk / "walk.hid").read_bytes() == capture  # bytes-ok: the input capture, untouched


def test_a_take_saves_its_edits_through_its_plan_and_never_replaces_edits_it_did_not_make(tmp_path):
    walk = simulate_walk(path="straight", steps=8, seed=3)
    stem = tmp_path / "walk"
    session = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, TakeConfig(output=stem), save=False))
    plan = OutputPlan(stem=stem)
    plan.add(f"{stem}.footprints.json", "-o")
    session.output_plan = plan
    window = PenwalkWindow(session, width=800, height=600, headless=True, tone=CountingTone())
    try:
        window.frame_take()
        handle(window)
        edit_in_window(window)
        assert session.save()  # Ctrl+S during the take: saved at once, by the plan's rules
        first = load_edits(f"{stem}.edits.json")
        window.dispatch_event("on_key_press", key.Z, key.MOD_CTRL)  # the closing step undone after the save
        handle(window)
    finally:
        window.close()
    with plan:  # the end of the take: its own earlier save is replaced
        write_take_files(session)
    assert [e.op for e in first] == ["move", "retime", "delete", "turn", "insert"]
    assert [e.op for e in load_edits(f"{stem}.edits.json")] == ["move", "retime", "delete", "turn"]
    assert load_take(f"{stem}.footprints.json").source["edits"]["applied"] == 4

    # Another take of that name, without --force: the file of edits made before is not replaced.
    other = TakeSession(walk.spec, TakeConfig(output=stem))
    other.output_plan = OutputPlan(stem=stem)
    asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, other.config, session=other, save=False))
    before = (tmp_path / "walk.edits.json").read_bytes()
    fp = other.take.footprints[0]
    reason = other.edit(Edit("delete", fp.foot, fp.start))
    assert reason is not None and "exists" in reason and "--force" in reason
    assert fp in other.take.footprints
    assert (tmp_path / "walk.edits.json").read_bytes() == before  # bytes-ok: a file left as it was


def test_an_edit_during_a_take_lands_in_it_and_the_take_goes_on(tmp_path):
    walk = simulate_walk(path="straight", steps=8, seed=3)
    plain = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, TakeConfig(), save=False)).take
    stem = tmp_path / "walk"
    config = TakeConfig(output=stem)
    session = TakeSession(walk.spec, config)
    moved = {}

    class EditingWindow(PenwalkWindow):
        """Moves the first footprint with the mouse as soon as it is shown, while the take runs."""

        def step(self) -> None:
            super().step()
            take = self.session.take
            if not moved and take.footprints and not self.closed:
                fp = take.footprints[0]
                moved["from"] = (fp.x_mm, fp.y_mm)
                moved["during"] = len(take.footprints) < len(plain.footprints)
                move_by_mouse(self, fp, 30, 0)
                moved["fp"] = fp

    done = run_take_beside_window(MemoryReplaySource(walk.events, speed=2.0), walk.spec, config, session=session,
                                  make_window=lambda s: EditingWindow(s, width=800, height=600, headless=True,
                                                                      tone=CountingTone()))
    assert moved["during"], "the edit was made while the take ran"
    fp = moved["fp"]
    assert fp.x_mm > moved["from"][0] and fp.y_mm == pytest.approx(moved["from"][1], abs=1e-3)
    assert len(done.take.footprints) == len(plain.footprints)  # the take went on: every later step came
    assert [e.op for e in load_edits(f"{stem}.edits.json")] == ["move"]
    assert load_take(f"{stem}.footprints.json").footprints[0].x_mm == pytest.approx(fp.x_mm)


def test_a_kept_window_stays_open_after_the_take_for_edits_until_esc(tmp_path):
    walk = simulate_walk(path="straight", steps=4, seed=3)
    config = TakeConfig(output=tmp_path / "walk")
    session = TakeSession(walk.spec, config)
    seen = {}

    class KeptWindow(PenwalkWindow):
        """Fixes a footstep once the take is over, then closes with Esc."""

        def take_ended(self) -> None:
            super().take_ended()
            seen["footprints"] = len(self.session.take.footprints)
            seen["banner"] = self.scene.hud.banner

        def step(self) -> None:
            super().step()
            if "footprints" in seen and "moved" not in seen and not self.closed:
                fp = self.session.take.footprints[-1]
                seen["moved"] = (fp, fp.x_mm)
                move_by_mouse(self, fp, 0, 20)
                self.dispatch_event("on_key_press", key.ESCAPE, 0)

    done = run_take_beside_window(MemoryReplaySource(walk.events), walk.spec, config, session=session,
                                  make_window=lambda s: KeptWindow(s, width=800, height=600, headless=True,
                                                                   tone=CountingTone()),
                                  save=False, hold=True)  # as the CLI runs it: the files once the window closed
    assert "take is over" in seen["banner"] and seen["footprints"] == len(done.take.footprints)
    fp, x = seen["moved"]
    assert fp.x_mm == pytest.approx(x, abs=1e-3) and [e.op for e in done.editor.edits] == ["move"]
    with OutputPlan(stem=config.output):  # what the CLI writes once the window closed
        write_take_files(done)
    assert load_take(tmp_path / "walk.footprints.json").footprints[-1].y_mm == pytest.approx(fp.y_mm)
    assert [e.op for e in load_edits(tmp_path / "walk.edits.json")] == ["move"]


def test_a_second_session_fixes_more_footsteps_after_the_edits_made_before(walk, capsys):
    # The first session: two edits saved beside the take.
    first = StaticSession(load_take(walk / "walk.footprints.json"), save_path=str(walk / "walk.footprints.json"))
    window = PenwalkWindow(first, width=800, height=600, headless=True, tone=CountingTone())
    try:
        window.frame_take()
        handle(window)
        move_by_mouse(window, first.take.footprints[1], 25, -15)
        window.edits.select(first.take.footprints[3])
        window.dispatch_event("on_key_press", key.DELETE, 0)
        handle(window)
        first.save()
    finally:
        window.close()
    assert [e.op for e in load_edits(walk / "walk.edits.json")] == ["move", "delete"]

    # The second: the capture replayed again (as `penwalk replay walk.hid --force --keep-window` runs it).
    from penwalk.sources import open_capture

    capture = open_capture(walk / "walk.hid")
    config = TakeConfig(output=walk / "walk")
    session = TakeSession(capture.spec, config)
    plan = OutputPlan(stem=config.output, force=True)
    plan.add(walk / "walk.footprints.json", "-o")
    session.output_plan = plan
    session.editor.load_base(walk / "walk.edits.json", lambda line: print(line))
    seen = {}

    class SecondWindow(PenwalkWindow):
        def step(self) -> None:
            super().step()
            editor = self.session.editor
            if not self.closed and "during" not in seen and editor.waiting and self.session.take.footprints:
                fp = self.session.take.footprints[0]
                seen["during"] = self.session.edit(Edit("delete", fp.foot, fp.start))

        def take_ended(self) -> None:
            super().take_ended()
            self.dispatch_event("on_key_press", key.C, 0)  # the closing step, after the edits made before
            self.dispatch_event("on_key_press", key.ESCAPE, 0)

    done = run_take_beside_window(capture.source(speed=4.0), capture.spec, config, session=session,
                                  make_window=lambda s: SecondWindow(s, width=800, height=600, headless=True,
                                                                     tone=CountingTone()),
                                  save=False, hold=True)
    assert "applies when the replay ends" in seen["during"]  # no window edit while the edits made before wait
    assert "2 of 2 edits applied" in capsys.readouterr().out
    assert [e.op for e in done.editor.edits] == ["move", "delete", "insert"]
    with plan:
        write_take_files(done)
    assert [e.op for e in load_edits(walk / "walk.edits.json")] == ["move", "delete", "insert"]
    assert main(["export", "walk.hid", "--keyframes", "from_capture.json"]) == 0
    assert main(["export", "walk.footprints.json", "--keyframes", "from_window.json"]) == 0
    same_footsteps(footsteps(walk / "from_capture.json"), footsteps(walk / "from_window.json"))


def test_backspace_after_an_insert_leaves_the_edits_file_true(tmp_path, capsys):
    """Backspace with nothing selected removes the closing step C inserted by a ``delete`` edit, so
    ``TAKE.edits.json`` says what the take holds and an export of the capture gives the window's footprints."""
    walk = simulate_walk(path="straight", steps=8, seed=3)
    walk.write(tmp_path / "walk.hid")
    stem = tmp_path / "walk"
    config = TakeConfig(output=stem)
    session = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, config, save=False))
    plain = [(f.foot, f.start) for f in session.take.footprints]
    window = PenwalkWindow(session, width=800, height=600, headless=True, tone=CountingTone())
    try:
        window.frame_take()
        handle(window)
        window.dispatch_event("on_key_press", key.C, 0)
        handle(window)
        closing = window.edits.selected
        assert closing is not None and closing is session.take.footprints[-1]
        window.edits.select(None)
        window.dispatch_event("on_key_press", key.BACKSPACE, 0)
        handle(window)
    finally:
        window.close()
    assert [(f.foot, f.start) for f in session.take.footprints] == plain  # the walked steps all stay
    assert [e.op for e in session.editor.edits] == ["insert", "delete"]
    with OutputPlan(stem=stem):
        write_take_files(session)
    assert [e.op for e in load_edits(tmp_path / "walk.edits.json")] == ["insert", "delete"]
    capsys.readouterr()
    assert main(["export", str(tmp_path / "walk.hid"), "--keyframes", str(tmp_path / "from_capture.json")]) == 0
    assert "2 of 2 edits applied" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "walk.footprints.json"), "--keyframes",
                 str(tmp_path / "from_window.json")]) == 0
    same_footsteps(footsteps(tmp_path / "from_capture.json"), footsteps(tmp_path / "from_window.json"))
    assert len(footsteps(tmp_path / "from_window.json")) == len(plain)
