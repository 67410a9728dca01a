"""The --plot picture (matplotlib): what it shows, where, in which colours and formats."""

import numpy as np
import pytest

from penwalk.errors import ParameterError
from penwalk.export.plot import COLOURS, MAX_MARKERS, plot_figure, plot_format, plot_image, render_plot
from penwalk.motion.keyframes import KeyframeParams, synthesize

STEPS = [
    {"foot": "left", "start": 0.0, "end": 0.5, "x": -0.1, "y": 0.0, "heading_deg": 0.0},
    {"foot": "right", "start": 0.4, "end": 1.0, "x": 0.1, "y": 0.3, "heading_deg": 0.0},
    {"foot": "left", "start": 0.9, "end": 1.5, "x": -0.1, "y": 0.6, "heading_deg": 0.0},
]


def _pixel(fig, ax, x, y):
    """Pixel (column, row) of data point (x, y) of ``ax`` (display y grows upward, rows downward)."""
    px, py = ax.transData.transform((x, y))
    height = fig.canvas.get_width_height()[1]
    return int(round(px)), int(round(height - py))


def _near(img, col, row, colour, radius=3, tol=40):
    patch = img[max(row - radius, 0) : row + radius + 1, max(col - radius, 0) : col + radius + 1].astype(int)
    return bool((np.abs(patch - np.array(colour)).sum(axis=2) < tol).any())


def test_side_view_shows_the_swing_apex_in_the_foot_colour_and_the_stance_on_the_floor():
    anim = synthesize(STEPS, KeyframeParams(lift_m=0.08, foot_mode="flat"))  # the ankle on the floor in stance
    fig = plot_figure(anim, size=(800, 600))
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[:, :, :3]
    side = fig.axes[0]
    # The left foot swings between its footprints (0.5 .. 0.9 s): the apex is lift high, mid-swing.
    assert _near(img, *_pixel(fig, side, 0.7, 0.08), COLOURS["left_foot"])
    # Mid-stance (t = 0.25 s) the left foot is on the floor, not at half the lift above it.
    assert not _near(img, *_pixel(fig, side, 0.25, 0.04), COLOURS["left_foot"], radius=2)
    assert side.get_xlabel() == "time (s)" and side.get_ylabel() == "foot height z (m)"
    assert len(side.get_xticks()) >= 3 and len(side.get_yticks()) >= 3


def test_top_view_is_in_metres_at_equal_scale_with_the_feet_and_pelvis_paths():
    anim = synthesize(STEPS, KeyframeParams(lift_m=0.08))
    fig = plot_figure(anim, size=(800, 600))
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[:, :, :3]
    top = fig.axes[1]
    assert top.get_xlabel() == "world X (m)" and top.get_ylabel() == "world Y (m)"
    assert top.get_aspect() == 1.0
    # A footprint's key marker sits at its world position, in its foot's colour.
    assert _near(img, *_pixel(fig, top, -0.1, 0.0), COLOURS["left_foot"], radius=6)
    assert _near(img, *_pixel(fig, top, 0.1, 0.3), COLOURS["right_foot"], radius=6)
    # The one-metre scale bar is there.
    texts = [t.get_text() for child in top.get_children() for t in getattr(child, "findobj", lambda *_: [])()
             if hasattr(t, "get_text")]
    assert "1 m" in texts
    assert (np.abs(img.astype(int) - np.array(COLOURS["pelvis"])).sum(axis=2) < 30).any()


def test_the_feet_have_the_window_colours():
    from penwalk.view.palette import LEFT, RIGHT

    assert COLOURS["left_foot"] == LEFT[:3] and COLOURS["right_foot"] == RIGHT[:3]


def test_full_frame_takes_get_thinned_markers_but_whole_curves():
    frames = [
        {"foot": "left" if (i // 30) % 2 == 0 else "right", "start": i / 60, "end": (i + 0.9) / 60,
         "x": 0.001 * i, "y": 0.002 * i, "heading_deg": 0.0}
        for i in range(3000)
    ]
    anim = synthesize(frames)
    fig = plot_figure(anim, size=(600, 500))
    top = fig.axes[1]
    markers = [c for c in top.collections if c.__class__.__name__ == "PathCollection"]
    assert markers and all(len(c.get_offsets()) <= MAX_MARKERS for c in markers)
    lines = [line for line in top.get_lines() if line.get_label() == "left foot"]
    assert len(lines[0].get_xdata()) > MAX_MARKERS


@pytest.mark.parametrize("ext, magic", [("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_the_format_follows_the_extension_and_the_same_take_gives_the_same_bytes(tmp_path, ext, magic):
    anim = synthesize(STEPS)
    a, b = tmp_path / f"a.{ext}", tmp_path / f"b.{ext}"
    assert render_plot(anim, a) == ext
    render_plot(anim, b)
    assert a.read_bytes().startswith(magic)
    assert a.read_bytes() == b.read_bytes()  # bytes-ok: one path twice on one machine
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"a.{ext}", f"b.{ext}"]  # no temp file left


def test_an_unknown_format_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ParameterError, match="unknown picture format 'jpg'") as err:
        render_plot(synthesize(STEPS), tmp_path / "walk.jpg")
    assert ".png, .svg or .pdf" in err.value.hint
    assert list(tmp_path.iterdir()) == []
    assert plot_format("x.PDF") == "pdf"


def test_plot_needs_keys():
    with pytest.raises(ValueError, match="plot: the animation has no keys"):
        plot_image(synthesize([]))


def test_plot_image_is_rgb_of_the_asked_size():
    img = plot_image(synthesize(STEPS), size=(640, 480))
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
