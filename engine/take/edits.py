"""Footstep edits: ``TAKE.edits.json``, a list of operations on a take's footprints, stored beside it.

>>> from penwalk.take.footprints import Footprint, Take
>>> take = Take.new(model="XD-0912-U", scale=25, fps=30)
>>> for i, (foot, x) in enumerate([("left", 100.0), ("right", 120.0), ("left", 140.0)]):
...     _ = take.add(Footprint(index=i, foot=foot, start=0.5 * i, end=0.5 * i + 0.6, x_mm=x, y_mm=100.0,
...                            heading_deg=0.0, serial=0))
>>> edits = edits_from_json({"format": "penwalk.edits", "version": 1, "edits": [
...     {"op": "move", "foot": "right", "start": 0.51, "x_mm": 125.0, "y_mm": 98.0},
...     {"op": "delete", "foot": "left", "start": 1.0},
...     {"op": "turn", "foot": "left", "start": 2.0, "heading_deg": 10.0}]})
>>> unmatched = apply_edits(take, edits)
>>> [(f.foot, f.x_mm, f.y_mm) for f in take.footprints]
[('left', 100.0, 100.0), ('right', 125.0, 98.0)]
>>> [str(e) for e in unmatched]
['turn of the left footprint at 2.000 s: no left footprint touches down within 1 frame (0.033 s) of it']

Each operation addresses a footprint by foot and touch-down time; the format: docs/edits.md.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from ..errors import TakeFormatError
from ..formats.jsonfile import MAX_DEGREES, MAX_POSITION_MM, MAX_SECONDS, READ_HINT, Fields, one_line, read_json
from .footprints import FEET, Footprint, Take

FORMAT: Final = "penwalk.edits"
VERSION: Final = 1
SUFFIX: Final = ".edits.json"
OPERATIONS: Final = ("move", "turn", "delete", "insert", "retime")
TOLERANCE_FRAMES: Final = 1.0
"""An operation's touch-down time matches a footprint's within this many frames."""


@dataclass(frozen=True)
class Edit:
    """One operation (see the module's list); ``values`` holds its fields besides op, foot and start."""

    op: str
    foot: str
    start: float
    values: dict[str, float] = field(default_factory=dict)

    def describe(self) -> str:
        """``move of the left footprint at 1.250 s``."""
        return f"{self.op} of the {self.foot} footprint at {self.start:.3f} s"


@dataclass(frozen=True)
class Unmatched:
    """An operation not applied: it matched nothing (an ``insert``: found one there), or ``refusal`` refused it."""

    edit: Edit
    reason: str

    def __str__(self) -> str:
        return f"{self.edit.describe()}: {self.reason}"


_FIELDS: Final = {
    "move": ("x_mm", "y_mm"),
    "turn": ("heading_deg",),
    "delete": (),
    "insert": ("end", "x_mm", "y_mm", "heading_deg"),
    "retime": ("new_start", "new_end"),
}
_RANGES: Final = {"x_mm": MAX_POSITION_MM, "y_mm": MAX_POSITION_MM, "heading_deg": MAX_DEGREES,
                  "end": MAX_SECONDS, "new_start": MAX_SECONDS, "new_end": MAX_SECONDS}


def edits_path(stem: str | os.PathLike[str]) -> Path:
    """``TAKE.edits.json`` of a take stem."""
    return Path(f"{os.fspath(stem)}{SUFFIX}")


def edits_from_json(data: Any, where: str = "<edits>") -> list[Edit]:
    """The operations of a parsed ``TAKE.edits.json``, every field checked.

    Raises:
        TakeFormatError: naming ``where`` and the first thing that is wrong, with a hint.
    """
    top = Fields(data, where)
    if top.obj.get("format") != FORMAT:
        raise TakeFormatError(f"{where}: not a penwalk edits file (format must be {FORMAT!r})",
                              hint="give the TAKE.edits.json written by penwalk (docs/edits.md)")
    if top.obj.get("version") != VERSION:
        raise TakeFormatError(f"{where}: unsupported version (this penwalk reads {VERSION})", hint=READ_HINT)
    edits = []
    for f in top.objects("edits"):
        op = f.text("op", choices=OPERATIONS)
        values = {k: f.number(k, lo=-_RANGES[k], hi=_RANGES[k]) for k in _FIELDS[op]}
        edit = Edit(op, f.text("foot", choices=FEET), f.number("start", lo=-MAX_SECONDS, hi=MAX_SECONDS), values)
        end, start = (values.get("end"), edit.start) if op == "insert" else (values.get("new_end"),
                                                                               values.get("new_start"))
        if end is not None and start is not None and not end >= start:
            raise TakeFormatError(f"{where}: {edit.describe()}: it lifts off ({end}) before it touches down ({start})",
                                  hint="give an end at or after the start")
        edits.append(edit)
    return edits


def load_edits(path: str | os.PathLike[str]) -> list[Edit]:
    """Read ``TAKE.edits.json`` (strictly: ``penwalk.formats.jsonfile.read_json``).

    Raises:
        TakeFormatError: unreadable or malformed; one line naming the file and the field.
    """
    where = one_line(os.fspath(path))
    return edits_from_json(read_json(path, where), where)


def apply_edits(take: Take, edits: list[Edit]) -> list[Unmatched]:
    """Apply the operations in order to ``take`` (renumbered after); returns those not applied.

    An operation is not applied when it matches nothing, or when it would leave a foot with
    two footprints it cannot make one at a time (``refusal``).
    """
    tolerance = tolerance_s(take)
    unmatched = []
    for edit in edits:
        fp = find_footprint(take, edit.foot, edit.start)
        if edit.op == "insert" and fp is not None:
            unmatched.append(Unmatched(edit, f"a {edit.foot} footprint touches down there already"))
            continue
        if edit.op != "insert" and fp is None:
            unmatched.append(Unmatched(edit, f"no {edit.foot} footprint touches down within 1 frame "
                                             f"({tolerance:.3f} s) of it"))
            continue
        reason = refusal(take, edit, fp)
        if reason is not None:
            unmatched.append(Unmatched(edit, reason))
            continue
        if edit.op == "insert":
            v = edit.values
            take.add(Footprint(index=0, foot=edit.foot, start=edit.start, end=v["end"], x_mm=v["x_mm"],  # type: ignore[arg-type]
                               y_mm=v["y_mm"], heading_deg=v["heading_deg"], serial=_serial(take, edit.foot)))
        else:
            assert fp is not None  # matched above
            if edit.op == "delete":
                take.footprints.remove(fp)
            elif edit.op == "move":
                fp.x_mm, fp.y_mm = edit.values["x_mm"], edit.values["y_mm"]
            elif edit.op == "turn":
                fp.heading_deg = edit.values["heading_deg"]
            else:  # retime
                fp.start, fp.end = edit.values["new_start"], edit.values["new_end"]
            fp.world = take.world_pose(fp.x_mm, fp.y_mm, fp.heading_deg)
        take.sort_and_index()
        take.duration = max([take.duration, *(fp.end for fp in take.footprints)])
    return unmatched


def refusal(take: Take, edit: Edit, fp: Footprint | None) -> str | None:
    """Why ``edit`` (on ``fp``, its footprint; None for an insert) may not apply: it breaks one footprint at a time.

    The rule (docs/edits.md): a footprint inserted or retimed may not overlap another of
    its foot in time nor touch down within a frame of one; and no operation may leave the
    foot's footprints so that ``penwalk export`` refuses the take (its own test,
    ``penwalk.motion.keyframes.widen_foot_gaps``, at the take's frame rate), unless the
    take broke that already.  None: it may apply.
    """
    if edit.op not in ("insert", "retime", "delete"):
        return None  # a move or a turn keeps every time
    from ..motion.keyframes import widen_foot_gaps

    frame_s = tolerance_s(take)
    own = sorted((f for f in take.footprints if f.foot == edit.foot), key=lambda f: (f.start, f.index))
    after: list[tuple[float, float, Footprint | None]] = [(f.start, f.end, f) for f in own if f is not fp]
    if edit.op != "delete":
        v = edit.values
        start, end = (edit.start, v["end"]) if edit.op == "insert" else (v["new_start"], v["new_end"])
        for f in own:
            if f is fp:
                continue
            if abs(f.start - start) <= frame_s:
                return f"it would touch down within a frame of the {edit.foot} footprint at {f.start:.3f} s" + _ONCE
            if f.start < end - SAME_TIME_S and start < f.end - SAME_TIME_S:
                return f"it would overlap the {edit.foot} footprint at {f.start:.3f}-{f.end:.3f} s in time" + _ONCE
        after.append((start, end, None))
        after.sort(key=lambda t: t[0])  # stable: an equal start follows the take's order, as the keys sort
    _, clash = widen_foot_gaps([(a, b) for a, b, _ in after], frame_s)
    if clash is None or widen_foot_gaps([(f.start, f.end) for f in own], frame_s)[1] is not None:
        return None
    what = " and ".join(f"{a:.3f}-{b:.3f} s" for a, b, _ in after[clash:clash + 2])
    return f"the {edit.foot} footprints at {what} would overlap in time" + _ONCE


SAME_TIME_S: Final = 1e-6
"""Times this close are one instant to ``refusal`` (the window rounds the times of its edits to microseconds)."""
_ONCE: Final = ": a foot makes one footprint at a time (penwalk export refuses a take that breaks it)"


def tolerance_s(take: Take) -> float:
    """How far (seconds) an operation's touch-down time may be from its footprint's: one frame of the take."""
    return TOLERANCE_FRAMES / float(take.fps or 30.0)


def find_footprint(take: Take, foot: str, start: float) -> Footprint | None:
    """The footprint of ``foot`` touching down nearest ``start``, within ``tolerance_s``; None if there is none."""
    tolerance = tolerance_s(take)
    found = [fp for fp in take.footprints if fp.foot == foot and abs(fp.start - start) <= tolerance]
    return min(found, key=lambda f: abs(f.start - start)) if found else None


def edit_to_json(edit: Edit) -> dict[str, Any]:
    """One operation as ``TAKE.edits.json`` lists it (what ``edits_from_json`` reads back)."""
    return {"op": edit.op, "foot": edit.foot, "start": edit.start, **edit.values}


def edits_to_json(edits: list[Edit]) -> dict[str, Any]:
    """A whole ``TAKE.edits.json`` of these operations."""
    return {"format": FORMAT, "version": VERSION, "edits": [edit_to_json(e) for e in edits]}


def _serial(take: Take, foot: str) -> int:
    """The pen serial of ``foot`` in the take (0 when it has none)."""
    return next((fp.serial for fp in take.footprints if fp.foot == foot), 0)


def apply_edits_beside(take: Take, stem: str | os.PathLike[str], say: Any) -> bool:
    """Apply ``STEM.edits.json`` to ``take`` when it is there and the take has not had it yet.

    Records in ``take.source["edits"]`` the file and how many operations applied and
    did not; ``say(line)`` is told of each unmatched one and of the count.  Returns
    whether edits were applied.

    Raises:
        TakeFormatError: the edits file is malformed (nothing is applied).
    """
    path = edits_path(stem)
    if take.source.get("edits") or not path.is_file():
        return False
    edits = load_edits(path)
    unmatched = apply_edits(take, edits)
    for miss in unmatched:
        say(f"{path}: not applied: {miss}")
    say(f"{path}: {len(edits) - len(unmatched)} of {len(edits)} edits applied (--no-edits leaves them out)")
    take.source["edits"] = edits_record(path, len(edits) - len(unmatched), len(unmatched))
    return True


def edits_record(path: str | os.PathLike[str] | None, applied: int, unmatched: int) -> dict[str, Any]:
    """What a take's footprints JSON records of the edits it carries (``"source": {"edits": ...}``)."""
    return {"file": None if path is None else Path(path).name, "applied": applied, "unmatched": unmatched}
