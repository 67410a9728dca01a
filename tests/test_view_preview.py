"""The 3D preview (key V): its model by hand, and real frames rendered headless (EGL).

Where the figure should appear is computed here with the textbook gluLookAt and
gluPerspective matrices (OpenGL 2.1 reference pages) from the preview's camera and the
rig's joint positions -- independently of the pyglet ``Mat4`` helpers the layer renders
with -- and the pixels there must be shades of the legs' colours.
"""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from penwalk.export.rig import PART_COLOURS, LegModel, pose_animation
from penwalk.motion.keyframes import evaluate, synthesize
from penwalk.take.footprints import Footprint, Take
from penwalk.view import palette
from penwalk.view.preview_model import DEFAULT_STEP_S, PREVIEW_FOOTPRINTS, PreviewModel, floor_area, grid_lines
from penwalk.view.session import StaticSession

sys.path.insert(0, str(Path(__file__).parent))
from test_view_render import Frame, draw  # noqa: E402

W, H = 800, 600


def step(i, start=None, period=0.5, lateral_mm=4.0, along_mm=14.0, heading=0.0):
    """Footprint i of a straight walk up the tablet (0.35 m steps at 1:25), feet 0.2 m apart."""
    foot = "left" if i % 2 == 0 else "right"
    start = i * period if start is None else start
    x = 150.0 + (-lateral_mm if foot == "left" else lateral_mm)
    return Footprint(0, foot, start, start + 0.65, x, 200.0 - along_mm * i, heading, serial=1 if foot == "left" else 2)


def walk_take(n, **kw):
    take = Take.new()
    for i in range(n):
        take.add(step(i, **kw))
    return take


# -- the model, pure ----------------------------------------------------------------------------


def test_preview_plays_one_step_behind_within_the_keyed_range():
    model = PreviewModel()
    take = walk_take(6, period=0.6)
    assert model.refresh(take)
    assert model.step_s == pytest.approx(0.6)
    assert model.time(2.9) == pytest.approx(2.3)
    assert model.time(100.0) == pytest.approx(model.animation.end_s)  # never past the last key
    assert model.time(0.1) == pytest.approx(model.animation.start_s)
    single = PreviewModel()
    single.refresh(walk_take(1))
    assert single.step_s == DEFAULT_STEP_S


def test_the_recent_footprints_give_the_whole_takes_motion_at_the_preview_time():
    take = walk_take(60)
    model = PreviewModel()
    model.refresh(take)
    assert len(model.soles) == PREVIEW_FOOTPRINTS
    whole = synthesize(take, model.animation.params)
    now = take.footprints[-1].end
    for t in np.linspace(model.time(now) - 1.5, model.time(now), 31):
        for name in ("left_foot", "right_foot", "pelvis"):
            assert evaluate(model.animation.tracks[name], t) == pytest.approx(evaluate(whole.tracks[name], t), abs=1e-9)


def test_the_model_resynthesises_only_when_the_committed_footprints_change():
    take = walk_take(4)
    model = PreviewModel()
    assert model.refresh(take) and not model.refresh(take) and model.syntheses == 1
    take.add(step(4))
    assert model.refresh(take) and len(model.soles) == 5
    take.remove_last()
    assert model.refresh(take) and len(model.soles) == 4
    for fp in take.footprints:  # what the S key does to committed footprints: relabelled in place
        fp.foot = "right" if fp.foot == "left" else "left"
    assert model.refresh(take) and model.soles[0].foot == "right"
    assert model.syntheses == 4


def test_the_figure_stands_on_the_synthesised_targets():
    take = walk_take(8)
    model = PreviewModel()
    model.refresh(take)
    frame = model.frame(3.0)
    pose = pose_animation(model.animation, [frame.time], LegModel())
    for foot in ("left", "right"):
        assert frame.ankles[foot] == pytest.approx(pose.position[0, 4 if foot == "left" else 7])
    assert frame.pelvis == pytest.approx(evaluate(model.animation.tracks["pelvis"], frame.time)[:3])
    # The camera looks at the figure from behind, to the right and above; Z is up.
    eye, target = np.array(frame.camera.eye), np.array(frame.camera.target)
    assert target[:2] == pytest.approx(frame.pelvis[:2]) and eye[2] > target[2] > 0
    # Colours: each part's colour times a shade in 0.55 .. 1.
    assert frame.colours.dtype == np.uint8 and frame.colours[:, 3].min() == 255
    assert PreviewModel().frame(0.0) is None  # nothing to show before the first footprint


def test_floor_is_the_tablets_area_with_a_grid_through_the_origin():
    take = Take.new()  # XD-0912-U at 1:25: 7.62 m x 6.015 m
    x0, y0, x1, y1 = floor_area(take)
    assert (x1 - x0, y1 - y0) == pytest.approx((7.62, 6.015)) and (x0 + x1, y0 + y1) == pytest.approx((0, 0))
    lines = grid_lines((x0, y0, x1, y1), 0.5)
    assert (0.0, y0, 0.0, y1) in lines and (x0, 0.0, x1, 0.0) in lines
    assert len(lines) == 15 + 13


# -- real frames ----------------------------------------------------------------------------------


def project(camera, point, rect):
    """Window pixel of a world point: gluLookAt then gluPerspective, then the viewport (the area)."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (camera.eye, camera.target, camera.up))
    f = (target - eye) / np.linalg.norm(target - eye)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = s, u, -f
    view[:3, 3] = -view[:3, :3] @ eye
    aspect = rect.width / rect.height
    g = 1 / math.tan(math.radians(camera.fov_deg) / 2)
    n, fa = camera.near, camera.far
    proj = np.array([[g / aspect, 0, 0, 0], [0, g, 0, 0],
                     [0, 0, (fa + n) / (n - fa), 2 * fa * n / (n - fa)], [0, 0, -1, 0]])  # fmt: skip
    clip = proj @ view @ [*point, 1.0]
    ndc = clip[:3] / clip[3]
    return rect.x + (ndc[0] + 1) / 2 * rect.width, rect.y + (ndc[1] + 1) / 2 * rect.height


def shade_of(pixel, colour, tol=6):
    """Whether ``pixel`` is ``k * colour`` for one k in 0.5 .. 1 (the preview's face shading)."""
    c = np.array(colour[:3], dtype=float)
    p = np.array(pixel[:3], dtype=float)
    k = p[np.argmax(c)] / c.max()
    return 0.5 <= k <= 1.001 and np.abs(p - k * c).max() <= tol


@pytest.fixture
def window():
    from penwalk.view.tone import CountingTone
    from penwalk.view.window import PenwalkWindow

    made = []

    def make(session):
        win = PenwalkWindow(session, width=W, height=H, headless=True, tone=CountingTone())
        made.append(win)
        return win

    yield make
    for win in made:
        win.close()


def press_v(win):
    from pyglet.window import key

    win.dispatch_event("on_key_press", key.V, 0)


def figure_points(frame):
    """(world point, colour) pairs that lie inside the figure's boxes: mid-thighs, mid-shins, pelvis, spine."""
    points = [(frame.pelvis, PART_COLOURS["body"]), (frame.pelvis + [0, 0, 0.2], PART_COLOURS["body"])]
    for foot in ("left", "right"):
        colour = PART_COLOURS[foot]
        points += [((frame.hips[foot] + frame.knees[foot]) / 2, colour),
                   ((frame.knees[foot] + frame.ankles[foot]) / 2, colour)]  # fmt: skip
    return points


def test_v_shows_the_figure_where_its_joints_project_and_v_again_restores_the_plan(window):
    session = StaticSession()
    for i in range(8):
        session.add_footprint(step(i))
    win = window(session)
    plan = draw(win)
    rect = win.preview.rect
    assert plan(rect.x + 5, rect.top - 5)[:3] == palette.PAPER[:3]
    press_v(win)
    shot = draw(win)
    frame = win.preview.frame
    assert win.preview.active and frame is not None
    assert not any(win.scene.groups[g].visible for g in ("board", "trail", "pens"))  # under the preview: not drawn
    assert frame.time == pytest.approx(session.now - 0.5)  # one step behind
    for point, colour in figure_points(frame):
        x, y = project(frame.camera, point, rect)
        assert rect.contains(x, y)
        assert shade_of(shot(x, y), colour), (point, shot(x, y), colour)
    # The ankles: the feet's boxes (the leg's colour) just above them.
    for foot in ("left", "right"):
        x, y = project(frame.camera, frame.ankles[foot] + [0, 0, 0.03], rect)
        assert shade_of(shot(x, y), PART_COLOURS[foot]), foot
    # Sky above the floor's far edge, the floor's paper beside the figure, the help line, the timeline still there.
    from penwalk.view.preview import SKY

    assert shot(rect.x + 5, rect.top - 5)[:3] == SKY[:3]
    x, y = project(frame.camera, frame.pelvis * [1, 1, 0] + [1.0, 0.0, 0.0], rect)
    assert shot(x, y)[:3] in (palette.PAPER[:3], palette.GRID[:3], palette.GRID_MAJOR[:3])
    ink = [shot(rect.x + 8 + dx, rect.y + 12) for dx in range(0, 120)]
    assert sum(1 for p in ink if max(p[:3]) < 120) >= 5  # the help text
    t = win.layout().timeline
    assert shot(t.x + 2, t.y + 2)[:3] == palette.TIMELINE_BG[:3]
    press_v(win)
    back = draw(win)
    assert not win.preview.active and all(g.visible for g in win.scene.groups.values())
    assert bytes(shot.data) != bytes(plan.data)  # bytes-ok: pixels (integers), one path on one machine
    # bytes-ok: pixels (integers), one path on one machine
    assert bytes(back.data) == bytes(plan.data)  # the plan view exactly as before


def test_the_preview_follows_new_footprints_and_screenshots_show_it(window):
    session = StaticSession()
    for i in range(6):
        session.add_footprint(step(i))
    win = window(session)
    draw(win)
    assert win.preview.model.syntheses == 0  # off: nothing computed
    press_v(win)
    draw(win)
    first = win.preview.frame
    session.add_footprint(step(6))
    session.add_footprint(step(7))
    frame_now = draw(win)
    assert win.preview.model.syntheses == 2
    frame = win.preview.frame
    assert frame.time == pytest.approx(first.time + 1.0)
    assert frame.pelvis[1] > first.pelvis[1] + 0.3  # walked on (forward is +Y)
    # The offscreen screenshot (its own framebuffer) holds the same picture.
    shot = Frame(win.snapshot())
    for point, colour in figure_points(frame):
        x, y = project(frame.camera, point, win.preview.rect)
        assert shade_of(shot(x, y), colour) and shot(x, y) == frame_now(x, y)


def test_the_preview_without_footprints_shows_the_empty_floor(window):
    session = StaticSession()
    win = window(session)
    press_v(win)
    shot = draw(win)
    rect = win.preview.rect
    assert win.preview.frame is None
    centre = shot(rect.x + rect.width / 2, rect.y + rect.height / 3)
    assert centre[:3] in (palette.PAPER[:3], palette.GRID[:3], palette.GRID_MAJOR[:3])
    session.add_footprint(step(0))
    draw(win)
    assert win.preview.frame is not None


def test_readme_and_window_name_the_v_key():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    assert "| V | 3D preview" in readme
    window_doc = (Path(__file__).resolve().parents[1] / "docs" / "window.md").read_text(encoding="utf-8")
    assert "V toggles" in window_doc  # the window's module docstring cites docs/window.md for its keys


def test_the_floor_plan_lies_on_the_3d_floor(window):
    from PIL import Image

    from penwalk.view.plan import DEMO_PLAN, demo_floorplan_path
    from penwalk.view.tone import CountingTone
    from penwalk.view.window import PenwalkWindow

    session = StaticSession()
    for i in range(8):
        session.add_footprint(step(i))
    win = PenwalkWindow(session, floorplan=demo_floorplan_path(), width=W, height=H, headless=True,
                        tone=CountingTone())  # fmt: skip
    try:
        press_v(win)
        shot = draw(win)
        frame, rect = win.preview.frame, win.preview.rect
        plan = Image.open(demo_floorplan_path()).convert("RGB")
        kx, ky = plan.width / DEMO_PLAN.width_mm, plan.height / DEMO_PLAN.height_mm
        mapping = session.take.mapping
        figure = np.array([project(frame.camera, v, rect) for v in frame.vertices])
        (fx0, fy0), (fx1, fy1) = figure.min(axis=0) - 6, figure.max(axis=0) + 6
        soles = [(fp.world.x, fp.world.y) for fp in session.take.footprints]
        checked, colours = 0, set()
        # Floor points around the figure (tablet mm), away from the legs, where the plan is one colour.
        for gx in range(60, 240, 12):
            for gy in range(60, 230, 12):
                px, py = gx * kx, gy * ky
                block = {plan.getpixel((int(px) + dx, int(py) + dy)) for dx in range(-10, 11) for dy in range(-10, 11)}
                if len(block) != 1:
                    continue
                wx, wy = mapping.to_world(gx, gy)
                x, y = project(frame.camera, (wx, wy, 0.0), rect)
                if not (rect.x + 10 < x < rect.right - 10 and rect.y + 30 < y < rect.top - 10):
                    continue
                if fx0 < x < fx1 and fy0 < y < fy1 or min(math.dist(c, (wx, wy)) for c in soles) < 0.3:
                    continue  # the figure stands in front, or a sole lies there
                (expected,) = block
                got = shot(x, y)[:3]
                assert all(abs(a - b) <= 12 for a, b in zip(got, expected, strict=True)), ((gx, gy), got, expected)
                checked += 1
                colours.add(expected)
        assert checked >= 20 and len(colours) >= 2, colours  # more than one room: the plan's orientation shows
    finally:
        win.close()
