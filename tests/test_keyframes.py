"""Keyframe synthesis (docs/keyframes.md): hand-computed cases and the gait rules."""

import ast
import math
from pathlib import Path

import pytest

from penwalk import _math
from penwalk.motion import animation, legs
from penwalk.motion import keyframes as kf
from penwalk.motion.keyframes import KeyframeParams, evaluate, evaluate_velocity, synthesize
from penwalk.take.footprints import Footprint, Take


def fp(foot, start, end, x, y, heading=0.0, **extra):
    return {"foot": foot, "start": start, "end": end, "x": x, "y": y, "heading_deg": heading, **extra}


# The paper's rule exactly (docs/keyframes.md, "Synthesis"): fixed pelvis height, flights keyed as walked.
PAPER = {"pelvis_mode": "fixed", "pause": "flight", "pelvis_height_m": 0.9, "foot_mode": "flat"}  # a fixed 0.9 m pelvis
# The feet of the paper's rule (the ankle on the floor from strike to toe-off) under the reach pelvis: the
# hand-computed foot rules below; the rolling feet and the riding pelvis are tests/test_motion.py's.
FLAT = {"foot_mode": "flat", "pelvis_mode": "reach"}


def smoothstep(s):
    return 3 * s * s - 2 * s**3


def frange(a, b, n):
    return [a + (b - a) * i / n for i in range(n + 1)]


THREE = [fp("left", 0.0, 0.5, -0.1, 0.0), fp("right", 0.4, 1.0, 0.1, 0.3), fp("left", 0.9, 1.5, -0.1, 0.6)]


@pytest.mark.parametrize("module", [animation, legs, _math])
def test_module_uses_only_the_standard_library_and_numpy(module):
    """The Blender add-on vendors animation.py, legs.py and _math.py: they import nothing but the stdlib and NumPy.

    Blender's Python has NumPy (the bpy wheel requires it; tests/test_blender_addon.py runs
    the vendored files in it).  The relative imports allowed are animation.py's of its
    vendored siblings legs.py and _math.py (``from .._math`` in penwalk, ``from ._math`` in the zip).
    """
    tree = ast.parse(Path(module.__file__).read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                allowed = ((animation, 1, "legs"), (animation, 2, "_math"), (animation, 1, "_math"))
                assert (module, node.level, node.module) in allowed, \
                    "only animation.py's `from .legs` and `from .._math`"
                continue
            imported.add(node.module.split(".")[0])
    stdlib = {"__future__", "bisect", "math", "collections", "dataclasses", "operator", "typing"}
    assert imported <= stdlib | {"numpy"}, imported


def test_two_footprints_hand_computed():
    # One foot, two footprints 0.5 s apart, turning 0 -> 90 degrees.
    steps = [fp("left", 0.0, 0.5, 0.0, 0.0, 0.0), fp("left", 1.0, 1.5, 0.0, 0.5, 90.0)]
    anim = synthesize(steps, KeyframeParams(lift_m=0.08, pelvis_phase=0.2, pelvis_weight=0.5, **PAPER))
    keys = anim.tracks["left_foot"].keys
    assert [k.time_s for k in keys] == [0.0, 0.5, 1.0, 1.5]
    assert [k.position for k in keys] == [(0, 0, 0), (0, 0, 0), (0, 0.5, 0), (0, 0.5, 0)]
    assert [k.heading_deg for k in keys] == [0, 0, 90, 90]
    # m = 4 * lift / T = 4 * 0.08 / 0.5 = 0.64 m/s up leaving, down arriving; zero in the stances.
    assert [k.out_tangent for k in keys] == [(0, 0, 0), (0, 0, pytest.approx(0.64)), (0, 0, 0), (0, 0, 0)]
    assert [k.in_tangent for k in keys] == [(0, 0, 0), (0, 0, 0), (0, 0, pytest.approx(-0.64)), (0, 0, 0)]
    assert [k.footprint for k in keys] == [0, 0, 1, 1]
    # Mid-gap: half way, apex, half turned.
    assert evaluate(anim.tracks["left_foot"], 0.75) == pytest.approx((0.0, 0.25, 0.08, 45.0))
    # s = 1/4: smoothstep = 0.15625; z = m T s (1 - s) = 0.64 * 0.5 * 0.25 * 0.75 = 0.06.
    assert evaluate(anim.tracks["left_foot"], 0.625) == pytest.approx((0.0, 0.078125, 0.06, 14.0625))
    # The right foot never steps: one key standing at the left foot's first footprint.
    assert [(k.time_s, k.position) for k in anim.tracks["right_foot"].keys] == [(0.0, (0, 0, 0))]
    # Pelvis: keys at start + 0.2 * 0.5; with no other foot it follows the current one.
    pelvis = anim.tracks["pelvis"].keys
    assert [k.time_s for k in pelvis] == pytest.approx([0.1, 1.1])
    assert [k.position for k in pelvis] == [(0, 0, 0.9), (0, 0.5, 0.9)]
    assert [k.heading_deg for k in pelvis] == [0, 90]
    assert all(k.in_tangent == k.out_tangent == (0, 0, 0) for k in pelvis)  # zero at first and last key


def test_three_footprints_hand_computed():
    anim = synthesize(THREE, KeyframeParams(lift_m=0.08, pelvis_phase=0.2, pelvis_weight=0.5, **PAPER))
    left, right, pelvis = (anim.tracks[n].keys for n in ("left_foot", "right_foot", "pelvis"))
    assert [k.time_s for k in left] == [0.0, 0.5, 0.9, 1.5]
    assert left[1].out_tangent[2] == pytest.approx(0.8)  # 4 * 0.08 / 0.4
    assert left[2].in_tangent[2] == pytest.approx(-0.8)
    assert [k.time_s for k in right] == [0.4, 1.0]
    assert all(k.in_tangent == k.out_tangent == (0, 0, 0) for k in right)
    # Pelvis keys at 0.0 + 0.1, 0.4 + 0.12, 0.9 + 0.12.
    assert [k.time_s for k in pelvis] == pytest.approx([0.1, 0.52, 1.02])
    # 0.1: left at (-0.1, 0), right holds its first pose (0.1, 0.3) -> (0, 0.15).
    # 0.52: right at (0.1, 0.3); left in the air, s = 0.02 / 0.4 = 0.05, y = 0.6 * smoothstep(0.05).
    # 1.02: left at (-0.1, 0.6); right holds its last pose (0.1, 0.3) -> (0, 0.45).
    y_mid = 0.5 * (0.3 + 0.6 * smoothstep(0.05))
    assert y_mid == pytest.approx(0.152175)
    assert [k.position for k in pelvis] == [
        pytest.approx((0.0, 0.15, 0.9)),
        pytest.approx((0.0, y_mid, 0.9)),
        pytest.approx((0.0, 0.45, 0.9)),
    ]
    # Middle pelvis slope: Fritsch-Butland weighted harmonic mean of the secants.
    h0, h1 = 0.42, 0.5
    d0, d1 = (y_mid - 0.15) / h0, (0.45 - y_mid) / h1
    w0, w1 = 2 * h1 + h0, h1 + 2 * h0
    assert pelvis[1].out_tangent == pytest.approx((0.0, (w0 + w1) / (w0 / d0 + w1 / d1), 0.0))
    assert pelvis[1].in_tangent == pelvis[1].out_tangent


@pytest.mark.parametrize("gap", [0.1, 0.25, 0.4, 0.8, 1.7])
@pytest.mark.parametrize("lift", [0.02, 0.08, 0.3])
def test_apex_within_ten_percent_of_lift(gap, lift):
    steps = [fp("right", 0.2, 0.8, 0.2, 0.0, 10.0), fp("right", 0.8 + gap, 1.4 + gap, 0.25, 0.7, -20.0)]
    track = synthesize(steps, KeyframeParams(lift_m=lift, **FLAT)).tracks["right_foot"]
    zs = [evaluate(track, t)[2] for t in frange(0.8, 0.8 + gap, 2000)]
    assert abs(max(zs) - lift) <= 0.1 * lift
    assert min(zs) >= -1e-12  # never below the floor
    # The apex is in the middle of the gap.
    assert zs.index(max(zs)) == pytest.approx(1000, abs=2)


def test_stance_foot_does_not_move():
    steps = [fp("left", 0.0, 0.7, 0.3, -0.2, 33.0), fp("left", 1.1, 1.9, 0.1, 0.5, 350.0), fp("right", 0.5, 1.3, 1, 1)]
    track = synthesize(steps, KeyframeParams(**FLAT)).tracks["left_foot"]
    for start, end, pose in ((0.0, 0.7, (0.3, -0.2, 0.0, 33.0)), (1.1, 1.9, (0.1, 0.5, 0.0, 33.0 + (350 - 33 - 360)))):
        for t in frange(start, end, 300):
            assert evaluate(track, t) == pose
            if t < end:
                assert evaluate_velocity(track, t) == (0.0, 0.0, 0.0, 0.0)
    # Before the first key and after the last: constant.
    assert evaluate(track, -5.0) == (0.3, -0.2, 0.0, 33.0)
    assert evaluate(track, 99.0) == evaluate(track, 1.9)


def test_vertical_tangent_matches_the_curve():
    steps = [fp("left", 0.0, 0.5, 0, 0), fp("left", 1.0, 1.5, 0, 0.5)]
    track = synthesize(steps, KeyframeParams(lift_m=0.1, **FLAT)).tracks["left_foot"]
    assert evaluate_velocity(track, 0.5)[2] == pytest.approx(0.8)  # leaves upward at 4 * 0.1 / 0.5
    assert evaluate_velocity(track, 1.0 - 1e-9)[2] == pytest.approx(-0.8, rel=1e-6)
    assert evaluate_velocity(track, 0.5)[:2] == (0.0, 0.0)  # horizontal motion eased


@pytest.mark.parametrize("weight", [0.0, 1.0])
def test_weights_zero_and_one(weight):
    anim = synthesize(THREE, KeyframeParams(pelvis_weight=weight, pelvis_phase=0.5, **PAPER))
    by_fp = {k.footprint: k for k in anim.tracks["pelvis"].keys}
    for i, step in enumerate(THREE):
        key = by_fp[i]
        other = anim.tracks["right_foot" if step["foot"] == "left" else "left_foot"]
        assert key.time_s == pytest.approx(step["start"] + 0.5 * (step["end"] - step["start"]))
        if weight == 1.0:
            expected = (step["x"], step["y"])
        else:
            expected = evaluate(other, key.time_s)[:2]
        assert key.position == pytest.approx((*expected, 0.9))


def test_weight_zero_uses_the_other_foot_in_the_air():
    # The right footprint's pelvis key falls while the left foot is mid-swing.
    steps = [fp("left", 0.0, 0.4, 0, 0), fp("right", 0.3, 1.3, 0.2, 0.4), fp("left", 0.6, 1.0, 0, 0.8)]
    anim = synthesize(steps, KeyframeParams(pelvis_weight=0.0, pelvis_phase=0.2, **PAPER))
    key = [k for k in anim.tracks["pelvis"].keys if k.footprint == 1][0]
    assert key.time_s == pytest.approx(0.5)  # mid-gap of the left foot (0.4 .. 0.6)
    assert key.position == pytest.approx((0.0, 0.4, 0.9))  # left foot half way from y=0 to y=0.8


def test_circular_average_across_180():
    # Left at 170 deg from 0 to 1 s, right at -170 deg from 0.5 to 1.5 s: pelvis keys at 0.2 and 0.7.
    steps = [fp("left", 0.0, 1.0, -0.1, 0, 170.0), fp("right", 0.5, 1.5, 0.1, 0, -170.0)]
    # 0.2: 170 + (1 - w) * wrap(-170 - 170 = 20); 0.7: -170 + (1 - w) * (-20), unwrapped near the first.
    for weight, expected in (
        (0.5, [180.0, 180.0]),
        (0.75, [175.0, 185.0]),
        (0.25, [185.0, 175.0]),
        (1.0, [170.0, 190.0]),
        (0.0, [190.0, 170.0]),
    ):
        params = KeyframeParams(pelvis_weight=weight, pelvis_phase=0.2, **PAPER)
        pelvis = synthesize(steps, params).tracks["pelvis"].keys
        assert [k.time_s for k in pelvis] == pytest.approx([0.2, 0.7])
        assert [k.heading_deg for k in pelvis] == pytest.approx(expected)
    # A naive arithmetic mean would give 0 (facing the other way).
    assert kf.blend_heading(170.0, -170.0, 0.5) == 180.0
    assert kf.blend_heading(-10.0, 10.0, 0.5) == 0.0
    assert kf.blend_heading(90.0, -90.0 + 1e-9, 0.5) == pytest.approx(0.0, abs=1e-6)


def test_pelvis_keys_at_one_instant_are_merged():
    steps = [fp("left", 0.0, 1.0, -0.1, 0, 170.0), fp("right", 0.0, 1.0, 0.1, 0.2, -170.0)]
    pelvis = synthesize(steps, KeyframeParams(pelvis_weight=0.75, pelvis_phase=0.2, **PAPER)).tracks["pelvis"].keys
    # 175 (left current) and -175 (right current) merge on the circle to 180; x, y to the mean.
    assert len(pelvis) == 1
    assert pelvis[0].time_s == pytest.approx(0.2)
    assert pelvis[0].heading_deg == pytest.approx(180.0)
    assert pelvis[0].position == pytest.approx((0.0, 0.1, 0.9))


def test_headings_unwrap_across_the_seam():
    steps = [
        fp("left", 0.0, 0.4, 0, 0, 170.0),
        fp("left", 0.8, 1.2, 0, 0.5, -170.0),
        fp("left", 1.6, 2.0, 0, 1.0, -150.0),
        fp("right", 0.4, 0.8, 0.2, 0.25, 175.0),
    ]
    anim = synthesize(steps, KeyframeParams(**FLAT))
    assert [k.heading_deg for k in anim.tracks["left_foot"].keys] == [170, 170, 190, 190, 210, 210]
    assert evaluate(anim.tracks["left_foot"], 0.6)[3] == pytest.approx(180.0)  # through 180, not through 0
    hs = [k.heading_deg for k in anim.tracks["pelvis"].keys]
    assert all(abs(b - a) < 180 for a, b in zip(hs, hs[1:], strict=False))
    assert all(150 < h < 220 for h in hs)


def test_double_support_and_pelvis_monotone():
    # A walk where the feet overlap in time (double support) and steps forward 0.3 m each.
    steps = []
    for i in range(8):
        foot = "left" if i % 2 == 0 else "right"
        steps.append(fp(foot, 0.5 * i, 0.5 * i + 0.7, -0.1 if foot == "left" else 0.1, 0.3 * i))
    anim = synthesize(steps, KeyframeParams(lift_m=0.08, pelvis_phase=0.2, pelvis_weight=0.5, **PAPER))
    pelvis = anim.tracks["pelvis"]
    ys = [evaluate(pelvis, t)[1] for t in frange(0, 4.5, 900)]
    assert all(b >= a - 1e-12 for a, b in zip(ys, ys[1:], strict=False))  # never walks backwards
    assert all(evaluate(pelvis, t)[2] == 0.9 for t in frange(0, 4.5, 50))
    times = pelvis.times
    assert all(b > a for a, b in zip(times, times[1:], strict=False))


def test_slide_stays_on_the_floor_and_short_gaps_widen_to_one_frame():
    steps = [fp("left", 0.0, 0.5, 0, 0), fp("left", 0.5, 1.0, 0, 0.2, slide=True), fp("left", 1.01, 1.5, 0, 0.4)]
    track = synthesize(steps, KeyframeParams(fps=25.0, **FLAT)).tracks["left_foot"]
    times = track.times
    # Gap 0 -> [0.48, 0.52]; gap 0.01 -> [0.985, 1.025]: one frame (0.04 s) around each middle.
    assert times == pytest.approx([0.0, 0.48, 0.52, 0.985, 1.025, 1.5])
    assert all(b > a for a, b in zip(times, times[1:], strict=False))
    assert all(evaluate(track, t)[2] == 0.0 for t in frange(0.0, 1.5, 600))
    assert evaluate(track, 0.5)[1] == pytest.approx(0.1)


def test_same_foot_overlap_is_rejected_naming_the_footprints():
    steps = [fp("left", 0.0, 1.0, 0, 0, index=4), fp("left", 0.0, 1.0, 0, 1, index=5)]
    with pytest.raises(ValueError, match="footprints 4 and 5 of the left foot overlap"):
        synthesize(steps, KeyframeParams(**FLAT))


def test_zero_length_footprint_gives_one_key():
    steps = [fp("right", 0.0, 0.3, 0, 0), fp("right", 0.6, 0.6, 0, 0.3), fp("right", 0.9, 1.2, 0, 0.6)]
    keys = synthesize(steps, KeyframeParams(lift_m=0.08, **FLAT)).tracks["right_foot"].keys
    assert [k.time_s for k in keys] == [0.0, 0.3, 0.6, 0.9, 1.2]
    mid = keys[2]
    assert mid.in_tangent[2] == pytest.approx(-4 * 0.08 / 0.3)
    assert mid.out_tangent[2] == pytest.approx(4 * 0.08 / 0.3)


def test_one_footprint_take():
    params = KeyframeParams(pelvis_phase=0.2, pelvis_weight=0.5, **PAPER)
    anim = synthesize([fp("right", 2.0, 2.5, 1.0, 2.0, 45.0)], params)
    for name in ("left_foot", "right_foot"):
        assert evaluate(anim.tracks[name], 0.0) == (1.0, 2.0, 0.0, 45.0)
    assert [k.time_s for k in anim.tracks["right_foot"].keys] == [2.0, 2.5]
    assert [(k.time_s, k.position) for k in anim.tracks["pelvis"].keys] == [(2.1, (1.0, 2.0, 0.9))]
    assert (anim.start_s, anim.end_s) == (2.0, 2.5)


def test_empty_take():
    anim = synthesize([])
    assert all(not t.keys for t in anim.tracks.values())
    with pytest.raises(ValueError, match="track 'pelvis' has no keys"):
        evaluate(anim.tracks["pelvis"], 0.0)


def test_input_order_does_not_matter_and_take_objects_work():
    take = Take.new(model="XD-0912-U", scale=25)
    for i, (foot, start, x, y, h) in enumerate(
        [("left", 0.0, 140, 150, 0), ("right", 0.5, 165, 140, -5), ("left", 1.0, 140, 125, 10)]
    ):
        take.add(
            Footprint(
                index=i,
                foot=foot,
                start=start,
                end=start + 0.6,
                x_mm=x,
                y_mm=y,
                heading_deg=h,
                serial=1 if foot == "left" else 2,
            )
        )
    from_take = synthesize(take, KeyframeParams(**FLAT))
    dicts = [
        {
            "foot": f.foot,
            "start": f.start,
            "end": f.end,
            "index": f.index,
            "world": {"x": f.world.x, "y": f.world.y, "heading_deg": f.world.heading_deg},
        }
        for f in reversed(take.footprints)
    ]
    from_dicts = synthesize(dicts, KeyframeParams(**FLAT))
    for name in kf.TRACK_NAMES:
        assert from_take.tracks[name].keys == from_dicts.tracks[name].keys
    # The parsed footprints JSON works too (its footprints carry nested "world" poses).
    from_json = synthesize(take.to_json(), KeyframeParams(**FLAT))
    for name in kf.TRACK_NAMES:  # to_json rounds world coordinates to micrometres
        pairs = list(zip(from_json.tracks[name].keys, from_take.tracks[name].keys, strict=True))
        assert all(a.time_s == b.time_s and a.position == pytest.approx(b.position, abs=1e-6) for a, b in pairs)
    # World coordinates are used, not tablet millimetres.
    first = take.footprints[0].world
    assert from_take.tracks["left_foot"].keys[0].position[:2] == (first.x, first.y)


@pytest.mark.parametrize(
    "bad, message",
    [
        ({"foot": "middle"}, "footprint 0: foot must be 'left' or 'right'"),
        ({"start": "soon"}, "footprint 0: needs numeric"),
        ({"end": -1.0}, "footprint 0: end -1.0 is before start 0.0"),
        ({"x": math.nan}, "must be finite"),
    ],
)
def test_bad_footprints_are_named(bad, message):
    with pytest.raises(ValueError, match=message):
        synthesize([{**fp("left", 0.0, 0.5, 0, 0), **bad}])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"lift_m": -0.1},
        {"pelvis_phase": 1.5},
        {"pelvis_weight": -0.01},
        {"pelvis_weight": math.nan},
        {"fps": 0},
        {"pelvis_height_m": math.inf},
    ],
)
def test_invalid_params(kwargs):
    name = next(iter(kwargs))
    with pytest.raises(ValueError, match=f"KeyframeParams.{name}"):
        KeyframeParams(**kwargs)
