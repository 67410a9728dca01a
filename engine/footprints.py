"""The canonical record of a take: ``*.footprints.json`` (SPEC sections 3 and 5).

>>> import tempfile, os
>>> from penwalk.footprints import Footprint, Take, load_take, save_take
>>> take = Take.new(model="XD-0912-U", scale=25, fps=30)
>>> fp = take.add(Footprint(index=0, foot="left", start=0.5, end=1.1, x_mm=140.0, y_mm=150.0,
...                    heading_deg=0.0, serial=0x12345678, slide=False))
>>> path = os.path.join(tempfile.mkdtemp(), "walk.footprints.json")
>>> save_take(take, path)
>>> again = load_take(path)
>>> again.footprints[0].world.y      # 29.7 mm below the centre line at 1:25
-0.7425

File format (version 1)::

    {"format": "penwalk.footprints", "version": 1,
     "tablet": {"model", "name", "vendor_id", "product_id", "counts_per_mm",
                "x_max", "y_max", "width_mm", "height_mm", "pressure_max", "distance_max"},
     "scale": 25.0,            # 1 tablet mm = scale world mm
     "fps": 30.0,              # frame rate the exporters default to
     "params": {...},          # segmentation parameters used (SegmenterParams)
     "bindings": {"<serial>": "left" | "right"},
     "source": {"capture": "walk.hid", ...},     # optional provenance
     "duration": 12.34,        # seconds from t0 to the last report
     "footprints": [{"index", "foot", "start", "end", "x_mm", "y_mm", "heading_deg",
                     "serial", "slide", "truncated",
                     "world": {"x", "y", "heading_deg"}}]}

Times are seconds since the take's t0 (a capture's first report); positions are
tablet millimetres (x right, y toward the user) and world metres (penwalk.world).
Footprints are stored in start-time order and indexed from 0.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Final, Literal

from .errors import TakeFormatError
from .fileio import atomic_write_text
from .tablets import DEFAULT_TABLET_MODEL, TabletSpec, tablet_by_model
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
        return {
            "index": self.index,
            "foot": self.foot,
            "start": round(self.start, 6),
            "end": round(self.end, 6),
            "x_mm": round(self.x_mm, 4),
            "y_mm": round(self.y_mm, 4),
            "heading_deg": round(self.heading_deg, 4),
            "serial": self.serial,
            "slide": self.slide,
            "truncated": self.truncated,
            "world": {
                "x": round(self.world.x, 6),
                "y": round(self.world.y, 6),
                "heading_deg": round(self.world.heading_deg, 4),
            },
        }


def normalize_heading(deg: float) -> float:
    """An angle in degrees folded into (-180, 180]."""
    a = math.fmod(deg, 360.0)
    if a <= -180.0:
        a += 360.0
    elif a > 180.0:
        a -= 360.0
    return a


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

    @classmethod
    def new(cls, model: str = DEFAULT_TABLET_MODEL, *, spec: TabletSpec | None = None, **kwargs: Any) -> Take:
        """An empty take for a tablet model (or an explicit spec)."""
        spec = spec or tablet_by_model(model)
        return cls(tablet=spec.to_json(), **kwargs)

    @property
    def mapping(self) -> WorldMapping:
        """The tablet-to-world mapping of this take."""
        return WorldMapping(float(self.tablet["width_mm"]), float(self.tablet["height_mm"]), float(self.scale))

    def world_pose(self, x_mm: float, y_mm: float, heading_deg: float) -> WorldPose:
        """World pose of a tablet position and heading."""
        x, y = self.mapping.to_world(x_mm, y_mm)
        return WorldPose(x, y, normalize_heading(heading_deg))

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
            "footprints": [f.to_json() for f in self.footprints],
        }


def save_take(take: Take, path: str | os.PathLike[str]) -> None:
    """Write a take's footprints JSON atomically."""
    atomic_write_text(path, json.dumps(take.to_json(), indent=1) + "\n")


def take_from_json(data: Any, where: str = "<json>") -> Take:
    """Build a Take from its parsed JSON, checking format, version and fields.

    Raises:
        TakeFormatError: naming ``where`` and the first thing that is wrong.
    """
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise TakeFormatError(f"{where}: not a penwalk footprints file (format must be {FORMAT!r})")
    if data.get("version") != VERSION:
        raise TakeFormatError(f"{where}: unsupported version {data.get('version')!r} (this penwalk reads {VERSION})")
    try:
        tablet = dict(data["tablet"])
        for key in ("width_mm", "height_mm"):
            float(tablet[key])
        take = Take(
            tablet=tablet,
            scale=float(data.get("scale", DEFAULT_SCALE)),
            fps=float(data.get("fps", 30.0)),
            params=dict(data.get("params", {})),
            bindings={int(k): v for k, v in dict(data.get("bindings", {})).items()},
            source=dict(data.get("source", {})),
            duration=float(data.get("duration", 0.0)),
        )
        for i, f in enumerate(data["footprints"]):
            foot = f["foot"]
            if foot not in FEET:
                raise TakeFormatError(f"{where}: footprint {i}: foot must be 'left' or 'right', not {foot!r}")
            fp = Footprint(
                index=int(f.get("index", i)),
                foot=foot,
                start=float(f["start"]),
                end=float(f["end"]),
                x_mm=float(f["x_mm"]),
                y_mm=float(f["y_mm"]),
                heading_deg=float(f["heading_deg"]),
                serial=int(f.get("serial", 0)),
                slide=bool(f.get("slide", False)),
                truncated=bool(f.get("truncated", False)),
            )
            if not fp.end >= fp.start:
                raise TakeFormatError(f"{where}: footprint {i}: end {fp.end} is before start {fp.start}")
            fp.world = take.world_pose(fp.x_mm, fp.y_mm, fp.heading_deg)
            take.footprints.append(fp)
    except TakeFormatError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise TakeFormatError(f"{where}: malformed take ({type(exc).__name__}: {exc})") from exc
    return take


def load_take(path: str | os.PathLike[str]) -> Take:
    """Read a ``*.footprints.json`` file.

    Raises:
        TakeFormatError: the file is not valid JSON or not a version-1 take.
    """
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except json.JSONDecodeError as exc:
        raise TakeFormatError(f"{path}:{exc.lineno}: invalid JSON ({exc.msg})") from exc
    return take_from_json(data, str(path))
