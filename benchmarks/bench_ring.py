"""Thin wrapper: ``python benchmarks/bench_ring.py [--quick]``.

Runs penwalk.benchmarks.ring (also part of ``penwalk bench``).
"""

import sys

from penwalk.benchmarks.ring import main

if __name__ == "__main__":
    sys.exit(main())
