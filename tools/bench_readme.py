"""Regenerate the performance figures (docs/performance.md, linked from README) from one ``penwalk bench --json`` run.

Usage (from the repository root, on a quiet machine):

    .venv/bin/python tools/bench_readme.py                 # runs penwalk bench --json once, then writes the figures
    .venv/bin/python tools/bench_readme.py --json run.json # from a saved run (penwalk bench --json > run.json)

The figures between the ``<!-- bench:begin -->`` and ``<!-- bench:end -->`` lines of
docs/performance.md are replaced by the date and machine of the run and every
benchmark's table, exactly as ``penwalk bench`` prints it; nothing in that block is
edited by hand.  The file is replaced atomically (penwalk.run.fileio) and only when the run
succeeded.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

BEGIN = "<!-- bench:begin -->"
END = "<!-- bench:end -->"
ROOT = Path(__file__).resolve().parent.parent
FIGURES = ROOT / "docs" / "performance.md"  # README's "Performance" links here


def figures_block(results: dict[str, Any], note: str = "") -> str:
    """The figures block (no marker lines) for a ``penwalk bench --json`` result, ``note`` after the machine."""
    import importlib

    from penwalk import benchmarks

    machine = results.get("machine") or {}
    memory = f", {machine['memory_gib']} GiB" if machine.get("memory_gib") else ""
    native = "native extension" if machine.get("native_extension") else "pure-Python build"
    lines = [
        f"Measured by `penwalk bench` on {machine.get('date', 'an unknown date')}: {machine.get('cpu', '?')}, "
        f"{machine.get('cores', '?')} cores{memory}, {machine.get('system', '?')}, "
        f"Python {machine.get('python', '?')}, NumPy {machine.get('numpy', '?')}, {native}. "
        "Regenerated from that one run by `tools/bench_readme.py`." + (f" {note}" if note else ""),
        "",
    ]
    for name, result in results.items():
        if name == "machine":
            continue
        if "error" in result:
            lines += [f"**{name}**: failed in this run ({result['error']})", ""]
            continue
        try:
            module: Any = importlib.import_module(f"penwalk.benchmarks.{name}")
        except ImportError:
            module = None
        lines += ["```text", benchmarks.render(module, result), "```", ""]
    return "\n".join(lines).rstrip() + "\n"


def replace_block(readme: str, block: str, begin: str = BEGIN, end: str = END) -> str:
    """``readme`` (the figures' document) with the text between the marker lines replaced by ``block``.

    Raises:
        ValueError: the markers are missing or out of order.
    """
    try:
        head, rest = readme.split(begin + "\n", 1)
        _, tail = rest.split(end, 1)
    except ValueError:
        raise ValueError(f"the document has no {begin} ... {end} block") from None
    return f"{head}{begin}\n{block}{end}{tail}"


def main(argv: list[str] | None = None) -> int:
    """Run (or read) the bench, rewrite the figures block of docs/performance.md; 0 on success."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="a saved `penwalk bench --json` output instead of a new run")
    parser.add_argument("--doc", "--readme", dest="readme", type=Path, default=FIGURES,
                        help="the document holding the figures block (default docs/performance.md)")
    parser.add_argument("--quick", action="store_true", help="run `penwalk bench --quick` (a rough check)")
    parser.add_argument("--note", default="", help="a sentence on the run after the machine (e.g. that it was shared)")
    args = parser.parse_args(argv)
    if args.json is not None:
        results = json.loads(args.json.read_text(encoding="utf-8"))
    else:
        cmd = [sys.executable, "-m", "penwalk", "bench", "--json"] + (["--quick"] if args.quick else [])
        run = subprocess.run(cmd, stdout=subprocess.PIPE, check=False)
        if run.returncode != 0:
            print(f"bench_readme: {' '.join(cmd)} failed (exit {run.returncode}); {args.readme} left as it was",
                  file=sys.stderr)
            return 1
        results = json.loads(run.stdout)
    from penwalk.run.fileio import atomic_write_text

    text = replace_block(args.readme.read_text(encoding="utf-8"), figures_block(results, args.note))
    atomic_write_text(args.readme, text)
    print(f"bench_readme: wrote the figures of {results.get('machine', {}).get('date', '?')} into {args.readme}",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
