"""The full-frame sample table ``TAKE.samples.npz``: every decoded sample of a take.

>>> import os, tempfile, numpy as np
>>> from penwalk._dtypes import SAMPLE_DTYPE, Kind
>>> from penwalk.fullframe.samples import load_samples, save_samples
>>> rows = np.zeros(3, SAMPLE_DTYPE)
>>> rows["t_ns"] = [1_000_000_000, 1_005_000_000, 1_010_000_000]
>>> rows["kind"] = [Kind.ENTER, Kind.PEN, Kind.EXIT]
>>> path = os.path.join(tempfile.mkdtemp(), "walk.samples.npz")
>>> save_samples(path, rows, t0_ns=1_000_000_000, tablet={"model": "XD-0912-U"})
>>> table = load_samples(path)
>>> len(table.samples), table.t0_ns, table.tablet["model"], float(table.seconds[-1])
(3, 1000000000, 'XD-0912-U', 0.01)

The layout (``samples``, ``t0_ns``, optional ``tablet``) and its columns: docs/fullframe.md
section 1.  ``load_samples`` checks all of it (``TakeFormatError`` naming the file).
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from .._dtypes import SAMPLE_DTYPE, SAMPLE_FIELDS, Kind
from ..errors import ParameterError, TakeFormatError
from ..formats.jsonfile import dumps_json, loads_json
from ..run.fileio import atomic_open

SUFFIX = ".samples.npz"

# Packets that carry a position (docs/protocol.md 4.3-4.7): pens, airbrush and pucks, both
# 4D mouse packets included ("x, y, distance as in 4.3 in both", 4.6); enter and exit
# packets carry none.
POSITION_KINDS: Final = np.array(
    [Kind.PEN, Kind.AIRBRUSH, Kind.MOUSE4D, Kind.ROTATION, Kind.MOUSE, Kind.LENS], dtype=np.uint8
)


@dataclass(frozen=True)
class SampleTable:
    """A take's decoded samples.

    Attributes:
        samples: ``SAMPLE_DTYPE`` records in time order.
        t0_ns: the take's t0 (ns on the samples' clock).
        tablet: the tablet's JSON object, or None when the file did not store it.
    """

    samples: np.ndarray
    t0_ns: int
    tablet: dict[str, Any] | None = None

    @property
    def seconds(self) -> np.ndarray:
        """Sample times in seconds since t0 (float64)."""
        return (self.samples["t_ns"] - self.t0_ns) / 1e9


def save_samples(
    path: str | os.PathLike[str], samples: np.ndarray, *, t0_ns: int, tablet: dict[str, Any] | None = None
) -> None:
    """Write a sample table atomically (the layout of the module docstring).

    Raises:
        ValueError: ``samples`` is not an array of ``SAMPLE_DTYPE``.
    """
    samples = np.asarray(samples)
    if samples.dtype != SAMPLE_DTYPE or samples.ndim != 1:
        raise ValueError(f"samples must be a 1-D SAMPLE_DTYPE array, not {samples.dtype} with shape {samples.shape}")
    arrays: dict[str, Any] = {"samples": samples, "t0_ns": np.int64(t0_ns)}
    if tablet is not None:
        arrays["tablet"] = np.str_(dumps_json(tablet, os.fspath(path), indent=None, sort_keys=True))
    with atomic_open(path, "wb") as f:
        np.savez_compressed(f, **arrays)


def load_samples(path: str | os.PathLike[str], take: Any = None) -> SampleTable:
    """Read and check a ``TAKE.samples.npz`` (the samples of ``take``, when given).

    Raises:
        ParameterError: the file does not exist.
        TakeFormatError: not an .npz, an array missing or of the wrong type, samples out
            of time order, or not one sample of ``take``'s pens; the message names the file.
    """
    where = os.fspath(path)
    if not Path(where).is_file():
        raise ParameterError(
            f"{where}: no such file", hint="record or replay with --full-frame to get TAKE.samples.npz"
        )
    try:
        loaded = np.load(where, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):  # a bare .npy array: np.load gives the array itself
            raise TakeFormatError(f"{where}: not a penwalk sample table (one .npy array, not an .npz of arrays)")
        with loaded as npz:
            names = set(npz.files)
            for name in ("samples", "t0_ns"):
                if name not in names:
                    raise TakeFormatError(f"{where}: not a penwalk sample table (array {name!r} is missing)")
            samples = npz["samples"]
            t0 = npz["t0_ns"]
            tablet_text = str(npz["tablet"]) if "tablet" in names else None
    except TakeFormatError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        if isinstance(exc, OSError) and exc.errno is not None:  # the read failed (EIO), not the format
            from ..formats.input_files import input_error

            raise input_error(where, exc, "sample table") from None
        raise TakeFormatError(f"{where}: not a readable .npz sample table ({type(exc).__name__}: {exc})") from exc
    if samples.ndim != 1 or samples.dtype.names != SAMPLE_DTYPE.names:
        raise TakeFormatError(f"{where}: 'samples' must be a 1-D array of SAMPLE_DTYPE records (got {samples.dtype})")
    for name in SAMPLE_FIELDS:
        got, want = samples.dtype[name], SAMPLE_DTYPE[name]
        if got != want:
            raise TakeFormatError(f"{where}: 'samples' field {name!r} is {got}, not {want} (ext/sample.h)")
    if samples.dtype != SAMPLE_DTYPE:
        # .npy may store the records packed (no reserved tail); same fields: re-lay them out.
        laid = np.zeros(len(samples), SAMPLE_DTYPE)
        for name in SAMPLE_FIELDS:
            laid[name] = samples[name]
        samples = laid
    if t0.shape != () or not np.issubdtype(t0.dtype, np.integer):
        raise TakeFormatError(f"{where}: 't0_ns' must be an integer scalar, not {t0.dtype} with shape {t0.shape}")
    if len(samples) > 1:
        back = np.flatnonzero(np.diff(samples["t_ns"]) < 0)
        if len(back):
            raise TakeFormatError(f"{where}: samples are not in time order (record {int(back[0]) + 1} goes back)")
    tablet = None
    if tablet_text is not None:
        tablet = loads_json(tablet_text, f"{where} (array 'tablet')")
        if not isinstance(tablet, dict):
            raise TakeFormatError(f"{where}: 'tablet' must be a JSON object")
    pens = sorted({int(fp.serial) for fp in take.footprints}) if take is not None else []
    positions = samples[np.isin(samples["kind"], POSITION_KINDS)]
    if pens and not np.isin(positions["serial"], np.array(pens, dtype=positions["serial"].dtype)).any():
        # Another take's table: no foot of the take would have a frame (an empty track, a traceback).
        raise TakeFormatError(f"{where}: not one position of the take's pens ({', '.join(map(str, pens))}): "
                              "the sample table of another take?",
                              hint="give the TAKE.samples.npz recorded with the take (--samples F)")
    return SampleTable(np.ascontiguousarray(samples), int(t0), tablet)


def take_stem(path: str | os.PathLike[str]) -> Path:
    """The stem a take's files share: ``walk.footprints.json`` / ``walk.samples.npz`` / ``walk.hid`` -> ``walk``.

    Any other suffix is dropped as well (``walk.cap`` -> ``walk``); a name without one is the stem.
    """
    p = Path(path)
    for suffix in (".footprints.json", SUFFIX, ".json", ".hid"):
        if p.name.lower().endswith(suffix) and len(p.name) > len(suffix):
            return p.with_name(p.name[: -len(suffix)])
    return p.with_suffix("")


def samples_path_for(take_path: str | os.PathLike[str]) -> Path:
    """``walk.footprints.json`` (or ``walk.hid``, ``walk``) -> ``walk.samples.npz`` beside it."""
    stem = take_stem(take_path)
    return stem.with_name(stem.name + SUFFIX)
