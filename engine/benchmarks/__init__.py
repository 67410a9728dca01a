"""Benchmarks of this machine, run on demand by ``penwalk bench`` (never by the tests).

>>> from penwalk.benchmarks import BENCHMARKS, select, short_name
>>> [short_name(m) for m in BENCHMARKS][:2]
['decode', 'ring']
>>> select(["ring"])
['penwalk.benchmarks.ring']

Each benchmark is a module exposing ``run(quick: bool) -> dict``.  The dict holds the
figures (JSON-serialisable) and, for the table, ``title``, ``columns``, ``rows`` and
optional ``notes`` (see ``penwalk.benchmarks.table``); a module may instead offer
``print_table(result)``.  To add a benchmark, write such a module and append its
name to ``BENCHMARKS``: ``penwalk bench`` runs them in this order, prints one table
each (or JSON with ``--json``) and shows progress on stderr.  A listed module that
is not present in this installation is left out.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable, Iterable
from typing import Any, Final

BENCHMARKS: Final = (
    "penwalk.benchmarks.decode",  # decode: native vs reference vs NumPy baseline
    "penwalk.benchmarks.ring",  # ring: producer thread -> consumer drain
    "penwalk.benchmarks.latency",  # end-to-end latency and whole-pipeline replay
    "penwalk.benchmarks.hidrecord",  # capture parsing: native vs plain Python
    "penwalk.benchmarks.window",  # window frame time with 10 000 footprints (headless GL)
    "penwalk.benchmarks.fullframe",  # full-frame synthesis and export of a 10-minute take
)


def short_name(module: str) -> str:
    """``penwalk.benchmarks.decode`` -> ``decode`` (the name ``penwalk bench --only`` takes)."""
    return module.rsplit(".", 1)[-1]


def select(names: Iterable[str] | None = None) -> list[str]:
    """The registered modules, or those whose short names are given (in registry order).

    Raises:
        ValueError: a name that is not registered (the message lists the known ones).
    """
    present = [m for m in BENCHMARKS if importlib.util.find_spec(m) is not None]
    if not names:
        return present
    wanted = set(names)
    known = {short_name(m) for m in present}
    unknown = sorted(wanted - known)
    if unknown:
        raise ValueError(f"unknown benchmark {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    return [m for m in present if short_name(m) in wanted]


def run_one(module: str, quick: bool) -> tuple[Any, dict[str, Any]]:
    """Import one benchmark module and run it; ``(module object, result dict)``."""
    mod = importlib.import_module(module)
    return mod, mod.run(quick)


def run_all(
    quick: bool = False, names: Iterable[str] | None = None, progress: Callable[[int, int, str], None] | None = None
) -> dict[str, dict[str, Any]]:
    """Run the selected benchmarks; ``{short name: result}``.  Errors propagate."""
    modules = select(names)
    results = {}
    for i, module in enumerate(modules):
        if progress:
            progress(i, len(modules), short_name(module))
        results[short_name(module)] = run_one(module, quick)[1]
    return results
