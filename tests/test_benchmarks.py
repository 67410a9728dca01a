"""The helpers the benchmark modules share (penwalk.benchmarks, .table) and ``penwalk bench`` running them."""

from __future__ import annotations

import json

import pytest

from penwalk import _native
from penwalk.benchmarks import NATIVE_MISSING, command_line, native_extension
from penwalk.benchmarks.stages import STAGES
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


@pytest.fixture
def fake_benchmarks(tmp_path, monkeypatch):
    """Three real benchmark modules on sys.path: a table, a print_table one and one that fails."""
    (tmp_path / "pwbench_table.py").write_text(
        "def run(quick):\n"
        "    print('chatter')  # must not reach stdout\n"
        "    return {'title': 'tbl', 'columns': ['k', 'v'], 'rows': [['quick', quick]]}\n"
    )
    (tmp_path / "pwbench_own.py").write_text(
        "def run(quick):\n    return {'n': 3}\n\ndef print_table(r):\n    print('own table', r['n'])\n"
    )
    (tmp_path / "pwbench_boom.py").write_text("def run(quick):\n    raise RuntimeError('no luck')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import penwalk.benchmarks as benchmarks

    monkeypatch.setattr(benchmarks, "BENCHMARKS", ("pwbench_table", "pwbench_boom", "pwbench_own", "pwbench_gone"))


def test_bench_runs_every_benchmark_even_after_one_fails(fake_benchmarks, capsys):
    from penwalk.cli.main import main

    assert main(["bench", "--quick"]) == 1  # one failed
    out, err = capsys.readouterr()
    assert out.split("\n\n")[:2] == ["tbl\nk      v\n-----  ---\nquick  yes", "own table 3"]
    assert "chatter" in err and "pwbench_boom failed: no luck" in err
    assert "pwbench_gone" not in err  # a listed module that is not installed is left out


def test_bench_json_holds_the_error_of_a_failed_benchmark(fake_benchmarks, capsys):
    from penwalk.cli.main import main

    assert main(["bench", "--json", "--only", "pwbench_boom", "--only", "pwbench_own"]) == 1
    results = json.loads(capsys.readouterr().out)
    assert results["pwbench_boom"] == {"name": "pwbench_boom", "error": "RuntimeError: no luck"}
    assert results["pwbench_own"] == {"n": 3}


def test_bench_unknown_name_is_exit_2_listing_the_known(fake_benchmarks, capsys):
    from penwalk.cli.main import main

    assert main(["bench", "--only", "nope"]) == 2
    assert "unknown benchmark nope; known: pwbench_boom, pwbench_own, pwbench_table" in capsys.readouterr().err


def test_take_benchmark_caches_its_capture_and_replays_it_with_every_export(tmp_path, monkeypatch):
    from penwalk.benchmarks import scaling, take

    monkeypatch.setattr(scaling.tempfile, "tempdir", str(tmp_path))
    path, made = scaling.pausing_capture(2)
    assert made and path.parent == tmp_path and "\nE: " in path.read_text()  # hid-recorder events
    before = path.stat().st_mtime_ns
    assert scaling.pausing_capture(2) == (path, False) and path.stat().st_mtime_ns == before  # reused, not rewritten
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no staging file left
    assert take.hex_loop_seconds(path) > 0
    child = take.replay_in_child(path, tmp_path / "out" / "walk")
    assert child["status"] == 0 and child["peak_rss_mib"] > 10
    assert {p.name for p in (tmp_path / "out").iterdir()} >= {"walk.glb", "walk.keyframes.json", "walk.ms"}
    stages = child["stages"]
    assert set(stages) == set(STAGES) and stages["segment"] > 0 and stages["synthesis"] > 0 and stages["glTF"] > 0
    assert sum(stages.values()) == pytest.approx(child["seconds"])  # every second in one stage


def test_the_pausing_take_pauses_between_walks_with_the_same_two_pens_and_lands_jumps(tmp_path, monkeypatch):
    from penwalk.benchmarks import scaling
    from penwalk.run.pipeline import TakeConfig, replay_capture
    from penwalk.take.checks import check_take

    monkeypatch.setattr(scaling.tempfile, "tempdir", str(tmp_path))
    walks = scaling.JUMP_EVERY + 1
    path, _ = scaling.pausing_capture(walks)
    take = replay_capture(path, TakeConfig()).take
    check_take(take)  # sets its pauses
    assert len(take.bindings) == 2  # two pens all along
    assert len(take.pauses) == walks - 1  # one between each two walks
    jumps = [fp for fp in take.footprints if fp.jump]
    landing = take.pauses[scaling.JUMP_EVERY - 2]["landing"]  # the pause before the 4th walk
    assert jumps and take.footprints[landing].jump and not take.pauses[scaling.JUMP_EVERY - 2]["held"]
    assert take.pauses[0]["held"]  # an ordinary landing: held
    assert {fp.slide for fp in take.footprints} == {True, False}  # slides among the steps
