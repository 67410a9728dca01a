"""The live path: one-record batches (one report per wake) give exactly the results of whole batches.

``Segmenter.feed`` of a single record takes a scalar route (``_PenMachine.feed_one``);
these random walks exercise every rule on it — hysteresis between press_off and
press_on, tilts below min_tilt and zero, backward tilt, short contacts, slides before
and at confirmation, the upper switch, airbrush and puck records, exits in contact,
drops — and require identical footprints, events, counters and live pen states.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from penwalk import SAMPLE_DTYPE, Button, Kind, Take, ToolClass
from penwalk.segment import Segmenter, SegmenterParams, _PenMachine

A, B, P = 0x1111_0001, 0x2222_0002, 0x3333_0003  # two pens and a 4D mouse
MS = 1_000_000
PRESSURES = (0, 30, 60, 100, 500)  # p = 0, below press_off, between (keeps the state), over press_on, firm
TILTS = ((0, 0), (3, 4), (-6, -7), (0, 30), (-25, 20), (40, -5), (-1, -60))  # the first three: below min_tilt


def random_walk(seed: int, n: int = 3000) -> tuple[np.ndarray, list[int]]:
    """Records of A, B and the puck in time order, and where drops are noted (record indices)."""
    rng = np.random.default_rng(seed)
    out = np.zeros(n, SAMPLE_DTYPE)
    pos = {A: [10000, 10000], B: [12000, 10000], P: [8000, 9000]}
    inside = {A: False, B: False, P: False}
    t = 0
    for i in range(n):
        t += int(rng.choice([0, 1, 2, 4, 6, 10, 40])) * MS  # equal stamps too
        serial = int(rng.choice([A, B, P], p=[0.45, 0.45, 0.1]))
        puck = serial == P
        r = out[i]
        r["t_ns"], r["serial"], r["tool_id"], r["proximity"] = t, serial, 0x97 if puck else 0x852, 1
        r["tool_class"] = int(ToolClass.MOUSE4D if puck else ToolClass.PEN)
        r["channel"] = int(rng.random() < 0.1)
        u = rng.random()
        if u < 0.02 or not inside[serial] and u < 0.3:
            r["kind"] = int(Kind.ENTER)
            inside[serial] = True
            continue
        if u < 0.035:
            r["kind"], r["proximity"] = int(Kind.EXIT), 0
            inside[serial] = False
            continue
        p = pos[serial]
        step = 900 if rng.random() < 0.05 else 120  # now and then a jump over the slide threshold
        p[0] += int(rng.integers(-step, step + 1))
        p[1] += int(rng.integers(-step, step + 1))
        r["x"], r["y"] = p
        if puck:
            r["kind"] = int(rng.choice([Kind.MOUSE4D, Kind.ROTATION]))
            r["buttons"] = int(Button.LEFT) if rng.random() < 0.7 else 0
            r["rotation"] = int(rng.integers(-900, 900))
            continue
        r["kind"] = int(Kind.AIRBRUSH if rng.random() < 0.03 else Kind.PEN)
        r["pressure"] = int(rng.choice(PRESSURES, p=[0.25, 0.1, 0.15, 0.1, 0.4]))
        r["tilt_x"], r["tilt_y"] = TILTS[int(rng.integers(len(TILTS)))]
        r["buttons"] = int(Button.UPPER) if rng.random() < 0.01 else 0
        r["distance"] = int(rng.integers(0, 32))
    drops = sorted(int(k) for k in rng.choice(np.arange(1, n), 4, replace=False))
    return out, drops


def segment(arr: np.ndarray, drops: list[int], params: SegmenterParams, cuts: list[int]):
    """Feed ``arr`` cut at ``cuts`` (and at every drop) and summarise everything observable."""
    seg = Segmenter(Take.new("XD-0912-U"), params, t0_ns=0)
    events: list[tuple[str, object]] = []
    for name in seg.event_types:  # what an event says as it happens (a live PenState changes after)
        seg.push_handlers(
            **{
                name: lambda *a, _n=name: events.append(
                    (_n, getattr(a[0], "start", None), getattr(a[0], "serial", None))
                )
            }
        )
    bounds = sorted({0, len(arr), *cuts, *drops})
    for a, b in zip(bounds, bounds[1:], strict=False):
        if a in drops:
            seg.note_dropped(3, int(arr["t_ns"][a]))
        seg.feed(arr[a:b])
    seg.finish(int(arr["t_ns"][-1]))
    pens = {s: dataclasses.asdict(p) for s, p in seg.pens.items()}
    return [fp.to_json() for fp in seg.take.footprints], dict(seg.take.bindings), events, dict(seg.counts), pens


@pytest.mark.parametrize(
    ("seed", "params"),
    [
        (1, SegmenterParams()),
        (2, SegmenterParams(tilt="backward", min_contact_s=0.012, slide_threshold_mm=3.0)),
        (3, SegmenterParams(left_serial=B, press_on=0.09, press_off=0.05)),
    ],
)
def test_one_record_batches_match_whole_batches(seed, params, monkeypatch):
    arr, drops = random_walk(seed)
    whole = segment(arr, drops, params, [])
    assert whole[0] and whole[3]["slide"] and whole[3]["short_contact"] and whole[3]["undo_button"]
    assert whole[3]["truncated"] and whole[3]["heading_tilt"] and whole[3]["heading_rotation"]
    calls = {"n": 0}
    scalar = _PenMachine._pen_one

    def counted(self, r, emit):
        calls["n"] += 1
        return scalar(self, r, emit)

    monkeypatch.setattr(_PenMachine, "_pen_one", counted)
    assert segment(arr, drops, params, list(range(1, len(arr)))) == whole
    assert calls["n"] > len(arr) // 2  # the scalar route really ran (most records are pens' PEN records)
    rng = np.random.default_rng(seed)
    cuts = sorted(int(c) for c in rng.choice(np.arange(1, len(arr)), 300, replace=False))
    assert segment(arr, drops, params, cuts) == whole  # pieces of any size, some of one record


@pytest.mark.parametrize("seed", [1, 2])
def test_the_vectorised_path_alone_is_batch_invariant_too(seed, monkeypatch):
    """Batches of up to ``_ONE_BY_ONE`` records go one by one; here every batch is vectorised."""
    import penwalk.segment as segment_module

    arr, drops = random_walk(seed)
    params = SegmenterParams()
    whole = segment(arr, drops, params, [])
    monkeypatch.setattr(segment_module, "_ONE_BY_ONE", 0)
    rng = np.random.default_rng(seed + 10)
    for n_cuts in (12, 300, len(arr) - 1):  # pieces of ~250, ~10 and 1 records
        cuts = sorted(int(c) for c in rng.choice(np.arange(1, len(arr)), n_cuts, replace=False))
        assert segment(arr, drops, params, cuts) == whole


def test_mixed_batch_sizes_take_both_paths_and_agree():
    arr, drops = random_walk(4)
    params = SegmenterParams()
    whole = segment(arr, drops, params, [])
    rng = np.random.default_rng(5)
    cuts, at = [], 0
    while at < len(arr):  # alternate pieces below and above the one-by-one limit
        at += int(rng.choice([1, 3, 20, 33, 90, 400]))
        cuts.append(at)
    assert segment(arr, drops, params, [c for c in cuts if c < len(arr)]) == whole


@pytest.mark.parametrize("seed", [6, 7])
def test_a_pens_batch_with_control_records_in_one_pass_matches_record_by_record(seed, monkeypatch):
    """A pen's batch holding enters, exits and ignored records goes through ``_PenMachine._pens``
    (one hysteresis pass, control records in record order between the spans); fed whole it must
    give what the records give one at a time, with ignored records in mid-contact too."""
    arr, drops = random_walk(seed)
    rng = np.random.default_rng(seed)
    pens = np.flatnonzero(arr["kind"] == Kind.PEN)
    ignored = rng.choice(pens, len(pens) // 40, replace=False)  # some in contact: a run cut in two
    arr["kind"][ignored] = rng.choice([Kind.NONE, Kind.OTHER], len(ignored))
    params = SegmenterParams()
    one_by_one = segment(arr, drops, params, list(range(1, len(arr))))
    assert one_by_one[3]["ignored_record"] == len(ignored) and one_by_one[3]["implicit_enter"]
    calls = {"n": 0}
    whole_batch = _PenMachine._pens

    def counted(self, rec, g, controls, emit):
        calls["n"] += 1
        return whole_batch(self, rec, g, controls, emit)

    monkeypatch.setattr(_PenMachine, "_pens", counted)
    assert segment(arr, drops, params, []) == one_by_one
    assert calls["n"] >= 2  # both pens' records went through it
    cuts = sorted(int(c) for c in rng.choice(np.arange(1, len(arr)), 20, replace=False))
    assert segment(arr, drops, params, cuts) == one_by_one


def test_live_pressure_after_an_exit_is_zero_whichever_route(monkeypatch):
    """An exit zeroes the live pressure; records after it without pressure (airbrush) keep it zero."""
    import penwalk.segment as segment_module

    kinds = [Kind.ENTER, Kind.PEN, Kind.PEN, Kind.PEN, Kind.EXIT, Kind.AIRBRUSH, Kind.AIRBRUSH]
    arr = np.zeros(len(kinds), SAMPLE_DTYPE)
    arr["t_ns"] = np.arange(len(kinds)) * 10 * MS
    arr["serial"], arr["tool_id"], arr["tool_class"] = A, 0x852, int(ToolClass.PEN)
    arr["kind"] = [int(k) for k in kinds]
    arr["pressure"] = [0, 500, 500, 500, 0, 0, 0]
    arr["x"], arr["y"], arr["tilt_y"] = 10000, 10000, -30
    one_by_one = segment(arr, [], SegmenterParams(), list(range(1, len(arr))))
    assert one_by_one[4][A]["pressure"] == 0.0 and one_by_one[3]["implicit_enter"] == 1
    monkeypatch.setattr(segment_module, "_ONE_BY_ONE", 0)  # seven records: vectorised, in one pass
    assert segment(arr, [], SegmenterParams(), []) == one_by_one


def test_a_batchs_tilt_sums_are_numpys_sums_to_the_bit():
    """``_sums`` adds every footprint's tilt vectors of a batch at once, in NumPy's pairwise order:
    each sum is ``np.add.reduce`` of its span, the same float with the same sign of zero, for spans
    shorter than NumPy's 8-value unroll, up to its 128-value block, and longer (split in two)."""
    from penwalk.segment import _sums

    rng = np.random.default_rng(11)
    lens = np.concatenate([np.arange(1, 300), rng.integers(1, 140, 200)])
    values = rng.normal(size=int(lens.sum())) * 10.0 ** rng.integers(-3, 4, int(lens.sum()))
    values[rng.random(len(values)) < 0.2] = -0.0  # unit tilt vectors are 0 * tilt below min_tilt
    values[rng.random(len(values)) < 0.1] = 0.0
    at = np.cumsum(lens) - lens
    zeros = np.flatnonzero(lens % 17 == 3)  # some spans of signed zeros only
    for k in zeros.tolist():
        values[at[k] : at[k] + lens[k]] = -0.0
    got = _sums(values, at, lens)
    want = [float(np.add.reduce(values[a : a + n])) for a, n in zip(at.tolist(), lens.tolist(), strict=True)]
    assert len(lens) > 100  # all at once, not a sum per span (small batches)
    assert [v.hex() for v in got] == [v.hex() for v in want]


@pytest.mark.parametrize("seed", [1, 3])
def test_headings_are_the_same_floats_on_both_routes(seed):
    """The batch route's headings (tilt sums of a batch at once) equal the record-by-record route's
    to the bit, not only as the JSON rounds them."""
    arr, drops = random_walk(seed)

    def headings(cuts: list[int]) -> list[str]:
        seg = Segmenter(Take.new("XD-0912-U"), SegmenterParams(), t0_ns=0)
        bounds = sorted({0, len(arr), *cuts})
        for a, b in zip(bounds, bounds[1:], strict=False):
            seg.feed(arr[a:b])
        seg.finish(int(arr["t_ns"][-1]))
        return [fp.heading_deg.hex() for fp in seg.take.footprints]

    whole = headings([])
    assert len(whole) > 20
    assert headings(list(range(1, len(arr)))) == whole


def test_record_tuples_are_what_tolist_gives():
    """The live route reads a small batch's records with ``struct``; the tuples are ``tolist``'s,
    field for field, at every field's extremes, for one record, several, and a strided view."""
    from penwalk.segment import record_tuples

    rng = np.random.default_rng(3)
    arr = np.zeros(40, SAMPLE_DTYPE)
    for name in SAMPLE_DTYPE.names:
        kind = SAMPLE_DTYPE[name]
        info = np.iinfo(kind)
        arr[name] = rng.integers(info.min, info.max, len(arr), endpoint=True, dtype=kind)
        arr[name][:2] = info.min, info.max
    for batch in (arr[:1], arr[1:2], arr[:7], arr, arr[::3]):
        assert record_tuples(batch) == batch.tolist()
        assert all(type(v) is int for r in record_tuples(batch) for v in r)
