"""mypy checks the package (engine/, imported as penwalk) with no errors.

The configuration is ``[tool.mypy]`` in pyproject.toml; mypy is pinned in the ``test``
extras.  Modules without type information are listed there by name, and the Blender
add-on's operators are exempt from one error code only (``valid-type``: Blender declares
operator properties as annotations whose value is a ``bpy.props`` call).
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_mypy_finds_no_error_in_engine() -> None:
    assert importlib.util.find_spec("mypy") is not None, "mypy is missing: pip install -e '.[test]'"
    proc = subprocess.run([sys.executable, "-m", "mypy", "engine"], cwd=ROOT, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, f"mypy engine exited {proc.returncode}:\n{proc.stdout}{proc.stderr}"
    assert "Success: no issues found" in proc.stdout
