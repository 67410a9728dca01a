"""Footstep editing in the window under pyglet's headless EGL (issue 25 outcome 4, the window).

Each operation is made with synthetic mouse and key events dispatched to the window's
handlers, as a user makes it; each is checked in the take, in the list of edits the
window keeps for ``TAKE.edits.json`` and in the pixels of the frame drawn after it.
Expected positions come from the window's ``Layout`` and the timeline's rows, colours
from ``penwalk.view.palette``.
"""

from __future__ import annotations

import math

import pytest
from test_view_render import draw  # the frame read back, as the window's render tests read it

from penwalk.take.footprints import Footprint
from penwalk.view import palette
from penwalk.view.editing import pointed_heading
from penwalk.view.footshape import sole_length_px
from penwalk.view.layout import heading_vector
from penwalk.view.session import StaticSession
from penwalk.view.tone import CountingTone
from penwalk.view.window import PenwalkWindow

from pyglet.window import key, mouse  # isort: skip  # only after penwalk.view.window has configured pyglet (headless)

W, H = 800, 600
STEPS = [("left", 140.0, 150.0), ("right", 150.0, 130.0), ("left", 140.0, 110.0)]


def close_to(a, b, tol=12):
    return all(abs(int(p) - int(q)) <= tol for p, q in zip(a[:3], b[:3], strict=True))


@pytest.fixture
def win():
    session = StaticSession()
    for i, (foot, x, y) in enumerate(STEPS):
        session.add_footprint(Footprint(i, foot, 0.6 * i, 0.6 * i + 0.7, x, y, 0.0, serial=1 if foot == "left" else 2))
    window = PenwalkWindow(session, width=W, height=H, headless=True, tone=CountingTone())
    window.frame_take()
    draw(window)
    yield window
    window.close()


def centre(win, fp):
    return win.layout().to_screen(fp.x_mm, fp.y_mm)


def toe(win, x_mm, y_mm, heading_deg):
    """A pixel well inside the sole toward its toes (a third of its length from the centre)."""
    cx, cy = win.layout().to_screen(x_mm, y_mm)
    ux, uy = heading_vector(heading_deg)
    reach = sole_length_px(win.session.take.scale, win.layout().px_per_mm) / 3
    return cx + ux * reach, cy + uy * reach


def drag(win, x0, y0, x1, y1):
    """Press at (x0, y0), drag in two moves to (x1, y1), release there."""
    x0, y0, x1, y1 = (round(v) for v in (x0, y0, x1, y1))
    win.dispatch_event("on_mouse_press", x0, y0, mouse.LEFT, 0)
    mx, my = (x0 + x1) // 2, (y0 + y1) // 2
    win.dispatch_event("on_mouse_drag", mx, my, mx - x0, my - y0, mouse.LEFT, 0)
    win.dispatch_event("on_mouse_drag", x1, y1, x1 - mx, y1 - my, mouse.LEFT, 0)
    win.dispatch_event("on_mouse_release", x1, y1, mouse.LEFT, 0)


def press_key(win, symbol, modifiers=0):
    win.dispatch_event("on_key_press", symbol, modifiers)
    return draw(win)


def ops(win):
    return [(e.op, e.foot, e.start, dict(e.values)) for e in win.session.editor.edits]


def test_a_click_selects_a_footprint_ringed_and_its_bar_outlined(win):
    fp = win.session.take.footprints[1]
    cx, cy = centre(win, fp)
    ring = 0.62 * sole_length_px(win.session.take.scale, win.layout().px_per_mm)
    before = draw(win)
    assert not close_to(before(cx - ring, cy), palette.SELECTED)
    win.dispatch_event("on_mouse_press", round(cx), round(cy), mouse.LEFT, 0)
    win.dispatch_event("on_mouse_release", round(cx), round(cy), mouse.LEFT, 0)
    frame = draw(win)
    assert win.edits.selected is fp and ops(win) == []  # a click changes nothing
    assert any(close_to(frame(cx - ring + d, cy), palette.SELECTED) for d in (-1, 0, 1))  # the ring's left side
    row = win.scene.timeline.rows["right"]
    axis = win.scene.timeline.axis(win.session.now)
    assert any(close_to(frame(axis.x((fp.start + fp.end) / 2), row.top + d), palette.SELECTED) for d in (0, 1, 2))
    assert "step 2 selected" in win.scene.hud.status_text
    # A press on the free floor drops the selection (and pans, as before).
    win.dispatch_event("on_mouse_press", 120, 500, mouse.LEFT, 0)
    draw(win)
    assert win.edits.selected is None


def test_dragging_a_footprint_moves_it_by_one_move_edit_and_undo_redo_bring_it_back_and_again(win):
    fp = win.session.take.footprints[1]
    cx, cy = centre(win, fp)
    drag(win, cx, cy, cx + 60, cy - 40)
    frame = draw(win)
    lay = win.layout()
    # The footprint follows the pointer: its centre moves by the pixels the pointer moved.
    x_mm, y_mm = lay.to_tablet(cx + round(cx + 60) - round(cx), cy + round(cy - 40) - round(cy))
    assert (fp.x_mm, fp.y_mm) == pytest.approx((x_mm, y_mm), abs=1e-3)
    assert ops(win) == [("move", "right", 0.6, {"x_mm": pytest.approx(x_mm, abs=1e-3),
                                                  "y_mm": pytest.approx(y_mm, abs=1e-3)})]
    assert close_to(frame(*toe(win, fp.x_mm, fp.y_mm, 180.0)), palette.RIGHT)  # its heel (the handle's arm is up)
    win.edits.select(None)
    frame = draw(win)
    assert close_to(frame(cx, cy), palette.PAPER, tol=40)  # gone from where it was (grid lines aside)

    frame = press_key(win, key.Z, key.MOD_CTRL)
    assert (fp.x_mm, fp.y_mm) == (150.0, 130.0) and ops(win) == []
    assert close_to(frame(cx, cy), palette.RIGHT)
    frame = press_key(win, key.Z, key.MOD_CTRL | key.MOD_SHIFT)
    assert (fp.x_mm, fp.y_mm) == pytest.approx((x_mm, y_mm), abs=1e-3) and len(ops(win)) == 1
    assert close_to(frame(*toe(win, fp.x_mm, fp.y_mm, 180.0)), palette.RIGHT)
    press_key(win, key.Z, key.MOD_CTRL)
    press_key(win, key.Y, key.MOD_CTRL)  # Ctrl+Y redoes too
    assert len(ops(win)) == 1
    assert "nothing to redo" in (press_key(win, key.Y, key.MOD_CTRL) and win.edits.message)


def test_the_handle_and_r_turn_a_footprint(win):
    fp = win.session.take.footprints[1]
    cx, cy = centre(win, fp)
    win.dispatch_event("on_mouse_press", round(cx), round(cy), mouse.LEFT, 0)
    win.dispatch_event("on_mouse_release", round(cx), round(cy), mouse.LEFT, 0)
    draw(win)
    hx, hy = win.edits.handle_at(fp)
    assert hy > cy and hx == pytest.approx(cx)  # heading 0: the handle above the toes
    drag(win, hx, hy, cx - 80, cy)  # to the left: toes turned 90 degrees counterclockwise
    draw(win)  # the events are handled here
    win.edits.select(None)
    frame = draw(win)
    assert fp.heading_deg == pytest.approx(pointed_heading(round(cx) - 80 - cx, round(cy) - cy), abs=1e-3)
    assert fp.heading_deg == pytest.approx(90.0, abs=1.0)
    assert ops(win)[0][0] == "turn"
    assert close_to(frame(*toe(win, fp.x_mm, fp.y_mm, 90.0)), palette.RIGHT)
    assert not close_to(frame(*toe(win, fp.x_mm, fp.y_mm, 0.0)), palette.RIGHT)

    win.edits.select(fp)
    press_key(win, key.R, key.MOD_SHIFT)  # 15 degrees clockwise
    assert fp.heading_deg == pytest.approx(pointed_heading(round(cx) - 80 - cx, round(cy) - cy) - 15.0, abs=1e-3)
    press_key(win, key.R)
    press_key(win, key.R)
    assert len(ops(win)) == 4
    press_key(win, key.Z, key.MOD_CTRL)
    press_key(win, key.Z, key.MOD_CTRL)
    press_key(win, key.Z, key.MOD_CTRL)
    press_key(win, key.Z, key.MOD_CTRL)
    win.edits.select(None)
    frame = draw(win)
    assert fp.heading_deg == 0.0
    assert close_to(frame(*toe(win, fp.x_mm, fp.y_mm, 0.0)), palette.RIGHT)


def test_delete_removes_the_selected_footprint_and_undo_puts_it_back(win):
    take = win.session.take
    fp = take.footprints[1]
    cx, cy = centre(win, fp)
    win.edits.select(fp)
    frame = press_key(win, key.DELETE)
    assert fp not in take.footprints and [f.index for f in take.footprints] == [0, 1]
    assert ops(win) == [("delete", "right", 0.6, {})]
    assert win.edits.selected is None
    assert not close_to(frame(cx, cy), palette.RIGHT)
    assert win.scene.marks.number_of(take.footprints[1]) == 2  # the later step renumbered
    frame = press_key(win, key.Z, key.MOD_CTRL)
    assert take.footprints[1] is fp and ops(win) == []
    assert close_to(frame(cx, cy), palette.RIGHT)
    assert [win.scene.marks.number_of(f) for f in take.footprints] == [1, 2, 3]
    # Backspace deletes a selection too; with nothing selected it still removes the last footprint.
    win.edits.select(take.footprints[0])
    press_key(win, key.BACKSPACE)
    assert len(take.footprints) == 2 and ops(win)[0][0] == "delete"
    press_key(win, key.BACKSPACE)
    assert len(take.footprints) == 1 and win.session.calls[-1] == "undo"


def test_c_inserts_the_closing_step_and_a_double_click_inserts_a_step_at_the_pointer(win):
    take = win.session.take
    frame = press_key(win, key.C)
    closing = take.footprints[-1]
    assert closing.foot == "right" and closing.synthetic is False  # an edit's footprint, not --close-stance's
    op, foot, start, values = ops(win)[0]
    assert (op, foot, start) == ("insert", "right", pytest.approx(closing.start))
    assert closing.y_mm == pytest.approx(110.0) and closing.x_mm > 140.0  # beside the last left footprint
    assert win.edits.selected is closing
    win.edits.select(None)
    frame = draw(win)
    assert close_to(frame(*centre(win, closing)), palette.RIGHT)
    assert "together already" in (press_key(win, key.C) and win.edits.message)

    lay = win.layout()
    px, py = lay.to_screen(170.0, 140.0)
    for _ in range(2):
        win.dispatch_event("on_mouse_press", round(px), round(py), mouse.LEFT, 0)
        win.dispatch_event("on_mouse_release", round(px), round(py), mouse.LEFT, 0)
    frame = draw(win)
    added = win.edits.selected
    assert added is not None and added in take.footprints and len(ops(win)) == 2
    assert (added.x_mm, added.y_mm) == pytest.approx(lay.to_tablet(round(px), round(py)), abs=1e-3)
    assert added.foot == "left" and added.start > closing.start  # the other foot's next step
    win.edits.select(None)
    assert close_to(draw(win)(round(px), round(py)), palette.LEFT)
    press_key(win, key.Z, key.MOD_CTRL)
    assert added not in take.footprints and len(ops(win)) == 1


def test_dragging_a_bar_on_the_timeline_retimes_its_footprint(win):
    take = win.session.take
    fp = take.footprints[0]
    timeline = win.scene.timeline
    row = timeline.rows["left"]
    axis = timeline.axis(win.session.now)
    bx, by = axis.x((fp.start + fp.end) / 2), row.y + row.height / 2
    dx = round(axis.width * 0.2 / axis.span_s)  # 0.2 s later
    drag(win, bx, by, bx + dx, by)
    frame = draw(win)
    dt = axis.seconds(round(bx + dx) - round(bx))
    assert fp.start == pytest.approx(dt, abs=1e-6) and fp.end == pytest.approx(0.7 + dt, abs=1e-6)
    assert ops(win) == [("retime", "left", 0.0, {"new_start": pytest.approx(dt, abs=1e-6),
                                                   "new_end": pytest.approx(0.7 + dt, abs=1e-6)})]
    assert win.edits.selected is fp
    win.edits.select(None)
    frame = draw(win)
    y = row.y + row.height / 2
    assert not close_to(frame(axis.x(dt / 2), y), palette.LEFT)  # the bar no longer starts at 0
    assert close_to(frame(axis.x(0.7 + dt / 2), y), palette.LEFT)  # and lasts past its old end
    press_key(win, key.Z, key.MOD_CTRL)
    assert (fp.start, fp.end) == (0.0, 0.7)
    assert close_to(draw(win)(axis.x(dt / 2), y), palette.LEFT)


def test_a_drag_on_the_free_floor_still_pans_and_edits_nothing(win):
    view = win.view
    win.dispatch_event("on_mouse_press", 120, 500, mouse.LEFT, 0)
    win.dispatch_event("on_mouse_drag", 150, 480, 30, -20, mouse.LEFT, 0)
    win.dispatch_event("on_mouse_release", 150, 480, mouse.LEFT, 0)
    draw(win)
    assert win.view != view and ops(win) == [] and math.isfinite(win.view[0])


def test_a_bar_dragged_into_its_foots_next_step_stops_at_it(win):
    take = win.session.take
    fp, later = take.footprints[0], take.footprints[2]  # both left: 0.0-0.7 and 1.2-1.9
    timeline = win.scene.timeline
    row = timeline.rows["left"]
    axis = timeline.axis(win.session.now)
    bx, by = axis.x(0.35), row.y + row.height / 2
    drag(win, bx, by, bx + axis.width * 2.0 / axis.span_s, by)  # 2 s later: past the next left step
    draw(win)
    assert fp.end == pytest.approx(later.start, abs=1e-6) and fp.start == pytest.approx(later.start - 0.7, abs=1e-6)
    assert fp.index < later.index  # still the step before it


def test_an_insert_overlapping_its_foots_step_is_refused_in_the_status_line_and_changes_nothing():
    """The feet together, the right one standing long: a double-click's step (the right foot, one swing after
    the last lift-off) would overlap it, so the editor refuses it (docs/edits.md, "One footprint at a time")."""
    from penwalk.take.stance import closing_step

    session = StaticSession()
    for i, (foot, x, y) in enumerate(STEPS):
        session.add_footprint(Footprint(i, foot, 0.6 * i, 0.6 * i + 0.7, x, y, 0.0, serial=1 if foot == "left" else 2))
    take = session.take
    beside = closing_step(take)
    right = take.footprints[1]
    right.x_mm, right.y_mm, right.end = beside.x_mm, beside.y_mm, 4.0  # standing beside the last left step
    right.world = take.world_pose(right.x_mm, right.y_mm, right.heading_deg)
    assert closing_step(take) is None  # the feet are together
    window = PenwalkWindow(session, width=W, height=H, headless=True, tone=CountingTone())
    try:
        window.frame_take()
        draw(window)
        before = [(f.foot, f.start, f.end, f.x_mm, f.y_mm) for f in take.footprints]
        px, py = (round(v) for v in window.layout().to_screen(170.0, 140.0))
        for _ in range(2):
            window.dispatch_event("on_mouse_press", px, py, mouse.LEFT, 0)
            window.dispatch_event("on_mouse_release", px, py, mouse.LEFT, 0)
        draw(window)
        assert "would overlap the right footprint at 0.600-4.000 s" in window.scene.hud.status_text
        assert [(f.foot, f.start, f.end, f.x_mm, f.y_mm) for f in take.footprints] == before
        assert ops(window) == [] and window.edits.selected is None
        assert "no footstep edit to undo" in (press_key(window, key.Z, key.MOD_CTRL) and window.edits.message)
    finally:
        window.close()


def test_backspace_after_an_insert_deletes_it_through_the_editor_and_undo_brings_it_back(win):
    take = win.session.take
    press_key(win, key.C)
    closing = take.footprints[-1]
    win.edits.select(None)
    press_key(win, key.BACKSPACE)  # nothing selected: the last footprint, an edit's, goes by a delete edit
    assert closing not in take.footprints and len(take.footprints) == 3
    assert [op[:2] for op in ops(win)] == [("insert", "right"), ("delete", "right")]
    assert ops(win)[1][2] == pytest.approx(closing.start)
    assert not close_to(draw(win)(*centre(win, closing)), palette.RIGHT)
    press_key(win, key.Z, key.MOD_CTRL)
    assert take.footprints[-1] is closing and [op[0] for op in ops(win)] == ["insert"]
    assert close_to(draw(win)(*centre(win, closing)), palette.RIGHT)
    press_key(win, key.Z, key.MOD_CTRL)
    win.edits.select(None)
    press_key(win, key.BACKSPACE)  # the performance's last footprint: the segmenter's undo, as before
    assert len(take.footprints) == 2 and ops(win) == [] and win.session.calls[-1] == "undo"
