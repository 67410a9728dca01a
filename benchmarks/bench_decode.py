"""Thin wrapper: ``python benchmarks/bench_decode.py [--quick]`` runs penwalk.benchmarks.decode (also in ``penwalk bench``)."""

import sys

from penwalk.benchmarks.decode import main

if __name__ == "__main__":
    sys.exit(main())
