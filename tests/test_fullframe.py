"""Full-frame mode: the sample table, the height calibration and the per-frame synthesis.

Accuracy is measured on simulated walks (penwalk.simulate.intuos) whose noise-free pen motion
is known (``SimulatedWalk.pen_path``): the walks run through the real pipeline
(``MemoryReplaySource`` -> ``TakeSession`` with ``TakeConfig(full_frame=True)``), and the
synthesised foot targets are compared with the pens' intended paths.
"""

from __future__ import annotations

import asyncio
import json
import math
import warnings
from unittest import mock

import numpy as np
import pytest

from penwalk._dtypes import SAMPLE_DTYPE, Kind
from penwalk.devices.decode import ReferenceDecoder
from penwalk.errors import InputFileError, ParameterError, TakeFormatError
from penwalk.fullframe import synthesis
from penwalk.fullframe.calib import PROXIMITY_HEIGHT_MM, HeightCalibration, height_from_distance
from penwalk.fullframe.samples import SampleTable, load_samples, samples_path_for, save_samples
from penwalk.fullframe.synthesis import (
    FullFrameParams,
    foot_serials,
    frame_times,
    monotone_slopes,
    pen_frames,
    synthesize_fullframe,
)
from penwalk.motion import keyframes as kf
from penwalk.run.pipeline import TakeConfig, run_take
from penwalk.simulate.intuos import simulate_walk
from penwalk.sources import MemoryReplaySource

SLIDE_THRESHOLD_MM = 5.0


def run_walk(walk, output=None):
    config = TakeConfig(full_frame=True, output=output)
    return asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, config))


class Walked:
    """A simulated walk, its pipeline session and its full-frame animation."""

    def __init__(self, path, steps, seed, fps=60.0, **kw):
        self.walk = simulate_walk(path, steps=steps, seed=seed, **kw)
        self.session = run_walk(self.walk)
        self.take = self.session.take
        self.params = FullFrameParams(fps=fps)
        self.anim = synthesize_fullframe(self.session, self.take, self.params)
        # The feet as the pens moved them, before they are planted where a pen only hovered (before the
        # first footprint, after the last, through a held pause: test_fullframe_planted.py): what
        # the pen-following tests below compare with the simulator's pen paths.
        with mock.patch.object(synthesis, "_planted", lambda track, keyed, held: track):
            self.followed = synthesize_fullframe(self.session, self.take, self.params)
        self.k = self.take.mapping.metres_per_mm

    def frames(self, foot):
        keys = self.followed.tracks[f"{foot}_foot"].keys
        t = np.array([k.time_s for k in keys])
        p = np.array([k.position for k in keys])
        h = np.array([k.heading_deg for k in keys])
        m = self.take.mapping
        x_mm = p[:, 0] / self.k + m.width_mm / 2
        y_mm = m.height_mm / 2 - p[:, 1] / self.k
        return t, x_mm, y_mm, p[:, 2] / self.k, h, keys

    def truth_spans(self, foot):
        """The pen's in-proximity spans of its noise-free path: (times, rows) per enter..exit."""
        path = self.walk.pen_path(self.walk.pens[foot])
        t = (path["t_ns"] - self.session.t0_ns) / 1e9
        spans, start = [], None
        for i, kind in enumerate(path["kind"]):
            if kind == Kind.ENTER:
                start = i
            elif kind == Kind.EXIT and start is not None:
                rows = np.arange(start + 1, i)
                spans.append((t[rows], path[rows]))
                start = None
        return spans


@pytest.fixture(scope="module")
def straight():
    # 12 steps: hover arcs, at least one swing lifted out of range, and the mid-walk pause.
    return Walked("straight", 12, 5)


@pytest.fixture(scope="module")
def slide():
    return Walked("slide", 6, 2, slide_threshold_mm=SLIDE_THRESHOLD_MM)


@pytest.fixture(scope="module")
def turn():
    return Walked("turn", 8, 4)


# -- the sample table -----------------------------------------------------------------------------


def test_samples_npz_holds_every_decoded_sample_of_both_pens(tmp_path):
    walk = simulate_walk("straight", steps=4, seed=1)
    session = run_walk(walk, output=tmp_path / "walk")
    table = load_samples(tmp_path / "walk.samples.npz")
    dec = ReferenceDecoder()
    expected = dec.decode_many([r for _, r in walk.events], [t for t, _ in walk.events])
    assert table.samples.dtype == SAMPLE_DTYPE
    assert np.array_equal(table.samples, expected)  # bit for bit what the reference decoder makes
    assert table.t0_ns == session.t0_ns == int(expected["t_ns"][0])
    assert set(np.unique(table.samples["serial"]).tolist()) == set(walk.pens.values())
    assert {Kind.ENTER, Kind.PEN, Kind.EXIT} <= set(table.samples["kind"].tolist())


def test_save_and_load_keep_the_tablet(tmp_path):
    rows = np.zeros(2, SAMPLE_DTYPE)
    rows["t_ns"] = [10, 20]
    save_samples(tmp_path / "a.samples.npz", rows, t0_ns=10, tablet={"model": "XD-0912-U", "width_mm": 304.8})
    table = load_samples(tmp_path / "a.samples.npz")
    assert table.tablet == {"model": "XD-0912-U", "width_mm": 304.8}
    assert table.seconds.tolist() == [0.0, 1e-8]
    with pytest.raises(ValueError, match="SAMPLE_DTYPE"):
        save_samples(tmp_path / "b.samples.npz", np.zeros(2), t0_ns=0)


def _npz(path, **arrays):
    with open(path, "wb") as f:
        np.savez(f, **arrays)
    return path


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p.write_bytes(b"not a zip at all"), "not a readable .npz"),
        (lambda p: _npz(p, t0_ns=np.int64(0)), "array 'samples' is missing"),
        (lambda p: _npz(p, samples=np.zeros(2, SAMPLE_DTYPE)), "array 't0_ns' is missing"),
        (lambda p: _npz(p, samples=np.zeros(3), t0_ns=np.int64(0)), "1-D array of SAMPLE_DTYPE"),
        (lambda p: _npz(p, samples=_wrong_type(), t0_ns=np.int64(0)), "field 'x' is float64, not int32"),
        (lambda p: _npz(p, samples=np.zeros(2, SAMPLE_DTYPE), t0_ns=np.float64(0.5)), "integer scalar"),
        (
            lambda p: _npz(p, samples=_unordered(), t0_ns=np.int64(0)),
            "not in time order (record 1 goes back)",
        ),
        (lambda p: _npz(p, samples=np.zeros(1, SAMPLE_DTYPE), t0_ns=np.int64(0), tablet=np.str_("{")), "invalid JSON"),
    ],
)
def test_bad_sample_files_are_take_format_errors_naming_the_file(tmp_path, make, message):
    path = tmp_path / "bad.samples.npz"
    make(path)
    with pytest.raises(TakeFormatError) as err:
        load_samples(path)
    assert str(err.value).startswith(str(path)) and message in str(err.value)


def _unordered():
    rows = np.zeros(2, SAMPLE_DTYPE)
    rows["t_ns"] = [5, 3]
    return rows


def test_missing_sample_file_says_how_to_get_one(tmp_path):
    with pytest.raises(ParameterError, match="no such file") as err:
        load_samples(tmp_path / "none.samples.npz")
    assert "--full-frame" in err.value.hint


def test_samples_path_beside_a_take():
    assert samples_path_for("d/walk.footprints.json").as_posix() == "d/walk.samples.npz"
    assert samples_path_for("d/walk.hid").as_posix() == "d/walk.samples.npz"
    assert samples_path_for("d/walk").as_posix() == "d/walk.samples.npz"
    assert samples_path_for("d/WALK.Footprints.JSON").as_posix() == "d/WALK.samples.npz"
    assert samples_path_for("d/walk.samples.npz").as_posix() == "d/walk.samples.npz"


# -- the calibration ------------------------------------------------------------------------------


def test_default_calibration_is_the_simulators_documented_model():
    cal = HeightCalibration.default()
    d = np.linspace(0, 31, 311)
    assert cal.height(d) == pytest.approx(height_from_distance(d), abs=1e-12)
    assert (np.diff(cal.height(np.arange(32))) > 0).all()
    assert cal.out_of_range_mm > PROXIMITY_HEIGHT_MM


@pytest.mark.parametrize(
    "distance, height, apex, message",
    [
        ((0,), (0.0,), 5.0, "at least two"),
        ((0, 5, 9), (0.0, 2.0), 5.0, "not 3 distance\\(s\\) and 2 height\\(s\\)"),
        ((0, 5, 5), (0.0, 1.0, 2.0), 5.0, "distances must increase strictly"),
        ((0, 5, 9), (0.0, 2.0, 2.0), 5.0, "heights must be >= 0 and increase strictly"),
        ((0, 5), (-1.0, 2.0), 5.0, "heights must be >= 0"),
        ((0, 5), (0.0, 2.0), 1.0, "out_of_range_mm 1.0 is below"),
        ((0, 5), (0.0, math.nan), 5.0, "finite"),
    ],
)
def test_bad_calibrations_are_refused(distance, height, apex, message):
    with pytest.raises(ParameterError, match=message):
        HeightCalibration(distance, height, apex)


def test_calibration_json_round_trip_and_errors(tmp_path):
    cal = HeightCalibration((0, 8, 16, 31), (0.0, 2.1, 4.6, 9.4), 14.0, "ruler")
    (tmp_path / "cal.json").write_text(json.dumps(cal.to_json()))
    assert HeightCalibration.load(tmp_path / "cal.json") == cal
    (tmp_path / "bad.json").write_text('{"format": "penwalk.height-calibration", "version": 1, "distance": [0, 1]}')
    with pytest.raises(TakeFormatError, match="bad.json: height_mm is missing"):
        HeightCalibration.load(tmp_path / "bad.json")
    (tmp_path / "down.json").write_text(json.dumps({**cal.to_json(), "height_mm": [0, 3, 2, 9.4]}))
    with pytest.raises(TakeFormatError, match="down.json: bad height calibration"):
        HeightCalibration.load(tmp_path / "down.json")
    with pytest.raises(TakeFormatError, match="not a height calibration"):
        HeightCalibration.from_json({"format": "x"}, "x.json")
    with pytest.raises(InputFileError, match="no such calibration file"):
        HeightCalibration.load(tmp_path / "none.json")


def test_a_replaced_calibration_sets_the_heights(straight):
    table = HeightCalibration((0, 31), (0.0, 31.0), 40.0, "1 mm per unit")
    with mock.patch.object(synthesis, "_planted", lambda track, keyed, held: track):  # the pens' own heights
        anim = synthesize_fullframe(straight.session, straight.take, FullFrameParams(calibration=table))
    z_default = np.array([k.position[2] for k in straight.followed.tracks["left_foot"].keys])
    z_table = np.array([k.position[2] for k in anim.tracks["left_foot"].keys])
    gaps = _gap_mask(straight, "left")
    air = (z_default > 0) & ~gaps
    # the default maps 31 units to 10 mm; this table maps them to 31 mm: 3.1 x as high
    assert z_table[air] == pytest.approx(z_default[air] * 3.1, rel=1e-9)
    assert z_table[gaps].max() == pytest.approx(40.0 * straight.k, rel=0.02)


# -- frames ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("fps", [60.0, 24.0, 29.97])
def test_one_key_per_frame_at_exactly_k_over_fps_over_the_whole_take(straight, fps):
    anim = synthesize_fullframe(straight.session, straight.take, FullFrameParams(fps=fps))
    n = math.floor(straight.take.duration * fps + 1e-9) + 1
    expected = [k / fps for k in range(n)]
    for name in kf.TRACK_NAMES:
        times = [key.time_s for key in anim.tracks[name].keys]
        assert times == expected, name  # none missing, none repeated, exactly k / fps
    assert anim.params.fps == fps


def test_frame_times_helper():
    assert frame_times(0.0, 60.0).tolist() == [0.0]
    assert frame_times(1.0, 60.0)[-1] == 1.0 and len(frame_times(1.0, 60.0)) == 61


# -- accuracy against the simulator's pen paths ---------------------------------------------------


@pytest.mark.parametrize("which", ["straight", "slide", "turn"])
@pytest.mark.parametrize("foot", ["left", "right"])
def test_foot_path_matches_the_pen_path_within_1_mm(request, which, foot):
    w = request.getfixturevalue(which)
    t, x, y, _z, _h, _keys = w.frames(foot)
    checked = 0
    for ts, rows in w.truth_spans(foot):
        sel = (t > ts[0]) & (t < ts[-1])
        ex = np.interp(t[sel], ts, rows["x_mm"])
        ey = np.interp(t[sel], ts, rows["y_mm"])
        err = np.hypot(x[sel] - ex, y[sel] - ey)
        assert err.max() < 1.0, f"{which} {foot}: {err.max():.3f} mm"
        checked += int(sel.sum())
    assert checked > 0.5 * len(t)  # most of the take is in proximity


def _decoded(w, foot):
    rows = w.session.samples()
    own = rows[(rows["serial"] == w.walk.pens[foot]) & (rows["kind"] == Kind.PEN)]
    return (own["t_ns"] - w.session.t0_ns) / 1e9, own


def _gap_mask(w, foot):
    t = np.array([k.time_s for k in w.anim.tracks[f"{foot}_foot"].keys])
    rows = w.session.samples()
    serial = w.walk.pens[foot]
    ts, _ = _decoded(w, foot)
    exits = (rows["t_ns"][(rows["serial"] == serial) & (rows["kind"] == Kind.EXIT)] - w.session.t0_ns) / 1e9
    mask = np.zeros(len(t), bool)
    for e in exits:
        i = np.searchsorted(ts, e)
        if 0 < i < len(ts):
            mask |= (t > ts[i - 1]) & (t < ts[i])
    return mask


@pytest.mark.parametrize("foot", ["left", "right"])
def test_height_is_zero_in_contact_and_monotonic_in_the_distance_field(straight, foot):
    t, _x, _y, z_mm, _h, keys = straight.frames(foot)
    ts, own = _decoded(straight, foot)
    contact = np.array([k.footprint is not None for k in keys])
    assert (z_mm[contact] == 0).all() and contact.any()
    air = ~contact & ~_gap_mask(straight, foot) & (t > ts[0]) & (t < ts[-1])
    d = np.interp(t[air], ts, own["distance"].astype(float))  # the distance field at each frame
    order = np.argsort(d, kind="stable")
    assert (np.diff(z_mm[air][order]) >= -1e-12).all()  # never lower where the pen reads farther
    assert z_mm[air].max() > 3.0  # hover arcs of 3-7 mm (and higher) are there


@pytest.mark.parametrize("foot", ["left", "right"])
def test_hover_height_matches_the_pen_height(straight, foot):
    t, _x, _y, z_mm, _h, _keys = straight.frames(foot)
    gaps = _gap_mask(straight, foot)
    for ts, rows in straight.truth_spans(foot):
        sel = (t > ts[0]) & (t < ts[-1]) & ~gaps
        true_h = np.interp(t[sel], ts, rows["height_mm"])
        # distance is whole units of 10/31 mm plus sensor noise: within about half a unit
        assert np.abs(z_mm[sel] - true_h).max() < 0.5


@pytest.mark.parametrize("foot", ["left", "right"])
def test_out_of_proximity_gaps_are_bridged_by_an_arc(straight, foot):
    t, x, y, z_mm, _h, _keys = straight.frames(foot)
    spans = straight.truth_spans(foot)
    assert len(spans) >= 2 or foot == "right"
    cal = straight.params.calibration
    bridged = 0
    for (ta, ra), (tb, rb) in zip(spans, spans[1:], strict=False):
        sel = (t > ta[-1]) & (t < tb[0])
        if not sel.any():
            continue
        bridged += 1
        zs = z_mm[sel]
        assert zs.max() > PROXIMITY_HEIGHT_MM  # above the reading range: the pen left it
        # its top: the calibration's out-of-range height, at the middle of the gap
        assert zs.max() == pytest.approx(cal.out_of_range_mm, rel=0.01)
        mid = np.argmin(np.abs(t[sel] - 0.5 * (ta[-1] + tb[0])))
        assert zs[mid] == pytest.approx(cal.out_of_range_mm, abs=0.05)
        # the arc runs from where the pen was last seen to where it comes back
        chord = math.hypot(rb["x_mm"][0] - ra["x_mm"][-1], rb["y_mm"][0] - ra["y_mm"][-1])
        steps = np.hypot(np.diff(x[sel]), np.diff(y[sel]))
        assert steps.sum() <= 1.5 * chord + 1.0
    assert bridged >= 1 or foot == "right"


def test_a_sliding_foot_slides_on_the_floor(slide):
    slides = [f for f in slide.take.footprints if f.slide]
    assert len(slides) >= 4
    for foot in ("left", "right"):
        t, x, y, z_mm, _h, keys = slide.frames(foot)
        contact = np.array([k.footprint is not None for k in keys])
        runs = []  # contact spans: runs of consecutive frames in footprints
        i = 0
        while i < len(contact):
            if contact[i]:
                j = i
                while j + 1 < len(contact) and contact[j + 1]:
                    j += 1
                runs.append((i, j))
                i = j + 1
            else:
                i += 1
        slid = 0
        for a, b in runs:
            fps_in = {keys[i].footprint for i in range(a, b + 1)}
            if not any(slide.take.footprints[f].slide for f in fps_in):
                continue
            assert (z_mm[a : b + 1] == 0).all()  # on the floor all along
            moved = math.hypot(x[b] - x[a], y[b] - y[a])
            assert moved > 2 * SLIDE_THRESHOLD_MM  # the simulator slides 3.4 x the threshold per contact
            slid += 1
        assert slid >= 2, foot


# -- headings ------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["straight", "turn"])
def test_headings_hold_the_footprint_in_contact_and_follow_the_tilt_without_lag(request, which):
    w = request.getfixturevalue(which)
    for foot in ("left", "right"):
        t, _x, _y, z_mm, h, keys = w.frames(foot)
        for i, key in enumerate(keys):
            if key.footprint is not None:
                want = w.take.footprints[key.footprint].world.heading_deg
                assert kf.wrap_deg(h[i] - want) == pytest.approx(0.0, abs=1e-9)
        gaps = _gap_mask(w, foot)
        seen = ~gaps[1:] & ~gaps[:-1]  # in a gap the heading turns as far as it must, unseen
        assert np.abs(np.diff(h))[seen].max() < 8.0  # unwrapped, no jumps at touch-down or lift-off
        for ts, rows in w.truth_spans(foot):
            sel = (t > ts[0]) & (t < ts[-1]) & ~gaps & (z_mm > 0)
            true_h = np.interp(t[sel], ts, np.unwrap(rows["heading_deg"], period=360.0))
            err = np.abs([kf.wrap_deg(v) for v in h[sel] - true_h])
            # tilt noise is +-1.5 units on 25-40: a few degrees; a lagging filter would trail the turn
            assert err.max() < 6.0, f"{which} {foot}: {err.max():.2f} deg"


def test_touch_down_heading_is_continuous(turn):
    for foot in ("left", "right"):
        _t, _x, _y, _z, h, keys = turn.frames(foot)
        for i in range(1, len(keys)):
            if keys[i].footprint is not None and keys[i - 1].footprint is None:
                assert abs(h[i] - h[i - 1]) < 2.0  # blended into the footprint's heading


# -- pelvis ---------------------------------------------------------------------------------------


def test_pelvis_follows_the_keyframe_weighting_rule_with_full_frame_feet(straight):
    anim, p = straight.anim, straight.params
    w, f = kf.pelvis_weight_of(straight.take.footprints, p.keyframe_params()), p.pelvis_phase
    for fp in straight.take.footprints:
        t = fp.start + f * (fp.end - fp.start)
        other = anim.tracks["right_foot" if fp.foot == "left" else "left_foot"]
        ox, oy, _oz, oh = kf.evaluate(other, t)
        x, y, z, h = kf.evaluate(anim.tracks["pelvis"], t)
        assert x == pytest.approx(w * fp.world.x + (1 - w) * ox, abs=2e-3)
        assert y == pytest.approx(w * fp.world.y + (1 - w) * oy, abs=2e-3)
        assert kf.wrap_deg(h - kf.blend_heading(fp.world.heading_deg, oh, w)) == pytest.approx(0.0, abs=0.5)
        # The keyframe synthesis's default --pelvis reach lowers the pelvis where a leg would not reach.
        assert 0.5 * kf.KeyframeParams().leg_length_m <= z <= p.keyframe_params().pelvis_height_m + 1e-12


def test_pelvis_weight_moves_the_pelvis_toward_the_current_foot(straight):
    heavy = straight.anim
    light = synthesize_fullframe(straight.session, straight.take, FullFrameParams(pelvis_weight=1.0))
    for fp in straight.take.footprints[2:-2]:
        t = fp.start + kf.PELVIS_PHASE * (fp.end - fp.start)  # its pelvis key
        x, y, _z, _h = kf.evaluate(light.tracks["pelvis"], t)
        assert (x, y) == pytest.approx((fp.world.x, fp.world.y), abs=2e-3)
        hx, _hy, _hz, _hh = kf.evaluate(heavy.tracks["pelvis"], t)
        assert abs(hx - fp.world.x) > abs(x - fp.world.x)


# -- pieces ---------------------------------------------------------------------------------------


def test_monotone_slopes_are_keyframe_modes_pchip_slopes():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.01, 0.1, 50))
    v = np.cumsum(rng.normal(0, 1, 50))
    v[10:15] = v[10]  # a flat stretch
    assert monotone_slopes(t, v) == pytest.approx(kf._pchip_slopes(t.tolist(), v.tolist()), abs=1e-12)


def test_curves_between_frames_never_dip_below_the_floor(straight):
    track = straight.anim.tracks["left_foot"]
    end = track.keys[-1].time_s
    z = [kf.evaluate(track, end * i / 20011)[2] for i in range(20012)]
    assert min(z) >= 0.0


def test_feet_are_bound_by_serial_whatever_the_channel(straight):
    serials = foot_serials(straight.take)
    assert serials == {straight.walk.pens["left"]: "left", straight.walk.pens["right"]: "right"}
    rows = straight.session.samples()
    # the pause makes the pens swap channels: each serial shows up on both
    for serial in serials:
        assert set(rows["channel"][rows["serial"] == serial].tolist()) == {0, 1}


def test_a_foot_without_samples_stands_where_the_other_starts(straight):
    rows = straight.session.samples()
    only_left = rows[rows["serial"] == straight.walk.pens["left"]]
    anim = synthesize_fullframe(SampleTable(only_left, straight.session.t0_ns), straight.take)
    right = anim.tracks["right_foot"].keys
    assert len(right) == 1 and right[0].position == anim.tracks["left_foot"].keys[0].position


def test_a_pen_without_data_samples_gives_no_frames():
    rows = np.zeros(2, SAMPLE_DTYPE)
    rows["kind"] = [Kind.ENTER, Kind.EXIT]
    assert pen_frames(rows, 0, [], frame_times(1.0, 60), FullFrameParams()) is None


@pytest.mark.parametrize("name, value", [("heading_window_s", 0.0), ("max_gap_s", -1.0), ("fps", 0.0)])
def test_bad_params_are_refused(name, value):
    with pytest.raises(ValueError, match=name):
        FullFrameParams(**{name: value})


def _wrong_type():
    dt = np.dtype([(n, "<f8" if n == "x" else SAMPLE_DTYPE.fields[n][0]) for n in SAMPLE_DTYPE.names])
    return np.zeros(2, dt)


def _puck_rows(tool_class, n=100):
    """A puck hovering along +x for n x 10 ms, alternating packet kinds, rotation ramping a quarter turn."""
    rows = np.zeros(n + 1, SAMPLE_DTYPE)
    rows["serial"] = 7
    rows["tool_class"] = tool_class
    rows["t_ns"] = np.arange(n + 1) * 10_000_000
    rows["kind"][0] = Kind.ENTER
    data = rows[1:]
    data["kind"] = np.where(np.arange(n) % 2, Kind.ROTATION, Kind.MOUSE4D)
    data["x"] = 10000 + 10 * np.arange(n)  # 100 mm + 0.1 mm per record
    data["y"] = 12000
    data["distance"] = 10
    data["rotation"] = np.where(data["kind"] == Kind.ROTATION, np.rint(-450 * np.arange(n) / (n - 1)), 0)
    return rows


def test_a_4d_mouse_turns_by_its_rotation_in_the_air():
    from penwalk._dtypes import ToolClass

    times = frame_times(1.0, 60.0)
    frames = pen_frames(_puck_rows(ToolClass.MOUSE4D), 0, [], times, FullFrameParams())
    # heading = -rotation x 0.2 deg (heading.ROTATION_SIGN): 0 -> 90 degrees over the second
    mid = np.flatnonzero((times > 0.2) & (times < 0.8))
    expected = 90.0 * (times[mid] - 0.01) / 0.99
    assert frames.heading_deg[mid] == pytest.approx(expected, abs=1.5)
    # both packet kinds carry the position: x follows every record
    assert frames.x_mm[mid] == pytest.approx(100.0 + 10.0 * (times[mid] - 0.01), abs=1e-9)
    assert (frames.height_mm[mid] > 0).all()


def test_a_2d_mouse_has_no_direction_of_its_own():
    from penwalk._dtypes import ToolClass

    rows = _puck_rows(ToolClass.MOUSE2D)
    rows["kind"][1:] = Kind.MOUSE
    frames = pen_frames(rows, 0, [], frame_times(1.0, 60.0), FullFrameParams())
    assert (frames.heading_deg == 0.0).all()  # rotation values are ignored: nothing turns it


def test_records_at_the_same_instant_do_not_break_the_frames():
    from penwalk._dtypes import ToolClass

    rows = _puck_rows(ToolClass.PEN)
    rows["kind"][1:] = Kind.PEN
    rows["t_ns"][5] = rows["t_ns"][4]  # two reports stamped alike, in the middle
    rows["t_ns"][-1] = rows["t_ns"][-2]  # and at the end (the last segment has no length)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no 0 / 0 on the way
        frames = pen_frames(rows, 0, [], frame_times(1.2, 60.0), FullFrameParams())
    assert np.isfinite(frames.x_mm).all() and np.isfinite(frames.height_mm).all()
