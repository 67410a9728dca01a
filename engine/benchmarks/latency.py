"""End-to-end latency and whole-pipeline replay throughput (SPEC section 9).

>>> from penwalk.benchmarks.latency import stepping_stream
>>> reports = stepping_stream(40, rate_hz=200.0)
>>> len(reports), reports[0][:2].hex()
(40, '02c2')

Latency: a writer thread sends reports into one end of a SOCK_SEQPACKET socketpair
(standing in for hidraw, which keeps report boundaries the same way) at a fixed rate;
the native reader thread on the other end stamps, decodes and publishes them; the
asyncio consumer feeds the segmenter, whose ``on_foot_down`` handler notes the time.
Latency = handler time - write time of the report that put the foot down, both on
CLOCK_MONOTONIC.  The stream is two pens stepping in place (contacts of a few
reports), so a run of 10 000 reports yields hundreds of foot-down events.  Every
report's own delivery latency (write -> batch consumed) is measured too.  Runs at
200 and 1000 reports/s, without and with the window stepping in the same loop.

Replay: a long simulated capture (written to a temporary file) through
``CaptureReplaySource`` at ``--speed max`` and the whole ``TakeSession``.
"""

from __future__ import annotations

import asyncio
import os
import socket
import tempfile
import multiprocessing
import time
from typing import Any

import numpy as np

from .. import encode
from ..pipeline import TakeConfig, TakeSession, run_take
from ..source import CaptureReplaySource, FdSource
from ..tablets import tablet_by_model

SERIALS = (0x1A2B3C4D, 0x5E6F7081)
PEN_ID = 0x852


def stepping_stream(n_reports: int, rate_hz: float) -> list[bytes]:
    """Two pens entering, then stepping in place: contacts long enough to count (> 30 ms).

    Reports alternate between the pens, so each pen gets ``rate_hz / 2`` reports/s.
    """
    per_pen_hz = rate_hz / 2
    down = max(3, int(np.ceil(0.045 * per_pen_hz)))  # 45 ms of contact: above the 30 ms minimum
    up = max(2, int(np.ceil(0.02 * per_pen_hz)))
    out = [encode.enter(0, PEN_ID, SERIALS[0]), encode.enter(1, PEN_ID, SERIALS[1])]
    k = 0
    while len(out) < n_reports:
        channel = k % 2
        phase = (k // 2 + channel * (down // 2)) % (down + up)
        pressure = 600 if phase < down else 0
        x = 10000 + channel * 2000
        out.append(encode.pen(channel, x, 12000, pressure, 0, 30, 0 if pressure else 4))
        k += 1
    return out[:n_reports]


def _percentiles(values_ms: np.ndarray) -> dict[str, float]:
    if not len(values_ms):
        return {"n": 0, "p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan")}
    return {
        "n": int(len(values_ms)),
        "p50_ms": float(np.percentile(values_ms, 50)),
        "p99_ms": float(np.percentile(values_ms, 99)),
        "max_ms": float(values_ms.max()),
    }


def _writer(sock: socket.socket, reports: list[bytes], rate_hz: float, sent_ns: Any, go: Any) -> None:
    """The stand-in tablet, in a process of its own (as a real device is outside Python).

    A thread here would hold our GIL while it spins for an exact send time, and the
    consumer would measure the interpreter's switch interval (5 ms), not penwalk.
    """
    go.wait()
    period = 1e9 / rate_hz
    t0 = time.monotonic_ns()
    for i, report in enumerate(reports):
        due = t0 + int(i * period)
        while True:  # sleep most of the wait, spin the last 0.3 ms for an accurate rate
            delay = due - time.monotonic_ns()
            if delay <= 0:
                break
            if delay > 300_000:
                time.sleep((delay - 300_000) / 1e9)
        sent_ns[i] = time.monotonic_ns()
        sock.send(report)
    time.sleep(0.05)
    sock.shutdown(socket.SHUT_WR)  # EOF: the reader reports device_lost and the take ends


async def _measure(n_reports: int, rate_hz: float, window: bool) -> dict[str, Any]:
    reports = stepping_stream(n_reports, rate_hz)
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    ctx = multiprocessing.get_context("fork")
    shared_sent = ctx.Array("q", len(reports), lock=False)
    foot_down: list[tuple[int, int]] = []  # (handler time, sample stamp) per event
    delivered: list[np.ndarray] = []
    spec = tablet_by_model("XD-0912-U")
    session = TakeSession(spec, TakeConfig(), device="socketpair", live=True)

    def on_foot_down(fp: Any) -> None:
        now = time.monotonic_ns()
        foot_down.append((now, (session.t0_ns or 0) + round(fp.start * 1e9)))

    session.push_handlers(on_foot_down=on_foot_down)
    original_feed = session.feed

    def feed(batch: np.ndarray, **kwargs: Any) -> None:
        original_feed(batch, **kwargs)
        delivered.append(np.full(len(batch), time.monotonic_ns(), np.int64) - batch["t_ns"])

    session.feed = feed  # type: ignore[method-assign]
    go = ctx.Event()
    writer = ctx.Process(target=_writer, args=(theirs, reports, rate_hz, shared_sent, go), daemon=True)
    writer.start()
    theirs.close()  # the writer process holds its own copy: EOF comes when it shuts down
    win = None
    if window:
        from ..view.window import PenwalkWindow, run_window

        win = PenwalkWindow(session, headless=True)

        class _Runner:
            async def run(self, stop: asyncio.Event) -> None:
                await run_window(win, stop)

        runner: Any = _Runner()
    else:
        runner = None
    source = FdSource(ours.fileno())
    loop = asyncio.get_running_loop()
    loop.call_later(0.05, go.set)
    await run_take(source, spec, TakeConfig(), session=session, window=runner)
    writer.join()
    ours.close()
    sent_ns = np.frombuffer(shared_sent, np.int64)
    stamps = np.array([s for _, s in foot_down], np.int64)
    handled = np.array([h for h, _ in foot_down], np.int64)
    # The report that put a foot down is the last one written at or before its stamp.
    idx = np.searchsorted(sent_ns, stamps, side="right") - 1
    ok = idx >= 0
    event_ms = (handled[ok] - sent_ns[idx[ok]]) / 1e6
    deliver_ms = np.concatenate(delivered) / 1e6 if delivered else np.zeros(0)
    stats = source.stats()
    return {
        "rate_hz": rate_hz,
        "window": window,
        "reports": len(reports),
        "footprint_event": _percentiles(event_ms),
        "report_delivery": _percentiles(deliver_ms),
        "dropped": int(stats.get("dropped", 0)),
        "footprints": len(session.take.footprints),
    }


def measure_latency(n_reports: int, rate_hz: float, *, window: bool = False) -> dict[str, Any]:
    """One latency run (see the module docstring)."""
    return asyncio.run(_measure(n_reports, rate_hz, window))


def measure_replay(seconds: float) -> dict[str, Any]:
    """Whole-pipeline replay throughput of a simulated capture lasting about ``seconds``."""
    from ..simulate import simulate_walk

    steps = max(4, int(seconds / 0.55))
    walk = simulate_walk(path="tour", steps=steps, seed=7)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "long.hid")
        walk.write(path)
        spec = walk.spec
        t = time.perf_counter()
        session = asyncio.run(run_take(CaptureReplaySource(path, speed="max"), spec, TakeConfig()))
        elapsed = time.perf_counter() - t
    return {
        "capture_s": walk.events[-1][0] / 1e9,
        "samples": session.samples_seen,
        "footprints": len(session.take.footprints),
        "seconds": elapsed,
        "samples_per_s": session.samples_seen / elapsed,
    }


def run(quick: bool = False) -> dict[str, Any]:
    """Latency at 200 and 1000 reports/s with and without the window, and replay throughput."""
    n = 2000 if quick else 10_000
    runs = []
    for window in (False, True):
        for rate in (200.0, 1000.0):
            if window and quick and rate == 200.0:
                continue
            runs.append(measure_latency(n, rate, window=window))
    replay = measure_replay(120.0 if quick else 1800.0)
    rows = []
    for r in runs:
        ev, dl = r["footprint_event"], r["report_delivery"]
        rows.append([f"{r['rate_hz']:.0f}/s" + (" +window" if r["window"] else ""), r["reports"], ev["n"],
                     ev["p50_ms"], ev["p99_ms"], ev["max_ms"], dl["p99_ms"], r["dropped"]])
    return {
        "title": "end-to-end latency: report written into a socketpair -> footprint event in asyncio (ms)",
        "columns": ["rate", "reports", "events", "p50", "p99", "max", "report p99", "dropped"],
        "rows": rows,
        "notes": [
            f"replay: {replay['samples']} samples ({replay['capture_s']:.0f} s of capture, "
            f"{replay['footprints']} footprints) in {replay['seconds']:.2f} s = "
            f"{replay['samples_per_s']:.3g} samples/s through the whole pipeline",
        ],
        "latency": runs,
        "replay": replay,
    }
