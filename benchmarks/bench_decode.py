"""Thin wrapper: ``python benchmarks/bench_decode.py [--quick]``.

Runs penwalk.benchmarks.decode (also part of ``penwalk bench``).
"""

import sys

from penwalk.benchmarks.decode import main

if __name__ == "__main__":
    sys.exit(main())
