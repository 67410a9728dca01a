"""Thin wrapper: ``python benchmarks/bench_segment.py [--quick]``.

Runs penwalk.benchmarks.segment (also part of ``penwalk bench``).
"""

import sys

from penwalk.benchmarks.segment import main

if __name__ == "__main__":
    sys.exit(main())
