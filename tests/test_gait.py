"""Each step's gait from contact timing (penwalk.take.gait), in the footprints JSON and the stride check."""

import json

import pytest

from penwalk.errors import TakeFormatError
from penwalk.take.checks import check_take, motion_params
from penwalk.take.footprints import Footprint, Take, load_take, save_take
from penwalk.take.gait import GAITS, MAX_FLIGHT_S, TOGETHER_S, classify
from penwalk.take.stride import GAIT_HIGH, StrideChecker


def steps(*rows):
    """Footprints as dicts: (foot, start, end[, jump])."""
    return [{"foot": r[0], "start": r[1], "end": r[2], "jump": r[3] if len(r) > 3 else False} for r in rows]


def test_a_walk_has_double_support_at_every_step():
    walk = steps(("left", 0.0, 0.7), ("right", 0.55, 1.25), ("left", 1.1, 1.8), ("right", 1.65, 2.35))
    assert classify(walk) == ["walk"] * 4


def test_a_run_has_a_flight_before_each_step_of_the_other_foot():
    run = steps(("left", 0.0, 0.2), ("right", 0.33, 0.53), ("left", 0.66, 0.86), ("right", 1.0, 1.2))
    assert classify(run) == ["run"] * 4  # the first takes its successor's gait


def test_a_hop_lands_on_the_same_foot_again():
    hops = steps(("left", 0.0, 0.2), ("left", 0.4, 0.6), ("left", 0.8, 1.0))
    assert classify(hops) == ["hop"] * 3


def test_a_jump_lands_both_feet_together_or_is_flagged():
    together = steps(("left", 0.0, 0.5), ("right", 0.1, 0.5), ("left", 0.7, 1.2), ("right", 0.7 + TOGETHER_S / 2, 1.2))
    assert classify(together)[2:] == ["jump", "jump"]
    flagged = steps(("left", 0.0, 0.7), ("right", 0.55, 1.25), ("left", 1.1, 1.8, True))
    assert classify(flagged) == ["walk", "walk", "jump"]


def test_a_long_flight_is_a_pause_and_the_step_after_it_walks():
    paused = steps(("left", 0.0, 0.7), ("right", 0.55, 1.25), ("left", 1.25 + MAX_FLIGHT_S + 0.1, 2.2))
    assert classify(paused) == ["walk"] * 3
    assert classify(paused, max_flight_s=1.0)[2] == "run"


def test_the_result_is_in_the_order_given_and_footprints_may_be_objects():
    run = steps(("left", 0.0, 0.2), ("right", 0.33, 0.53), ("left", 0.66, 0.86))
    take = Take.new(scale=25)
    for r in reversed(run):
        take.footprints.append(Footprint(0, r["foot"], r["start"], r["end"], 150.0, 120.0, 0.0, serial=1))
    assert classify(take.footprints) == ["run"] * 3
    assert classify([]) == []
    assert set(classify(run)) <= set(GAITS)


def _run_take(step_mm, duration=0.2, gap=0.13):
    """A straight run along +Y on the tablet: steps ``step_mm`` apart, flights of ``gap`` seconds."""
    take = Take.new(scale=25)
    t = 0.0
    for i in range(4):
        foot = "left" if i % 2 == 0 else "right"
        take.add(Footprint(0, foot, t, t + duration, 150.0 + (4 if foot == "right" else -4), 200.0 - i * step_mm,
                           0.0, serial=1 if foot == "left" else 2))  # fmt: skip
        t += duration + gap
    return take


def test_the_take_check_records_each_gait_and_the_footprints_json_keeps_it(tmp_path):
    take = _run_take(step_mm=48.0)  # 1.2 m steps at 1:25
    check_take(take, motion_params(take))
    assert [fp.gait for fp in take.footprints] == ["run"] * 4
    path = tmp_path / "run.footprints.json"
    save_take(take, path)
    document = json.loads(path.read_text())
    assert [f["gait"] for f in document["footprints"]] == ["run"] * 4
    assert [fp.gait for fp in load_take(path).footprints] == ["run"] * 4


def test_older_files_without_a_gait_load_and_a_wrong_one_is_named(tmp_path):
    take = _run_take(step_mm=48.0)
    path = tmp_path / "old.footprints.json"
    save_take(take, path)  # never checked: no gait written
    document = json.loads(path.read_text())
    assert all("gait" not in f for f in document["footprints"])
    assert all(fp.gait is None for fp in load_take(path).footprints)
    document["footprints"][1]["gait"] = "skip"
    path.write_text(json.dumps(document))
    with pytest.raises(TakeFormatError, match=r"footprints\[1\]\.gait.*'walk' or 'run' or 'hop' or 'jump'"):
        load_take(path)


def test_a_runs_long_strides_are_not_too_long_but_a_walks_are():
    checker = StrideChecker(leg_length_m=0.9)
    run = _run_take(step_mm=60.0)  # 1.5 m steps, within 2.0 leg lengths
    assert checker.check_all(run) == []
    walk = _run_take(step_mm=60.0, duration=0.6, gap=-0.15)  # the same steps with double support
    flagged = checker.check_all(walk)
    assert [r.gait for r in flagged] == ["walk"] * 3 and flagged[0].warning() == "stride: 1.51 m, longer than 0.90 m"
    sprint = _run_take(step_mm=80.0)  # 2.01 m (0.2 m apart sideways): beyond a run's 1.8 m for 0.9 m legs
    flagged = checker.check_all(sprint)
    assert flagged and flagged[0].warning() == "stride: 2.01 m, longer than 1.80 m for a run"
    assert checker.limits_m("run") == (0.27, round(GAIT_HIGH["run"] * 0.9, 9))


def test_the_live_check_tells_the_gait_from_the_footprints_before_the_step():
    take = _run_take(step_mm=60.0)
    last = take.footprints[-1]
    assert last.gait is None and StrideChecker.step_gait(take, last) == "run"
    assert StrideChecker(leg_length_m=0.9).check(take, last) is None
