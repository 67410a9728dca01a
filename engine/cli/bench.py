"""Throughput figures of this machine (decode, ring, capture parsing, window), or of a tablet.

Runs the benchmark modules registered in ``penwalk.benchmarks.BENCHMARKS``, side by
side in one run, and prints one fixed-width table each (``--json``: one JSON object
keyed by benchmark name).  Progress goes to stderr.  ``--device [NODE]`` measures
the connected tablet's report rate, jitter and drops instead.

Examples:
  penwalk bench --quick
  penwalk bench --only decode --only ring --json
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
import traceback
from typing import Any

from .. import benchmarks
from ..errors import ParameterError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``penwalk bench``."""
    parser.add_argument("--json", action="store_true", help="print the figures as JSON instead of tables")
    parser.add_argument("--quick", action="store_true", help="smaller inputs, fewer repeats (a rough check)")
    parser.add_argument(
        "--only",
        action="append",
        metavar="NAME",
        help="run only this benchmark (repeatable): "
        + ", ".join(benchmarks.short_name(m) for m in benchmarks.select()),
    )
    try:
        from ..devices.bench import add_device_arguments
    except ImportError:  # the device bench is optional
        return
    add_device_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Run the selected benchmarks; 1 if any of them failed."""
    if getattr(args, "device", None) is not None:
        from ..devices.bench import run_device_bench

        return run_device_bench(args.device or None, args.seconds, as_json=args.json)
    try:
        modules = benchmarks.select(args.only)
    except ValueError as exc:
        raise ParameterError(str(exc), hint="give --only one of those names (`penwalk bench --help`)") from None
    results: dict[str, Any] = {}
    failed = False
    for i, module in enumerate(modules):
        name = benchmarks.short_name(module)
        print(f"penwalk bench: [{i + 1}/{len(modules)}] {name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        try:
            # A benchmark's own prints must not mix into the tables or the JSON on stdout.
            with contextlib.redirect_stdout(sys.stderr):
                mod, result = benchmarks.run_one(module, args.quick)
        except Exception as exc:  # noqa: BLE001 - one broken benchmark must not hide the others
            failed = True
            traceback.print_exc(file=sys.stderr)
            print(f"penwalk bench: {name} failed: {exc}", file=sys.stderr)
            results[name] = {"name": name, "error": f"{type(exc).__name__}: {exc}"}
            continue
        print(f"penwalk bench: {name} done in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
        results[name] = result
        if not args.json:
            print(benchmarks.render(mod, result) + "\n", flush=True)
    if args.json:
        # Where and when: tools/bench_readme.py puts this beside the figures in docs/performance.md.
        results = {"machine": benchmarks.machine_facts(), **results}
        json.dump(results, sys.stdout, indent=2, default=str)
        sys.stdout.write("\n")
    return 1 if failed else 0
