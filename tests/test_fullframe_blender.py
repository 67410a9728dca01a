"""Full-frame keyframes imported by the add-on in real Blender: the empties follow the recorded samples.

Runs tests/blender/check_import.py with the Blender venv's Python (PyPI bpy; see
tests/test_blender_addon.py) and skips, saying so, when that venv is missing.
"""

from __future__ import annotations

import asyncio
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from penwalk._dtypes import Kind
from penwalk.fullframe.synthesis import FullFrameParams, synthesize_fullframe, write_fullframe_exports
from penwalk.motion import keyframes as kf
from penwalk.run.pipeline import TakeConfig, run_take
from penwalk.simulate.intuos import simulate_walk
from penwalk.sources import MemoryReplaySource

sys.path.insert(0, str(Path(__file__).parent))
from test_blender_addon import require_blender, run_blender_check  # noqa: E402

FPS = 60.0


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    require_blender()  # before the costly set-up
    d = tmp_path_factory.mktemp("ffblender")
    walk = simulate_walk("straight", steps=6, seed=7)
    session = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, TakeConfig(full_frame=True)))
    written = write_fullframe_exports(session, session.take, d / "walk", FPS)
    keyframes = next(p for p in written if p.name.endswith(".keyframes.json"))
    glb = next(p for p in written if p.suffix == ".glb")
    anim = synthesize_fullframe(session, session.take, FullFrameParams(fps=FPS))
    n = len(anim.tracks["left_foot"].keys)
    on_frames = [k / FPS for k in range(0, n, 5)]
    between = [(k + 0.5) / FPS for k in range(1, n - 1, 11)]
    (d / "times.json").write_text(json.dumps(on_frames + between))
    results, _ = run_blender_check(
        d,
        "--fullframe", str(keyframes),
        "--probe-times", str(d / "times.json"),
        "--fullframe-gltf", str(glb),
    )  # fmt: skip
    return {
        "r": results["fullframe"],
        "gltf": results["fullframe_gltf"],
        "anim": anim,
        "on": on_frames,
        "between": between,
        "session": session,
        "walk": walk,
        "frames": n,
    }


def test_import_makes_three_empties_with_a_key_per_frame(imported):
    r = imported["r"]
    assert r["result"] == ["FINISHED"] and r["tracks"] == ["left_foot", "pelvis", "right_foot"]
    assert r["scene_fps"] == FPS
    for name in kf.TRACK_NAMES:
        counts = r["keys"][name]
        assert set(counts) == {"location[0]", "location[1]", "location[2]", "rotation_euler[2]"}
        assert set(counts.values()) == {imported["frames"]}


def test_empties_are_at_the_synthesised_pose_on_and_between_frames(imported):
    r, anim = imported["r"], imported["anim"]
    times = imported["on"] + imported["between"]
    for name in kf.TRACK_NAMES:
        for t, got in zip(times, r["poses"][name], strict=True):
            x, y, z, heading = kf.evaluate(anim.tracks[name], t)
            assert got[:3] == pytest.approx([x, y, z], abs=1e-5), (name, t)
            assert math.remainder(got[3] - math.radians(heading), 2 * math.pi) == pytest.approx(0.0, abs=1e-4)


def _planted_spans(take, foot):
    """Where a full-frame foot is planted, not following its pen (before its first footprint, after its last,
    across its swings that overlap a held pause)."""
    mine = sorted((f for f in take.footprints if f.foot == foot), key=lambda f: f.start)
    spans = [(-math.inf, mine[0].start), (mine[-1].end, math.inf)]
    for p in (p for p in kf.find_pauses(take) if p.held):
        spans += [(a.end, b.start) for a, b in zip(mine, mine[1:], strict=False)
                  if a.end < p.end_s and b.start > p.start_s]  # fmt: skip
    return spans


def test_feet_follow_the_recorded_samples(imported):
    r, session, walk = imported["r"], imported["session"], imported["walk"]
    take = session.take
    mapping = take.mapping
    rows = session.samples()
    times = np.array(imported["on"] + imported["between"])
    for foot in ("left", "right"):
        serial = walk.pens[foot]
        own = rows[rows["serial"] == serial]
        data = own[own["kind"] == Kind.PEN]
        ts = (data["t_ns"] - session.t0_ns) / 1e9
        exits = (own["t_ns"][own["kind"] == Kind.EXIT] - session.t0_ns) / 1e9
        got = np.array(r["poses"][f"{foot}_foot"])
        checked = 0
        planted = _planted_spans(take, foot)
        for t, pose in zip(times, got, strict=True):
            i = np.searchsorted(ts, t)
            if i == 0 or i == len(ts) or ((exits > ts[i - 1]) & (exits < ts[i])).any():
                continue  # outside the pen's samples, or in an out-of-proximity arc
            if any(a < t < b for a, b in planted):
                continue  # the foot stands where the pen only hovered (tests/test_fullframe_planted.py)
            x_mm, y_mm = mapping.to_tablet(pose[0], pose[1])
            ex = np.interp(t, ts, data["x"] / 100.0)
            ey = np.interp(t, ts, data["y"] / 100.0)
            assert math.hypot(x_mm - ex, y_mm - ey) < 1.0, (foot, t)  # within 1 tablet mm of the samples
            checked += 1
        assert checked > 0.3 * len(times)  # a six-step walk: its planted start, end and pause are much of it


def test_blenders_gltf_importer_plays_the_sampled_gltf_frame_by_frame(imported):
    g, anim = imported["gltf"], imported["anim"]
    assert g["result"] == ["FINISHED"] and g["tracks"] == ["left_foot", "pelvis", "right_foot"]
    n = len(imported["on"])
    for name in kf.TRACK_NAMES:
        for t, got in zip(imported["on"], g["poses"][name][:n], strict=True):
            x, y, z, heading = kf.evaluate(anim.tracks[name], t)
            assert got[:3] == pytest.approx([x, y, z], abs=1e-4), (name, t)
            assert math.remainder(got[3] - math.radians(heading), 2 * math.pi) == pytest.approx(0.0, abs=1e-3)
