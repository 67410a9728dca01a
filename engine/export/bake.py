"""One key per frame (``--bake``): an animation's tracks resampled at every frame, for tools that want that.

>>> from penwalk.motion.keyframes import KeyframeParams, synthesize
>>> from penwalk.export.bake import bake
>>> steps = [{"foot": "left", "start": 0.0, "end": 0.5, "x": 0.0, "y": 0.0, "heading_deg": 0.0},
...          {"foot": "left", "start": 1.0, "end": 1.5, "x": 0.0, "y": 0.6, "heading_deg": 0.0}]
>>> baked = bake(synthesize(steps, KeyframeParams(fps=10)))
>>> [round(k.time_s, 6) for k in baked.tracks["left_foot"].keys][:4], len(baked.tracks["left_foot"].keys)
([0.0, 0.1, 0.2, 0.3], 16)

What it owns: the baked animation, keys at the frames of ``bvh.frame_timeline`` (``k / fps``
from t = 0, idle spans shortened and listed in ``shortened``), each with the model's own
value and derivative there (docs/keyframes.md, "Keys").
"""

from __future__ import annotations

import numpy as np

from ..motion import keyframes as kf
from .bvh import frame_timeline


def bake(anim: kf.Animation) -> kf.Animation:
    """``anim`` with a key per frame on every track that has keys (the same params, pauses and footsteps).

    Raises:
        ValueError: the animation has no keys.
        ParameterError: more frames than ``timeline.MAX_FRAMES``.
    """
    line = frame_timeline(anim)
    frame_s, take_s = line.frame_s, line.take_s
    # A shortened span runs faster in the frames than in the take: its slopes scaled by that pace.
    pace = np.gradient(take_s, frame_s) if len(frame_s) > 1 else np.ones(len(frame_s))
    tracks: dict[str, kf.Track] = {}
    for name, track in anim.tracks.items():
        if not track.keys:
            tracks[name] = track
            continue
        columns = kf.track_columns(track)
        values, arriving = kf._evaluate_pair(columns, take_s)  # their segments found once
        leaving = arriving.copy()
        # A frame on one of the track's keys (a touch-down on a frame) keeps that key's two tangents.
        at = np.clip(np.searchsorted(columns.times, take_s), 0, len(columns.times) - 1)
        on = columns.times[at] == take_s
        arriving[on], leaving[on] = columns.in_tangents[at[on]], columns.out_tangents[at[on]]
        footprints = kf._footprints_at(kf._footprint_index(track), columns, take_s)
        keys = kf._Columns(frame_s.copy(), values, arriving * pace[:, None], leaving * pace[:, None])
        tracks[name] = kf.Track(name, kf.KeyColumns(keys, footprints))
    return kf.Animation(tracks, anim.params, list(anim.pauses), list(anim.footsteps),
                        [*anim.shortened, *line.shortened])  # fmt: skip
