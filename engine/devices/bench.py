"""``penwalk bench --device``: the connected tablet's own report rate, jitter, gaps and drops.

>>> from penwalk.devices.bench import measure_device, format_device_report
>>> enter = bytes.fromhex("02c28521234567800000")
>>> pen = bytes.fromhex("02e027b01fb880166300")
>>> stream = [(0, enter)] + [(i * 10_000_000, pen) for i in range(1, 200)]
>>> result = measure_device(stream, seconds=1.0)  # stamps 0 .. 990 ms count
>>> (pen0,) = result["pens"]
>>> pen0["serial"], pen0["reports"], pen0["rate_hz"], pen0["interval_p50_ms"], pen0["gaps"]
(305419896, 99, 100.0, 10.0, 0)
>>> print(format_device_report(result).splitlines()[0])
device bench: 100 reports in 1.000 s (100.0 reports/s)

What is measured per pen (rate, interval percentiles), gaps, decoder drops and the device's
events, and what to expect: docs/performance.md, "A tablet's own report rate".
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Iterator
from typing import IO, Any, Final

import numpy as np

from .._dtypes import ERROR_COUNTERS, Kind, ToolClass
from ..errors import DeviceDisconnectedError, ParameterError
from .decode import ReferenceDecoder
from .wacom import Tablet, open_tablet

GAP_FACTOR: Final = 2.0
"""An interval longer than this many nominal intervals is a gap."""

READ_TIMEOUT_MS: Final = 100


def _tablet_stream(tablet: Tablet, seconds: float, clock: Callable[[], int], state: dict[str, Any]
                   ) -> Iterator[tuple[int, bytes]]:
    """Reports read from the tablet until ``seconds`` have passed on ``clock``."""
    start = clock()
    end = start + int(seconds * 1e9)
    state["start_ns"] = start
    while True:
        now = clock()
        if now >= end:
            break
        timeout = max(1, min(READ_TIMEOUT_MS, (end - now + 999_999) // 1_000_000))
        report = tablet.read(timeout)
        if report:
            t_ns = clock()
            if t_ns < end:
                yield t_ns, report
    state["end_ns"] = end


class _Pen:
    __slots__ = ("serial", "tool_id", "tool_class", "reports", "intervals", "last_ns", "enters")

    def __init__(self, serial: int) -> None:
        self.serial = serial
        self.tool_id = 0
        self.tool_class = ToolClass.NONE
        self.reports = 0
        self.intervals: list[int] = []
        self.last_ns: int | None = None
        self.enters = 0


def measure_device(
    source: Tablet | Iterable[tuple[int, bytes]],
    seconds: float,
    *,
    clock: Callable[[], int] = time.monotonic_ns,
    nominal_ms: float | None = None,
    decoder: Any = None,
) -> dict[str, Any]:
    """Measure a tablet (or a stream of stamped reports) for ``seconds``.

    Args:
        source: an open :class:`~penwalk.devices.wacom.Tablet`, or ``(t_ns, report)`` pairs.
        seconds: how long to measure (tablet: on ``clock``; stream: by its stamps,
            counted from its first report).
        clock: the tablet reader's clock (ignored for streams).
        nominal_ms: the expected interval per pen; default: each pen's median interval.
        decoder: a decoder with the reference decoder's interface; default a new
            :class:`~penwalk.devices.decode.ReferenceDecoder`.

    Returns:
        A JSON-ready dict: ``seconds``, ``reports``, ``reports_per_s``, ``report_ids``,
        ``pens`` (one dict per serial), ``decoder`` (all counters), ``decode_errors``,
        ``dropped``, ``mode_losses``, ``feature5_recoveries``, ``disconnected`` (None or
        the reason), ``device`` (the tablet's ``describe()`` or None).
    """
    if seconds <= 0:
        raise ParameterError(f"--seconds must be positive, not {seconds}")
    dec = decoder if decoder is not None else ReferenceDecoder()
    tablet = source if isinstance(source, Tablet) else None
    state: dict[str, Any] = {}
    stream: Iterable[tuple[int, bytes]] = (
        _tablet_stream(source, seconds, clock, state) if isinstance(source, Tablet) else source
    )
    pens: dict[int, _Pen] = {}
    report_ids: dict[str, int] = {}
    total = mode_losses = recoveries = 0
    first_ns: int | None = None
    last_ns: int | None = None
    reached = False
    disconnected: str | None = None
    limit_ns = int(seconds * 1e9)
    try:
        for t_ns, report in stream:
            if first_ns is None:
                first_ns = t_ns
            if tablet is None and t_ns - first_ns >= limit_ns:
                reached = True
                break
            last_ns = t_ns
            total += 1
            key = str(report[0]) if report else "empty"
            report_ids[key] = report_ids.get(key, 0) + 1
            samples = dec.decode(report, t_ns)
            if tablet is not None:
                # What a take does too: a boot-mouse report means the mode was lost
                # (docs/protocol.md section 7); data without a tool asks for GET_FEATURE 5.
                if dec.take_mode_lost():
                    mode_losses += 1
                    tablet.redo_mode_switch()
                recovered = tablet.recover_tools(dec, t_ns)
                recoveries += len(recovered)
                if len(recovered):
                    samples = np.concatenate([samples, recovered])
            for rec in samples:
                _account(pens, rec)
    except DeviceDisconnectedError as exc:  # a state, not a crash
        disconnected = str(exc)
    if tablet is not None:
        start_ns = state.get("start_ns", 0)
        end_ns = state["end_ns"] if "end_ns" in state else clock()  # end_ns: the window completed
    else:
        start_ns = first_ns or 0
        end_ns = start_ns + limit_ns if reached else (last_ns if last_ns is not None else start_ns)
    duration_s = max(0.0, (end_ns - start_ns) / 1e9)
    stats = dict(dec.stats)
    return {
        "seconds": duration_s,
        "reports": total,
        "reports_per_s": total / duration_s if duration_s else 0.0,
        "report_ids": report_ids,
        "pens": [_pen_result(p, nominal_ms) for p in sorted(pens.values(), key=lambda p: p.serial)],
        "decoder": stats,
        "decode_errors": sum(stats.get(c, 0) for c in ERROR_COUNTERS),
        "dropped": stats.get("err_no_tool", 0),
        "mode_losses": mode_losses,
        "feature5_recoveries": recoveries,
        "disconnected": disconnected,
        "device": tablet.describe() if tablet is not None else None,
    }


def _account(pens: dict[int, _Pen], rec: np.void) -> None:
    serial = int(rec["serial"])
    pen = pens.get(serial)
    if pen is None:
        pen = pens[serial] = _Pen(serial)
    kind = int(rec["kind"])
    pen.tool_id = int(rec["tool_id"])
    pen.tool_class = ToolClass(int(rec["tool_class"]))
    t_ns = int(rec["t_ns"])
    if kind == Kind.ENTER:
        pen.enters += 1
        pen.last_ns = None  # a new proximity run: no interval back to the last one
        return
    if kind == Kind.EXIT:
        pen.last_ns = None
        return
    pen.reports += 1
    if pen.last_ns is not None:
        pen.intervals.append(t_ns - pen.last_ns)
    pen.last_ns = t_ns


def _pen_result(pen: _Pen, nominal_ms: float | None) -> dict[str, Any]:
    iv = np.asarray(pen.intervals, dtype=np.float64) / 1e6  # ms
    out: dict[str, Any] = {
        "serial": pen.serial,
        "serial_hex": f"0x{pen.serial:08x}",
        "tool_id": f"0x{pen.tool_id:03x}",
        "tool": pen.tool_class.name.lower(),
        "reports": pen.reports,
        "proximity_runs": pen.enters,
        "intervals": int(iv.size),
    }
    if iv.size == 0:
        out.update(rate_hz=0.0, interval_p50_ms=None, interval_p99_ms=None, interval_max_ms=None,
                   nominal_ms=nominal_ms, gaps=0, missing_estimate=0, longest_gap_ms=None)
        return out
    p50, p99 = (float(v) for v in np.percentile(iv, [50, 99]))
    nominal = float(nominal_ms) if nominal_ms is not None else p50
    gaps = iv[iv > GAP_FACTOR * nominal]
    out.update(
        rate_hz=float(iv.size / iv.sum() * 1e3),
        interval_p50_ms=p50,
        interval_p99_ms=p99,
        interval_max_ms=float(iv.max()),
        nominal_ms=nominal,
        gaps=int(gaps.size),
        # A gap of k nominal intervals lost about k - 1 reports.
        missing_estimate=int(np.round(gaps / nominal).sum() - gaps.size) if gaps.size else 0,
        longest_gap_ms=float(gaps.max()) if gaps.size else None,
    )
    return out


def _ms(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def format_device_report(result: dict[str, Any]) -> str:
    """A fixed-width table of :func:`measure_device`'s result."""
    lines = [
        f"device bench: {result['reports']} reports in {result['seconds']:.3f} s "
        f"({result['reports_per_s']:.1f} reports/s)"
    ]
    if result.get("device"):
        d = result["device"]
        lines.append(f"tablet: {d['model']} at {d['node']}, mode switch attempts {d['mode_attempts']}, "
                     f"fast rate {'on (feature 4 read back ' + str(d['feature4']) + ')' if d['fast_rate'] else 'off'}")
    header = f"{'serial':>10}  {'tool':<9} {'reports':>7} {'rate/s':>7} {'p50 ms':>8} {'p99 ms':>8} " \
             f"{'max ms':>8} {'gaps':>5} {'lost~':>6}"
    lines.append(header)
    for pen in result["pens"]:
        lines.append(
            f"{pen['serial_hex']:>10}  {pen['tool']:<9} {pen['reports']:>7} {pen['rate_hz']:>7.1f} "
            f"{_ms(pen['interval_p50_ms']):>8} {_ms(pen['interval_p99_ms']):>8} {_ms(pen['interval_max_ms']):>8} "
            f"{pen['gaps']:>5} {pen['missing_estimate']:>6}"
        )
    if not result["pens"]:
        lines.append("  (no tool came into proximity: hold a pen over the tablet while measuring)")
    lines.append(
        f"decoder: {result['decode_errors']} errors, {result['dropped']} dropped (no known tool), "
        f"{result['mode_losses']} mode losses, {result['feature5_recoveries']} GET_FEATURE 5 recoveries"
    )
    errors = {k: v for k, v in result["decoder"].items() if k in ERROR_COUNTERS and v}
    if errors:
        lines.append("  by cause: " + ", ".join(f"{k} {v}" for k, v in errors.items()))
    if result.get("disconnected"):
        lines.append(f"disconnected: {result['disconnected']}")
    return "\n".join(lines)


def add_device_arguments(parser: Any) -> None:
    """The ``--device [NODE]`` and ``--seconds N`` options, for ``penwalk bench``."""
    parser.add_argument("--device", nargs="?", const="", default=None, metavar="NODE",
                        help="measure the connected tablet (default: the only one) instead of this machine")
    parser.add_argument("--seconds", type=float, default=10.0, metavar="N",
                        help="how long to measure the tablet (default 10)")


def run_device_bench(node: str | None, seconds: float, *, as_json: bool = False, out: IO[str] | None = None,
                     backend: Any = None, fast_rate: bool = False) -> int:
    """Open the tablet, measure it and print the table (or JSON); the verb's exit status.

    Raises:
        DeviceNotFoundError, DevicePermissionError, ModeSwitchError: from opening the tablet.
    """
    import json

    out = out if out is not None else sys.stdout
    print(f"penwalk: measuring the tablet for {seconds:g} s; move a pen (or two) over it", file=sys.stderr)
    with open_tablet(node or None, backend=backend, fast_rate=fast_rate) as tablet:
        result = measure_device(tablet, seconds)
    if as_json:
        json.dump(result, out, indent=2)
        out.write("\n")
    else:
        print(format_device_report(result), file=out)
    if result["disconnected"]:
        print(f"penwalk: the tablet went away during the measurement: {result['disconnected']}", file=sys.stderr)
        return 1
    return 0
