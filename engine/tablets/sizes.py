"""Active-area sizes of devices by USB vendor:product, for evdev devices whose axes give no resolution.

>>> from penwalk.tablets.sizes import device_size_mm
>>> device_size_mm(0x056A, 0x00B1)            # Wacom Intuos3 6x8
(203.2, 152.4, 'libwacom data/intuos3-6x8.tablet (Width=8, Height=6 inches)')
>>> device_size_mm(0x056A, 0x0043)[:2]        # penwalk's own Intuos2 table
(304.8, 240.6)
>>> device_size_mm(0x1234, 0x5678) is None
True

For devices whose axes give no resolution (evemu 1.0/1.1, some drivers): penwalk's own table
first, then ``LIBWACOM`` (libwacom's ``data/*.tablet``, inches); docs/evdev.md, "Units".
"""

from __future__ import annotations

from typing import Final

from . import find_tablet

INCH_MM: Final = 25.4

LIBWACOM: Final[dict[tuple[int, int], tuple[int, int, str]]] = {
    (0x056A, 0x003F): (17, 13, "cintiq-21ux.tablet"),
    (0x056A, 0x00B1): (8, 6, "intuos3-6x8.tablet"),
    (0x056A, 0x00B9): (9, 6, "intuos4-6x9.tablet"),
    (0x056A, 0x00D1): (6, 4, "bamboo-2fg-4x5.tablet"),
}
"""(vendor, product) -> (Width, Height in inches, libwacom data file)."""


def device_size_mm(vendor: int, product: int) -> tuple[float, float, str] | None:
    """(width_mm, height_mm, where the size comes from) of a known model, else None."""
    spec = find_tablet(vendor, product)
    if spec is not None:
        return spec.width_mm, spec.height_mm, f"penwalk's tablet table ({spec.model}, {spec.source})"
    known = LIBWACOM.get((vendor, product))
    if known is None:
        return None
    width, height, name = known
    return (round(width * INCH_MM, 6), round(height * INCH_MM, 6),
            f"libwacom data/{name} (Width={width}, Height={height} inches)")
