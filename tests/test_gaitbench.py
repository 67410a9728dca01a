"""The gait bench: BVH reading and forward kinematics, footprints from a capture, the measures.

Pinned on hand-built data and analytic curves; the bench's own numbers are measured, not
asserted (``penwalk bench --only gait``), beyond their plausibility for real human motion.
"""

import itertools
import math

import numpy as np
import pytest

from penwalk.benchmarks import gait as bench
from penwalk.benchmarks import gaitmetrics as gm
from penwalk.benchmarks.mocap import (
    CLIPS,
    CMU_METRES_PER_UNIT,
    extract_footprints,
    floor_plane,
    forward_kinematics,
    heading_of,
    load_clip,
    read_bvh,
    to_world,
)

TWO_JOINTS = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Leg
  {
    OFFSET 0 -2 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 1 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 0 0 0 0 0 0
0 0 0 90 0 90 0 0 0
"""


def test_bvh_forward_kinematics_composes_the_channels_in_their_order():
    motion = read_bvh(TWO_JOINTS)
    assert [j.name for j in motion.joints] == ["Hips", "Leg"] and motion.frame_time_s == 0.5
    positions, _, ends = forward_kinematics(motion)
    assert positions[0, 0] == pytest.approx([1, 2, 3]) and positions[0, 1] == pytest.approx([1, 0, 3])
    assert ends[0, 1] == pytest.approx([2, 0, 3])
    # Zrotation 90 then Xrotation 90 is Rz @ Rx: (0, -2, 0) -> (0, 0, -2) -> (0, 0, -2);
    # the end site's (1, 0, 0) -> (1, 0, 0) -> (0, 1, 0). Rx @ Rz would give (0, 0, 1) instead.
    assert positions[1, 1] == pytest.approx([0, 0, -2], abs=1e-12)
    assert ends[1, 1] == pytest.approx([0, 1, -2], abs=1e-12)


def test_bvh_errors_name_what_is_wrong():
    with pytest.raises(ValueError, match="expected 'HIERARCHY'"):
        read_bvh("MOTION")
    with pytest.raises(ValueError, match="2 frames x 9 channels"):
        read_bvh(TWO_JOINTS.replace("0 0 0 90 0 90 0 0 0\n", ""))


def test_y_up_becomes_penwalks_z_up_in_metres():
    assert to_world(np.array([1.0, 2.0, 3.0]), 1.0) == pytest.approx([1.0, -3.0, 2.0])
    assert CMU_METRES_PER_UNIT == pytest.approx(0.0254 / 0.45)


def test_the_units_give_human_legs_and_hips():
    # Hip joint to ankle is about 0.49 of stature (Winter's segment table: hip 0.530, ankle
    # 0.039), so 0.75-0.95 m for adults of 1.55-1.95 m; hip joints 0.15-0.25 m apart.
    for name in CLIPS:
        clip = load_clip(name)
        assert 0.75 < clip.leg_length_m < 0.95 and 0.15 < clip.hip_width_m < 0.25
        assert 0.9 * clip.leg_length_m < clip.pelvis_height_m < 1.02 * clip.leg_length_m


def _stepping_foot(fps=30.0, x=0.3, shift=0.0):
    """One foot walking along +Y: stance 0.5-1.0 s at y = 1 and 1.5-2.0 s at y = 2, toes along +Y.

    The first stance frame strikes with the toes 20 degrees up about the heel, the last (at
    1.0 s and 2.0 s) lifts the heel 30 degrees about the ball; swings arc 15 cm up. ``shift``
    moves the walk later in time by that many seconds (and ``shift`` metres back).
    """
    t = np.arange(0.0, 2.0 + 1e-9, 1.0 / fps)
    local = {"heel": np.array([0.0, -0.05, 0.0]), "ankle": np.array([0.0, 0.0, 0.07]),
             "ball": np.array([0.0, 0.15, 0.0]), "toe": np.array([0.0, 0.2, 0.0])}  # fmt: skip
    points = {k: np.zeros((len(t), 3)) for k in local}
    for i, t_own in enumerate(t):
        ti = t_own - shift + 1.0  # a second behind the walk's start, so a shift keeps it in range
        phase = ti % 1.0
        stance = phase >= 0.5 - 1e-9
        y = math.floor(ti + 1e-9) - 1.0 + (1.0 if stance else phase / 0.5)
        lift = 0.0 if stance else 0.15 * math.sin(math.pi * phase / 0.5)
        pitch, pivot = 0.0, "heel"
        if stance and abs(phase - 0.5) < 1e-6:
            pitch = 20.0
        if abs(phase) < 1e-6 or abs(phase - 1.0) < 1e-6:
            pitch, pivot = -30.0, "ball"
        c, s = math.cos(math.radians(pitch)), math.sin(math.radians(pitch))
        for k, p in local.items():
            d = p - local[pivot]
            rotated = local[pivot] + np.array([d[0], c * d[1] - s * d[2], s * d[1] + c * d[2]])
            points[k][i] = rotated + np.array([x, y, lift])
    return t, points


def test_footprints_are_the_contacts_a_pen_would_mark():
    t, foot = _stepping_foot()
    prints = extract_footprints(t, {"left": foot})
    stances = [p for p in prints if p.start >= 0.4]  # the clip's first frame is a toe-off: cut, left out
    assert [(p.foot, round(p.start, 3), round(p.end, 3)) for p in stances] == [("left", 0.5, 1.0), ("left", 1.5, 2.0)]
    for p, y in zip(stances, (1.0, 2.0), strict=True):
        assert (p.x, p.y) == (pytest.approx(0.3), pytest.approx(y))  # the ankle's ground projection at foot-flat
        assert p.heading_deg == pytest.approx(0.0, abs=1e-9)  # heel to toe along +Y
    assert stances[0].pitch_strike_deg == pytest.approx(20.0, abs=1e-6)
    assert stances[0].pitch_off_deg == pytest.approx(-30.0, abs=1e-6)


def test_two_contacts_cut_by_the_first_frame_are_in_the_order_they_end():
    # A clip starting in double support: the trailing foot (down until 0.1 s) struck before the
    # leading one (down until 0.3 s), whatever the feet are called.
    t, trailing = _stepping_foot(x=0.5, shift=0.1)
    _, leading = _stepping_foot(x=0.3, shift=0.3)
    for names in (("right", "left"), ("left", "right")):
        prints = extract_footprints(t, dict(zip(names, (trailing, leading), strict=True)))
        first = [(p.foot, p.start, round(p.end, 3)) for p in prints[:2]]
        assert first == [(names[0], 0.0, 0.1), (names[1], 0.0, 0.3)]
        assert all(a.foot != b.foot for a, b in itertools.pairwise(prints))


def test_a_contact_missing_one_frame_is_one_footprint_but_two_frames_part_it():
    t, foot = _stepping_foot()
    i = int(np.searchsorted(t, 0.75))  # mid-stance of the first contact (0.5-1.0 s)
    parted = [(0.5, round(t[i - 1], 3)), (round(t[i + 2], 3), 1.0), (1.5, 2.0)]
    for gap, expected in ((1, [(0.5, 1.0), (1.5, 2.0)]), (2, parted)):
        lifted = {k: p.copy() for k, p in foot.items()}
        for p in lifted.values():
            p[i : i + gap, 2] += 0.1  # the foot off the floor for ``gap`` frames
        prints = [p for p in extract_footprints(t, {"left": lifted}) if p.start >= 0.4]
        assert [(round(p.start, 3), round(p.end, 3)) for p in prints] == expected


def test_headings_and_a_sloping_floor():
    assert heading_of(np.array([0.0, 1.0])) == pytest.approx(0.0)
    assert heading_of(np.array([-1.0, 0.0])) == pytest.approx(90.0)  # facing -X, counterclockwise
    t, left = _stepping_foot()
    _, right = _stepping_foot(x=0.5, shift=0.5)
    points = [p + np.column_stack([np.zeros(len(t)), np.zeros(len(t)), 0.02 * p[:, 1]])
              for foot in (left, right) for p in foot.values()]
    a, b, c = floor_plane(points)
    grid = np.array([(x, y) for x in (0.3, 0.4, 0.5) for y in np.linspace(0.0, 2.0, 9)])
    floor = a + b * grid[:, 0] + c * grid[:, 1]
    assert floor == pytest.approx(0.02 * grid[:, 1], abs=0.003)  # a 4 cm rise over the walk, to 3 mm


def test_moving_average_and_acceleration_of_a_parabola_are_exact():
    fps = 30.0
    t = np.arange(0, 1, 1 / fps)
    assert gm.moving_average3(2 * t + 1) == pytest.approx((2 * t + 1)[1:-1])
    a = gm.vertical_acceleration(0.5 * 9.81 * t**2, fps)
    assert a == pytest.approx(np.full(len(t) - 4, 9.81), rel=1e-9)


def test_peak_acceleration_of_a_sine_is_its_sampled_amplitude():
    fps, amplitude, period = 30.0, 0.02, 0.55
    t = np.arange(0, 3, 1 / fps)
    w, dt = 2 * math.pi / period, 1 / fps
    expected = amplitude * w**2 * (1 + 2 * math.cos(w * dt)) / 3 * (2 - 2 * math.cos(w * dt)) / (w * dt) ** 2
    assert gm.peak_vertical_acceleration(amplitude * np.sin(w * t), fps) == pytest.approx(expected, rel=0.01)


def test_rise_and_fall_and_the_time_of_the_low_per_step():
    t = np.arange(0, 2, 1 / 60)
    z = 0.9 + 0.015 * np.cos(2 * np.pi * t / 0.5)  # highest at each strike, lowest half a step on
    strikes = [0.0, 0.5, 1.0, 1.5]
    assert gm.rise_and_fall(t, z, strikes) == pytest.approx([0.03] * 3, abs=1e-6)
    assert gm.low_times(t, z, strikes) == pytest.approx([0.25] * 3, abs=1 / 60)
    late = 0.9 - 0.015 * np.cos(2 * np.pi * (t + 0.1) / 0.5)  # lowest 0.1 s before each strike
    assert gm.low_times(t, late, strikes) == pytest.approx([-0.1] * 3, abs=1 / 60)


def test_correlation_of_curves():
    t = np.linspace(0, 2, 61)
    z = np.sin(3 * t)
    assert gm.correlation(z, 2 * z + 1) == pytest.approx(1.0)
    assert gm.correlation(z, -z) == pytest.approx(-1.0)
    assert math.isnan(gm.correlation(z, np.ones_like(z)))


def test_offset_along_the_path_and_sway_toward_the_stance_foot():
    ahead = gm.along_path_offsets(np.array([[-0.1, 0.0]]), np.array([[0.0, 0.0]]), np.array([90.0]))
    assert ahead == pytest.approx([0.1])  # facing -X, 0.1 m along it
    feet = np.array([[-0.1, 0.0], [0.1, 0.7], [-0.1, 1.4], [0.1, 2.1]])  # alternating, along +Y
    pelvis = np.array([[-0.025, 0.0], [0.025, 0.7], [-0.025, 1.4], [0.025, 2.1]])  # 2.5 cm toward each
    offsets = gm.sway_offsets(pelvis, feet)
    assert offsets == pytest.approx([0.025, 0.025]) and 2 * offsets.mean() == pytest.approx(0.05)


def test_the_ankle_rises_above_its_stance_level_in_swing():
    t = np.arange(0, 2, 1 / 30)
    z = np.where((t > 0.6) & (t < 1.0), 0.07 + 0.12 * np.sin(np.pi * (t - 0.6) / 0.4), 0.07)
    assert gm.swing_rises(t, z, [(0.0, 0.6), (1.0, 1.6)]) == pytest.approx([0.12], abs=0.005)


# Issue 22.8's walks of 1.3-1.6 m/s (subjects 39, 7, 8 and 16), and the walks either side of that range.
IN_RANGE_WALKS = ("39_03", "07_01", "39_10", "08_02", "16_47")
WALKS = ("35_05", "07_11", *IN_RANGE_WALKS, "16_58")


def test_the_walks_in_issue_22s_range_mark_alternating_human_steps():
    # Each walk of 1.3-1.6 m/s (issue 22.8), and subject 16's other at 1.29 m/s, gives its pens left,
    # right, left ... with steps of 0.6-0.9 m (the 35_05 walk at 1.2 m/s steps 0.67-0.72 m, the
    # 07_11 walk at 1.7 m/s 0.85-0.91 m).
    for name in (*IN_RANGE_WALKS, "16_58"):
        prints = load_clip(name).footprints
        pairs = list(itertools.pairwise(prints))
        assert len(prints) >= 4 and all(a.foot != b.foot for a, b in pairs)
        steps = [math.hypot(b.x - a.x, b.y - a.y) for a, b in pairs]
        assert all(0.6 < step < 0.9 for step in steps), (name, steps)


def test_turned_footprints_travel_along_plus_y_and_their_headings_turn_with_them():
    for name in CLIPS:
        clip = load_clip(name)
        turned = bench.turned_footprints(clip)
        ys = [f.y for f in turned]
        assert ys == sorted(ys) and ys[-1] - ys[0] > 1.0  # forward is +Y ...
        assert all(abs((f.heading_deg + 180.0) % 360.0 - 180.0) < 25.0 for f in turned)  # ... heel to toe too
        assert [(f.foot, f.start, f.end) for f in turned] == [(f.foot, f.start, f.end) for f in clip.footprints]


def test_the_bench_table_compares_each_clip_and_tolerates_a_missing_pitch_channel():
    result = bench.run()
    assert result["columns"] == ["measure"] + [f"{c} {w}" for c in CLIPS for w in ("human", "penwalk")]
    assert len(result["rows"]) == len(bench.ROWS) and all(len(r) == 1 + 2 * len(CLIPS) for r in result["rows"])
    by_clip = {r["clip"]: r for r in result["clips"]}
    for r in by_clip.values():
        assert r["human"]["correlation"] == 1.0 and -1.0 <= r["penwalk"]["correlation"] <= 1.0
        assert set(r["targets"]) >= {"accel", "correlation"}  # a run's targets (issue 22.4); walks have all six
    # Real human motion, classified from its contacts: the walks walk, the run runs.
    assert set(WALKS) | {"35_26"} == set(CLIPS)
    assert all(set(by_clip[c]["gaits"]) == {"walk"} for c in WALKS)
    assert all(len(by_clip[c]["targets"]) == 6 for c in WALKS)
    # Issue 22.8: walks of 1.3-1.6 m/s, of four people (subjects 39, 7, 8 and 16: a clip's
    # subject is its name's first number); subject 16's whole straight trials are measured over
    # 5 steps (16_47, 1.31 m/s) and 4 (16_58, just below the range at 1.29 m/s).
    assert all(1.3 < by_clip[c]["human"]["speed"] < 1.6 for c in IN_RANGE_WALKS)
    assert len({c.split("_")[0] for c in IN_RANGE_WALKS}) == 4 and by_clip["16_47"]["steps"] >= 5
    assert 1.25 < by_clip["16_58"]["human"]["speed"] < 1.3 and by_clip["16_58"]["steps"] >= 4
    # At the middle of the contact people's pelvis has passed over the ankle (push-off is behind them).
    assert all(0.03 < by_clip[c]["human"]["ahead"] < 0.15 for c in CLIPS)
    # The human is the reference of the along-path offset: its own offset is 0 by definition.
    assert all(by_clip[c]["human"]["offset"] == 0.0 for c in CLIPS)
    assert set(by_clip["35_26"]["gaits"]) == {"run"}
    assert 1.1 < by_clip["35_05"]["human"]["speed"] < 1.8 and by_clip["35_26"]["human"]["speed"] > 2.5
    assert 0.015 < by_clip["35_05"]["human"]["rise"] < 0.07 and by_clip["35_05"]["human"]["pitch_strike"] > 10
    assert any("NSF EIA-0196217" in n for n in result["notes"])


def test_a_pitch_channel_is_read_when_the_model_carries_one(monkeypatch):
    from penwalk.motion import keyframes

    monkeypatch.delattr(keyframes, "evaluate_pitch_many", raising=False)
    original = keyframes.evaluate_many

    def with_pitch(track, times):  # a fifth column
        values = original(track, times)
        return np.column_stack([values, np.full(len(values), 7.0)])

    monkeypatch.setattr(keyframes, "evaluate_many", with_pitch)
    row = bench.compare_clip("07_11")
    assert row["pitch_carried"] and row["penwalk"]["pitch_strike"] == pytest.approx(7.0)
    monkeypatch.setattr(keyframes, "evaluate_many", original)  # or a function of its own
    monkeypatch.setattr(keyframes, "evaluate_pitch_many", lambda track, times: np.full(len(times), -3.0),
                        raising=False)  # fmt: skip
    row = bench.compare_clip("07_11")
    assert row["pitch_carried"] and row["penwalk"]["pitch_off"] == pytest.approx(-3.0)


def test_verdicts_follow_issue_22s_targets_on_hand_built_numbers():
    met = bench.target_met
    assert met("rise", 0.03, 0.0181, run=False) and met("rise", 0.03, 0.0479, run=False)  # 0.6x-1.6x
    assert not met("rise", 0.03, 0.017, run=False) and not met("rise", 0.03, 0.049, run=False)
    assert not met("rise", 0.0, 0.01, run=False)  # no ratio to a human who does not rise
    assert met("accel", 3.0, 6.0, run=False) and not met("accel", 3.0, 6.1, run=False)
    assert met("correlation", 1.0, 0.8, run=False) and not met("correlation", 1.0, 0.79, run=False)
    assert met("correlation", 1.0, 0.6, run=True) and not met("correlation", 1.0, 0.59, run=True)
    assert met("offset", 0.0, -0.05, run=False) and not met("offset", 0.0, 0.051, run=False)
    assert met("sway", 0.05, 0.025, run=False) and met("sway", 0.05, 0.075, run=False)
    assert not met("sway", 0.05, 0.024, run=False) and not met("sway", -0.01, -0.01, run=False)
    assert met("low", 0.05, 0.109, run=False) and met("low", 0.05, -0.009, run=False)  # within 60 ms
    assert not met("low", 0.05, 0.111, run=False)
    assert not met("accel", 3.0, float("nan"), run=False)  # a measure that could not be taken is not met
    with pytest.raises(KeyError):
        met("pitch", 1.0, 1.0, run=False)


def test_a_run_is_judged_on_issue_22_4s_targets_and_the_summary_counts_them():
    human = {"rise": 0.03, "accel": 3.0, "correlation": 1.0, "offset": 0.0, "sway": 0.05, "low": 0.05}
    ours = {"rise": 0.04, "accel": 7.0, "correlation": 0.7, "offset": -0.1, "sway": 0.05, "low": 0.05}
    walk = bench.verdicts(human, ours, run=False)
    run = bench.verdicts(human, ours, run=True)
    assert [v["target"] for v in walk] == ["rise", "accel", "correlation", "offset", "sway", "low"]
    assert [(v["target"], v["met"]) for v in run] == [("accel", False), ("correlation", True)]
    assert {v["target"]: v["met"] for v in walk} == {"rise": True, "accel": False, "correlation": False,
                                                      "offset": False, "sway": True, "low": True}  # fmt: skip
    assert walk[2]["rule"] == "at least 0.8" and run[1]["rule"] == "at least 0.6"
    total = bench.summary([{"verdicts": walk}, {"verdicts": run}])
    assert total["targets"]["accel"] == {"met": 0, "of": 2} and total["targets"]["rise"] == {"met": 1, "of": 1}
    assert (total["met"], total["of"], total["all_met"]) == (4, 8, False)


def test_along_path_lead_is_measured_against_the_reference_along_its_travel():
    t = np.arange(0, 3, 1 / 30)
    sway = 0.025 * np.sin(np.pi * t / 0.55)
    reference = np.column_stack([sway, 1.3 * t])  # along +Y, swaying side to side
    behind = reference - np.array([0.0, 0.03])
    assert gm.along_path_leads(t, behind, reference, 0.5) == pytest.approx(np.full(len(t), -0.03), abs=1e-3)
    sideways = reference + np.array([0.04, 0.0])  # beside the reference is not ahead of it
    inner = slice(15, -15)  # half a second from the ends, where the window is whole
    assert gm.along_path_leads(t, sideways, reference, 0.5)[inner] == pytest.approx(np.zeros(60), abs=2e-3)
    angle = 1.3 * t / 5.0  # a curve of radius 5 m, counterclockwise
    circle = 5.0 * np.column_stack([np.cos(angle), np.sin(angle)])
    later = 5.0 * np.column_stack([np.cos(angle + 0.01), np.sin(angle + 0.01)])  # 5 cm ahead on the arc
    assert gm.along_path_leads(t, later, circle, 0.5)[5:-5] == pytest.approx(0.05, abs=1e-3)


def test_the_bench_prints_a_verdict_table_and_its_json_carries_the_verdicts():
    import json

    from penwalk.benchmarks.table import format_result

    result = bench.run()
    table = result["tables"][0]
    assert table["columns"] == ["clip", "gait", "target", "rule", "human", "penwalk", "verdict"]
    judged = sum(len(r["verdicts"]) for r in result["clips"])
    assert len(table["rows"]) == judged + 1 and table["rows"][-1][2] == "summary"
    assert {row[6] for row in table["rows"][:-1]} <= {"met", "MISSED"}
    assert result["summary"]["of"] == judged
    text = format_result(result)
    assert table["title"] in text and "summary" in text
    decoded = json.loads(json.dumps(result))
    assert decoded["clips"][0]["verdicts"][0].keys() >= {"target", "rule", "human", "penwalk", "met"}
