"""Cost follows the data, not the clock (issue 20, outcome 5; docs/keyframes.md and docs/fullframe.md, "Idle spans").

An 8-step walk with one long gap inserted (a day, 1e6 s, 1e9 s) -- in a held pause, in a
stance the other foot swings through, in double support -- exports within a constant of
the same walk without the gap: file sizes, keys and peak Python memory (tracemalloc), for
the take's check and every export (glTF with the figure, keyframes JSON, MAXScript, STP,
the plot), and the per-frame exports (full-frame's and the BVH), whose idle spans are
shortened to ``IDLE_SPAN_S`` and said so (in the files and the summary; the BVH on stderr).  The gapped .glb passes the
Khronos validator and its feet (and the figure) stand still across a held gap.  Bounds
are "the same as without the gap, plus a constant", never a time.
"""

from __future__ import annotations

import asyncio
import copy
import functools
import json
import math
import re
import struct
import tracemalloc

import numpy as np
import pytest
from test_gltf import assert_clean, read_gltf, sample, validate

from penwalk.cli.export import export_take
from penwalk.errors import ParameterError
from penwalk.export.keyframes_json import read_keyframes
from penwalk.export.registry import default_exports
from penwalk.fullframe.samples import SampleTable
from penwalk.fullframe.synthesis import synthesize_fullframe, timeline, write_fullframe_exports
from penwalk.motion import keyframes as kf
from penwalk.motion.keyframes import IDLE_SPAN_S, evaluate, idle_grid, idle_spans
from penwalk.run.pipeline import TakeConfig, run_take
from penwalk.segment import SegmenterParams
from penwalk.simulate.intuos import simulate_walk
from penwalk.sources import MemoryReplaySource
from penwalk.take.checks import check_take, motion_params, take_animation

GAPS = (86_400.0, 1e6, 1e9)
MODES = ("pause", "stance", "double")
# What a gap may add, whatever its length: a few idle spans (a gap splits a key interval in two
# at most twice), each with ``_IDLE_EDGE_S`` of frames at either end and ``_IDLE_MIDDLE`` points
# across (``keyframes.idle_grid``): keys per track, bytes per file, and the chunks the grids are
# evaluated in (``keyframes._CHUNK`` instants) in memory.
SPANS_PER_GAP = 3
KEYS_PER_SPAN = 2 * math.ceil(kf._IDLE_EDGE_S * 30) + 2 * kf._IDLE_MIDDLE + 8
BYTES_PER_KEY = {".glb": 400, ".keyframes.json": 400, ".ms": 0, ".stp": 0}  # a .glb: three tracks' keys, or a pose
TEXT_SLACK = 200  # MAXScript and STP: larger frame numbers only
MEMORY_SLACK = 8 << 20  # bytes
# Beyond this take time float32 (glTF's key times, spec 3.6) cannot tell frames at 30 fps apart.
FLOAT32_FRAMES_UNTIL_S = 2.0**24 / 30 / 2


@functools.cache
def walk_json():
    """The 8-step walk's take (as JSON: each test gets its own copy)."""
    walk = simulate_walk(path="straight", steps=8, seed=5)
    config = TakeConfig(params=SegmenterParams(feet="auto"))
    return asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, config, save=False)).take


def walk():
    return copy.deepcopy(walk_json())


def cut_for(take, mode):
    """Where the gap goes: in a flight (a held pause), in a stance (the other foot in the air), in double support."""
    fps = sorted(take.footprints, key=lambda f: f.start)
    if mode == "pause":  # the longest span with no foot on the floor
        ends = np.maximum.accumulate([f.end for f in fps])
        i = int(np.argmax([b.start - e for b, e in zip(fps[1:], ends[:-1], strict=True)]))
        return 0.5 * (ends[i] + fps[i + 1].start)
    if mode == "stance":  # a footprint's middle, the other foot's neighbours both off the floor then
        for f in fps[2:-2]:
            mid = 0.5 * (f.start + f.end)
            if not any(g is not f and g.start <= mid <= g.end for g in fps):
                return mid
    for a, b in zip(fps, fps[1:], strict=False):  # double support: two footprints overlapping
        if b.start < a.end and a.foot != b.foot and a.start > fps[0].start:
            return 0.5 * (b.start + a.end)
    raise AssertionError(f"no place for a {mode} gap")


def gapped(gap, mode):
    """The walk with ``gap`` seconds inserted at ``cut_for(mode)``: later times move on by the gap."""
    take = walk()
    cut = cut_for(take, mode)
    for fp in take.footprints:
        fp.start += gap if fp.start >= cut else 0.0
        fp.end += gap if fp.end >= cut else 0.0
    take.duration += gap
    return take, cut


def costs(take, folder, kinds=None):
    """Per default export (and the check): (bytes written, peak traced memory); and keys per track."""
    params = motion_params(take, 30.0)
    out = {}
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        summary = check_take(take, params).summary()
        out["check"] = (0, tracemalloc.get_traced_memory()[1] - base)
        for suffix, kind in default_exports(stp=True):
            if kinds is not None and kind not in kinds:
                continue
            tracemalloc.reset_peak()
            base = tracemalloc.get_traced_memory()[0]
            try:
                written = export_take(take, {kind: str(folder / ("t" + suffix))}, params)
                size = sum(p.stat().st_size for p in written)
            except ParameterError as exc:  # refused: a one-line reason, in bounded memory
                size = str(exc)
            out[suffix] = (size, tracemalloc.get_traced_memory()[1] - base)
    finally:
        tracemalloc.stop()
    keys = {name: len(track.keys) for name, track in take_animation(take, params).tracks.items()}
    return out, keys, summary


@pytest.fixture(scope="module")
def base_costs(tmp_path_factory):
    costs(walk(), tmp_path_factory.mktemp("warm"))  # imports and caches made once, outside the measures
    return costs(walk(), tmp_path_factory.mktemp("base"))


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("gap", (600.0, *GAPS), ids=lambda g: f"{g:g}s")  # 600 s: the lowering's knots 9 s apart
def test_a_gap_costs_a_constant_whatever_its_length(gap, mode, base_costs, tmp_path):
    base, base_keys, _ = base_costs
    take, _cut = gapped(gap, mode)
    got, keys, summary = costs(take, tmp_path)
    for name, n in keys.items():
        assert n <= base_keys[name] + SPANS_PER_GAP * KEYS_PER_SPAN, (name, n, base_keys[name])
    for what, (size, peak) in got.items():
        assert peak <= base[what][1] + MEMORY_SLACK, (what, peak, base[what][1])
        if what == "check":
            continue
        if isinstance(size, str):  # only the glTF, where float32 cannot hold the take's frames apart
            assert what == ".glb" and take.duration > FLOAT32_FRAMES_UNTIL_S and "float32" in size, size
            continue
        bound = base[what][0] + TEXT_SLACK + BYTES_PER_KEY[what] * SPANS_PER_GAP * KEYS_PER_SPAN
        assert size <= bound, (what, size, base[what][0])
    assert not isinstance(got[".glb"][0], str) or gap > FLOAT32_FRAMES_UNTIL_S
    assert "idle span" in summary


@pytest.mark.parametrize("gap", GAPS, ids=lambda g: f"{g:g}s")
def test_the_plot_of_a_gapped_take_costs_what_the_plot_of_the_walk_does(gap, base_costs, tmp_path):
    from penwalk.export.plot import MAX_SAMPLES, render_plot

    take, _cut = gapped(gap, "double")
    anim = take_animation(take, motion_params(take, 30.0))
    tracemalloc.start()
    try:
        render_plot(anim, tmp_path / "t.png")
        gapped_peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        walk_take = walk()
        render_plot(take_animation(walk_take, motion_params(walk_take, 30.0)), tmp_path / "w.png")
        walk_peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert gapped_peak <= walk_peak + MEMORY_SLACK and MAX_SAMPLES <= 20000


def test_the_gapped_glb_is_valid_and_its_feet_and_figure_stand_still_across_a_held_gap(tmp_path):
    take, cut = gapped(GAPS[0], "pause")
    params = motion_params(take, 30.0)
    anim = take_animation(take, params)
    assert [p.held for p in anim.pauses if p.start_s < cut < p.end_s] == [True]
    path = tmp_path / "gap.glb"
    export_take(take, {"gltf": str(path)}, params)
    (report,) = validate(path)
    assert_clean(report)
    gltf, curves = read_gltf(path)
    start, end = cut, cut + GAPS[0] - 1.0  # the feet lift off a swing before the next touch-down, after the gap
    instants = np.linspace(start, end, 41).tolist()
    for foot in ("left_foot", "right_foot"):
        curve = curves[(foot, "translation")]
        still = [sample(curve, t) for t in instants]
        assert max(abs(a - b) for p in still for a, b in zip(p, still[0], strict=True)) <= 1e-6, foot
        assert all(evaluate(anim.tracks[foot], t)[:3] == evaluate(anim.tracks[foot], start)[:3] for t in instants)
    # The figure (LINEAR poses): held between two equal poses around the gap, with few poses between.
    for joint in ("hips", "leftFoot", "rightFoot", "leftLowerLeg", "leftUpperArm", "chest"):
        path_name = "translation" if joint == "hips" else "rotation"
        interpolation, times, values = curves[(joint, path_name)]
        first = max(i for i, t in enumerate(times) if t <= start)
        last = min(i for i, t in enumerate(times) if t >= end)
        assert interpolation == "LINEAR" and last - first <= 2 * kf._STILL_EDGE + 1, (joint, last - first)
        assert all(v == values[first] for v in values[first : last + 1]), joint
    extras = gltf.asset.extras["penwalk"]
    assert extras["rig"]["frames"] < 1000 and "shortened" not in extras  # keyed: nothing shortened


@pytest.mark.parametrize("mode", MODES)
def test_keys_of_a_gap_are_the_same_whatever_its_length(mode):
    """The keys of a day's gap are those of a gap twice as long, per track.

    Within two keys: the times at the span's ends round differently at other times, which
    may leave one knot of the lowering flat or not.  (Not much longer: past
    ``FLOAT32_FRAMES_UNTIL_S`` keys a frame apart are one float32 time, one key.)
    """
    counts = []
    for gap in (86_400.0, 2 * 86_400.0):
        take, _cut = gapped(gap, mode)
        counts.append({n: len(t.keys) for n, t in take_animation(take, motion_params(take, 30.0)).tracks.items()})
    assert counts[0].keys() == counts[1].keys()
    assert all(abs(counts[0][n] - counts[1][n]) <= 2 for n in counts[0]), counts


# --- the grid itself ---------------------------------------------------------------------------


@pytest.mark.parametrize("mode", MODES)
def test_thinning_changes_no_key_of_a_still_span_and_no_reach_of_a_moving_one(mode, monkeypatch):
    """The thinned grid against the whole one (no idle spans at all), on a 10-minute gap (one path, one machine)."""
    take, _cut = gapped(600.0, mode)
    # The grids themselves, not the fewest keys made of them (penwalk.motion.keyfit, tests/test_keyfit.py), on the
    # earlier model (flat feet, the constant pelvis lowered where needed: knots every 1/30 s); the riding pelvis on
    # rolling feet needs a few knots at most.
    monkeypatch.setattr(kf, "fit_keys", lambda times, *args, **kw: np.arange(len(times)))
    lowering = kf.KeyframeParams(foot_mode="flat", pelvis_mode="reach")
    thinned = kf.synthesize(take, lowering)
    monkeypatch.setattr(kf, "IDLE_SPAN_S", math.inf)
    whole = kf.synthesize(take, lowering)
    monkeypatch.undo()
    a, b = (kf.track_columns(anim.tracks["pelvis"]) for anim in (thinned, whole))
    if mode == "pause":  # held: every track still across the gap, the very keys of the whole grid
        # The same instants and keys, within 1e-12 (the two grids are evaluated as arrays of other
        # lengths, which NumPy's SIMD kernels may round differently in the last bit).
        assert a.times.shape == b.times.shape and a.values.shape == b.values.shape
        for got, whole in ((a.times, b.times), (a.values, b.values), (a.out_tangents, b.out_tangents)):
            np.testing.assert_allclose(got, whole, rtol=0, atol=1e-12)
        return
    assert len(a.times) < len(b.times) / 10  # moving: a bounded count of knots, not one per 1/30 s
    found = [{(f.footprint, f.foot): f.excess_m for f in kf.reach_check(anim, rate_hz=1000)}
             for anim in (thinned, whole)]  # fmt: skip
    assert found[0].keys() == found[1].keys()  # the same legs short (the lowering never goes below half a leg)
    assert all(abs(found[0][k] - found[1][k]) <= 2e-3 for k in found[0]), found
    lowest = [float(kf.evaluate_many(anim.tracks["pelvis"], np.linspace(0, take.duration, 20001))[:, 2].min())
              for anim in (thinned, whole)]
    assert lowest[0] <= lowest[1] + 1e-9  # covers the whole grid's need: never higher where it lowers most


def test_idle_grid_is_the_whole_grid_without_idle_spans():
    anim = take_animation(walk(), motion_params(walk(), 30.0))
    assert not len(idle_spans(anim.tracks.values())[0])
    t0, t1 = anim.start_s, anim.end_s
    n = math.ceil((t1 - t0) * 30)
    assert idle_grid(anim.tracks.values(), n, lambda t: (t - t0) * 30, 30.0).tolist() == list(range(n + 1))


def test_a_still_idle_span_keeps_two_points_at_each_end_and_a_moving_one_a_bounded_count():
    still = kf.Track("a", [kf.Key(0.0, (0.0, 0.0, 0.0), 0.0), kf.Key(1.0, (0.0, 0.0, 0.0), 0.0),
                           kf.Key(1e6, (0.0, 0.0, 0.0), 0.0)])  # fmt: skip
    moving = kf.Track("b", [kf.Key(0.0, (0.0, 0.0, 0.0), 0.0), kf.Key(1.0, (0.0, 0.0, 0.0), 0.0),
                            kf.Key(1e6, (1.0, 0.0, 0.0), 90.0)])  # fmt: skip
    n = 30 * 10**6
    grid = idle_grid([still], n, lambda t: t * 30, 30.0)
    assert len(grid) == 31 + 2 + 2 + 1 and grid[-1] == n  # the first second, two in, two out, the last point
    grid = idle_grid([moving], n, lambda t: t * 30, 30.0)
    assert len(grid) <= 31 + 2 * 30 + kf._IDLE_MIDDLE + 2 and np.all(np.diff(grid) >= 1.0)


# --- full-frame: per frame by nature, idle spans shortened ---------------------------------------


@functools.cache
def fullframe_walk():
    walk = simulate_walk("straight", steps=8, seed=5)
    session = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, TakeConfig(full_frame=True, fps=60.0)))
    return session.take, session.samples().copy(), int(session.t0_ns)


def fullframe_gapped(gap):
    take, rows, t0 = copy.deepcopy(fullframe_walk())
    cut = cut_for(take, "pause")
    late = (rows["t_ns"] - t0) / 1e9 >= cut
    rows["t_ns"][late] += int(gap * 1e9)
    for fp in take.footprints:
        fp.start += gap if fp.start >= cut else 0.0
        fp.end += gap if fp.end >= cut else 0.0
    take.duration += gap
    return SampleTable(rows, t0), take, cut


def test_timeline_without_idle_spans_is_every_frame():
    line = timeline(5.0, 60.0, np.linspace(0.0, 5.0, 11))
    assert line.take_s is line.frame_s and len(line.frame_s) == 301 and line.shortened == []


@pytest.mark.parametrize("gap", (0.0, *GAPS), ids=lambda g: f"{g:g}s")
def test_fullframe_exports_shorten_an_idle_span_to_the_limit_and_say_so(gap, tmp_path):
    table, take, cut = fullframe_gapped(gap)
    tracemalloc.start()
    try:
        written = write_fullframe_exports(table, take, tmp_path / "walk", 60.0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    anim = synthesize_fullframe(table, take)
    base_table, base_take, _ = fullframe_gapped(0.0)
    base = synthesize_fullframe(base_table, base_take)
    frames = {n: len(t.keys) for n, t in anim.tracks.items()}
    if gap == 0.0:
        assert anim.shortened == [] and frames == {n: len(t.keys) for n, t in base.tracks.items()}
        return
    (span,) = anim.shortened
    assert span["start"] <= cut <= span["end"] and span["end"] - span["start"] >= gap and span["kept_s"] == IDLE_SPAN_S
    # The span (the gap and the pens' own time away around the cut) lasts IDLE_SPAN_S of frames, whatever its length.
    away = span["end"] - span["start"] - gap
    for name, track in base.tracks.items():
        assert abs(frames[name] - (len(track.keys) + (IDLE_SPAN_S - away) * 60)) <= 2, (name, frames[name])
    glb, keys = written
    doc = _glb_json(glb)
    assert doc["asset"]["extras"]["penwalk"]["shortened"] == [span]
    text = json.loads(keys.read_text())
    assert text["shortened"] == [span] and read_keyframes(keys).shortened == [span]
    # Bounded whatever the gap (a day, 10^6 s, 10^9 s: the same size); the .glb holds the figure's
    # humanoid's poses too, one per frame kept (issue 22.7), about 400 kB here.
    assert glb.stat().st_size <= 6 * 100_000 and keys.stat().st_size <= 3 * 420_000
    assert peak <= 16 << 20
    if gap == GAPS[0]:
        (report,) = validate(glb)
        assert_clean(report)


def test_fullframe_feet_cross_the_shortened_span_without_a_jump():
    table, take, cut = fullframe_gapped(GAPS[0])
    anim = synthesize_fullframe(table, take)
    (span,) = anim.shortened
    for foot in ("left_foot", "right_foot"):
        columns = kf.track_columns(anim.tracks[foot])
        inside = (columns.times > span["at"] + 0.5) & (columns.times < span["at"] + span["kept_s"] - 0.5)
        assert inside.sum() >= 500
        # The pens were away: the gap's arc (docs/fullframe.md "Gaps"), shortened, with no jump between frames.
        step = np.abs(np.diff(columns.values[inside, :3], axis=0)).max()
        assert step < 0.05, (foot, step)


def _glb_json(path):
    data = path.read_bytes()
    length, kind = struct.unpack_from("<II", data, 12)
    assert kind == 0x4E4F534A
    return json.loads(data[20 : 20 + length])


def test_penwalk_export_full_frame_of_a_gapped_take_says_what_it_shortened(tmp_path, capsys):
    from penwalk.cli.main import main
    from penwalk.fullframe.samples import save_samples
    from penwalk.take.footprints import save_take

    table, take, _cut = fullframe_gapped(GAPS[0])
    save_take(take, tmp_path / "walk.footprints.json")
    save_samples(tmp_path / "walk.samples.npz", table.samples, t0_ns=table.t0_ns)
    capsys.readouterr()
    assert main(["export", str(tmp_path / "walk.footprints.json"), "--full-frame"]) == 0
    err = capsys.readouterr().err
    assert "1 idle span over 10 s" in err and "per-frame exports shorten it" in err, err
    keys = json.loads((tmp_path / "walk.fullframe.keyframes.json").read_text())
    doc = _glb_json(tmp_path / "walk.fullframe.glb")
    (span,) = keys["shortened"]
    assert doc["asset"]["extras"]["penwalk"]["shortened"] == [span] and span["end"] - span["start"] > GAPS[0]


# --- BVH: per frame by nature, idle spans shortened (penwalk.export.bvh.frame_timeline) ----------


def bvh_costs(take, path):
    """(frames, bytes, peak traced memory, stderr-free) of ``penwalk export --bvh`` of a take."""
    params = motion_params(take, 30.0)
    take_animation(take, params)  # the keys made once, outside the measure (the other exports share them)
    tracemalloc.start()
    try:
        export_take(take, {"bvh": str(path)}, params)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    text = path.read_text()
    frames = int(text.split("Frames: ", 1)[1].split("\n", 1)[0])
    return frames, path.stat().st_size, peak


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("gap", GAPS, ids=lambda g: f"{g:g}s")
def test_a_gapped_takes_bvh_costs_its_walk_plus_a_constant(gap, mode, tmp_path, capsys):
    bvh_costs(walk(), tmp_path / "warm.bvh")
    base_frames, base_size, base_peak = bvh_costs(walk(), tmp_path / "walk.bvh")
    take, _cut = gapped(gap, mode)
    capsys.readouterr()
    frames, size, peak = bvh_costs(take, tmp_path / "gap.bvh")
    err = capsys.readouterr().err
    # Each idle span the gap makes (SPANS_PER_GAP at most) is IDLE_SPAN_S of frames, whatever the gap's length.
    extra = SPANS_PER_GAP * (IDLE_SPAN_S * 30 + 1)
    assert base_frames < frames <= base_frames + extra, (frames, base_frames)
    per_frame = base_size / base_frames
    assert size <= base_size + 1.2 * per_frame * extra, (size, base_size)
    assert peak <= base_peak + MEMORY_SLACK, (peak, base_peak)
    assert re.search(r"gap\.bvh: \d idle spans? shortened to 10 s of frames", err), err


def test_the_bvh_of_a_day_long_pause_reads_back_with_the_feet_on_their_footprints(tmp_path):
    import bvhio

    from penwalk.export.bvh import frame_timeline
    from penwalk.motion.gait import foot_flat

    take, cut = gapped(GAPS[0], "pause")
    params = motion_params(take, 30.0)
    anim = take_animation(take, params)
    line = frame_timeline(anim)
    (span,) = line.shortened
    assert span["start"] <= cut <= span["end"] and span["kept_s"] == IDLE_SPAN_S
    path = tmp_path / "gap.bvh"
    export_take(take, {"bvh": str(path)}, params)
    data = bvhio.readAsBvh(str(path))
    assert data.FrameCount == len(line.frame_s)
    root = bvhio.readAsHierarchy(str(path))
    removed = span["end"] - span["start"] - span["kept_s"]
    for fp in take.footprints:  # before the span at their own time, after it IDLE_SPAN_S after its start
        flat = 0.5 * sum(foot_flat(fp.start, fp.end, fp.end - fp.start))  # the middle of foot flat
        at = flat if flat <= span["start"] else flat - removed
        root.loadPose(round(at * 30))
        p = root.filter(f"{fp.foot}Foot")[0].PositionWorld  # BVH axes: (x, up, -forward)
        ankle = params.ankle_height_m  # the ankle over its footprint at foot flat, at its height
        assert math.dist((p.x, -p.z, p.y), (fp.world.x, fp.world.y, ankle)) < 0.01, (fp.foot, flat)
