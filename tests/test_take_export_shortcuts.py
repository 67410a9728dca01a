"""The long-take shortcuts of the exporters give exactly what the plain routes give (issue 13).

Each shortcut is checked against the route it replaces on inputs made to hit its edges:
the narrowed key search against ``np.searchsorted``; the plain-root prefilter of the reach
check against the correctly rounded distance; a snapshot of footprints against a changed
footprint; a take's check kept for an unchanged take against a fresh check.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from penwalk.motion import keyframes as kf
from penwalk.motion.legs import hip_to_foot


def _segment_ends(times, t):
    """What ``kf._segment_runs`` says of each instant: the keys at or before it (``_evaluate_piece`` reads it so)."""
    lo, hi, runs = kf._segment_runs(times, t)
    if runs is None:
        return np.searchsorted(times[lo:hi], t, side="right") + lo
    return np.repeat(np.arange(lo, hi + 1), runs)


def test_segment_ends_is_searchsorted():
    rng = np.random.default_rng(3)
    times = np.sort(rng.uniform(0.0, 100.0, 500))
    times[100:103] = times[100]  # equal key times
    cases = [np.sort(rng.uniform(20.0, 30.0, 64)), rng.uniform(-5.0, 105.0, 64), times[95:110].copy(),
             np.array([]), np.array([times[0], times[-1]]), np.array([-np.inf, 50.0, np.inf]),
             np.array([10.0, np.nan, 20.0]), np.array([np.nan])]  # fmt: skip
    for t in cases:
        assert np.array_equal(_segment_ends(times, t), np.searchsorted(times, t, side="right")), t


def test_maybe_beyond_keeps_every_row_the_exact_distance_puts_beyond():
    rng = np.random.default_rng(5)
    limit = 0.8
    n = 20000
    hip = tuple(rng.uniform(-1.0, 1.0, n) for _ in range(3))
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    # Feet at the limit to a few units in the last place either side, and a few far off or not finite.
    distance = limit * (1.0 + rng.integers(-8, 9, n) * np.finfo(float).eps)
    foot = np.stack(hip, axis=1) + direction * distance[:, None]
    foot[:10] = [np.nan, 0.0, 0.0]
    foot[10:20] = [1e200, 0.0, 0.0]
    exact = hip_to_foot(hip, (foot[:, 0], foot[:, 1], foot[:, 2]))
    beyond = np.flatnonzero(exact > limit)
    assert len(beyond) > n // 4  # the sample does test the edge
    assert set(beyond.tolist()) <= set(kf._maybe_beyond(hip, foot, limit).tolist())


def test_snapshot_sees_a_changed_footprint_and_refuses_mutable_values():
    world = SimpleNamespace(x=1.0, y=2.0, heading_deg=0.0)
    fp = SimpleNamespace(index=0, foot="left", start=0.0, end=0.4, world=world, pressure_peak=None, slide=False,
                         jump=False)  # fmt: skip
    before = kf._snapshot([fp])
    world.x = 1.5
    assert kf._snapshot([fp]) != before
    fp.pressure_peak = [0.5]  # a value that could change in place: not snapshotted
    assert kf._snapshot([fp]) is None


def _checked_take():
    from penwalk.take.footprints import Footprint, Take

    take = Take.new(scale=25)
    for i, (foot, t, y_mm) in enumerate((("left", 0.0, 150.0), ("right", 0.5, 90.0), ("left", 2.0, 70.0))):
        take.add(Footprint(i, foot, t, t + 0.6, 140.0 + 20 * (foot == "right"), y_mm, 0.0, serial=1 + i % 2))
    return take


def test_a_take_checked_again_unchanged_gets_the_same_findings_afresh():
    from penwalk.take.checks import check_take

    take = _checked_take()
    first = check_take(take)
    warnings = [list(fp.warnings) for fp in take.footprints]
    take.footprints[1].warnings.append("stale")  # what a check writes is written again, not kept
    take.pauses.clear()
    again = check_take(take)
    assert again == first and [fp.warnings for fp in take.footprints] == warnings and len(take.pauses) == 1
    assert take.footprints[0].warnings is not take.footprints[2].warnings


def test_a_take_changed_since_its_last_check_is_checked_anew():
    from penwalk.take import checks as takecheck

    def fresh(take):  # what a check finds with nothing kept from before
        takecheck._last_check[0] = None
        return takecheck.check_take(take), [list(fp.warnings) for fp in take.footprints]

    take = _checked_take()
    before = takecheck.check_take(take)
    moved = take.footprints[1]
    moved.y_mm = 140.0  # the long step made short, the next one long
    moved.world = take.world_pose(moved.x_mm, moved.y_mm, moved.heading_deg)
    found = takecheck.check_take(take), [list(fp.warnings) for fp in take.footprints]
    assert found == fresh(take) and found[1] != [["stride: 1.58 m, longer than 0.90 m"]] and found[0] != before
    kept = takecheck.check_take(take), [list(fp.warnings) for fp in take.footprints]
    take.scale = 10.0  # the same footprints on a smaller floor: every step shorter
    found = takecheck.check_take(take), [list(fp.warnings) for fp in take.footprints]
    assert found == fresh(take) and found != kept


def test_a_take_holding_a_changeable_value_is_checked_each_time():
    from penwalk.take.checks import _check_state, check_take, motion_params

    take = _checked_take()
    take.footprints[0].pressure_peak = [0.5]  # not a plain value: it could change unseen
    assert _check_state(take, motion_params(take)) is None
    check_take(take)
    assert check_take(take).stride == 1
