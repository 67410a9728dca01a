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

Shared by the benchmark modules: ``native_extension()`` (the compiled extension the
engine uses, or None), ``NATIVE_MISSING`` (the note a benchmark adds when it skips the
native rows) and ``command_line`` (the ``python -m penwalk.benchmarks.<name> [--quick]``
entry point).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import io
import sys
from collections.abc import Callable, Iterable
from typing import Any, Final

from .table import format_result

BENCHMARKS: Final = (
    "penwalk.benchmarks.decode",  # decode: native vs reference vs NumPy baseline
    "penwalk.benchmarks.ring",  # ring: producer thread -> consumer drain
    "penwalk.benchmarks.latency",  # end-to-end latency and CPU per report while recording
    "penwalk.benchmarks.hidrecord",  # capture parsing: native vs plain Python
    "penwalk.benchmarks.segment",  # the segmenter alone by batch size, whole-pipeline replay
    "penwalk.benchmarks.replay_formats",  # whole-pipeline replay: evemu beside hid-recorder
    "penwalk.benchmarks.window",  # window frame time with 10 000 footprints (headless GL)
    "penwalk.benchmarks.fullframe",  # full-frame synthesis and export of a 10-minute take
    "penwalk.benchmarks.take",  # a whole 2.5-hour take: replay + default exports beside a line split
    "penwalk.benchmarks.web",  # browser path: message -> footprint event, page round trip
    "penwalk.benchmarks.gait",  # penwalk's motion against human motion capture (CMU walks and a run)
)

NATIVE_MISSING: Final = "native extension not in use (not built, or PENWALK_PUREPYTHON=1): native rows skipped"


def native_extension() -> Any:
    """The compiled extension module (``penwalk._intuos``) the engine uses, or None.

    None when it is not built or ``PENWALK_PUREPYTHON=1`` is set: ``penwalk._native``
    makes that choice once at import, so the benchmarks measure what the engine runs.
    """
    from .. import _native

    return _native._intuos if _native.NATIVE else None


def command_line(
    run: Callable[[bool], dict[str, Any]], description: str, quick_help: str, argv: list[str] | None = None
) -> int:
    """A benchmark module's ``main``: parse ``[--quick]``, run, print the table; exit status 0.

    Args:
        run: the module's ``run(quick)``.
        description: the ``--help`` description.
        quick_help: what ``--quick`` makes smaller.
        argv: the arguments (default ``sys.argv[1:]``).
    """
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--quick", action="store_true", help=quick_help)
    print(format_result(run(parser.parse_args(argv).quick)))
    sys.stdout.flush()
    return 0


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


def render(module: Any, result: dict[str, Any]) -> str:
    """The text table of one benchmark's result (its ``columns``/``rows``, or its own ``print_table``)."""
    if "columns" in result and "rows" in result:
        return format_result(result)
    if hasattr(module, "print_table"):
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            module.print_table(result)
        return buf.getvalue().rstrip("\n")
    return "\n".join([result.get("name", "benchmark")] + [f"  {k}: {v}" for k, v in result.items()])


def machine_facts() -> dict[str, Any]:
    """What the figures were measured on: date, processor, cores, memory, Python, NumPy, the extension."""
    import datetime
    import os
    import platform

    import numpy as np

    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError):
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    memory_gib = None
    with contextlib.suppress(OSError, ValueError, AttributeError):
        memory_gib = round(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30, 1)
    return {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "memory_gib": memory_gib,
        "system": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "native_extension": native_extension() is not None,
    }


def run_one(module: str, quick: bool) -> tuple[Any, dict[str, Any]]:
    """Import one benchmark module and run it; ``(module object, result dict)``."""
    mod = importlib.import_module(module)
    return mod, mod.run(quick)

