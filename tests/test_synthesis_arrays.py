"""A long take's synthesis as arrays (issue 26.2): the feet keyed without ``Key`` objects, bounded temporaries.

What the keys are is pinned by the take fixtures (tests/test_take_vectorised.py,
tests/test_fullframe_digests.py, tests/test_keyframes.py); here, how they are made: a rolling
foot's keys straight into ``KeyColumns``, many instants evaluated at once as each one alone,
and the key reducer's reference points made a block at a time.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from penwalk.motion import keyfit
from penwalk.motion import keyframes as kf
from penwalk.motion.animation import KeyColumns


def walk(steps: int) -> list[dict]:
    """A straight walk of ``steps`` footprints, 0.7 s contacts overlapping by 0.1 s, one jump landing."""
    return [{"foot": ("left", "right")[i % 2], "start": 0.6 * i, "end": 0.6 * i + 0.7,
             "x": 0.1 * (-1) ** (i + 1), "y": 0.35 * i, "heading_deg": 5.0 * (i % 3), "jump": i == 5}
            for i in range(steps)]  # fmt: skip


def test_a_rolling_foot_is_keyed_as_arrays_without_key_objects(monkeypatch):
    params = kf.KeyframeParams()
    by_foot = [[s for s in kf._steps(walk(12)) if s.foot == foot] for foot in kf.FEET]
    ends = kf._lead_spots(by_foot, params, 0.4)[1]  # the right foot swings in from beside the left's first
    assert ends[0] is not None
    steps = by_foot[1]
    expected = kf._foot_track("right_foot", steps, params, ends=ends)

    def no_key(*args, **kwargs):
        raise AssertionError("a rolling foot's keys are made as arrays, not as Key objects")

    monkeypatch.setattr(kf, "Key", no_key)
    track = kf._foot_track("right_foot", steps, params, ends=ends)
    assert isinstance(track.keys, KeyColumns) and track.keys.pitch is not None
    assert track.keys == expected.keys
    times = track.keys.columns.times
    assert (np.diff(times) > 0).all() and times[0] == ends[0].time_s
    # Every footprint keyed: each of its keys names it, the swing's middle key the footprint it lands on
    # (the standing key before the first: none).
    assert set(track.keys.footprints.tolist()) == {s.index for s in steps} | {-1}


def test_a_take_of_one_footprint_and_of_none_keys_its_feet():
    anim = kf.synthesize(walk(1))
    assert len(anim.tracks["left_foot"].keys) >= 1 and len(anim.tracks["right_foot"].keys) >= 1
    empty = kf._foot_track("left_foot", [], kf.KeyframeParams())
    assert isinstance(empty.keys, KeyColumns) and len(empty.keys) == 0


def test_swings_arc_to_the_lift_and_slides_do_not():
    anim = kf.synthesize(walk(8), kf.KeyframeParams(lift_m=0.2))
    keys = anim.tracks["left_foot"].keys
    # Mid-swing (between two left contacts: 0.7 .. 1.2 s): the ankle at the lift over its height.
    swing = [k for k in keys if 0.7 < k.time_s < 1.2]
    assert max(k.position[2] for k in swing) == pytest.approx(anim.params.ankle_height_m + 0.2, abs=1e-12)
    # Sliding from footprint to footprint (after the first), the ankle stays at its height: flat, no arc.
    slid = [dict(s, slide=i > 0) for i, s in enumerate(walk(8))]
    keys = kf.synthesize(slid, kf.KeyframeParams(lift_m=0.2)).tracks["left_foot"].keys
    between = [k for k in keys if k.time_s <= 3.6]  # to the last left contact (which rolls off to the lead-out)
    assert between and all(k.position[2] == pytest.approx(anim.params.ankle_height_m, abs=1e-12) for k in between)


def test_the_key_reducer_keeps_its_temporaries_to_blocks_of_a_long_curve():
    n = 200_000  # a 2.5-hour take's pelvis knots are of this order
    t = np.arange(n) / 30.0
    values = np.column_stack([np.sin(t), np.cos(t), 0.01 * np.sin(7 * t), 10 * t])
    slopes = np.column_stack([np.cos(t), -np.sin(t), 0.07 * np.cos(7 * t), np.full(n, 10.0)])
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        kept = keyfit.fit_keys(t, values, keyfit.POSE_TOLERANCE, slopes=slopes)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    # A few words per reference point (its segment, its error), its temporaries a block at a time:
    # all of them at once (one segment spans the curve at first) were 130 MB here.
    assert peak < 2 * values.nbytes, peak
    assert kept[0] == 0 and kept[-1] == n - 1 and len(kept) < n / 4


def test_many_instants_evaluate_as_one_at_a_time_in_or_out_of_order():
    # A track evaluated at many instants, as columns or rows, values and velocities found together,
    # is each instant's own evaluation (sorted instants are counted from the keys' side: another path).
    from penwalk.motion.animation import Key, Track, evaluate, evaluate_velocity

    rng = np.random.default_rng(7)
    times = np.cumsum(rng.uniform(0.05, 0.4, 40))
    keys = [Key(float(t), tuple(rng.normal(size=3)), float(rng.normal()), in_tangent=tuple(rng.normal(size=3)),
                out_tangent=tuple(rng.normal(size=3)), heading_in_tangent=float(rng.normal()),
                heading_out_tangent=float(rng.normal())) for t in times]  # fmt: skip
    track = Track("t", keys)
    columns = kf.track_columns(track)
    inside = np.sort(rng.uniform(times[0] - 1.0, times[-1] + 1.0, 300))
    cases = [inside, inside[::-1].copy(), np.r_[inside[:5], times[3], times[3], times[-1] + 2.0],
             np.array([times[0] - 3.0, times[0] - 2.0]), np.array([times[-1] + 1.0]), times.copy()]
    for t in cases:
        want = np.array([evaluate(track, x) for x in t.tolist()])
        want_v = np.array([evaluate_velocity(track, x) for x in t.tolist()])
        values, velocities = kf._evaluate_pair(columns, t)
        np.testing.assert_allclose(values, want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(velocities, want_v, rtol=0, atol=1e-12)
        by_column = kf._evaluate_columns(kf._positions(columns), t, by_column=True)
        np.testing.assert_allclose(by_column, want[:, :3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(kf._evaluate_columns(columns, t, velocity=True, by_column=True), want_v,
                                   rtol=0, atol=1e-12)  # fmt: skip
    assert np.isnan(kf._evaluate_columns(columns, np.array([1.0, np.nan]))[1]).all()


def test_reach_ceilings_from_plain_roots_read_as_the_exact_ones_where_read():
    # The lowering reads which instants need it (and by how much), a ride window its least ceiling: from plain
    # roots first and correctly rounded ones only near those readings, they read as from correctly rounded ones.
    from penwalk.motion.legs import LegModel

    rng = np.random.default_rng(11)
    model = LegModel(0.9)
    n = 33 * 40
    t = np.sort(rng.uniform(0.0, 10.0, n))
    pose = np.column_stack([rng.normal(0.0, 0.3, n), rng.normal(0.0, 0.3, n), np.zeros(n), rng.uniform(-180, 180, n)])
    key_t = np.linspace(-1.0, 11.0, 30)
    feet = {name: kf._Columns(key_t, np.column_stack([rng.normal(0.0, 0.6, (30, 2)), rng.uniform(0, 0.2, 30)]),
                              rng.normal(0.0, 0.5, (30, 3)), rng.normal(0.0, 0.5, (30, 3)))
            for name in ("left_foot", "right_foot")}  # fmt: skip
    exact = kf._ceiling(pose, feet, model, t)
    slack = kf._ceiling_slack(model)
    z = exact + rng.uniform(-0.002, 0.002, n)  # pelvis heights about the ceilings: some need lowering, some not
    wanted = z - exact > -kf._LOWER_MARGIN_M
    plain = kf._ceiling(pose, feet, model, t, lambda p: z - p > -kf._LOWER_MARGIN_M - slack)
    assert wanted.any() and not wanted.all()
    np.testing.assert_array_equal(z - plain > -kf._LOWER_MARGIN_M, wanted)
    np.testing.assert_allclose(plain[wanted], exact[wanted], rtol=0, atol=1e-15)

    def near_least(p):
        return p <= np.repeat(p.reshape(-1, 33).min(axis=1), 33) + 2.0 * slack

    least = kf._ceiling(pose, feet, model, t, near_least).reshape(-1, 33).min(axis=1)
    np.testing.assert_allclose(least, exact.reshape(-1, 33).min(axis=1), rtol=0, atol=1e-15)
