"""The tablets penwalk knows: Wacom Intuos (GD) and Intuos2 (XD), as data.

>>> from penwalk.tablets import find_tablet, tablet_by_model
>>> spec = find_tablet(0x056A, 0x0043)
>>> spec.model, spec.width_mm, spec.height_mm
('XD-0912-U', 304.8, 240.6)
>>> tablet_by_model("XD-0912-U").product_id == 0x43
True

One JSON file per model under ``tablets/wacom/``, read from the kernel's wacom driver; how to
add one and what the tests hold: docs/protocol.md section 6.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any, Final, Protocol

from ..errors import ParameterError, UnsupportedTabletError
from ..formats.jsonfile import shown_value, type_name

WACOM_VENDOR_ID: Final = 0x056A


@dataclass(frozen=True)
class TabletSpec:
    """Geometry and protocol facts of one tablet model."""

    model: str
    name: str
    vendor_id: int
    product_id: int
    family: str
    report_id: int
    report_length: int
    counts_per_mm: int
    x_max: int
    y_max: int
    pressure_max: int
    distance_max: int
    dual_track: bool
    init_features: tuple[tuple[int, ...], ...]
    source: str

    @property
    def width_mm(self) -> float:
        """Active area width in millimetres."""
        return self.x_max / self.counts_per_mm

    @property
    def height_mm(self) -> float:
        """Active area height in millimetres."""
        return self.y_max / self.counts_per_mm

    def to_json(self) -> dict:
        """The fields a take records about its tablet."""
        return {
            "model": self.model,
            "name": self.name,
            "vendor_id": f"0x{self.vendor_id:04x}",
            "product_id": f"0x{self.product_id:04x}",
            "counts_per_mm": self.counts_per_mm,
            "x_max": self.x_max,
            "y_max": self.y_max,
            "width_mm": self.width_mm,
            "height_mm": self.height_mm,
            "pressure_max": self.pressure_max,
            "distance_max": self.distance_max,
        }


def canonical_json(data: dict) -> str:
    """The one text form of a tablet file: sorted keys, two-space indent, final newline.

    >>> print(canonical_json({"y_max": 1, "model": "X"}), end="")
    {
      "model": "X",
      "y_max": 1
    }
    """
    return json.dumps(data, indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def _from_json(data: dict) -> TabletSpec:
    return TabletSpec(
        model=data["model"],
        name=data["name"],
        vendor_id=int(data["vendor_id"], 16),
        product_id=int(data["product_id"], 16),
        family=data["family"],
        report_id=int(data["report_id"]),
        report_length=int(data["report_length"]),
        counts_per_mm=int(data["counts_per_mm"]),
        x_max=int(data["x_max"]),
        y_max=int(data["y_max"]),
        pressure_max=int(data["pressure_max"]),
        distance_max=int(data["distance_max"]),
        dual_track=bool(data["dual_track"]),
        init_features=tuple(tuple(int(b) for b in f) for f in data["init_features"]),
        source=data["source"],
    )


@lru_cache(maxsize=1)
def all_tablets() -> tuple[TabletSpec, ...]:
    """Every known tablet, sorted by product id."""
    folder = resources.files(__package__) / "wacom"
    specs = [
        _from_json(json.loads(entry.read_text(encoding="utf-8")))
        for entry in folder.iterdir()
        if entry.name.endswith(".json")
    ]
    return tuple(sorted(specs, key=lambda s: (s.vendor_id, s.product_id)))


def find_tablet(vendor_id: int, product_id: int) -> TabletSpec | None:
    """The tablet with these USB ids, or None if penwalk does not know it."""
    for spec in all_tablets():
        if spec.vendor_id == vendor_id and spec.product_id == product_id:
            return spec
    return None


def tablet_by_model(model: str) -> TabletSpec:
    """The first tablet of a model name such as ``"XD-0912-U"`` (case-insensitive).

    Raises:
        KeyError: no such model.
    """
    for spec in all_tablets():
        if spec.model.lower() == model.lower():
            return spec
    raise KeyError(f"unknown tablet model {model!r}")


def model_names() -> list[str]:
    """Every known model name, sorted (``--tablet`` accepts these)."""
    return sorted({spec.model for spec in all_tablets()})


def tablet_by_option(model: str) -> TabletSpec:
    """The tablet ``--tablet MODEL`` names.

    Raises:
        ParameterError: no such model (the message lists the known ones).
    """
    try:
        return tablet_by_model(model)
    except KeyError:
        raise ParameterError(f"--tablet {model!r}: unknown model; known models: {', '.join(model_names())}",
                             hint="give one of the models listed (printed on a tablet's back)") from None


class _DeviceIds(Protocol):
    @property
    def vendor_id(self) -> int: ...
    @property
    def product_id(self) -> int: ...
    @property
    def name(self) -> str: ...


EVDEV_HINT: Final = "for other tablets, record through evdev: `penwalk record -d /dev/input/eventN`"


def tablet_for_capture(header: _DeviceIds, where: str, model: str | None = None) -> TabletSpec:
    """The tablet a capture was recorded from (by its ``I:`` ids), or the model ``--tablet`` forces.

    A capture of a device penwalk does not know is refused rather than read as some
    other tablet: a different tablet's counts per millimetre, pressure range and
    report layout would give wrong footprints without any warning.

    Args:
        header: the capture's device (``penwalk.formats.hidrecord.CaptureHeader``).
        where: the capture's name for the message.
        model: the ``--tablet`` model, or None to go by the ids.

    Raises:
        UnsupportedTabletError: the ids are not in the table and no model is forced.
        ParameterError: ``model`` is not a known model.
    """
    if model is not None:
        return tablet_by_option(model)
    spec = find_tablet(header.vendor_id, header.product_id)
    if spec is None:
        raise UnsupportedTabletError(
            f"{where}: device {header.vendor_id:04x}:{header.product_id:04x} {header.name!r} is not a tablet "
            "penwalk reads from hidraw captures (Wacom Intuos GD / Intuos2 XD)",
            hint=f"if it is one of those, force the model with --tablet MODEL; {EVDEV_HINT}",
        )
    return spec


MAX_AREA_MM: Final = 10_000
"""No tablet's or touch screen's side is longer (10 m; ``penwalk.formats.jsonfile.MAX_TABLET_MM``, a take's limit)."""


def check_tablet_json(data: Any) -> dict[str, Any]:
    """``data`` if it is a tablet's JSON (``TabletSpec.to_json``) as a capture's header records it.

    A take reads its area from it, so ``x_max`` and ``y_max`` are required: whole numbers
    of at least 1 and at most ``MAX_AREA_MM`` in ``counts_per_mm`` units (100 per mm when
    the header does not say); ``model`` and ``name``, when present, are texts.

    >>> check_tablet_json({"x_max": 30480, "y_max": 24060})["x_max"]
    30480
    >>> check_tablet_json({"x_max": 10**9, "y_max": 24060})
    Traceback (most recent call last):
    ...
    ValueError: tablet.x_max must be a whole number from 1 to 1000000 (counts of 1/100 mm), not 1000000000

    Raises:
        ValueError: naming the field and what it must be (one line).
    """
    if not isinstance(data, dict):
        raise ValueError(f"tablet must be an object (a tablet's fields), not {type_name(data)}")
    counts = data.get("counts_per_mm", 100)
    if isinstance(counts, bool) or not isinstance(counts, int) or not 1 <= counts <= 100_000:
        raise ValueError(f"tablet.counts_per_mm must be a whole number from 1 to 100000, not {shown_value(counts)}")
    top = MAX_AREA_MM * counts
    for key in ("x_max", "y_max"):
        if key not in data:
            raise ValueError(f"tablet.{key} is missing (the area's size in counts)")
        v = data[key]
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= top:
            raise ValueError(f"tablet.{key} must be a whole number from 1 to {top} (counts of 1/{counts} mm), "
                             f"not {shown_value(v)}")
    for key in ("model", "name"):
        if key in data and not isinstance(data[key], str):
            raise ValueError(f"tablet.{key} must be a text, not {type_name(data[key])}")
    return data


DEFAULT_TABLET_MODEL: Final = "XD-0912-U"
"""The model of the bundled descriptor fixture and of simulated captures."""
