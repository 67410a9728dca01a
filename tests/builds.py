"""Which build a test runs on: the native extension, unless it is not built or not wanted.

The suite runs twice in CI, natively and with ``PENWALK_PUREPYTHON=1``; tests of the
extension itself skip in the second run, saying why::

    _intuos, NATIVE_SKIP = native_extension("ring")
    needs_native = pytest.mark.skipif(NATIVE_SKIP is not None, reason=NATIVE_SKIP or "")
"""

from __future__ import annotations

import os
from types import ModuleType


def native_extension(part: str) -> tuple[ModuleType | None, str | None]:
    """``(penwalk._intuos, None)``, or ``(None, why the native `part` is not tested)``."""
    if os.environ.get("PENWALK_PUREPYTHON") == "1":
        return None, f"PENWALK_PUREPYTHON=1: the native {part} is not used"
    try:
        from penwalk import _intuos
    except ImportError:
        return None, "native extension not built"
    return _intuos, None
