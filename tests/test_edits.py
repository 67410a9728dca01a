"""Footstep edits through the files: TAKE.edits.json applied by replay and export (issue 25 outcome 4, files).

Each operation on a real replayed take, by the real CLI; an operation that no longer
matches is reported, not guessed; --no-edits leaves the file out; the capture is never
touched and an export of the edited footprints JSON does not apply the edits twice.
"""

from __future__ import annotations

import json

import pytest

from penwalk.cli.main import main
from penwalk.errors import TakeFormatError
from penwalk.simulate.intuos import simulate_walk
from penwalk.take.edits import apply_edits, edits_from_json
from penwalk.take.footprints import load_take


@pytest.fixture
def take(tmp_path, monkeypatch):
    """A replayed eight-step walk, walk.hid and walk.footprints.json in ``tmp_path`` (the cwd)."""
    monkeypatch.chdir(tmp_path)
    simulate_walk(path="straight", steps=8, seed=3).write(tmp_path / "walk.hid")
    assert main(["replay", "walk.hid", "--no-window"]) == 0
    return load_take(tmp_path / "walk.footprints.json")


def write_edits(path, *edits):
    path.write_text(json.dumps({"format": "penwalk.edits", "version": 1, "edits": list(edits)}))


def test_every_operation_applies_through_replay_and_the_capture_stays(take, tmp_path, capsys):
    fps = take.footprints
    a, b, c, d = fps[1], fps[2], fps[3], fps[4]
    capture = (tmp_path / "walk.hid").read_bytes()
    write_edits(tmp_path / "walk.edits.json",
                {"op": "move", "foot": a.foot, "start": a.start + 0.01, "x_mm": a.x_mm + 5, "y_mm": a.y_mm - 3},
                {"op": "turn", "foot": b.foot, "start": b.start, "heading_deg": 45.0},
                {"op": "delete", "foot": c.foot, "start": c.start - 0.02},
                {"op": "retime", "foot": d.foot, "start": d.start, "new_start": d.start + 0.1, "new_end": d.end + 0.1},
                {"op": "insert", "foot": "left", "start": take.duration + 0.5, "end": take.duration + 1.2,
                 "x_mm": 100.0, "y_mm": 50.0, "heading_deg": 0.0},
                {"op": "turn", "foot": "right", "start": 99.0, "heading_deg": 0.0})  # matches nothing
    capsys.readouterr()
    assert main(["replay", "walk.hid", "--no-window", "--force"]) == 0
    err = capsys.readouterr().err
    assert "not applied: turn of the right footprint at 99.000 s: no right footprint touches down" in err
    assert "5 of 6 edits applied" in err
    assert (tmp_path / "walk.hid").read_bytes() == capture  # bytes-ok: the input capture, untouched
    edited = load_take(tmp_path / "walk.footprints.json")
    by_start = {(f.foot, round(f.start, 6)): f for f in edited.footprints}
    moved = by_start[(a.foot, round(a.start, 6))]
    assert (moved.x_mm, moved.y_mm) == pytest.approx((a.x_mm + 5, a.y_mm - 3))
    assert by_start[(b.foot, round(b.start, 6))].heading_deg == 45.0
    assert (c.foot, round(c.start, 6)) not in by_start
    retimed = by_start[(d.foot, round(d.start + 0.1, 6))]
    assert retimed.end == pytest.approx(d.end + 0.1)
    assert edited.footprints[-1].start == pytest.approx(take.duration + 0.5)  # inserted, in time order
    assert len(edited.footprints) == len(fps)  # one deleted, one inserted
    assert [f.index for f in edited.footprints] == list(range(len(fps)))
    assert edited.source["edits"] == {"file": "walk.edits.json", "applied": 5, "unmatched": 1}

    # The exports of the edited take carry the edits, and an export of it does not apply them again.
    keys = json.loads((tmp_path / "walk.keyframes.json").read_text())
    assert len(keys["footsteps"]) == len(fps)
    assert main(["export", "walk.footprints.json", "--keyframes", "again.json"]) == 0
    assert "edits applied" not in capsys.readouterr().err
    assert json.loads((tmp_path / "again.json").read_text())["footsteps"] == keys["footsteps"]


def test_export_of_the_capture_applies_the_edits_and_no_edits_leaves_them_out(take, tmp_path, capsys):
    first = take.footprints[0]
    write_edits(tmp_path / "walk.edits.json", {"op": "delete", "foot": first.foot, "start": first.start})
    assert main(["export", "walk.hid", "--keyframes", "edited.json"]) == 0
    assert main(["export", "walk.hid", "--keyframes", "plain.json", "--no-edits"]) == 0
    edited = json.loads((tmp_path / "edited.json").read_text())["footsteps"]
    plain = json.loads((tmp_path / "plain.json").read_text())["footsteps"]
    assert len(edited) == len(plain) - 1
    assert main(["replay", "walk.hid", "-o", "raw", "--no-window", "--no-edits"]) == 0
    assert len(load_take(tmp_path / "raw.footprints.json").footprints) == len(take.footprints)


def test_a_malformed_edits_file_is_one_line_and_nothing_is_written(take, tmp_path, capsys):
    write_edits(tmp_path / "walk.edits.json", {"op": "move", "foot": "left", "start": 1.0, "x_mm": "far"})
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    capsys.readouterr()
    assert main(["replay", "walk.hid", "--no-window", "--force"]) == 2
    err = capsys.readouterr().err
    assert "walk.edits.json: edits[0].y_mm is missing" in err or "edits[0].x_mm" in err, err
    assert "\nhint: " in err and "Traceback" not in err
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before  # bytes-ok: files left as they were


def test_operations_check_their_fields():
    with pytest.raises(TakeFormatError, match="not a penwalk edits file"):
        edits_from_json({"format": "x", "version": 1, "edits": []}, "e.json")
    with pytest.raises(TakeFormatError, match="lifts off"):
        edits_from_json({"format": "penwalk.edits", "version": 1, "edits": [
            {"op": "retime", "foot": "left", "start": 1.0, "new_start": 2.0, "new_end": 1.5}]}, "e.json")
    with pytest.raises(TakeFormatError, match="op"):
        edits_from_json({"format": "penwalk.edits", "version": 1, "edits": [{"op": "fly", "foot": "left",
                                                                               "start": 1.0}]}, "e.json")
    from penwalk.take.footprints import Footprint, Take

    take = Take.new(fps=30)
    take.add(Footprint(0, "left", 1.0, 1.5, 100.0, 100.0, 0.0, serial=4))
    clash = edits_from_json({"format": "penwalk.edits", "version": 1, "edits": [
        {"op": "insert", "foot": "left", "start": 1.02, "end": 1.4, "x_mm": 0.0, "y_mm": 0.0, "heading_deg": 0.0}]})
    assert [str(u) for u in apply_edits(take, clash)] == [
        "insert of the left footprint at 1.020 s: a left footprint touches down there already"]


def test_an_edit_overlapping_its_foots_step_is_not_applied_and_the_take_still_exports(take, tmp_path, capsys):
    left = [f for f in take.footprints if f.foot == "left"]
    a, b = left[1], left[2]
    write_edits(tmp_path / "walk.edits.json",
                {"op": "insert", "foot": "left", "start": a.start + 0.1, "end": a.end, "x_mm": 90.0, "y_mm": 90.0,
                 "heading_deg": 0.0},  # down while a is
                {"op": "retime", "foot": "left", "start": b.start, "new_start": (a.start + a.end) / 2,
                 "new_end": b.end},  # back into a
                {"op": "retime", "foot": "left", "start": b.start, "new_start": b.start + 0.05,
                 "new_end": b.end + 0.05})  # clear of it: applies
    capsys.readouterr()
    assert main(["replay", "walk.hid", "--no-window", "--force"]) == 0
    err = capsys.readouterr().err
    assert (f"not applied: insert of the left footprint at {a.start + 0.1:.3f} s: it would overlap the left "
            f"footprint at {a.start:.3f}-{a.end:.3f} s in time: a foot makes one footprint at a time") in err
    assert f"not applied: retime of the left footprint at {b.start:.3f} s: it would overlap" in err
    assert "1 of 3 edits applied" in err
    assert main(["export", "walk.hid", "--keyframes", "k.json"]) == 0  # what the edits made, the export takes


def test_no_edit_the_rule_accepts_makes_a_take_the_export_refuses():
    """The rule holds the export's own test (penwalk.motion.keyframes.widen_foot_gaps): every retime and insert
    it lets through synthesises, and every one after which synthesis fails is refused."""
    import copy

    from penwalk.motion.keyframes import synthesize
    from penwalk.take.edits import Edit
    from penwalk.take.footprints import Footprint, Take

    take = Take.new(fps=30)
    for i, (foot, start, end) in enumerate([("left", 0.0, 0.6), ("right", 0.4, 1.0), ("left", 0.8, 1.3),
                                             ("left", 1.3, 1.5), ("right", 1.4, 2.0), ("left", 1.9, 2.5)]):
        take.add(Footprint(i, foot, start, end, 100.0 + 10 * i, 100.0, 0.0, serial=1 if foot == "left" else 2))
    take.sort_and_index()

    def exports(t):
        try:
            synthesize(t)
        except ValueError as exc:
            assert "overlap in time" in str(exc)
            return False
        return True

    seen = {"applied": 0, "refused": 0, "export refuses": 0}
    for i, fp in enumerate(take.footprints):
        for shift in [k / 60 for k in range(-60, 61, 5)]:
            for stretch in (0.0, 0.2):
                start, end = round(fp.start + shift, 6), round(fp.end + shift + stretch, 6)
                for edit in (Edit("retime", fp.foot, fp.start, {"new_start": start, "new_end": end}),
                             Edit("insert", fp.foot, start, {"end": end, "x_mm": 0.0, "y_mm": 0.0,
                                                            "heading_deg": 0.0})):
                    forced = copy.deepcopy(take)  # the edit made regardless of the rule
                    if edit.op == "insert":
                        forced.add(Footprint(0, fp.foot, start, end, 0.0, 0.0, 0.0, serial=1))
                    else:
                        forced.footprints[i].start, forced.footprints[i].end = start, end
                    forced.sort_and_index()
                    trial = copy.deepcopy(take)
                    applied = apply_edits(trial, [edit]) == []
                    seen["applied" if applied else "refused"] += 1
                    if applied:
                        assert exports(trial), edit
                    elif not exports(forced):
                        seen["export refuses"] += 1
    assert min(seen.values()) > 20, seen
