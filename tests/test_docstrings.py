"""Module docstrings stay short: what the module owns and an example; rules live once, in docs/.

Issue 21.5: a module docstring is at most about 15 lines (``MAX_LINES`` allows a little
slack), so the docs/ page that owns a rule is its only copy and the docstring cites it.
"""

import ast
from pathlib import Path

import penwalk

ENGINE = Path(penwalk.__file__).resolve().parent
MAX_LINES = 18


def _docstring_lines(path: Path) -> int:
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")), clean=False)
    return len(doc.splitlines()) if doc else 0


def test_every_module_docstring_is_short():
    long = []
    for path in sorted(ENGINE.rglob("*.py")):
        rel = path.relative_to(ENGINE)
        n = _docstring_lines(path)
        if n > MAX_LINES:
            long.append(f"{rel}: {n} lines")
    assert not long, f"module docstrings over {MAX_LINES} lines (move the rules to docs/, cite them): {long}"

