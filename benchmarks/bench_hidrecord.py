"""Thin wrapper: ``python benchmarks/bench_hidrecord.py [--quick]`` runs penwalk.benchmarks.hidrecord (also in ``penwalk bench``)."""

import sys

from penwalk.benchmarks.hidrecord import main

if __name__ == "__main__":
    sys.exit(main())
