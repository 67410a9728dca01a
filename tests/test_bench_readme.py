"""tools/bench_readme.py: the performance figures (docs/performance.md) come from one bench run, between markers."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("bench_readme", ROOT / "tools" / "bench_readme.py")
bench_readme = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench_readme)

RESULTS = {
    "machine": {"date": "2026-12-17 09:00 UTC", "cpu": "Test CPU", "cores": 2, "memory_gib": 23.4,
                "system": "Linux 6.1", "python": "3.11.7", "numpy": "2.2.0", "native_extension": True},
    "segment": {"title": "Segmenter alone", "columns": ["input", "samples/s"], "rows": [["synthetic", 5.5e5]]},
    "window": {"name": "window", "error": "RuntimeError: no EGL"},
}


def test_the_block_between_the_markers_is_replaced_and_the_rest_kept(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n## Performance\n\n{bench_readme.BEGIN}\nold figures\n{bench_readme.END}\n\n## Next\n")
    saved = tmp_path / "run.json"
    saved.write_text(json.dumps(RESULTS))
    assert bench_readme.main(["--json", str(saved), "--readme", str(readme)]) == 0
    text = readme.read_text()
    assert text.startswith("# x\n\n## Performance\n\n<!-- bench:begin -->\nMeasured by `penwalk bench` on 2026-12-17")
    assert "Test CPU, 2 cores, 23.4 GiB" in text and "native extension" in text
    assert "Segmenter alone\ninput      samples/s\n---------  ---------\nsynthetic  5.50e+05" in text
    assert "**window**: failed in this run (RuntimeError: no EGL)" in text
    assert "old figures" not in text
    assert text.endswith(f"{bench_readme.END}\n\n## Next\n")


def test_a_note_on_the_run_follows_the_machine(tmp_path):
    readme = tmp_path / "performance.md"
    readme.write_text(f"{bench_readme.BEGIN}\nold\n{bench_readme.END}\n")
    saved = tmp_path / "run.json"
    saved.write_text(json.dumps(RESULTS))
    assert bench_readme.main(["--json", str(saved), "--readme", str(readme), "--note", "Two cores shared."]) == 0
    assert "Regenerated from that one run by `tools/bench_readme.py`. Two cores shared.\n" in readme.read_text()


def test_a_readme_without_markers_is_left_alone(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# x\nno markers\n")
    saved = tmp_path / "run.json"
    saved.write_text(json.dumps(RESULTS))
    with pytest.raises(ValueError, match="no <!-- bench:begin -->"):
        bench_readme.main(["--json", str(saved), "--readme", str(readme)])
    assert readme.read_text() == "# x\nno markers\n"


def test_the_performance_document_has_the_block_and_readme_links_it():
    assert bench_readme.FIGURES == ROOT / "docs" / "performance.md"
    text = bench_readme.FIGURES.read_text()
    assert text.count(bench_readme.BEGIN) == 1 and text.count(bench_readme.END) == 1
    readme = (ROOT / "README.md").read_text()
    assert bench_readme.BEGIN not in readme and "(docs/performance.md)" in readme  # the user's path stays short
