"""The helpers the benchmark modules share (penwalk.benchmarks, penwalk.benchmarks.table)."""

from __future__ import annotations

import pytest

from penwalk import _native
from penwalk.benchmarks import NATIVE_MISSING, command_line, native_extension
from penwalk.benchmarks.table import targets_note


def test_native_extension_is_the_one_the_engine_uses():
    # penwalk._native decides once (built? PENWALK_PUREPYTHON?); the benchmarks must agree with it.
    ext = native_extension()
    if _native.NATIVE:
        assert ext is not None and ext.__name__ == "penwalk._intuos"
    else:
        assert ext is None
    assert "PENWALK_PUREPYTHON=1" in NATIVE_MISSING


def test_targets_note_names_each_target_met_or_missed():
    assert targets_note({"a": True, "b": False}) == "targets: a=met, b=MISSED"


def test_command_line_passes_quick_and_prints_the_table(capsys):
    seen = []

    def run(quick: bool) -> dict:
        seen.append(quick)
        return {"title": "t", "columns": ["x"], "rows": [["1"]], "notes": ["n"]}

    assert command_line(run, "desc", "smaller", ["--quick"]) == 0
    assert command_line(run, "desc", "smaller", []) == 0
    assert seen == [True, False]
    assert capsys.readouterr().out.splitlines()[:5] == ["t", "x", "-", "1", "  n"]


def test_command_line_help_shows_the_descriptions(capsys):
    with pytest.raises(SystemExit):
        command_line(lambda q: {}, "penwalk example benchmark", "fewer things", ["--help"])
    out = capsys.readouterr().out
    assert "penwalk example benchmark" in out and "fewer things" in out
