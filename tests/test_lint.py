"""The code base stays lint-clean (ruff, configured in pyproject.toml): a failing rule fails the suite."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _ruff() -> list[str]:
    exe = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(exe).exists():
        pytest.fail("ruff is not installed: `pip install -e '.[test]'` brings it")
    return [exe]


def test_ruff_check_is_clean():
    result = subprocess.run([*_ruff(), "check", "engine", "tests", "benchmarks", "tools"], cwd=ROOT,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
