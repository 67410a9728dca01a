"""Capture formats: which one a file is (told by its content), and how to replay it.

>>> from importlib import resources
>>> from penwalk.sources.formats import CAPTURE_FORMATS, capture_format
>>> [f.name for f in CAPTURE_FORMATS]
['evemu', 'hid-recorder']
>>> capture_format(resources.files("penwalk.data") / "demo.hid").name
'hid-recorder'
>>> fmt = capture_format(resources.files("penwalk.data") / "touch-walk.evemu")
>>> fmt.name, fmt.suffix, fmt.spec(resources.files("penwalk.data") / "touch-walk.evemu").family
('evemu', '.evemu', 'evdev-touchscreen')

``replay``, ``decode`` and ``export`` accept any capture in this table wherever they
accept one; the first format whose ``sniff`` accepts the start of the file is used,
never the file's name.  hid-recorder is last and takes anything else, so a damaged
file still gets hid-recorder's line-numbered errors.  A new format is one module
under ``penwalk.sources`` and one line here.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from ..capture import read_header, read_pause_spans
from ..errors import PenwalkError
from ..evemu import SUFFIX as EVEMU_SUFFIX
from ..evemu import looks_like_evemu
from ..tablets import DEFAULT_TABLET_MODEL, TabletSpec, find_tablet, tablet_by_model
from .evemu import EvemuReplaySource, evemu_spec, iter_evemu_samples
from .replay import CaptureReplaySource

SNIFF_BYTES: Final = 65536  # enough for any header (evemu's B: lines are the longest)

Path = str | os.PathLike[str]


@dataclass(frozen=True)
class CaptureFormat:
    """One capture format.

    Attributes:
        name: the format's name.
        suffix: what a take's copy of such a capture is called (``TAKE<suffix>``).
        sniff: ``sniff(first bytes)`` is True for a file of this format.
        spec: ``spec(path)``: the tablet geometry of the capture's device.
        source: ``source(path, speed=...)``: a replay source (``penwalk.sources.Source``).
        samples: ``samples(path)``: the decoded samples, streamed, for ``penwalk decode``.
        pause_spans: ``pause_spans(path)``: spans ``penwalk record`` marked as paused.
    """

    name: str
    suffix: str
    sniff: Callable[[bytes], bool]
    spec: Callable[[Path], TabletSpec]
    source: Callable[..., Any]
    samples: Callable[[Path], Iterator[np.ndarray]]
    pause_spans: Callable[[Path], list[list[float | None]]]


def _hid_spec(path: Path) -> TabletSpec:
    header = read_header(path)
    return find_tablet(header.vendor_id, header.product_id) or tablet_by_model(DEFAULT_TABLET_MODEL)


def _hid_samples(path: Path) -> Iterator[np.ndarray]:
    from .. import _native
    from ..capture import CaptureReader

    decoder = _native.make_decoder()
    with CaptureReader(path) as reader:
        for times, reports, lengths in reader.iter_event_arrays():
            yield decoder.decode_many([row[:n].tobytes() for row, n in zip(reports, lengths, strict=True)],
                                      times.tolist())  # fmt: skip


CAPTURE_FORMATS: Final[tuple[CaptureFormat, ...]] = (
    CaptureFormat("evemu", EVEMU_SUFFIX, looks_like_evemu, evemu_spec, EvemuReplaySource, iter_evemu_samples,
                  read_pause_spans),
    CaptureFormat("hid-recorder", ".hid", lambda head: True, _hid_spec, CaptureReplaySource, _hid_samples,
                  read_pause_spans),
)  # fmt: skip


def capture_format(path: Path) -> CaptureFormat:
    """The format of a capture file, from its first bytes.

    Raises:
        PenwalkError: the file cannot be read.
    """
    try:
        with open(path, "rb") as f:
            head = f.read(SNIFF_BYTES)
    except OSError as exc:
        raise PenwalkError(f"cannot read {os.fspath(path)}: {exc.strerror or exc}",
                             hint="give an evemu or hid-recorder capture") from None  # fmt: skip
    for fmt in CAPTURE_FORMATS:
        if fmt.sniff(head):
            return fmt
    raise AssertionError("the last format accepts every file")
