"""The take's editor (penwalk.take.editor): operations applied, undone and redone; edits made before kept."""

from __future__ import annotations

import json

from penwalk.take.editor import TakeEditor
from penwalk.take.edits import Edit, load_edits
from penwalk.take.footprints import Footprint, Take


def make_take():
    take = Take.new(fps=30)
    for i, (foot, x) in enumerate([("left", 100.0), ("right", 120.0), ("left", 140.0)]):
        take.add(Footprint(i, foot, 0.5 * i, 0.5 * i + 0.6, x, 100.0, 0.0, serial=1 if foot == "left" else 2))
    return take


def test_each_undo_restores_the_take_and_tells_the_views():
    take = make_take()
    told = []
    editor = TakeEditor(take, lambda event, *args: told.append((event, args[1])))
    deleted = take.footprints[1]
    before = [(f.foot, f.start, f.end, f.x_mm, f.y_mm, f.heading_deg) for f in take.footprints]
    for edit in [Edit("retime", "left", 1.0, {"new_start": 1.1, "new_end": 1.8}),
                 Edit("delete", "right", 0.5),
                 Edit("insert", "right", 2.0, {"end": 2.6, "x_mm": 150.0, "y_mm": 90.0, "heading_deg": 5.0}),
                 Edit("turn", "left", 0.0, {"heading_deg": 30.0})]:
        assert editor.apply(edit) is None
    assert [f.foot for f in take.footprints] == ["left", "left", "right"]
    assert take.source["edits"] == {"file": None, "applied": 4, "unmatched": 0}
    assert told == [("on_footprint_changed", "edited"), ("on_footprint_changed", "removed"),
                    ("on_footprint_changed", "inserted"), ("on_footprint_changed", "edited")]
    refused = editor.apply(Edit("insert", "left", 1.11, {"end": 1.5, "x_mm": 1.0, "y_mm": 1.0, "heading_deg": 0.0}))
    assert refused is not None and "touches down there already" in refused and len(editor.edits) == 4
    while editor.undo():
        pass
    assert [(f.foot, f.start, f.end, f.x_mm, f.y_mm, f.heading_deg) for f in take.footprints] == before
    assert take.footprints[1] is deleted and [f.index for f in take.footprints] == [0, 1, 2]
    assert "edits" not in take.source and editor.edits == []
    assert editor.redo() and editor.redo() and [e.op for e in editor.edits] == ["retime", "delete"]
    assert editor.apply(Edit("move", "left", 0.0, {"x_mm": 99.0, "y_mm": 99.0})) is None
    assert not editor.redo()  # a new operation drops what was undone


def test_edits_made_before_apply_first_stay_in_the_list_when_they_match_nothing_and_are_saved_back(tmp_path):
    (tmp_path / "walk.edits.json").write_text(json.dumps({"format": "penwalk.edits", "version": 1, "edits": [
        {"op": "move", "foot": "left", "start": 0.0, "x_mm": 90.0, "y_mm": 95.0},
        {"op": "delete", "foot": "right", "start": 9.0}]}))
    take = make_take()
    said = []
    editor = TakeEditor(take, lambda *event: None, stem=tmp_path / "walk")
    editor.load_base(tmp_path / "walk.edits.json", said.append)
    assert editor.waiting and editor.save() is None  # nothing edited in this session: the file is left as it is
    editor.apply_base()
    assert not editor.waiting and take.footprints[0].x_mm == 90.0
    assert any("not applied: delete of the right footprint at 9.000 s" in line for line in said)
    assert said[-1].endswith("1 of 2 edits applied (--no-edits leaves them out)")
    assert take.source["edits"] == {"file": "walk.edits.json", "applied": 1, "unmatched": 1}
    assert editor.apply(Edit("turn", "right", 0.5, {"heading_deg": 12.0})) is None
    assert editor.save() == tmp_path / "walk.edits.json"
    assert [e.op for e in load_edits(tmp_path / "walk.edits.json")] == ["move", "delete", "turn"]
    assert editor.undo() and editor.undo() and editor.undo()  # the edits made before are undoable too
    assert take.footprints[0].x_mm == 100.0 and editor.save() is not None
    assert load_edits(tmp_path / "walk.edits.json") == []


def test_sorting_the_take_at_its_end_tells_each_move_so_an_index_keyed_copy_follows():
    """A closing step inserted during the take, then steps walked before its time: at the end the take is
    sorted, and each footprint that moved is told as ``index_change`` says (the page's and the link's rule)."""
    from penwalk.take.events import index_change

    take = make_take()
    copy: list = []  # what the page and the live link keep: the footprints by index

    def told(event, fp, change, before=None):
        out, into = index_change(fp, change, before)
        if out is not None:
            copy.pop(out)
        if into is not None:
            copy.insert(into, (fp.foot, fp.start))

    editor = TakeEditor(take, told)
    copy[:] = [(f.foot, f.start) for f in take.footprints]
    assert editor.apply(Edit("insert", "right", 3.0, {"end": 3.5, "x_mm": 150.0, "y_mm": 90.0,
                                                      "heading_deg": 0.0})) is None
    for start in (1.5, 2.0):  # walked after the insert, committed at the end of the list (the segmenter's Take.add)
        take.add(Footprint(0, "left" if start == 2.0 else "right", start, start + 0.4, 150.0, 100.0, 0.0, serial=1))
        copy.append((take.footprints[-1].foot, start))
    assert [s for _, s in copy] == [0.0, 0.5, 1.0, 3.0, 1.5, 2.0]
    editor.sort_take()
    assert copy == [(f.foot, f.start) for f in take.footprints]
    assert [s for _, s in copy] == [0.0, 0.5, 1.0, 1.5, 2.0, 3.0]


def test_an_edit_breaking_one_footprint_at_a_time_is_refused_and_leaves_undo_and_redo_as_they_were():
    take = make_take()
    told = []
    editor = TakeEditor(take, lambda *event: told.append(event))
    assert editor.apply(Edit("turn", "left", 0.0, {"heading_deg": 20.0})) is None
    assert editor.apply(Edit("move", "right", 0.5, {"x_mm": 125.0, "y_mm": 100.0})) is None
    assert editor.undo()  # the move can be redone
    before, told[:] = [(f.foot, f.start, f.end) for f in take.footprints], []
    for edit in (Edit("insert", "left", 0.3, {"end": 0.9, "x_mm": 1.0, "y_mm": 1.0, "heading_deg": 0.0}),
                 Edit("retime", "left", 1.0, {"new_start": 0.4, "new_end": 1.2})):
        reason = editor.apply(edit)
        assert reason is not None and "would overlap the left footprint at 0.000-0.600 s" in reason
    assert [(f.foot, f.start, f.end) for f in take.footprints] == before and told == []
    assert [e.op for e in editor.edits] == ["turn"]
    assert editor.redo() and [e.op for e in editor.edits] == ["turn", "move"]  # the redo survived the refusals
