"""tests/tiers.py: a tier whose tool is missing skips for a developer and fails under CI=true."""

import pytest
from tiers import missing_tool


def test_a_missing_tool_skips_outside_ci(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="no node"):
        missing_tool("no node")


def test_a_missing_tool_fails_under_ci(monkeypatch):
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true and a test tier's tool is missing: no node"):
        missing_tool("no node")
