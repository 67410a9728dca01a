"""A picture of the synthesised keyframes, drawn by matplotlib: feet height over time, paths from above.

>>> import os, tempfile
>>> from penwalk.motion.keyframes import synthesize
>>> from penwalk.export.plot import render_plot
>>> anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.5, "x": -0.1, "y": 0.0, "heading_deg": 0.0},
...                    {"foot": "right", "start": 0.4, "end": 1.0, "x": 0.1, "y": 0.3, "heading_deg": 0.0},
...                    {"foot": "left", "start": 0.9, "end": 1.5, "x": -0.1, "y": 0.6, "heading_deg": 0.0}])
>>> folder = tempfile.mkdtemp()
>>> render_plot(anim, os.path.join(folder, "walk.png"))
'png'
>>> render_plot(anim, os.path.join(folder, "walk.svg")), render_plot(anim, os.path.join(folder, "walk.pdf"))
('svg', 'pdf')

What the two panels show, the colours and the sampling: docs/keyframes.md, "The plot".
"""

from __future__ import annotations

import math
import os
from typing import Any, Final

import numpy as np

from ..errors import ParameterError
from ..motion.keyframes import Animation, evaluate_many, idle_grid, idle_spans
from .colours import FOOT_RGBA


def _rgb(colour: tuple[int, ...]) -> tuple[int, int, int]:
    return (colour[0], colour[1], colour[2])


COLOURS: Final = {
    "left_foot": _rgb(FOOT_RGBA["left"]),
    "right_foot": _rgb(FOOT_RGBA["right"]),
    "pelvis": (130, 130, 130),
}
"""Track name -> RGB 0-255: the window's foot colours, grey for the pelvis."""
LABELS: Final = {"left_foot": "left foot", "right_foot": "right foot", "pelvis": "pelvis"}
FORMATS: Final = ("png", "svg", "pdf")
"""The picture formats, by file extension."""
MAX_SAMPLES: Final = 20000
"""Samples per curve at most: more than the pixels of a long take would only cost time."""
MAX_MARKERS: Final = 400
"""Key markers per foot at most (full-frame takes have a key per frame)."""
DPI: Final = 100


def plot_format(path: str | os.PathLike[str]) -> str:
    """The picture format a plot path asks for (its extension).

    >>> plot_format("take.SVG")
    'svg'

    Raises:
        ParameterError: not one of ``FORMATS``.
    """
    ext = os.path.splitext(os.fspath(path))[1].lower().lstrip(".")
    if ext not in FORMATS:
        raise ParameterError(
            f"--plot {os.fspath(path)!r}: unknown picture format {ext or '(none)'!r}",
            hint="name the plot file .png, .svg or .pdf",
        )
    return ext


def _mpl(colour: tuple[int, int, int]) -> tuple[float, float, float]:
    return (colour[0] / 255, colour[1] / 255, colour[2] / 255)


def plot_figure(anim: Animation, size: tuple[int, int] = (960, 720), samples_per_s: float = 200.0) -> Any:
    """The plot as a matplotlib ``Figure`` on an Agg canvas (``size`` in pixels at ``DPI``).

    The figure's axes are ``figure.axes[0]`` (height over time) and ``figure.axes[1]``
    (the floor from above); their ``transData`` maps data to pixels, which the tests use.

    Raises:
        ValueError: the animation has no keys.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    feet = [n for n in ("left_foot", "right_foot") if anim.tracks[n].keys]
    if not feet:
        raise ValueError("plot: the animation has no keys")
    t0, t1 = anim.start_s, anim.end_s
    t1 = t1 if t1 > t0 else t0 + 1.0
    times = _sample_times(anim, t0, t1, samples_per_s)
    curves = {name: evaluate_many(track, times) for name, track in anim.tracks.items() if track.keys}

    fig = Figure(figsize=(size[0] / DPI, size[1] / DPI), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    side, top = fig.subplots(2, 1, height_ratios=[1, 1.7])

    for name in feet:
        side.plot(times, curves[name][:, 2], color=_mpl(COLOURS[name]), lw=1.8, label=LABELS[name])
    z_top = max(float(curves[name][:, 2].max()) for name in feet)
    side.set_ylim(0.0, z_top * 1.15 if z_top > 0 else 0.1)
    side.set_xlim(t0, t1)
    side.set_xlabel("time (s)")
    side.set_ylabel("foot height z (m)")
    side.set_title("feet height over time", fontsize="medium")
    side.grid(True, color="0.88")
    side.legend(loc="upper right", fontsize="small")

    if "pelvis" in curves:
        top.plot(curves["pelvis"][:, 0], curves["pelvis"][:, 1], color=_mpl(COLOURS["pelvis"]), lw=1.4,
                 label=LABELS["pelvis"])
    for name in feet:
        colour = _mpl(COLOURS[name])
        top.plot(curves[name][:, 0], curves[name][:, 1], color=colour, lw=1.4, label=LABELS[name])
        keys = anim.tracks[name].keys
        step = max(1, math.ceil(len(keys) / MAX_MARKERS))
        shown = keys[::step]
        kx = np.array([k.position[0] for k in shown])
        ky = np.array([k.position[1] for k in shown])
        heading = np.radians([k.heading_deg for k in shown])
        top.scatter(kx, ky, s=18, facecolors="none", edgecolors=[colour], linewidths=1.2)
        # Heading 0 = toes along +Y (up the page), counterclockwise positive: direction (-sin h, cos h).
        top.quiver(kx, ky, -np.sin(heading), np.cos(heading), color=[colour], angles="xy",
                   scale_units="width", scale=40, width=0.003)
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("world X (m)")
    top.set_ylabel("world Y (m)")
    top.set_title("paths seen from above (X right, Y forward)", fontsize="medium")
    top.grid(True, color="0.88")
    top.legend(loc="upper right", fontsize="small")
    top.add_artist(AnchoredSizeBar(top.transData, 1.0, "1 m", "lower left", pad=0.4, frameon=False,
                                   size_vertical=0.01))
    return fig


def _sample_times(anim: Animation, t0: float, t1: float, samples_per_s: float) -> np.ndarray:
    """The instants the curves are drawn from: ``samples_per_s`` over the take, at most ``MAX_SAMPLES + 1``.

    Idle spans (``keyframes.idle_grid``) are thinned first, so a take with a long pause
    spends its samples on the walking, not on the pause.
    """
    n = max(2, int((t1 - t0) * samples_per_s))
    if not len(idle_spans(anim.tracks.values())[0]):  # evenly over the take
        return np.linspace(t0, t1, min(n, MAX_SAMPLES) + 1)
    grid = idle_grid(anim.tracks.values(), n, lambda t: (t - t0) * (n / (t1 - t0)), n / (t1 - t0))
    if len(grid) > MAX_SAMPLES + 1:
        grid = grid[np.rint(np.linspace(0, len(grid) - 1, MAX_SAMPLES + 1)).astype(np.intp)]
    return t0 + (t1 - t0) * (grid / n)


def plot_image(anim: Animation, size: tuple[int, int] = (960, 720), samples_per_s: float = 200.0) -> np.ndarray:
    """The plot rendered to pixels: an RGB ``uint8`` array of shape (height, width, 3).

    Raises:
        ValueError: the animation has no keys.
    """
    fig = plot_figure(anim, size, samples_per_s)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()


def render_plot(anim: Animation, path: str | os.PathLike[str], size: tuple[int, int] = (960, 720)) -> str:
    """Write the plot (PNG, SVG or PDF by extension) atomically; returns the format.

    Raises:
        ParameterError: the extension is not a picture format penwalk writes.
        ValueError: the animation has no keys.
    """
    import matplotlib

    from ..run.fileio import atomic_open

    fmt = plot_format(path)
    fig = plot_figure(anim, size)
    # SVG and PDF otherwise carry the creation date and random ids: the same take gives the same bytes.
    metadata = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}.get(fmt, {})
    with matplotlib.rc_context({"svg.hashsalt": "penwalk"}), atomic_open(path, "wb") as f:
        fig.savefig(f, format=fmt, metadata=metadata)
    return fmt
