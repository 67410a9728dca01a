"""Package data: the real report descriptor of a Wacom Intuos2 9x12 (XD-0912-U).

>>> from penwalk.data import intuos2_descriptor, INTUOS2_9X12_HID_NAME
>>> desc = intuos2_descriptor()
>>> len(desc), desc[:4].hex(" ")
(154, '05 01 09 02')
>>> INTUOS2_9X12_HID_NAME
'Tablet XD-0912-U'

``intuos2-9x12.rdesc`` is the 154-byte descriptor read from a real XD-0912-U
(linuxwacom/wacom-hid-descriptors, "Wacom Intuos2 9x12"; docs/protocol.md sections 1 and 8).
Simulated captures carry it in their ``R:`` line.  The file is checked against its
published sha256 on every read, so a damaged copy is an error, not a silent change.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from importlib import resources
from typing import Final

INTUOS2_9X12_RDESC: Final = "intuos2-9x12.rdesc"
INTUOS2_9X12_SHA256: Final = "38fd3e21a929d2c2e5af8908fd6108b49e8f8b248a77cb3bf72f6f5ca73577c2"
INTUOS2_9X12_HID_NAME: Final = "Tablet XD-0912-U"  # HIDIOCGRAWNAME of the real unit (docs/protocol.md section 1)


@lru_cache(maxsize=1)
def intuos2_descriptor() -> bytes:
    """The XD-0912-U report descriptor (154 bytes).

    Raises:
        RuntimeError: the packaged file is missing bytes or differs from the published one.
    """
    data = resources.files(__package__).joinpath(INTUOS2_9X12_RDESC).read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    if digest != INTUOS2_9X12_SHA256:
        raise RuntimeError(
            f"package data {INTUOS2_9X12_RDESC} is damaged: sha256 {digest}, expected {INTUOS2_9X12_SHA256}"
        )
    return data
