"""The capture options of ``replay``, ``export`` and ``decode``: which device, which tablet.

>>> import argparse
>>> from penwalk.cli._capture_args import add_capture_arguments
>>> p = argparse.ArgumentParser()
>>> add_capture_arguments(p)
>>> p.parse_args(["--tablet", "XD-0912-U", "--device-index", "1"])
Namespace(tablet='XD-0912-U', device_index=1)

``open_capture`` reads a capture's header as every verb does: the device of a capture
holding several (``D:`` lines, ``--device-index``), a note on stderr naming the devices
ignored, and the tablet it was recorded from by its USB ids, refused when penwalk does
not know them unless ``--tablet`` forces a model (``penwalk.tablets.tablet_for_capture``).
"""

from __future__ import annotations

import argparse
import sys

from ..capture import CaptureHeader, CaptureReader
from ..errors import UnsupportedTabletError
from ..tablets import EVDEV_HINT, TabletSpec, find_tablet, model_names, tablet_for_capture


def add_capture_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--tablet MODEL`` and ``--device-index N``."""
    p.add_argument("--tablet", metavar="MODEL",
                   help="read the capture as this model whatever its USB ids say: " + ", ".join(model_names()))
    p.add_argument("--device-index", type=int, metavar="N",
                   help="of a capture holding several devices (D: lines), read device N "
                        "(default: the one that is a supported tablet)")


def describe(header: CaptureHeader) -> str:
    """``D: 1 (056a:0043 'Tablet XD-0912-U')``."""
    return f"D: {header.device} ({header.vendor_id:04x}:{header.product_id:04x} {header.name!r})"


def open_capture(path: str, args: argparse.Namespace) -> tuple[CaptureHeader, TabletSpec]:
    """The header of the capture's device to read and its tablet; notes ignored devices on stderr.

    Raises:
        InputFileError: the file cannot be read.
        CaptureFormatError: a malformed header.
        ParameterError: ``--device-index`` names no device, or ``--tablet`` no model.
        UnsupportedTabletError: the device is not a known tablet and ``--tablet`` is not given.
    """
    with CaptureReader(path, device_index=getattr(args, "device_index", None)) as reader:
        header, ignored = reader.header, reader.ignored_devices
    model = getattr(args, "tablet", None)
    if ignored:
        print(f"penwalk: {path} holds {len(ignored) + 1} devices; reading {describe(header)}, ignoring "
              f"{', '.join(describe(h) for h in ignored)} (choose with --device-index N)", file=sys.stderr)
        known = [h for h in ignored if find_tablet(h.vendor_id, h.product_id) is not None]
        if model is None and find_tablet(header.vendor_id, header.product_id) is None and known:
            raise UnsupportedTabletError(
                f"{path}: device {describe(header)} is not a tablet penwalk reads; {describe(known[0])} is",
                hint=f"read it with --device-index {known[0].device}, or force a model with --tablet MODEL")
        if model is None and find_tablet(header.vendor_id, header.product_id) is None:
            raise UnsupportedTabletError(
                f"{path}: none of its devices is a tablet penwalk reads from hidraw captures "
                f"({', '.join(describe(h) for h in [header, *ignored])})",
                hint=f"choose a device with --device-index N and force its model with --tablet MODEL; {EVDEV_HINT}")
    return header, tablet_for_capture(header, path, model)
