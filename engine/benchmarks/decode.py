"""Benchmark: decode throughput, native vs reference vs a NumPy-vectorised baseline (docs/performance.md).

>>> from penwalk.benchmarks.decode import make_reports, numpy_decode
>>> reports, lengths, times = make_reports(1000)
>>> reports.shape, int(lengths[0]), int(times[1])
((1000, 10), 10, 5000000)
>>> fields = numpy_decode(reports)
>>> sorted(fields)[:3]
['buttons', 'channel', 'distance']

Input, contenders (reference, a NumPy baseline, native) and targets: docs/performance.md,
"How the decode benchmark measures".  Run: ``python -m penwalk.benchmarks.decode [--quick]``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..devices.decode import ReferenceDecoder
from ..devices.encode import pen_many
from . import NATIVE_MISSING, command_line, native_extension
from .table import targets_note

CHUNK = 65_536
REPORT_INTERVAL_NS = 5_000_000  # 200 reports/s for the whole device (docs/protocol.md section 1)

_ENTER = (bytes.fromhex("02c28521234567800000"), bytes.fromhex("02c38529abcdef100000"))  # V1, V4
_EXIT = (bytes.fromhex("02800000000000000000"), bytes.fromhex("02810000000000000000"))


def make_reports(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A synthetic dual-pen stream of ``n`` 10-byte reports.

    Returns:
        ``(reports uint8[n, 10], lengths uint16[n], times_ns int64[n])``.
    """
    rng = np.random.default_rng(seed)
    i = np.arange(n)
    ch = (i & 1).astype(np.uint8)
    x = np.clip(15000 + np.cumsum(rng.integers(-40, 41, n)), 0, 30480)
    y = np.clip(12000 + np.cumsum(rng.integers(-40, 41, n)), 0, 24060)
    pressure = np.clip(512 + np.cumsum(rng.integers(-30, 31, n)) % 1400 - 300, 0, 1023)
    tilt_x = rng.integers(-64, 64, n)
    tilt_y = rng.integers(-64, 64, n)
    distance = np.where(pressure > 0, 0, rng.integers(0, 32, n))
    lower = rng.random(n) < 0.02  # the lower side switch, now and then
    r = pen_many(ch, x, y, pressure, tilt_x, tilt_y, distance, lower=lower)
    for k in range(2):
        if k < n:
            r[k] = np.frombuffer(_ENTER[k], np.uint8)
    for k in range(10_000, n - 1, 10_000):  # a pen leaves and comes back
        c = k & 1
        r[k] = np.frombuffer(_EXIT[c], np.uint8)
        r[k + 2 if k + 2 < n else k] = np.frombuffer(_ENTER[c], np.uint8)
    return r, np.full(n, 10, np.uint16), i.astype(np.int64) * REPORT_INTERVAL_NS


def numpy_decode(r: np.ndarray) -> dict[str, np.ndarray]:
    """Stateless NumPy decode of the pen fields of every row (docs/protocol.md 4.3, 4.4).

    The honest afternoon baseline: column slices of the ``(N, 10)`` uint8 array and
    whole-array integer arithmetic, one output array per field.
    """
    d1 = r[:, 1]
    d7 = r[:, 7]
    d8 = r[:, 8]
    return {
        "x": (r[:, 2].astype(np.int32) << 8) | r[:, 3],
        "y": (r[:, 4].astype(np.int32) << 8) | r[:, 5],
        "pressure": (r[:, 6].astype(np.int16) << 2) | (d7 >> 6),
        "tilt_x": (((d7 & 0x3F).astype(np.int16) << 1) | (d8 >> 7)) - 64,
        "tilt_y": (d8 & 0x7F).astype(np.int16) - 64,
        "distance": r[:, 9] >> 3,
        "channel": d1 & 1,
        "proximity": (d1 >> 6) & 1,
        "buttons": (d1 >> 1) & 3,
    }


def _best(fn: Callable[[], Any], repeats: int) -> float:
    """Best wall time of ``repeats`` calls after one warm-up call."""
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _chunked(fn: Callable[[slice], Any], n: int) -> Callable[[], None]:
    def go() -> None:
        for lo in range(0, n, CHUNK):
            fn(slice(lo, min(lo + CHUNK, n)))

    return go


def run(quick: bool = False) -> dict[str, Any]:
    """Measure every contender; the result dict (title, columns, rows, figures, targets)."""
    n = 200_000 if quick else 2_000_000
    n_ref = 10_000 if quick else 50_000
    repeats = 3 if quick else 5
    reports, lengths, times = make_reports(n)
    ref_reports = [bytes(reports[i]) for i in range(n_ref)]
    ref_times = times[:n_ref].tolist()
    rates: dict[str, float] = {}

    t = _best(lambda: ReferenceDecoder().decode_many(ref_reports, ref_times), max(1, repeats // 2))
    rates["reference"] = n_ref / t
    rates["numpy"] = n / _best(lambda: numpy_decode(reports), repeats)
    rates["numpy_chunked"] = n / _best(_chunked(lambda s: numpy_decode(reports[s]), n), repeats)

    notes = [f"{n} reports ({n_ref} for the reference); best of {repeats}; chunks of {CHUNK}"]
    intuos = native_extension()
    if intuos is not None:
        # Not timed: the native records must equal the reference's before their speed counts.
        ref = ReferenceDecoder().decode_many(ref_reports, ref_times)
        nat = intuos.Decoder().decode_array(reports[:n_ref], lengths[:n_ref], times[:n_ref])
        if nat.tobytes() != ref.tobytes():
            raise AssertionError("native and reference decoders disagree on the benchmark input")
        rates["native"] = n / _best(lambda: intuos.Decoder().decode_array(reports, lengths, times), repeats)
        whole_out = np.empty(n + n // 32 + 2, ref.dtype)
        rates["native_out"] = n / _best(
            lambda: intuos.Decoder().decode_array(reports, lengths, times, out=whole_out), repeats
        )

        def chunks(out: np.ndarray | None) -> Callable[[], None]:
            def go() -> None:
                dec = intuos.Decoder()  # one decoder for the whole stream: its state carries over
                for lo in range(0, n, CHUNK):
                    s = slice(lo, min(lo + CHUNK, n))
                    dec.decode_array(reports[s], lengths[s], times[s], out=out)

            return go

        rates["native_chunked"] = n / _best(chunks(None), repeats)
        rates["native_chunked_out"] = n / _best(chunks(np.empty(2 * CHUNK, ref.dtype)), repeats)
    else:
        notes.append(NATIVE_MISSING)

    def row(label: str, key: str, numpy_key: str | None) -> list[Any]:
        rate = rates.get(key)
        if rate is None:
            return [label, None, None, None]
        vs_np = rate / rates[numpy_key] if numpy_key else None
        return [label, rate, rate / rates["reference"], vs_np]

    rows = [
        row("reference (pure Python)", "reference", None),
        row("numpy, whole array", "numpy", None),
        row("numpy, chunks", "numpy_chunked", None),
        row("native, whole array", "native", "numpy"),
        row("native, whole array, out=", "native_out", "numpy"),
        row("native, chunks", "native_chunked", "numpy_chunked"),
        row("native, chunks, out=", "native_chunked_out", "numpy_chunked"),
    ]
    targets = {}
    if "native" in rates:
        targets = {
            "native_vs_reference_50x": rates["native_chunked"] / rates["reference"] >= 50,
            "native_ge_numpy_whole": rates["native"] >= rates["numpy"],
            "native_ge_numpy_chunks": rates["native_chunked"] >= rates["numpy_chunked"],
        }
        notes.append(targets_note(targets))
    return {
        "name": "decode",
        "title": "decode: reports/s (higher is better)",
        "columns": ["decoder", "reports/s", "x reference", "x numpy"],
        "rows": rows,
        "reports_per_s": rates,
        "targets": targets,
        "notes": notes,
    }


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m penwalk.benchmarks.decode [--quick]``."""
    return command_line(run, "penwalk decode benchmark", "smaller input, fewer repeats", argv)


if __name__ == "__main__":
    sys.exit(main())
