"""tools/gait_table.py: docs/motion.md's gait table comes from one gait bench run, between markers."""

import importlib.util
import json
from pathlib import Path

from penwalk.benchmarks import gait as bench

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("gait_table", ROOT / "tools" / "gait_table.py")
gait_table = importlib.util.module_from_spec(spec)
spec.loader.exec_module(gait_table)


def _saved_run(tmp_path):
    saved = tmp_path / "run.json"
    saved.write_text(json.dumps({"machine": {"date": "2026-12-24 20:00 UTC"}, "gait": bench.run()}))
    return saved


def test_the_gait_block_is_replaced_with_every_clip_and_the_verdicts(tmp_path):
    doc = tmp_path / "motion.md"
    doc.write_text(f"# Motion\n\nintro\n\n{gait_table.BEGIN}\nold table\n{gait_table.END}\n\n## Next\n")
    assert gait_table.main(["--json", str(_saved_run(tmp_path)), "--doc", str(doc)]) == 0
    text = doc.read_text()
    assert text.startswith("# Motion\n\nintro\n\n") and text.endswith(f"{gait_table.END}\n\n## Next\n")
    assert "old table" not in text and "2026-12-24 20:00 UTC" in text
    block = text.split(gait_table.BEGIN)[1].split(gait_table.END)[0]
    for clip in bench.run()["clips"]:
        assert f"| {clip['clip']} {clip['gait']}, human | penwalk" in block and f"| {clip['clip']} | " in block
    assert "| all clips |" in block and all(label in block for _, label, _ in bench.ROWS)


def test_a_run_without_the_gait_result_leaves_the_document_as_it_was(tmp_path):
    doc = tmp_path / "motion.md"
    original = f"x\n{gait_table.BEGIN}\nkept\n{gait_table.END}\n"
    doc.write_text(original)
    saved = tmp_path / "run.json"
    saved.write_text(json.dumps({"machine": {}, "gait": {"name": "gait", "error": "RuntimeError: boom"}}))
    assert gait_table.main(["--json", str(saved), "--doc", str(doc)]) == 1
    assert doc.read_text() == original


def test_docs_motion_md_carries_the_generated_block():
    text = (ROOT / "docs" / "motion.md").read_text()
    assert text.count(gait_table.BEGIN) == 1 and text.count(gait_table.END) == 1
    assert "tools/gait_table.py" in text.split(gait_table.BEGIN)[1].split(gait_table.END)[0]
