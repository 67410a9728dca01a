"""Thin wrapper: ``python benchmarks/bench_hidrecord.py [--quick]``.

Runs penwalk.benchmarks.hidrecord (also part of ``penwalk bench``).
"""

import sys

from penwalk.benchmarks.hidrecord import main

if __name__ == "__main__":
    sys.exit(main())
