"""Build the installable add-on zip (``penwalk blender-addon``); standard library only.

>>> from penwalk.blender_addon.bundle import addon_sources
>>> sorted(n for n in addon_sources() if n.endswith(("animation.py", "keyframes.py")))
['penwalk_blender/animation.py']

The zip holds one folder, ``penwalk_blender/``, with this package's add-on modules and, beside
them, copies of penwalk's readers (``VENDORED``): the keys' data model, reader and evaluation,
the figure's leg geometry, strict JSON reading, its exceptions and the live link's wire format.
No synthesis: the add-on imports the animation ``penwalk export`` made.  Files are stored with
a fixed timestamp, so the same sources give the same zip bytes.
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
    "animation.py": HERE.parent / "motion" / "animation.py",  # the keys: data model, JSON reader, evaluation
    "legs.py": HERE.parent / "motion" / "legs.py",  # the figure's leg geometry (the rig, the reach check)
    "_math.py": HERE.parent / "_math.py",  # the Hermite segment animation.py evaluates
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
