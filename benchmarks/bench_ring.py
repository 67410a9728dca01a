"""Thin wrapper: ``python benchmarks/bench_ring.py [--quick]`` runs penwalk.benchmarks.ring (also in ``penwalk bench``)."""

import sys

from penwalk.benchmarks.ring import main

if __name__ == "__main__":
    sys.exit(main())
