"""BVH export: the humanoid skeleton (``penwalk.export.skeleton``) walking, one frame per ``--fps``.

>>> import os, tempfile
>>> from penwalk.motion.keyframes import synthesize
>>> from penwalk.export.bvh import write_bvh
>>> anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.6, "x": -0.1, "y": 0.0, "heading_deg": 0.0},
...                    {"foot": "right", "start": 0.5, "end": 1.1, "x": 0.1, "y": 0.35, "heading_deg": 0.0}])
>>> path = os.path.join(tempfile.mkdtemp(), "walk.bvh")
>>> write_bvh(anim, path)
34
>>> text = open(path).read().splitlines()
>>> text[:3], text[4]
(['HIERARCHY', 'ROOT hips', '{'], '  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation')
>>> [line for line in text if line.startswith("Frame")]
['Frames: 34', 'Frame Time: 0.0333333333']

The format as written (skeleton, Y-up axes, metres, ZXY rotations, frames, idle spans
shortened): docs/character.md, "BVH".
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import IO, Final

import numpy as np

from ..motion import keyframes as kf
from ..motion.keyframes import Animation
from ..run.fileio import atomic_open
from . import skeleton as sk
from .timeline import IDLE_SPAN_S, Timeline, timeline

CHUNK_FRAMES: Final = 4096
"""Frames posed and formatted at once: memory, not results."""
WORLD_TO_BVH: Final = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
"""penwalk's world (Z up, Y forward) -> BVH (Y up, forward -Z): ``(x, y, z) -> (x, z, -y)``."""
ROOT_CHANNELS: Final = "Xposition Yposition Zposition Zrotation Xrotation Yrotation"
JOINT_CHANNELS: Final = "Zrotation Xrotation Yrotation"


def zxy_euler_deg(m: np.ndarray) -> np.ndarray:
    """Angles (z, x, y) in degrees with ``m = Rz(z) Rx(x) Ry(y)``, for rotation matrices (..., 3, 3).

    From the product's entries: ``m[2,1] = sin x``, ``m[0,1] = -sin z cos x``,
    ``m[1,1] = cos z cos x``, ``m[2,0] = -cos x sin y``, ``m[2,2] = cos x cos y``.

    >>> from penwalk.export.rig import rot_z
    >>> [round(float(a), 6) + 0.0 for a in zxy_euler_deg(rot_z(np.array(30.0)))]
    [30.0, 0.0, 0.0]
    """
    x = np.arcsin(np.clip(m[..., 2, 1], -1.0, 1.0))
    z = np.arctan2(-m[..., 0, 1], m[..., 1, 1])
    y = np.arctan2(-m[..., 2, 0], m[..., 2, 2])
    return np.degrees(np.stack([z, x, y], axis=-1))


def hierarchy_text(figure: sk.Figure) -> str:
    """The ``HIERARCHY`` section of a figure (offsets in BVH axes, metres)."""
    offsets = sk.rest_offsets(figure) @ WORLD_TO_BVH.T
    offsets[0] = 0.0  # the root's position channels are where it is; readers differ on adding an offset to them
    ends = {j: v @ WORLD_TO_BVH.T for j, v in sk.end_site_offsets(figure).items()}
    lines = ["HIERARCHY"]

    def number(v: float) -> str:
        return f"{v + 0.0:.6f}"  # + 0.0: no "-0.000000"

    def joint(j: int, depth: int) -> None:
        pad = "  " * depth
        name = sk.JOINTS[j]
        lines.append(f"{pad}{'ROOT' if j == 0 else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {' '.join(number(c) for c in offsets[j])}")
        channels = ROOT_CHANNELS if j == 0 else JOINT_CHANNELS
        lines.append(f"{pad}  CHANNELS {len(channels.split())} {channels}")
        children = [k for k, parent in enumerate(sk.PARENTS) if parent == j]
        for child in children:
            joint(child, depth + 1)
        if not children:
            lines.extend([f"{pad}  End Site", f"{pad}  {{",
                      f"{pad}    OFFSET {' '.join(number(c) for c in ends[name])}", f"{pad}  }}"])  # fmt: skip
        lines.append(f"{pad}}}")

    joint(0, 0)
    return "\n".join(lines) + "\n"


def motion_rows(anim: Animation, times: np.ndarray, figure: sk.Figure) -> Iterator[np.ndarray]:
    """The channel values of each frame, ``CHUNK_FRAMES`` rows at a time, shape (frames, 6 + 3 (J - 1)).

    Row layout: the root's position (BVH axes, metres), then each joint's rotation in
    the order the hierarchy lists the joints (``channel_order``: depth first).
    """
    c = WORLD_TO_BVH
    order = channel_order()
    previous: np.ndarray | None = None
    for start in range(0, len(times), CHUNK_FRAMES):
        pose = sk.pose_frames(anim, times[start:start + CHUNK_FRAMES], figure)
        local = c @ pose.local_rotation @ c.T  # the same rotations in BVH's axes
        angles = zxy_euler_deg(local[:, order])  # (frames, J, 3)
        if previous is not None:  # continue the unwrapping across the pieces
            angles = np.unwrap(np.concatenate([previous[None], angles]), period=360.0, axis=0)[1:]
        else:
            angles = np.unwrap(angles, period=360.0, axis=0)
        previous = angles[-1]
        root = pose.position[:, 0] @ c.T
        yield np.concatenate([root, angles.reshape(len(angles), -1)], axis=1)


def channel_order() -> list[int]:
    """Joint indices in the order the hierarchy lists them (depth first from the root)."""
    out: list[int] = []

    def visit(j: int) -> None:
        out.append(j)
        for k, parent in enumerate(sk.PARENTS):
            if parent == j:
                visit(k)

    visit(0)
    return out


def _write_rows(f: IO[str], rows: np.ndarray) -> None:
    formats = " ".join(["%.6f"] * 3 + ["%.5f"] * (rows.shape[1] - 3))
    rows = rows + 0.0  # no -0.0
    f.write("\n".join(formats % tuple(row) for row in rows.tolist()) + "\n")


def frame_timeline(anim: Animation, fps: float | None = None) -> Timeline:
    """The BVH's frames (module docstring): ``t = k / fps`` from t = 0 to the last key, idle spans shortened.

    The events of ``penwalk.export.timeline.timeline`` are the keys of every track, less
    those inside a keyed idle span (``keyframes.idle_spans``: a run of long key intervals
    is one span, shortened once); ``take_s`` is the instant each frame poses.

    >>> from penwalk.motion.keyframes import Key, KeyframeParams, Track
    >>> still = [Key(t, (0.0, 0.0, 0.0), 0.0) for t in (0.0, 1.0, 86_401.0)]
    >>> anim = Animation({"pelvis": Track("pelvis", still)}, KeyframeParams(fps=10))
    >>> line = frame_timeline(anim)
    >>> len(line.frame_s), line.shortened   # 1 s, the day as 10 s, the last frame
    (111, [{'start': 1.0, 'end': 86401.0, 'at': 1.0, 'kept_s': 10.0}])

    Raises:
        ValueError: the animation has no keys.
        ParameterError: more than ``timeline.MAX_FRAMES`` frames even so.
    """
    if not any(t.keys for t in anim.tracks.values()):
        raise ValueError("the animation has no keys to pose the figure on")
    rate = float(anim.params.fps if fps is None else fps)
    start = min(0.0, anim.start_s)
    keyed = np.unique(np.concatenate([kf.track_columns(t).times for t in anim.tracks.values() if t.keys]))
    starts, ends, _still = kf.idle_spans(anim.tracks.values())
    if len(starts):  # a run of long intervals is one span: its inner keys are no events
        i = np.clip(np.searchsorted(starts, keyed, side="right") - 1, 0, None)
        keyed = keyed[~((keyed > starts[i]) & (keyed < ends[i]))]
    line = timeline(anim.end_s - start, rate, keyed - start, what="BVH")
    if start == 0.0:
        return line
    shift = [{**s, "start": s["start"] + start, "end": s["end"] + start, "at": s["at"] + start} for s in line.shortened]
    return Timeline(line.frame_s + start, line.take_s + start, shift)


def shortened_text(path: str | os.PathLike[str], line: Timeline) -> str:
    """The line an export prints when the BVH shortened idle spans (empty when it did not).

    >>> shortened_text("t.bvh", Timeline(np.zeros(1), np.zeros(1), [{"start": 2.0, "end": 86402.0, "at": 2.0,
    ...                                                                "kept_s": 10.0}]))
    'penwalk: t.bvh: 1 idle span shortened to 10 s of frames (take 2-86402 s, from 2 s in the file)'
    """
    if not line.shortened:
        return ""
    n = len(line.shortened)
    spans = "; ".join(f"take {s['start']:g}-{s['end']:g} s, from {s['at']:g} s in the file"
                      for s in line.shortened[:3]) + ("; ..." if n > 3 else "")  # fmt: skip
    return (f"penwalk: {os.fspath(path)}: {n} idle span{'s' if n > 1 else ''} shortened to {IDLE_SPAN_S:g} s of "
            f"frames ({spans})")


def write_bvh(anim: Animation, path: str | os.PathLike[str], *, figure: sk.Figure | None = None,
              fps: float | None = None, line: Timeline | None = None) -> int:  # fmt: skip
    """Write the animation's humanoid as BVH, atomically (staged in the active output plan); returns the frames.

    Args:
        anim: the synthesised targets.
        path: the file.
        figure: the proportions (default: the animation's, ``skeleton.figure_for``).
        fps: frames per second (default the animation's ``params.fps``).
        line: the frames (default ``frame_timeline(anim, fps)``: idle spans shortened).

    Raises:
        ValueError: no keys, or a pose that is not finite.
        ParameterError: more frames than ``timeline.MAX_FRAMES``, idle spans shortened.
    """
    figure = figure or sk.figure_for(anim.params)
    rate = float(anim.params.fps if fps is None else fps)
    times = (line or frame_timeline(anim, rate)).take_s  # the instants posed, one per frame
    with atomic_open(path, "w") as f:
        f.write(hierarchy_text(figure))
        f.write(f"MOTION\nFrames: {len(times)}\nFrame Time: {1.0 / rate:.10f}\n")
        for rows in motion_rows(anim, times, figure):
            if not np.all(np.isfinite(rows)):
                raise ValueError("the figure's pose is not finite (NaN or infinite targets)")
            _write_rows(f, rows)
    return len(times)

