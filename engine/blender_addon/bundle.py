"""Build the installable add-on zip (``penwalk blender-addon``); standard library only.

The zip holds one folder, ``penwalk_blender/``, with this package's add-on modules and
copies of ``penwalk/motion/keyframes.py`` (the keyframe synthesis), ``penwalk/motion/legs.py``
(its leg model), ``penwalk/_math.py`` (angle folding, the Hermite segment), ``penwalk/formats/jsonfile.py``
(strict JSON reading) and ``penwalk/errors.py`` (its exceptions), all stdlib-only, beside them,
so the add-on runs inside Blender without penwalk installed.  Files are stored with a fixed
timestamp, so the same sources give the same zip bytes.
"""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path
from typing import Final

from ..run.fileio import atomic_write_bytes
from . import ADDON_MODULE

HERE: Final = Path(__file__).resolve().parent
# The add-on's own modules; bundle.py (this builder) stays out of the zip.
ADDON_FILES: Final = ("__init__.py", "parse.py", "operators.py", "scene.py", "retarget.py", "drive.py",
                      "listener.py", "live.py")
VENDORED: Final = {
    "keyframes.py": HERE.parent / "motion" / "keyframes.py",
    "legs.py": HERE.parent / "motion" / "legs.py",  # the leg model keyframes.py imports
    "keyfit.py": HERE.parent / "motion" / "keyfit.py",  # the key reducer keyframes.py imports
    "gait.py": HERE.parent / "motion" / "gait.py",  # the feet and the pelvis's ride keyframes.py imports
    "_math.py": HERE.parent / "_math.py",  # angle folding and the Hermite segment keyframes.py imports
    "jsonfile.py": HERE.parent / "formats" / "jsonfile.py",  # strict JSON reading, shared with penwalk
    "errors.py": HERE.parent / "errors.py",  # jsonfile's exceptions
    "livelink.py": HERE.parent / "formats" / "livelink.py",  # the live link's wire format, shared with penwalk
}
_EPOCH: Final = (2020, 1, 1, 0, 0, 0)


def addon_sources() -> dict[str, bytes]:
    """Archive name -> bytes of every file of the add-on zip."""
    files = {f"{ADDON_MODULE}/{name}": (HERE / name).read_bytes() for name in ADDON_FILES}
    files.update({f"{ADDON_MODULE}/{name}": src.read_bytes() for name, src in VENDORED.items()})
    return files


def addon_zip_bytes() -> bytes:
    """The add-on zip, as bytes."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, data in sorted(addon_sources().items()):
            info = zipfile.ZipInfo(name, date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)
    return buf.getvalue()


def build_zip(path: str | os.PathLike[str]) -> list[str]:
    """Write the add-on zip atomically; returns the archive's file names."""
    data = addon_zip_bytes()
    atomic_write_bytes(path, data)
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        return zf.namelist()
