"""Full-frame takes stand on their feet: planted before the first footprint, after the last and through a held pause.

A full-frame foot follows its pen (tests/test_fullframe.py), but where the pen only hovers --
before its first touch-down, after its last lift-off, while both pens are lifted for a held
pause -- the foot stands on its footprint as in keyframe mode, and the figure stands over
it (docs/fullframe.md, "Planted feet"; issue 22.7: before, both feet floated 0.37 m up with
the knees folded 110 degrees, and a take began and ended with a foot hovering 0.24 m up).
"""

from __future__ import annotations

import asyncio
import json
import math
import struct

import numpy as np
import pytest

from penwalk.export import rig
from penwalk.fullframe.synthesis import FullFrameParams, synthesize_fullframe, write_fullframe_exports
from penwalk.motion import keyframes as kf
from penwalk.run.pipeline import TakeConfig, run_take
from penwalk.simulate.intuos import simulate_walk
from penwalk.sources import MemoryReplaySource

FPS = 60.0


@pytest.fixture(scope="module")
def walked():
    walk = simulate_walk("straight", steps=10, seed=7)  # a held pause mid-walk
    session = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, TakeConfig(full_frame=True)))
    anim = synthesize_fullframe(session, session.take, FullFrameParams(fps=FPS))
    return session, anim


def columns(anim, foot):
    c = kf.track_columns(anim.tracks[f"{foot}_foot"])
    return c.times, c.values


@pytest.mark.parametrize("foot", ["left", "right"])
def test_a_take_starts_and_ends_with_the_feet_planted(walked, foot):
    session, anim = walked
    t, v = columns(anim, foot)
    mine = sorted((f for f in session.take.footprints if f.foot == foot), key=lambda f: f.start)
    for span in (t < mine[0].start, t > mine[-1].end):
        assert span.sum() > 5
        assert (v[span, 2] == 0).all()  # on the floor, never hovering
        assert np.ptp(v[span, :2], axis=0).max() == 0 and np.ptp(v[span, 3]) == 0  # standing still
    first = np.flatnonzero(t >= mine[0].start)[0]  # where the pen touches: continuous
    assert np.linalg.norm(v[first, :2] - v[first - 1, :2]) < 1e-9


def test_a_held_pause_keeps_the_feet_planted_and_the_figure_standing(walked):
    session, anim = walked
    (pause,) = kf.find_pauses(session.take)
    assert pause.held and pause.duration_s > 1.0
    t = kf.track_columns(anim.tracks["left_foot"]).times
    still = (t > pause.start_s) & (t < pause.end_s - 0.5)  # before either foot lifts off for the landing
    assert still.sum() > 30
    for foot in ("left", "right"):
        _t, v = columns(anim, foot)
        assert (v[still, 2] == 0).all()
        assert np.ptp(v[still, :3], axis=0).max() < 1e-12
    legs = anim.params.legs
    keyed = kf.synthesize(session.take, anim.params)  # keyframe mode's figure, standing in the same stride
    for side in "LR":
        flex, keyed_flex = (knee_flex(a, t[still], legs, side) for a in (anim, keyed))
        assert flex.max() < 50.0  # standing, a step apart (it was 110 degrees, the feet 0.37 m up)
        assert np.abs(flex - keyed_flex).max() < 5.0
    pose = rig.pose_animation(anim, t[still], legs)
    assert all(reached.all() for reached in pose.reached.values())
    pelvis = kf.evaluate_many(anim.tracks["pelvis"], t[still])
    assert pelvis[:, 2].min() > 0.8 * legs.leg_length_m


def knee_flex(anim, times, legs, side):
    """Degrees the knee of side ``L`` or ``R`` is bent at ``times`` (0: a straight leg)."""
    pose = rig.pose_animation(anim, times, legs)
    index = {name: i for i, name in enumerate(rig.JOINTS)}
    hip, knee, ankle = (pose.position[:, index[f"{j}.{side}"]] for j in ("thigh", "shin", "foot"))
    a, b = knee - hip, ankle - knee
    return np.degrees(np.arccos(np.sum(a * b, axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))))


def test_the_planted_foot_meets_the_pen_where_it_lifts_and_lands(walked):
    session, anim = walked
    for foot in ("left", "right"):
        t, v = columns(anim, foot)
        step = np.linalg.norm(np.diff(v[:, :3], axis=0), axis=1)
        # No jump anywhere: at most what the pens themselves move in a frame (a swing's peak speed).
        assert step.max() * FPS < 8.0
    heading = kf.track_columns(anim.tracks["left_foot"]).values[:, 3]
    assert np.abs(np.diff(heading)).max() < 20.0


def test_the_fullframe_glb_carries_the_figure(tmp_path, walked):
    session, _anim = walked
    written = write_fullframe_exports(session, session.take, tmp_path / "walk", FPS)
    glb = next(p for p in written if p.suffix == ".glb")
    data = glb.read_bytes()
    (length,) = struct.unpack_from("<I", data, 12)
    doc = json.loads(data[20:20 + length])
    names = [n["name"] for n in doc["nodes"]]
    assert {"figure", "hips", "leftFoot", "rightFoot"} <= set(names)
    assert doc["skins"] and doc["asset"]["extras"]["penwalk"]["rig"]["out_of_reach_frames"] == {
        "left_foot": 0, "right_foot": 0}
    assert math.isclose(doc["asset"]["extras"]["penwalk"]["rig"]["fps"], FPS)
