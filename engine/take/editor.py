"""Footstep edits made on a shown take: each applied at once, undone and redone, kept for ``TAKE.edits.json``.

>>> from penwalk.take.edits import Edit
>>> from penwalk.take.editor import TakeEditor
>>> from penwalk.take.footprints import Footprint, Take
>>> take = Take.new(fps=30)
>>> _ = take.add(Footprint(0, "left", 0.0, 0.6, 100.0, 100.0, 0.0, serial=1))
>>> editor = TakeEditor(take, lambda event, *args: None)   # tells the views (penwalk.take.events)
>>> editor.apply(Edit("move", "left", 0.0, {"x_mm": 110.0, "y_mm": 95.0})), editor.undo(), editor.redo()
(None, True, True)
>>> take.footprints[0].x_mm, [e.op for e in editor.edits]
(110.0, ['move'])

The window's controls (docs/edits.md, "In the window") build the operations; this applies
them with ``penwalk.take.edits.apply_edits``, as ``export`` and ``replay`` do.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .edits import Edit, apply_edits, edits_path, edits_record, edits_to_json, find_footprint, load_edits
from .events import FOOTPRINT_CHANGED
from .footprints import Footprint, Take


@dataclass(frozen=True)
class _Done:
    """An operation applied, and how to take it back."""

    edit: Edit
    inverse: Edit | None  # the operation restoring what it changed; None for a delete
    removed: Footprint | None  # a delete's footprint: undoing it puts this very footprint back
    applied: bool = True  # False: an edit made before that matched nothing here (kept in the list)
    added: Footprint | None = None  # an insert's footprint


class TakeEditor:
    """The operations applied to ``take`` in this session, in order, with undo and redo.

    Args:
        take: the take edited in place.
        dispatch: ``dispatch(event, *args)`` tells the views (``penwalk.take.events``):
            ``on_footprint_changed(fp, change, before)`` with ``change`` ``"edited"``,
            ``"removed"`` or ``"inserted"`` (a delete undone too) and ``before`` the index
            ``fp`` had before (None for one inserted): ``index_change`` says what moved.
        stem: the take's stem, whose ``STEM.edits.json`` ``save`` writes (None: kept in memory).

    Attributes:
        edits: the operations applied and not undone, in order (what ``TAKE.edits.json`` holds):
            the edits made before (``load_base``), then this session's.
        changed: this session applied, undid or redid an operation.
    """

    def __init__(self, take: Take, dispatch: Callable[..., Any], stem: str | os.PathLike[str] | None = None) -> None:
        self.take, self._dispatch, self.stem = take, dispatch, stem
        self.edits: list[Edit] = []
        self._done: list[_Done] = []
        self._undone: list[_Done] = []
        self.changed = False
        self._written = False  # save wrote the file: it is kept up to date, even when every edit is undone
        self.base: Path | None = None  # the edits file made before, when there is one (load_base)
        self._base: list[Edit] | None = None  # its operations, until apply_base applies them
        self._say: Callable[[str], Any] = print

    def load_base(self, path: str | os.PathLike[str], say: Callable[[str], Any]) -> None:
        """Read the edits made before (``TAKE.edits.json`` of a replayed take); ``apply_base`` applies them.

        This session's edits follow them, and ``save`` writes the whole list back.
        ``say(line)`` is told of each one that matches nothing, and of the count.

        Raises:
            TakeFormatError: the file is malformed.
        """
        self._base, self.base, self._say = load_edits(path), Path(path), say

    @property
    def waiting(self) -> bool:
        """Edits made before are read and not yet applied (the take is still being replayed)."""
        return self._base is not None

    def apply_base(self) -> None:
        """Apply the edits made before (at the end of the replay), each undoable like this session's."""
        base, self._base = self._base, None
        if base is None:
            return
        for edit in base:
            done = self._do(edit)
            if isinstance(done, str):
                self._say(f"{self.base}: not applied: {done}")
                done = _Done(edit, None, None, applied=False)
            self._done.append(done)
        applied = sum(d.applied for d in self._done)
        self._say(f"{self.base}: {applied} of {len(base)} edits applied (--no-edits leaves them out)")
        self._record()

    def apply(self, edit: Edit) -> str | None:
        """Apply one operation; returns why it was not applied (nothing changed, undo and redo kept), or None.

        Not applied: it matched nothing, or it would break one footprint at a time
        (``penwalk.take.edits.refusal``).
        """
        done = self._do(edit)
        if isinstance(done, str):
            return done
        self._done.append(done)
        self._undone.clear()
        self._changed()
        return None

    def undo(self) -> bool:
        """Take the last operation back; False when there is none."""
        if not self._done:
            return False
        done = self._done.pop()
        take = self.take
        if not done.applied:
            pass  # it changed nothing here: it only leaves the list
        elif done.removed is not None:
            take.footprints.append(done.removed)
            take.sort_and_index()
            self._dispatch(FOOTPRINT_CHANGED, done.removed, "inserted", None)
        elif done.inverse is not None:
            target = find_footprint(take, done.inverse.foot, done.inverse.start)
            before = None if target is None else target.index
            apply_edits(take, [done.inverse])
            if target is not None:
                self._dispatch(FOOTPRINT_CHANGED, target, "removed" if done.inverse.op == "delete" else "edited",
                               before)
        self._undone.append(done)
        self._changed()
        return True

    def redo(self) -> bool:
        """Apply the last undone operation again; False when there is none (or it no longer matches)."""
        if not self._undone:
            return False
        done = self._do(self._undone[-1].edit)
        if isinstance(done, str):
            return False
        self._undone.pop()
        self._done.append(done)
        self._changed()
        return True

    def backspace(self) -> Edit | None:
        """The ``delete`` Backspace makes with nothing selected, when an operation inserted the take's last footprint.

        None: the last footprint is the performance's, removed by the segmenter's undo
        (docs/segmentation.md section 9), which ``TAKE.edits.json`` knows nothing of.
        """
        last = self.take.footprints[-1] if self.take.footprints else None
        if last is None or not any(d.added is last for d in self._done):
            return None
        return Edit("delete", last.foot, last.start)

    def sort_take(self) -> None:
        """Put the take in time order again, telling the views each footprint that moved (``index_change``).

        A step inserted ahead of the walk (a closing step during the take) is followed by the
        steps walked after it, committed at the end of the list; at the take's end they go before it.
        """
        shown = list(self.take.footprints)  # the order the views know
        self.take.sort_and_index()
        for i, fp in enumerate(self.take.footprints):
            at = next(j for j in range(i, len(shown)) if shown[j] is fp)
            if at != i:
                shown.insert(i, shown.pop(at))
                self._dispatch(FOOTPRINT_CHANGED, fp, "edited", at)

    def _do(self, edit: Edit) -> _Done | str:
        take = self.take
        fp = find_footprint(take, edit.foot, edit.start) if edit.op != "insert" else None
        before = None if fp is None else (fp.x_mm, fp.y_mm, fp.heading_deg, fp.start, fp.end)
        index = None if fp is None else fp.index  # a delete or a retime renumbers the take
        unmatched = apply_edits(take, [edit])
        if unmatched:
            return str(unmatched[0])
        if edit.op == "insert":
            new = find_footprint(take, edit.foot, edit.start)
            self._dispatch(FOOTPRINT_CHANGED, new, "inserted", None)
            return _Done(edit, Edit("delete", edit.foot, edit.start), None, added=new)
        assert fp is not None and before is not None  # apply_edits matched it
        if edit.op == "delete":
            self._dispatch(FOOTPRINT_CHANGED, fp, "removed", index)
            return _Done(edit, None, fp)
        x, y, heading, start, end = before
        inverse = {
            "move": Edit("move", fp.foot, fp.start, {"x_mm": x, "y_mm": y}),
            "turn": Edit("turn", fp.foot, fp.start, {"heading_deg": heading}),
            "retime": Edit("retime", fp.foot, fp.start, {"new_start": start, "new_end": end}),
        }[edit.op]
        self._dispatch(FOOTPRINT_CHANGED, fp, "edited", index)
        return _Done(edit, inverse, None)

    def _changed(self) -> None:
        self.changed = True
        self._record()

    def _record(self) -> None:
        """Keep ``edits`` and the take's record of them (its footprints JSON's ``source.edits``) in step."""
        self.edits = [d.edit for d in self._done]
        if self.edits:
            # The footprints JSON says its footprints carry these, so an export of it does not apply them again.
            applied = sum(d.applied for d in self._done)
            path = self.base or (edits_path(self.stem) if self.stem is not None else None)
            self.take.source["edits"] = edits_record(path, applied, len(self.edits) - applied)
        else:
            self.take.source.pop("edits", None)

    def to_json(self) -> dict[str, Any]:
        """``TAKE.edits.json`` of the operations applied."""
        return edits_to_json(self.edits)

    def save(self) -> Path | None:
        """Write ``STEM.edits.json`` (atomically; staged in the active ``OutputPlan``) when there are edits.

        Returns the path written, or None: no stem, nothing edited in this session, or
        nothing to write (every edit undone, and no file of edits before or of this session's saves).
        """
        if self.stem is None or not self.changed or not (self.edits or self._written or self.base):
            return None
        from ..formats.jsonfile import write_json
        from ..run.fileio import atomic_open

        path = edits_path(self.stem)
        self._written = True
        with atomic_open(path, "w") as f:
            write_json(f.write, self.to_json(), os.fspath(path))
            f.write("\n")
        return path
