"""The canonical record of a take: ``*.footprints.json`` (docs/segmentation.md section 11).

>>> import tempfile, os
>>> from penwalk.take.footprints import Footprint, Take, load_take, save_take
>>> take = Take.new(model="XD-0912-U", scale=25, fps=30)
>>> fp = take.add(Footprint(index=0, foot="left", start=0.5, end=1.1, x_mm=140.0, y_mm=150.0,
...                    heading_deg=0.0, serial=0x12345678, slide=False))
>>> path = os.path.join(tempfile.mkdtemp(), "walk.footprints.json")
>>> save_take(take, path)
>>> again = load_take(path)
>>> again.footprints[0].world.y      # 29.7 mm below the centre line at 1:25
-0.7425

The file format (version 1), its units and what is optional on reading: docs/segmentation.md
section 11.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, Final, Literal

import numpy as np

from .._math import wrap_deg
from ..errors import TakeFormatError
from ..formats.jsonfile import (
    MAX_DEGREES,
    MAX_FPS,
    MAX_INT,
    MAX_POSITION_MM,
    MAX_SCALE,
    MAX_SECONDS,
    MAX_SERIAL,
    MAX_TABLET_MM,
    READ_HINT,
    Fields,
    check_document,
    field_name,
    one_line,
    read_json,
    write_json_ending_in_list,
)
from ..formats.jsonfile import shown_text as _shown_text
from ..run.fileio import atomic_open
from ..tablets import DEFAULT_TABLET_MODEL, TabletSpec, tablet_by_model
from .gait import GAITS
from .world import DEFAULT_SCALE, WorldMapping

FORMAT: Final = "penwalk.footprints"
VERSION: Final = 1
FEET: Final = ("left", "right")

Foot = Literal["left", "right"]


@dataclass(frozen=True)
class WorldPose:
    """A footprint in world metres; heading in degrees (0 = forward, CCW positive)."""

    x: float
    y: float
    heading_deg: float


@dataclass
class Footprint:
    """One foot's contact with the floor, from touch-down to lift-off."""

    index: int
    foot: Foot
    start: float
    end: float
    x_mm: float
    y_mm: float
    heading_deg: float
    serial: int
    slide: bool = False
    truncated: bool = False  # closed early because samples were dropped
    world: WorldPose = field(default=WorldPose(0.0, 0.0, 0.0))
    pressure_peak: float | None = None  # normalised 0..1 over the contact samples; None: no pressure
    pressure_mean: float | None = None
    jump: bool = False  # the pen's lower side switch held at touch-down: a jump landing
    warnings: list[str] = field(default_factory=list)  # stride and reach checks (penwalk.take.checks)
    synthetic: bool = False  # made by penwalk, not walked (the closing step of --close-stance, penwalk.take.stance)
    gait: str | None = None  # walk, run, hop or jump, from contact timing (penwalk.take.gait; the take checks set it)

    @property
    def duration(self) -> float:
        """Contact time in seconds."""
        return self.end - self.start

    @property
    def mid(self) -> float:
        """Middle of the contact, seconds."""
        return 0.5 * (self.start + self.end)

    def to_json(self) -> dict[str, Any]:
        """This footprint as its JSON object."""
        return self._json(*(round(getattr(self, name), digits) for name, digits in _ROUNDED),
                          *(round(getattr(self.world, name), digits) for name, digits in _WORLD_ROUNDED))  # fmt: skip

    def _json(self, start: float, end: float, x_mm: float, y_mm: float, heading_deg: float, world_x: float,
              world_y: float, world_heading_deg: float) -> dict[str, Any]:  # fmt: skip
        """The JSON object, given the rounded values (``_ROUNDED``, then ``_WORLD_ROUNDED``)."""
        return {
            "index": self.index,
            "foot": self.foot,
            "start": start,
            "end": end,
            "x_mm": x_mm,
            "y_mm": y_mm,
            "heading_deg": heading_deg,
            "serial": self.serial,
            "slide": self.slide,
            "truncated": self.truncated,
            # Full precision: the weight dip computed from a loaded take equals the live one.
            "pressure_peak": self.pressure_peak,
            "pressure_mean": self.pressure_mean,
            "jump": self.jump,
            "warnings": list(self.warnings),
            **({"synthetic": True} if self.synthetic else {}),  # absent for every walked footprint
            **({"gait": self.gait} if self.gait is not None else {}),  # absent until the take is checked
            "world": {"x": world_x, "y": world_y, "heading_deg": world_heading_deg},
        }


# The fields a footprint's JSON rounds, and to how many decimals (docs/segmentation.md section 11).
_ROUNDED: Final = (("start", 6), ("end", 6), ("x_mm", 4), ("y_mm", 4), ("heading_deg", 4))
_WORLD_ROUNDED: Final = (("x", 6), ("y", 6), ("heading_deg", 4))


def _rounded(values: list[Any], digits: int) -> list[Any]:
    """``[round(v, digits) for v in values]``, the same numbers, the floats among them a column at a time.

    Python's ``round`` gives the double nearest the correctly rounded decimal.  Where
    ``x * 10**digits`` is surely not near a half-way point (it is within half a unit in the
    last place of the exact product: IEEE 754 section 4.3), its nearest integer ``r`` is
    that decimal's digits, and ``r / 10**digits`` (an integer below 2**53 over an exact power
    of ten, one correctly rounded division) is that double.  The other values, and
    anything not a float, are rounded by ``round`` itself.
    """
    if not 0 <= digits <= 22:  # 10**digits is an exact double up to 10**22
        return [round(v, digits) for v in values]
    x = np.array([v if type(v) is float else np.nan for v in values], dtype=np.float64)
    scale = 10.0**digits
    with np.errstate(over="ignore", invalid="ignore"):
        y = x * scale
        r = np.rint(y)
        sure = (np.abs(y) < 2.0**52) & (np.abs(np.abs(y - r) - 0.5) > 4 * np.abs(np.spacing(y)))  # spacing(-y) < 0
    out: list[Any] = (r / scale).tolist()
    for i in np.flatnonzero(~sure).tolist():
        out[i] = round(values[i], digits)
    return out


@dataclass
class Take:
    """A take's metadata and footprints; what ``*.footprints.json`` holds."""

    tablet: dict[str, Any]
    scale: float = DEFAULT_SCALE
    fps: float = 30.0
    params: dict[str, Any] = field(default_factory=dict)
    bindings: dict[int, Foot] = field(default_factory=dict)
    source: dict[str, Any] = field(default_factory=dict)
    duration: float = 0.0
    footprints: list[Footprint] = field(default_factory=list)
    pauses: list[dict[str, Any]] = field(default_factory=list)  # penwalk.motion.keyframes.Pause.to_json

    @classmethod
    def new(cls, model: str = DEFAULT_TABLET_MODEL, *, spec: TabletSpec | None = None, **kwargs: Any) -> Take:
        """An empty take for a tablet model (or an explicit spec)."""
        spec = spec or tablet_by_model(model)
        return cls(tablet=spec.to_json(), **kwargs)

    @property
    def mapping(self) -> WorldMapping:
        """The tablet-to-world mapping of this take (made anew when the tablet's size or the scale changes)."""
        # Asked for several times per footprint (its world pose, the stride check): kept
        # beside the values it was made from rather than rebuilt and re-validated each time.
        made_from = (self.tablet["width_mm"], self.tablet["height_mm"], self.scale)
        kept = self.__dict__.get("_mapping")
        if kept is None or kept[0] != made_from:
            kept = self.__dict__["_mapping"] = (made_from, WorldMapping(*(float(v) for v in made_from)))
        return kept[1]

    def world_pose(self, x_mm: float, y_mm: float, heading_deg: float) -> WorldPose:
        """World pose of a tablet position and heading."""
        x, y = self.mapping.to_world(x_mm, y_mm)
        return WorldPose(x, y, wrap_deg(heading_deg))

    def add(self, fp: Footprint) -> Footprint:
        """Append a footprint, filling its world pose and index; returns it."""
        fp.world = self.world_pose(fp.x_mm, fp.y_mm, fp.heading_deg)
        fp.index = len(self.footprints)
        self.footprints.append(fp)
        return fp

    def remove_last(self) -> Footprint | None:
        """Undo: remove and return the last footprint (None if there is none)."""
        return self.footprints.pop() if self.footprints else None

    def of_foot(self, foot: Foot) -> list[Footprint]:
        """The footprints of one foot, in time order."""
        return [f for f in self.footprints if f.foot == foot]

    def sort_and_index(self) -> None:
        """Order footprints by start time and renumber them from 0."""
        self.footprints.sort(key=lambda f: (f.start, f.foot))
        for i, fp in enumerate(self.footprints):
            fp.index = i

    def to_json(self) -> dict[str, Any]:
        """The whole take as the version-1 JSON object."""
        return {**self.json_head(), "footprints": self._footprints_json(self.footprints)}

    def json_head(self) -> dict[str, Any]:
        """``to_json`` but its last field, the footprints (``save_take`` streams them)."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "tablet": self.tablet,
            "scale": self.scale,
            "fps": self.fps,
            "params": self.params,
            "bindings": {str(k): v for k, v in sorted(self.bindings.items())},
            "source": self.source,
            "duration": round(self.duration, 6),
            "pauses": [dict(p) for p in self.pauses],
        }

    def footprints_json(self, chunk: int = 512) -> Iterator[dict[str, Any]]:
        """``to_json``'s footprints one by one, made ``chunk`` at a time (a long take's are many)."""
        for start in range(0, len(self.footprints), chunk):
            yield from self._footprints_json(self.footprints[start:start + chunk])

    @staticmethod
    def _footprints_json(fps: list[Footprint]) -> list[dict[str, Any]]:
        """``[f.to_json() for f in fps]``, each column rounded at once."""
        columns = [_rounded([getattr(f, name) for f in fps], digits) for name, digits in _ROUNDED]
        columns += [_rounded([getattr(f.world, name) for f in fps], digits) for name, digits in _WORLD_ROUNDED]
        return [f._json(*values) for f, *values in zip(fps, *columns, strict=True)]


def shown(value: Any) -> str:
    """A JSON value for a one-line message (texts quoted, escaped and shortened)."""
    return _shown_text(value) if isinstance(value, str) else _shown_text(repr(value))[1:-1]


def save_take(take: Take, path: str | os.PathLike[str]) -> None:
    """Write a take's footprints JSON atomically: exactly what ``take`` holds, nothing recomputed.

    Its warnings and pauses are whatever the checks set before (``penwalk.take.checks.check_take``;
    the recorder stage runs them before every save, ``penwalk.run.record.save_checked_take``).

    Raises:
        ParameterError: a value is NaN or infinite (JSON has none), naming the field.
    """
    where = os.fspath(path)
    head = take.json_head()
    with atomic_open(path, "w") as f:  # streamed: the text ``dumps_json`` gives of ``to_json``, never held whole
        write_json_ending_in_list(f.write, head, "footprints", take.footprints_json(), where)
        f.write("\n")


def take_from_json(data: Any, where: str = "<json>") -> Take:
    """Build a Take from its parsed JSON, checking format, version, every field's type and range.

    Raises:
        TakeFormatError: naming ``where`` and the first thing that is wrong.
    """
    data = check_document(data, where)
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise TakeFormatError(f"{where}: not a penwalk footprints file (format must be {FORMAT!r})",
                              hint="give a TAKE.footprints.json written by penwalk record or replay")  # fmt: skip
    if data.get("version") != VERSION:
        raise TakeFormatError(
            f"{where}: unsupported version {shown(data.get('version'))} (this penwalk reads {VERSION})",
            hint="re-export the take with this penwalk (penwalk replay CAPTURE)",
        )
    top = Fields(data, where)
    tablet = top.object("tablet")
    for key in ("width_mm", "height_mm"):
        tablet.number(key, lo=0, hi=MAX_TABLET_MM, above=True)
    if "counts_per_mm" in tablet.obj:
        tablet.number("counts_per_mm", lo=0, hi=1e5, above=True)
    if "model" in tablet.obj:
        tablet.text("model")
    params = top.scalars("params", default={})
    # What full-frame synthesis reads of the segmentation's params (the motion's: KeyframeParams.from_json).
    seg = top.object("params", default={})
    if "min_tilt" in params:
        seg.number("min_tilt", lo=0, hi=1e6)
    if "tilt" in params:
        seg.text("tilt", choices=("forward", "backward"))
    take = Take(
        tablet=dict(tablet.obj),
        scale=top.number("scale", lo=0, hi=MAX_SCALE, above=True, default=DEFAULT_SCALE),
        fps=top.number("fps", lo=0, hi=MAX_FPS, above=True, default=30.0),
        params=params,
        source=dict(top.object("source", default={}).obj),
        duration=top.number("duration", lo=0, hi=MAX_SECONDS, default=0.0),
    )
    bindings = top.object("bindings", default={})
    for key in bindings.obj:
        if not (key.isascii() and key.isdigit() and len(key) <= 10 and int(key) <= MAX_SERIAL):
            raise TakeFormatError(f"{where}: bindings: key {shown(key)} is not a pen serial (0..{MAX_SERIAL})",
                                  hint=READ_HINT)  # fmt: skip
        take.bindings[int(key)] = bindings.text(key, choices=FEET)  # type: ignore[assignment]
    for i, f in enumerate(top.objects("footprints")):
        fp = Footprint(
            index=f.integer("index", lo=0, hi=MAX_INT, default=i),
            foot=f.text("foot", choices=FEET),  # type: ignore[arg-type]
            start=f.number("start", lo=-MAX_SECONDS, hi=MAX_SECONDS),
            end=f.number("end", lo=-MAX_SECONDS, hi=MAX_SECONDS),
            x_mm=f.number("x_mm", lo=-MAX_POSITION_MM, hi=MAX_POSITION_MM),
            y_mm=f.number("y_mm", lo=-MAX_POSITION_MM, hi=MAX_POSITION_MM),
            heading_deg=f.number("heading_deg", lo=-MAX_DEGREES, hi=MAX_DEGREES),
            serial=f.integer("serial", lo=0, hi=MAX_SERIAL, default=0),
            slide=f.boolean("slide", default=False),
            truncated=f.boolean("truncated", default=False),
            pressure_peak=_optional_pressure(f, "pressure_peak"),
            pressure_mean=_optional_pressure(f, "pressure_mean"),
            jump=f.boolean("jump", default=False),
            warnings=_texts(f, "warnings"),
            synthetic=f.boolean("synthetic", default=False),
            gait=None if f.obj.get("gait") is None else f.text("gait", choices=GAITS),
        )
        if not fp.end >= fp.start:
            raise TakeFormatError(f"{where}: footprints[{i}]: end {fp.end} is before start {fp.start}", hint=READ_HINT)
        fp.world = take.world_pose(fp.x_mm, fp.y_mm, fp.heading_deg)
        take.footprints.append(fp)
    if "pauses" in data:
        for p in top.objects("pauses"):
            take.pauses.append({
                "start": p.number("start", lo=-MAX_SECONDS, hi=MAX_SECONDS),
                "end": p.number("end", lo=-MAX_SECONDS, hi=MAX_SECONDS),
                "landing": p.integer("landing", lo=0, hi=MAX_INT),
                "held": p.boolean("held"),
                "jump": p.boolean("jump", default=False),
            })
    return take


def _optional_pressure(f: Fields, key: str) -> float | None:
    """A normalised pressure 0..1, or None when absent or null."""
    return None if f.obj.get(key) is None else f.number(key, lo=0, hi=1)


def _texts(f: Fields, key: str) -> list[str]:
    """A list of texts (empty when absent)."""
    if key not in f.obj:
        return []
    value = f.obj[key]
    if not isinstance(value, list):
        raise TakeFormatError(f"{f.where}: {field_name((*f.path, key))} must be a list of texts", hint=READ_HINT)
    items = Fields(dict(enumerate(value)), f.where, (*f.path, key))
    return [items.text(i) for i in range(len(value))]  # type: ignore[arg-type]


def load_take(path: str | os.PathLike[str]) -> Take:
    """Read a ``*.footprints.json`` file (strictly: ``penwalk.formats.jsonfile.read_json``).

    Raises:
        TakeFormatError: unreadable, not UTF-8, not valid JSON, or not a version-1 take;
            one line naming the file and the field, with a hint.
    """
    where = one_line(os.fspath(path))
    return take_from_json(read_json(path, where), where)
