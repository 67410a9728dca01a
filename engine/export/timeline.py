"""Per-frame time lines: frames every ``1 / fps``, each idle span shortened to ``IDLE_SPAN_S``.

>>> import numpy as np
>>> from penwalk.export.timeline import timeline
>>> line = timeline(100.0, 1.0, np.array([0.0, 2.0, 92.0, 100.0]))   # 90 s with nothing happening
>>> len(line.frame_s), line.shortened
(21, [{'start': 2.0, 'end': 92.0, 'at': 2.0, 'kept_s': 10.0}])

What this module owns: the one rule by which every output that is per frame by nature
(full-frame mode's exports, ``penwalk.fullframe.synthesis``; the BVH, ``penwalk.export.bvh``) goes
through a take's idle time, so that no such file grows with it (issue 20, outcome 5;
docs/fullframe.md and docs/character.md, "BVH"): ``timeline`` maps the exports'
evenly spaced frames to the take instants they show, and lists each span it cut short
(``Timeline.shortened``, written to the files that can hold it and said in the summary).
``frame_times`` is the frames without idle spans, bounded by ``MAX_FRAMES``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import numpy as np

from ..errors import ParameterError
from ..motion.keyframes import IDLE_SPAN_S as _KEYED_IDLE_SPAN_S

MAX_FRAMES: Final = 1_000_000
"""The most frames a per-frame output may have (4.6 hours of activity at 60 fps, 9.3 at 30)."""


def frame_times(duration_s: float, fps: float, *, what: str = "full-frame animation") -> np.ndarray:
    """``k / fps`` for ``k = 0 .. floor(duration_s * fps)`` (float64 seconds).

    >>> frame_times(0.05, 60.0).tolist() == [0.0, 1 / 60, 2 / 60, 3 / 60]
    True

    Raises:
        ParameterError: more than ``MAX_FRAMES`` frames (checked before allocating).
    """
    frames = max(0.0, duration_s) * fps + 1e-9
    if not frames < MAX_FRAMES:  # also NaN / inf
        raise ParameterError(
            f"{what} of {duration_s:.6g} s at {fps:g} fps would need {frames:.3g} frames; "
            f"at most {MAX_FRAMES:,} are made",
            hint="lower --fps, or check the capture: a report far later than the others (a damaged clock) "
                 "stretches the take",
        )
    n = int(math.floor(frames)) + 1
    return np.arange(n) / fps


IDLE_SPAN_S: Final = _KEYED_IDLE_SPAN_S
"""Seconds: a span with nothing happening (``timeline``'s events: full-frame's samples and
footprint ends, the BVH's keys) longer than this is idle; the frames shorten it to this length
(the keyed exports' limit, ``keyframes.IDLE_SPAN_S``; docs/fullframe.md, "Idle spans")."""


@dataclass(frozen=True)
class Timeline:
    """The frames of a full-frame animation: when each is shown, and which take instant it shows.

    Attributes:
        frame_s: each frame's time in the exports, ``k / fps``.
        take_s: the take time each frame shows (``frame_s`` itself, but after a shortened span).
        shortened: each idle span cut short (``kf.Animation.shortened``'s entries).
    """

    frame_s: np.ndarray
    take_s: np.ndarray
    shortened: list[dict[str, float]]


def timeline(duration_s: float, fps: float, events: np.ndarray, *, what: str = "full-frame animation") -> Timeline:
    """The frames over ``duration_s`` seconds at ``fps``, each idle span shortened to ``IDLE_SPAN_S``.

    ``events``: the take times at which something happens (samples, footprints starting
    and ending).  A span of more than ``IDLE_SPAN_S`` between consecutive events (or the
    take's start, or its end) is idle: the frames go through it at the pace that makes
    it ``IDLE_SPAN_S`` long (linearly: a foot arcing across it arcs, shorter), so the
    frames' count follows the take's active time and its idle spans' number, never
    their length.  Without idle spans the frames are ``frame_times(duration_s, fps)``.

    >>> line = timeline(100.0, 1.0, np.array([0.0, 2.0, 92.0, 100.0]))
    >>> len(line.frame_s), line.take_s[:4].tolist(), line.take_s[-2:].tolist(), line.shortened
    (21, [0.0, 1.0, 2.0, 11.0], [99.0, 100.0], [{'start': 2.0, 'end': 92.0, 'at': 2.0, 'kept_s': 10.0}])

    Raises:
        ParameterError: more than ``MAX_FRAMES`` frames even so (checked before allocating).
    """
    duration_s = max(0.0, float(duration_s))
    times = np.unique(np.clip(np.concatenate([[0.0, duration_s], np.asarray(events, dtype=np.float64)]),
                              0.0, duration_s))  # fmt: skip
    long = np.flatnonzero(np.diff(times) > IDLE_SPAN_S)
    if not len(long):
        frames = frame_times(duration_s, fps, what=what)
        return Timeline(frames, frames, [])
    starts, ends = times[long], times[long + 1]
    cut = np.cumsum(ends - starts - IDLE_SPAN_S)  # seconds removed up to the end of each span
    at = starts - np.concatenate([[0.0], cut[:-1]])  # where each span begins in the frames
    frames = frame_times(duration_s - float(cut[-1]), fps, what=what)  # refused if too many even so
    # Frame time -> take time, piecewise linear: IDLE_SPAN_S of frames per idle span, one to one between them.
    end = duration_s - float(cut[-1])
    knots_frame = np.concatenate([[0.0], np.column_stack([at, at + IDLE_SPAN_S]).reshape(-1), [end]])
    knots_take = np.concatenate([[0.0], np.column_stack([starts, ends]).reshape(-1), [duration_s]])
    take = np.interp(frames, knots_frame, knots_take)
    before = frames <= at[0]
    take[before] = frames[before]  # the very frame times up to the first span
    shortened = [{"start": round(a, 6), "end": round(b, 6), "at": round(f, 6), "kept_s": IDLE_SPAN_S}
                 for a, b, f in zip(starts.tolist(), ends.tolist(), at.tolist(), strict=True)]  # fmt: skip
    return Timeline(frames, take, shortened)
