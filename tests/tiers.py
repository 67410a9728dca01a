"""One rule for test tiers that need a tool (Blender, node, EGL, Chromium): skip here, fail under CI.

A developer without Blender sees the Blender tier skipped, with the command that installs
it; CI (``CI=true``, set by the CI runner) installs every tool, so a missing one there is a
broken setup and must fail the run rather than pass it with tests quietly skipped.
"""

import os

import pytest


def missing_tool(reason: str) -> None:
    """Skip the test (or fail it under ``CI=true``) because a tool it needs is missing."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"CI=true and a test tier's tool is missing: {reason}")
    pytest.skip(reason)
