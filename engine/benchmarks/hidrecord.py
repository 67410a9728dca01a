"""Benchmark: parsing hid-recorder ``E:`` lines, native vs a plain Python parse (docs/protocol.md section 8).

>>> from penwalk.benchmarks.hidrecord import make_capture_text, python_parse
>>> text = make_capture_text(3)
>>> text.splitlines()[1]
b'E: 0.005000 10 02 e1 3a 99 2e e0 80 16 63 00'
>>> len(python_parse(text)[0])
3

The input is the ``E:`` part of a synthetic capture (unpadded timestamps, as the C
hid-recorder writes them).  ``python_parse`` is the straightforward ``split()``
reading; ``native`` is ``penwalk._intuos.parse_hidrecord_events`` on chunks of
4 MiB, the way a streaming capture reader feeds it.  Target (issue 2): the native
parser replays >= 1 million reports/s.  Run: ``python -m penwalk.benchmarks.hidrecord``.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np

from . import NATIVE_MISSING, command_line, native_extension
from .table import targets_note

CHUNK_BYTES = 4 << 20


def make_capture_text(n: int) -> bytes:
    """``n`` ``E:`` lines of 10-byte pen reports, 5 ms apart, first one at time 0."""
    lines = [b"E: 0.000000 10 02 c2 85 21 23 45 67 80 00 00"]
    for i in range(1, n):
        x = 15000 + (i % 400)
        t = i * 5000
        data = bytes([0x02, 0xE0 | (i & 1), x >> 8, x & 0xFF, 0x2E, 0xE0, 0x80, 0x16, 0x63, 0x00])
        lines.append(f"E: {t // 1_000_000}.{t % 1_000_000:06d} 10 {data.hex(' ')}".encode())
    return b"\n".join(lines[:n]) + b"\n"


def python_parse(text: bytes) -> tuple[list[int], list[bytes]]:
    """Plain Python: split each line, int() the fields."""
    times, reports = [], []
    for line in text.splitlines():
        if not line.startswith(b"E:"):
            continue
        parts = line.split()
        sec, usec = parts[1].split(b".")
        times.append(int(sec) * 1_000_000_000 + int(usec) * 1000)
        reports.append(bytes(int(b, 16) for b in parts[3:]))
    return times, reports


def run(quick: bool = False) -> dict[str, Any]:
    """Measure both parsers on the same text; the result dict."""
    n = 200_000 if quick else 1_000_000
    text = make_capture_text(n)
    rates: dict[str, float] = {}
    n_py = min(n, 100_000)
    py_text = b"".join(text.splitlines(keepends=True)[:n_py])
    t0 = time.perf_counter()
    python_parse(py_text)
    rates["python"] = n_py / (time.perf_counter() - t0)
    notes = [
        f"{n} E: lines ({len(text) / 1e6:.1f} MB; {n_py} for plain Python); native in {CHUNK_BYTES >> 20} MiB chunks"
    ]
    intuos = native_extension()
    if intuos is not None:
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            pos, line, total = 0, 1, 0
            while pos < len(text):
                chunk = text[pos : pos + CHUNK_BYTES]
                times, _, _, consumed, error = intuos.parse_hidrecord_events(chunk, line)
                if error or consumed == 0:
                    raise AssertionError(f"benchmark text rejected: {error}")
                line += chunk.count(b"\n", 0, consumed)
                pos += consumed
                total += len(times)
            best = min(best, time.perf_counter() - t0)
        if total != n or not np.all(np.diff(times) >= 0):
            raise AssertionError(f"native parser returned {total} events, expected {n}")
        rates["native"] = n / best
    else:
        notes.append(NATIVE_MISSING)
    rows = [["plain Python split()", rates["python"], 1.0]]
    if "native" in rates:
        rows.append(["native parse_hidrecord_events", rates["native"], rates["native"] / rates["python"]])
    targets = {"native_ge_1M_reports_per_s": rates["native"] >= 1e6} if "native" in rates else {}
    if targets:
        notes.append(targets_note(targets))
    return {
        "name": "hidrecord",
        "title": "hid-recorder E: lines parsed per second",
        "columns": ["parser", "reports/s", "x python"],
        "rows": rows,
        "reports_per_s": rates,
        "targets": targets,
        "notes": notes,
    }


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m penwalk.benchmarks.hidrecord [--quick]``."""
    return command_line(run, "penwalk capture parsing benchmark", "fewer lines", argv)


if __name__ == "__main__":
    sys.exit(main())
