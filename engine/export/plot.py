"""A picture of the synthesised keyframes: side view z(t) of both feet, top view of the paths.

>>> import os, tempfile
>>> from penwalk.export.keyframes import synthesize
>>> from penwalk.export.plot import render_plot
>>> anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.5, "x": -0.1, "y": 0.0, "heading_deg": 0.0},
...                    {"foot": "right", "start": 0.4, "end": 1.0, "x": 0.1, "y": 0.3, "heading_deg": 0.0},
...                    {"foot": "left", "start": 0.9, "end": 1.5, "x": -0.1, "y": 0.6, "heading_deg": 0.0}])
>>> path = os.path.join(tempfile.mkdtemp(), "walk.png")
>>> render_plot(anim, path).size
(960, 720)

For humans (the README shows one): the upper panel plots each foot's height over
time, so the arcs between footprints and the still stances are visible; the lower
panel is the floor seen from above (world X right, Y up the page), with each foot's
path, a tick for the heading at every footprint, and the pelvis path in grey.  The
curves are sampled from ``keyframes.evaluate``, so the picture shows exactly what
the exporters write.  Needs Pillow (imported when called).
"""

from __future__ import annotations

import math
import os
from typing import Any, Final

from .keyframes import Animation, evaluate

COLOURS: Final = {"left_foot": (40, 110, 220), "right_foot": (220, 60, 50), "pelvis": (130, 130, 130)}
BACKGROUND: Final = (255, 255, 255)
AXIS: Final = (60, 60, 60)
GRID: Final = (225, 225, 225)
_MARGIN: Final = 48
MAX_SAMPLES: Final = 20000  # per curve


def plot_image(anim: Animation, size: tuple[int, int] = (960, 720), samples_per_s: float = 200.0) -> Any:
    """The plot as a Pillow ``Image`` (RGB).

    Args:
        anim: the synthesised keyframes (at least one key).
        size: width and height in pixels.
        samples_per_s: curve sampling density.

    Raises:
        ValueError: the animation has no keys.
    """
    from PIL import Image, ImageDraw

    feet = [n for n in ("left_foot", "right_foot") if anim.tracks[n].keys]
    if not feet:
        raise ValueError("plot: the animation has no keys")
    width, height = size
    img = Image.new("RGB", size, BACKGROUND)
    draw = ImageDraw.Draw(img)
    t0, t1 = anim.start_s, anim.end_s
    t1 = t1 if t1 > t0 else t0 + 1.0
    # Far more samples than pixels on long takes would only cost time.
    n = max(2, min(int((t1 - t0) * samples_per_s), MAX_SAMPLES))
    times = [t0 + (t1 - t0) * i / n for i in range(n + 1)]
    curves = {name: [evaluate(anim.tracks[name], t) for t in times] for name in anim.tracks if anim.tracks[name].keys}

    # Upper panel: z(t) of the feet.
    side = (_MARGIN, _MARGIN // 2, width - _MARGIN // 2, int(height * 0.38))
    z_top = max(max(p[2] for p in curves[name]) for name in feet)
    z_top = z_top * 1.15 if z_top > 0 else 0.1
    _frame(draw, side, "foot height z (m) over time (s)")

    def side_xy(t: float, z: float) -> tuple[float, float]:
        x0, y0, x1, y1 = side
        return (x0 + (t - t0) / (t1 - t0) * (x1 - x0), y1 - z / z_top * (y1 - y0))

    draw.text((side[0] - 40, side[1]), f"{z_top:.2f}", fill=AXIS)
    draw.text((side[0] - 40, side[3] - 10), "0", fill=AXIS)
    draw.text((side[0], side[3] + 4), f"{t0:.1f}", fill=AXIS)
    draw.text((side[2] - 30, side[3] + 4), f"{t1:.1f}", fill=AXIS)
    for name in feet:
        draw.line([side_xy(t, p[2]) for t, p in zip(times, curves[name], strict=True)], fill=COLOURS[name], width=2)

    # Lower panel: the floor from above, equal scale on both axes.
    top = (_MARGIN, int(height * 0.38) + _MARGIN, width - _MARGIN // 2, height - _MARGIN // 2)
    _frame(draw, top, "paths seen from above (world X right, Y forward)")
    points = [p for c in curves.values() for p in c]
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    span = max(max(xs) - min(xs), max(ys) - min(ys), 0.1) * 1.1
    cx, cy = (max(xs) + min(xs)) / 2, (max(ys) + min(ys)) / 2
    box_w, box_h = top[2] - top[0], top[3] - top[1]
    k = min(box_w, box_h) / span
    mid_x, mid_y = (top[0] + top[2]) / 2, (top[1] + top[3]) / 2

    def top_xy(x: float, y: float) -> tuple[float, float]:
        return (mid_x + (x - cx) * k, mid_y - (y - cy) * k)

    for name in ("pelvis", *feet):
        if name in curves:
            draw.line([top_xy(p[0], p[1]) for p in curves[name]], fill=COLOURS[name], width=2)
    for name in feet:
        for key in anim.tracks[name].keys:
            x, y, _z = key.position
            h = math.radians(key.heading_deg)
            px, py = top_xy(x, y)
            draw.ellipse((px - 4, py - 4, px + 4, py + 4), outline=COLOURS[name], width=2)
            # Heading 0 = toes along +Y (up the page), counterclockwise positive.
            draw.line((px, py, px - 14 * math.sin(h), py - 14 * math.cos(h)), fill=COLOURS[name], width=2)
    draw.text((top[0] + 6, top[3] - 16), "left foot", fill=COLOURS["left_foot"])
    draw.text((top[0] + 80, top[3] - 16), "right foot", fill=COLOURS["right_foot"])
    draw.text((top[0] + 160, top[3] - 16), "pelvis", fill=COLOURS["pelvis"])
    return img


def _frame(draw: Any, box: tuple[int, int, int, int], title: str) -> None:
    x0, y0, x1, y1 = box
    for i in range(1, 4):
        y = y0 + (y1 - y0) * i / 4
        draw.line((x0, y, x1, y), fill=GRID)
    draw.rectangle(box, outline=AXIS)
    draw.text((x0 + 6, y0 + 4), title, fill=AXIS)


def render_plot(anim: Animation, path: str | os.PathLike[str], size: tuple[int, int] = (960, 720)) -> Any:
    """Write the plot as a PNG (atomically) and return the image.

    Raises:
        ValueError: the animation has no keys.
    """
    from ..fileio import atomic_open

    img = plot_image(anim, size)
    with atomic_open(path, "wb") as f:
        img.save(f, format="PNG")
    return img
