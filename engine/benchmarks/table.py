"""Fixed-width tables for benchmark results (one table per benchmark module).

>>> from penwalk.benchmarks.table import format_table
>>> print(format_table("decode", ["decoder", "reports/s"], [["native", 1.5e8], ["reference", 2.1e5]]))
decode
decoder    reports/s
---------  ---------
native     1.50e+08
reference  2.10e+05

A benchmark's ``run(quick)`` returns a dict with ``title``, ``columns`` and ``rows``
(plus any figures of its own); ``format_result`` turns such a dict into the table
``penwalk bench`` prints.  Floats are shown with 3 significant digits, large and
small ones in scientific notation, so columns of rates line up.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def _cell(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return "-" if value is None else ("yes" if value else "no")
    if isinstance(value, float):
        if value != value:  # NaN
            return "-"
        if value == 0 or 0.01 <= abs(value) < 1e5:
            return f"{value:.3g}"
        return f"{value:.2e}"
    return str(value)


def format_table(title: str, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A title line, a header, a rule and one line per row, columns padded to fit.

    Args:
        title: first line of the table.
        columns: column headers.
        rows: cells (numbers are formatted, anything else shown with ``str``).

    Returns:
        The table as text without a trailing newline.
    """
    cells = [[_cell(v) for v in row] for row in rows]
    widths = [max([len(c)] + [len(r[i]) for r in cells if i < len(r)]) for i, c in enumerate(columns)]
    lines = [title, "  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=False)).rstrip() for r in cells]
    return "\n".join(lines)


def targets_note(targets: dict[str, bool]) -> str:
    """The ``notes`` line that says which targets a run met.

    >>> targets_note({"ge_1M": True, "zero_loss": False})
    'targets: ge_1M=met, zero_loss=MISSED'
    """
    return "targets: " + ", ".join(f"{k}={'met' if v else 'MISSED'}" for k, v in targets.items())


def format_result(result: dict[str, Any]) -> str:
    """The table of a benchmark result dict, then any further ``tables`` (dicts of their own), then its ``notes``."""
    text = format_table(result.get("title", "benchmark"), result["columns"], result["rows"])
    for extra in result.get("tables") or []:
        text += "\n\n" + format_table(extra.get("title", ""), extra["columns"], extra["rows"])
    notes = result.get("notes") or []
    return text + "".join(f"\n  {n}" for n in notes)
