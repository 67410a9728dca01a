"""Segmenter accuracy on simulated two-pen walks of every path (issue 3, outcome 3).

The simulator (``penwalk.simulate``) writes the raw 10-byte reports of two pens and
the intended footprints ("truth"); the reports go through the reference decoder and
the segmenter, and every intended footprint must be found exactly once, none extra,
with start and end within 20 ms, position within 1 mm, heading within 5 degrees, on
the right foot.  For the slide path the truth lists the footprints the slide rule
implies, so the count is checked too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from penwalk import Take
from penwalk.decode import ReferenceDecoder
from penwalk.segment import Segmenter, SegmenterParams

simulate = pytest.importorskip("penwalk.simulate")

PATHS = ["straight", "curve", "turn", "slide", "run"]
SEEDS = [0, 1, 2]
TIME_TOL_S = 0.020
POSITION_TOL_MM = 1.0
HEADING_TOL_DEG = 5.0


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def _segment(walk, batch: int | None = None) -> Segmenter:
    params = walk.truth["params"]
    seg_params = SegmenterParams(
        press_on=params["press_on"], press_off=params["press_off"], slide_threshold_mm=params["slide_threshold_mm"]
    )
    times = [t for t, _ in walk.events]
    samples = ReferenceDecoder().decode_many([r for _, r in walk.events], times)
    seg = Segmenter(Take.new(spec=walk.spec), seg_params, t0_ns=times[0])
    step = batch or len(samples)
    for a in range(0, len(samples), step):
        seg.feed(np.array(samples[a : a + step]))
    seg.finish(times[-1])
    return seg


def _match(truth: list[dict], found: list) -> list[tuple[dict, object]]:
    """Pair each intended footprint with the found ones of its serial that start within tolerance."""
    pairs = []
    used: set[int] = set()
    for want in truth:
        near = [
            i
            for i, fp in enumerate(found)
            if fp.serial == want["serial"] and abs(fp.start - want["start"]) <= TIME_TOL_S
        ]
        assert len(near) == 1, f"intended footprint {want} found {len(near)} times: {[found[i] for i in near]}"
        assert near[0] not in used, f"footprint {found[near[0]]} matches two intended ones"
        used.add(near[0])
        pairs.append((want, found[near[0]]))
    extra = [fp for i, fp in enumerate(found) if i not in used]
    assert not extra, f"{len(extra)} footprints nobody intended: {extra[:3]}"
    return pairs


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("path", PATHS)
def test_walk_accuracy(path, seed):
    walk = simulate.simulate_walk(path=path, steps=12, seed=seed)
    truth = walk.truth
    seg = _segment(walk)
    found = seg.take.footprints
    assert len(found) == len(truth["footprints"])
    worst = {"time": 0.0, "position": 0.0, "heading": 0.0}
    for want, fp in _match(truth["footprints"], found):
        assert fp.foot == want["foot"], f"{fp} should be {want['foot']}"
        assert fp.slide == want["slide"], f"{fp}: slide should be {want['slide']}"
        dt = max(abs(fp.start - want["start"]), abs(fp.end - want["end"]))
        dpos = math.hypot(fp.x_mm - want["x_mm"], fp.y_mm - want["y_mm"])
        dhead = _angle_diff(fp.heading_deg, want["heading_deg"])
        worst = {"time": max(worst["time"], dt), "position": max(worst["position"], dpos),
                 "heading": max(worst["heading"], dhead)}  # fmt: skip
        assert dt <= TIME_TOL_S, f"{fp} vs {want}: times off by {dt * 1000:.1f} ms"
        assert dpos <= POSITION_TOL_MM, f"{fp} vs {want}: position off by {dpos:.2f} mm"
        assert dhead <= HEADING_TOL_DEG, f"{fp} vs {want}: heading off by {dhead:.1f} deg"
    pens = truth["pens"]
    assert seg.take.bindings[pens["left"]] == "left" and seg.take.bindings[pens["right"]] == "right"
    assert [fp.start for fp in found] == sorted(fp.start for fp in found)  # committed in start order
    print(f"{path} seed {seed}: {len(found)} footprints, worst time {worst['time'] * 1000:.1f} ms, "
          f"position {worst['position']:.2f} mm, heading {worst['heading']:.2f} deg")  # fmt: skip


def test_slide_walk_count_follows_the_slide_rule():
    walk = simulate.simulate_walk(path="slide", steps=8, seed=0)
    slides = [f for f in walk.truth["footprints"] if f["slide"]]
    assert slides, "the slide path must contain sliding steps"
    seg = _segment(walk)
    assert len(seg.take.footprints) == len(walk.truth["footprints"])
    assert sum(fp.slide for fp in seg.take.footprints) == len(slides)


def test_slide_threshold_changes_the_count():
    walk = simulate.simulate_walk(path="slide", steps=8, seed=0)
    times = [t for t, _ in walk.events]
    samples = ReferenceDecoder().decode_many([r for _, r in walk.events], times)
    counts = []
    for threshold in (5.0, 1000.0):
        seg = Segmenter(Take.new(spec=walk.spec), SegmenterParams(slide_threshold_mm=threshold), t0_ns=times[0])
        seg.feed(samples)
        seg.finish(times[-1])
        counts.append(len(seg.take.footprints))
    steps_without_slides = sum(not f["slide"] for f in walk.truth["footprints"])
    assert counts == [len(walk.truth["footprints"]), steps_without_slides]


def test_replaying_in_live_sized_batches_gives_the_same_footprints():
    walk = simulate.simulate_walk(path="curve", steps=10, seed=3)
    whole = [fp.to_json() for fp in _segment(walk).take.footprints]
    assert [fp.to_json() for fp in _segment(walk, batch=3).take.footprints] == whole
