"""One "footprint changed" event (``on_footprint_changed``): raised by the segmenter and the take's
session for an undo and an edit (feet swapped), heard alike by the window, the page and a handler."""

import asyncio

import pytest
from PIL import Image

from penwalk.run.pipeline import TakeConfig, TakeSession, run_take
from penwalk.simulate.intuos import simulate_walk
from penwalk.sources import MemoryReplaySource
from penwalk.sources.web import WebSource, footprint_message, virtual_tablet
from penwalk.take.events import ENGINE_EVENTS, FOOTPRINT_CHANGED, FOOTPRINT_CHANGES

W, H = 900, 700


def replayed_session():
    """A finished take of a simulated walk, in the session that recorded it (segmenter and all)."""
    walk = simulate_walk(path="straight", steps=4, seed=2, pause=False)
    config = TakeConfig(leg_length_m=2.0)  # no stride warnings: every sole shows its foot's colour
    session = TakeSession(walk.spec, config)
    asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, config, session=session))
    assert len(session.take.footprints) >= 3
    return walk, session


def test_the_event_is_one_of_the_engine_events_with_its_changes():
    assert FOOTPRINT_CHANGED in ENGINE_EVENTS and "on_footprint_removed" not in ENGINE_EVENTS
    assert FOOTPRINT_CHANGES == ("edited", "removed", "inserted")


def test_the_segmenter_raises_it_for_an_undo_and_for_each_footprint_a_swap_relabels():
    _, session = replayed_session()
    seg = session.segmenter
    heard = []
    seg.push_handlers(on_footprint_changed=lambda fp, change: heard.append((fp, change, fp.foot)))
    before = [(fp, fp.foot) for fp in session.take.footprints]
    seg.swap_feet()
    assert [(fp, change) for fp, change, _ in heard] == [(fp, "edited") for fp, _ in before]
    assert [foot for _, _, foot in heard] == [{"left": "right", "right": "left"}[f] for _, f in before]  # told after
    heard.clear()
    last = session.take.footprints[-1]
    assert seg.undo() is last
    assert [(fp, change) for fp, change, _ in heard] == [(last, "removed")]


def test_the_page_and_a_session_handler_hear_the_same_changes():
    _, session = replayed_session()
    page = WebSource(virtual_tablet())
    told = []
    page.on_output = told.append
    page.bind_session(session)
    handler = []
    session.push_handlers(on_footprint_changed=lambda fp, change: handler.append((fp.index, change)))
    session.swap_feet()
    n = len(session.take.footprints)
    assert handler == [(i, "edited") for i in range(n)]
    # The page (and its live link, which applies the same messages) replaces each footprint by index.
    assert told == [{"type": "footprint", "fp": footprint_message(fp), "change": "edited", "before": fp.index}
                    for fp in session.take.footprints]
    told.clear()
    session.undo()
    assert handler[-1] == (n - 1, "removed")
    assert told == [{"type": "removed", "index": n - 1}]


def _colour_at(image, lay, take, fp):
    from penwalk.view.footshape import sole_length_px
    from penwalk.view.layout import heading_vector

    length = sole_length_px(take.scale, lay.px_per_mm)
    x, y = lay.to_screen(fp.x_mm, fp.y_mm)
    hx, hy = heading_vector(fp.heading_deg)
    return image.getpixel((round(x + hx * 0.2 * length), H - 1 - round(y + hy * 0.2 * length)))


def test_the_window_redraws_an_edited_footprint_and_drops_an_undone_one(tmp_path):
    pytest.importorskip("pyglet")
    from penwalk.view import palette
    from penwalk.view.layout import Layout
    from penwalk.view.window import PenwalkWindow

    walk, session = replayed_session()
    take = session.take
    first, last = take.footprints[0], take.footprints[-1]
    window = PenwalkWindow(session, width=W, height=H, headless=True)
    try:
        lay = Layout(W, H, walk.spec.width_mm, walk.spec.height_mm)
        window.step()
        shown = len(window.scene.marks)
        window.save_screenshot(tmp_path / "before.png")
        assert _colour_at(Image.open(tmp_path / "before.png").convert("RGB"), lay, take, first) == palette.LEFT[:3]
        session.swap_feet()  # not the window's S key (which also redraws everything): the events alone
        session.undo()
        window.step()
        window.save_screenshot(tmp_path / "after.png")
        after = Image.open(tmp_path / "after.png").convert("RGB")
        assert _colour_at(after, lay, take, first) == palette.RIGHT[:3]
        assert len(window.scene.marks) == shown - 1 and last not in take.footprints
        assert _colour_at(after, lay, take, last) not in (palette.LEFT[:3], palette.RIGHT[:3])  # its sole is gone
    finally:
        window.close()
