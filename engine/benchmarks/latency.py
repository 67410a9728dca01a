"""End-to-end latency and CPU per report while recording (docs/performance.md).

>>> from penwalk.benchmarks.latency import stepping_stream
>>> reports = stepping_stream(40, rate_hz=200.0)
>>> len(reports), reports[0][:2].hex()
(40, '02c2')

A writer process feeds a socketpair at a fixed rate, the native reader and the consumer run
as ``penwalk record`` runs them, and a control process gives the machine's own wake floor;
what is measured and how: docs/performance.md, "How the latency benchmark measures".
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import multiprocessing
import os
import socket
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from .. import _native
from .._dtypes import SAMPLE_DTYPE
from ..devices import encode
from ..devices.hidraw_info import device_header_for
from ..formats.hidrecord import CaptureWriter
from ..run.engine_loop import available_loops, run_engine
from ..run.fileio import OutputPlan
from ..run.pipeline import TakeConfig, TakeSession, run_take
from ..run.record import CaptureTee, mark_pauses
from ..sources import FdSource
from ..sources.base import DEFAULT_RING_CAPACITY
from ..tablets import tablet_by_model
from .table import format_table, targets_note

SERIALS = (0x1A2B3C4D, 0x5E6F7081)
PEN_ID = 0x852


def stepping_stream(n_reports: int, rate_hz: float) -> list[bytes]:
    """Two pens entering, then stepping in place: contacts long enough to count (> 30 ms).

    Reports alternate between the pens, so each pen gets ``rate_hz / 2`` reports/s.
    """
    down, up = _step_cycle(rate_hz)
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


def _step_cycle(rate_hz: float) -> tuple[int, int]:
    """Each pen's reports down and up in one step of ``stepping_stream``: 45 ms down (> 30 ms), 20 ms up."""
    per_pen_hz = rate_hz / 2
    return max(3, int(np.ceil(0.045 * per_pen_hz))), max(2, int(np.ceil(0.02 * per_pen_hz)))


def reports_for_events(events: int, rate_hz: float) -> int:
    """Reports of ``stepping_stream`` that put a foot down at least ``events`` times (5 % to spare).

    >>> reports_for_events(2000, 200.0), reports_for_events(2000, 1000.0)
    (14702, 69302)
    """
    down, up = _step_cycle(rate_hz)  # the pens alternate: one foot-down per cycle of reports
    return int(np.ceil(events * (down + up) * 1.05)) + 2


LATENCY_EVENTS = 2000  # issue 26: at least this many footprint events per latency row


# Issue 13: penwalk's own share of the p99 (event minus control): 0.5 ms headless, one 60 Hz frame with the window.
DELTA_P99_TARGET_MS = {"headless": 0.5, "window": 1000.0 / 60.0}
CPU_PER_REPORT_TARGET_US = 50.0  # issue 13: engine loop CPU per report, p50, recording at 200 reports/s
FLOOR_RATIO_TARGET = 1.5  # issue 26: the engine loop's CPU per report at most 1.5x its loop's bare wake
CPU_RATES_HZ = (200.0, 1000.0)
IDLE_CORE_SHARE_TARGET = 0.01  # issue 13: the idle engine (no pen in proximity) uses at most 1 % of a core
STALL_MS = 1.0  # a control wake this late means the machine itself stalled (its p50 is ~0.05-0.1 ms)


def _percentiles(values_ms: np.ndarray) -> dict[str, float]:
    if not len(values_ms):
        return {"n": 0, "p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan")}
    return {
        "n": int(len(values_ms)),
        "p50_ms": float(np.percentile(values_ms, 50)),
        "p99_ms": float(np.percentile(values_ms, 99)),
        "max_ms": float(values_ms.max()),
    }


def _writer(
    sock: socket.socket, ctl: socket.socket, reports: list[bytes], rate_hz: float, sent_ns: Any, go: Any
) -> None:
    """The stand-in tablet, in a process of its own (as a real device is outside Python).

    A thread here would hold our GIL while it spins for an exact send time, and the
    consumer would measure the interpreter's switch interval (5 ms), not penwalk.
    Right after each report it also writes the report's index to the control socket.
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
        ctl.send(i.to_bytes(4, "little"))
    time.sleep(0.05)
    sock.shutdown(socket.SHUT_WR)  # EOF: the reader reports device_lost and the take ends
    ctl.shutdown(socket.SHUT_WR)


def _control(ctl: socket.socket, woke_ns: Any, cpu_ns: Any = None) -> None:
    """The jitter floor: a process doing nothing but wake on the writer's control writes.

    It is woken by the same writer at the same instants as penwalk's reader, through the
    same kind of socket, and runs none of penwalk's code, so its latency (write -> awake)
    is what the machine's scheduler alone costs for one wake; when it is late by
    milliseconds, the VM (steal time, another tenant) stalled, not penwalk.  Its thread's
    CPU time over the run goes to ``cpu_ns`` (a shared value): the CPU one wake costs here.
    """
    cpu0 = time.thread_time_ns()
    while True:
        msg = ctl.recv(16)
        now = time.monotonic_ns()
        if not msg:
            break
        woke_ns[int.from_bytes(msg, "little")] = now
    if cpu_ns is not None:
        cpu_ns.value = time.thread_time_ns() - cpu0


class _SchedStat:
    """This thread's CPU time and the time it spent runnable but waiting for a CPU.

    CPU time from ``CLOCK_THREAD_CPUTIME_ID`` (exact); the wait from Linux
    ``/proc/thread-self/schedstat`` (0 where that does not exist).
    """

    def __init__(self) -> None:
        try:
            self._fd: int | None = os.open("/proc/thread-self/schedstat", os.O_RDONLY | os.O_CLOEXEC)
        except OSError:
            self._fd = None

    def read(self) -> tuple[int, int]:
        cpu = time.thread_time_ns()  # schedstat's own CPU figure only moves at ticks
        if self._fd is None:
            return cpu, 0
        return cpu, int(os.pread(self._fd, 96, 0).split()[1])

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)


def _machine_times() -> np.ndarray:
    """All CPUs' jiffies from /proc/stat: user nice system idle iowait irq softirq steal (zeros elsewhere)."""
    try:
        with open("/proc/stat") as f:
            return np.array(f.readline().split()[1:9], np.int64)
    except (OSError, ValueError):
        return np.zeros(8, np.int64)


def _stalled(start_ns: np.ndarray, end_ns: np.ndarray, stall_lo: np.ndarray, stall_hi: np.ndarray) -> np.ndarray:
    """Which intervals [start, end] overlap any control stall interval [lo, hi] (sorted by lo)."""
    if not len(stall_lo):
        return np.zeros(len(start_ns), bool)
    hi_max = np.maximum.accumulate(stall_hi)
    # The stalls that began before each interval ended; the latest-ending of them decides.
    k = np.searchsorted(stall_lo, end_ns, side="right") - 1
    return (k >= 0) & (hi_max[np.maximum(k, 0)] >= start_ns)


_Batch = tuple[np.ndarray, int, int, int, int, int, int, int]  # stamps, wake, feed in/out, sched before/after

#: Causes of a late report, in the order they are tried (see ``_stages``).
CAUSES = ("machine", "gc", "loop waited", "loop on CPU", "other")


def _stages(
    sent_ns: np.ndarray,
    batches: list[_Batch],
    stalls: tuple[np.ndarray, np.ndarray],
    gc_pauses: tuple[np.ndarray, np.ndarray],
) -> tuple[dict[str, dict[str, float]], dict[str, int]]:
    """Where each sample's time went, and why the late ones were late.

    ``batches`` holds, per consumed batch, its samples' stamps, the consumer's latest
    wake, the times the batch entered and left ``TakeSession.feed``, and the event
    loop thread's (CPU ns, runnable-waiting ns) at both.  A sample stamped after the
    wake was picked up by the same drain (no wake of its own).

    Stages: write -> reader stamp -> consumer wake -> feed entered -> feed left.
    A sample later than ``STALL_MS`` (write -> feed left) gets the first cause that
    applies: ``machine`` (its interval overlaps a stall the control saw), ``gc`` (a
    collection ran meanwhile), ``loop waited`` (since the previous batch the loop thread
    was runnable but without a CPU for over 0.5 ms: other processes had both cores),
    ``loop on CPU`` (the loop thread was on a CPU, as the guest kernel counts it, for
    over 1 ms since the previous batch, where a report costs ~0.1 ms: window frames,
    or the hypervisor not running that vCPU, which this guest does not report as steal),
    else ``other`` (the reader thread's side).
    """
    if not batches:
        return {}, {}
    cols = [np.array([b[k] for b in batches], np.int64) for k in range(1, 8)]
    wake_b, drained_b, done_b, cpu0, wait0, cpu1, wait1 = cols
    cycle_wait = np.diff(wait1, prepend=wait0[0])  # since the previous batch left feed
    cycle_cpu = np.diff(cpu1, prepend=cpu0[0])
    count = [len(b[0]) for b in batches]
    t = np.concatenate([b[0] for b in batches])
    per_sample = [np.repeat(c, count) for c in (wake_b, drained_b, done_b, cycle_wait, cycle_cpu)]
    idx = np.searchsorted(sent_ns, t, side="right") - 1
    ok = idx >= 0
    t = t[ok]
    wake, drained, done, c_wait, c_cpu = (a[ok] for a in per_sample)
    sent = sent_ns[idx[ok]]
    wake = np.maximum(wake, t)
    total = done - sent
    stages = {
        "write->stamp": _percentiles((t - sent) / 1e6),  # kernel + the native reader thread's wake
        "stamp->wake": _percentiles((wake - t) / 1e6),  # ring push + eventfd + the event loop's wake
        "wake->feed": _percentiles((drained - wake) / 1e6),  # asyncio hand-off, drain, copy
        "feed": _percentiles((done - drained) / 1e6),  # TakeSession.feed: segmenter and bookkeeping
        "total": _percentiles(total / 1e6),
        # Per batch, not per sample: the loop thread's CPU time from one batch to the next
        # (wake, hand-off, drain, feed: penwalk's own cost, whatever the wall clock did).
        "loop CPU": _percentiles(cycle_cpu[1:] / 1e6),
    }
    late = total > STALL_MS * 1e6
    n_late = int(late.sum())
    lo, hi = sent[late], done[late]
    tests = [
        _stalled(lo, hi, *stalls),
        _stalled(lo, hi, *gc_pauses),
        c_wait[late] > 500_000,
        c_cpu[late] > 1_000_000,
        np.ones(n_late, bool),
    ]
    blame = {"late": n_late}
    left = np.ones(n_late, bool)
    for cause, hit in zip(CAUSES, tests, strict=True):
        blame[cause] = int((left & hit).sum())
        left &= ~hit
    return stages, blame


class _WriterAndControl:
    """The stand-in tablet (``_writer``) and the jitter floor (``_control``), as processes.

    ``source_fd`` is the end penwalk reads.  ``start()`` launches both processes (forked
    before anything else starts a thread) and closes the ends they hold; ``go()`` lets
    the writer begin 50 ms later on the running loop; ``join()`` waits for both and
    closes penwalk's end.  Afterwards ``sent_ns`` and
    ``woke_ns`` hold each report's send and control-wake times, ``control_cpu_ns`` the
    control's CPU time.
    """

    def __init__(self, reports: list[bytes], rate_hz: float) -> None:
        self._ours, self._theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self._ctl_in, self._ctl_out = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        ctx = multiprocessing.get_context("fork")
        self._sent = ctx.Array("q", len(reports), lock=False)
        self._woke = ctx.Array("q", len(reports), lock=False)
        self._control_cpu = ctx.Value("q", 0, lock=False)
        self._go = ctx.Event()
        self._writer = ctx.Process(target=_writer, args=(self._theirs, self._ctl_out, reports, rate_hz, self._sent,
                                                         self._go), daemon=True)  # fmt: skip
        self._control = ctx.Process(target=_control, args=(self._ctl_in, self._woke, self._control_cpu), daemon=True)
        self.source_fd = self._ours.fileno()

    def start(self) -> None:
        self._writer.start()
        self._control.start()
        self._theirs.close()  # the writer process holds its own copy: EOF comes when it shuts down
        self._ctl_in.close()
        self._ctl_out.close()

    def go(self) -> None:
        asyncio.get_running_loop().call_later(0.05, self._go.set)

    def join(self) -> None:
        self._writer.join()
        self._control.join()
        self._ours.close()

    @property
    def sent_ns(self) -> np.ndarray:
        return np.frombuffer(self._sent, np.int64)

    @property
    def woke_ns(self) -> np.ndarray:
        return np.frombuffer(self._woke, np.int64)

    @property
    def control_cpu_ns(self) -> int:
        return int(self._control_cpu.value)


@contextlib.contextmanager
def _recording_source(fd: int, spec: Any, session: TakeSession | None = None) -> Iterator[FdSource]:
    """An ``FdSource`` on ``fd`` with the capture tee ``penwalk record`` runs: the same wiring, into a temp dir.

    ``penwalk.cli.record``'s own pieces: the capture a ``LiveCapture`` (created in place by an
    ``OutputPlan``, written through its ``GuardedWriter``), a ``CaptureWriter`` with the header
    ``device_header_for`` gives a node that is not hidraw, handed to the source in a ``CaptureTee``
    (the reader thread fills its ring, the consumer drains it on each wake), the
    session's pauses marked in it; closed when the take ends, as ``LiveCapture.run`` does.
    """
    from ..cli.record import LiveCapture

    header = device_header_for(None, spec)
    with tempfile.TemporaryDirectory() as tmp, OutputPlan() as plan:
        live = LiveCapture(plan, Path(tmp) / "take.hid")
        writer = live.open_writer(lambda sink: CaptureWriter(sink, header.descriptor, header.name, header.bus,
                                                            header.vendor_id, header.product_id, header.phys))
        if session is not None:
            mark_pauses(session, writer)
        try:
            yield FdSource(fd, tee=CaptureTee(writer))
        finally:
            writer.close()
            live.sink.close()


async def _measure(n_reports: int, rate_hz: float,
                   announce: Callable[[TakeSession], None] | None = None) -> dict[str, Any]:
    """One run; with ``announce`` (run_beside_window's) the window draws beside this engine loop."""
    window = announce is not None
    reports = stepping_stream(n_reports, rate_hz)
    rig = _WriterAndControl(reports, rate_hz)
    foot_down: list[tuple[int, int]] = []  # (handler time, sample stamp) per event
    batches: list[_Batch] = []
    sched = _SchedStat()  # of this thread: the event loop's
    gc_lo: list[int] = []
    gc_hi: list[int] = []

    def on_gc(phase: str, _info: dict[str, Any]) -> None:
        (gc_lo if phase == "start" else gc_hi).append(time.monotonic_ns())

    spec = tablet_by_model("XD-0912-U")
    session = TakeSession(spec, TakeConfig(), device="socketpair", live=True)
    # As penwalk record runs the take: the capture tee included.
    with _recording_source(rig.source_fd, spec, session) as source:

        def on_foot_down(fp: Any) -> None:
            now = time.monotonic_ns()
            foot_down.append((now, (session.t0_ns or 0) + round(fp.start * 1e9)))

        session.push_handlers(on_foot_down=on_foot_down)
        original_feed = session.feed

        def feed(batch: np.ndarray, **kwargs: Any) -> None:
            drained = time.monotonic_ns()
            cpu0, wait0 = sched.read()
            original_feed(batch, **kwargs)
            done = time.monotonic_ns()
            cpu1, wait1 = sched.read()
            batches.append((batch["t_ns"].copy(), source.wake_ns, drained, done, cpu0, wait0, cpu1, wait1))

        session.feed = feed  # type: ignore[method-assign, assignment]
        rig.start()
        if announce is not None:
            announce(session)  # the window is made on the calling thread, beside this loop
        rig.go()
        machine0 = _machine_times()
        gc.callbacks.append(on_gc)
        try:
            await run_take(source, spec, TakeConfig(), session=session)
        finally:
            gc.callbacks.remove(on_gc)
    machine = _machine_times() - machine0
    rig.join()
    sched.close()
    sent_ns, woke_ns = rig.sent_ns, rig.woke_ns
    stamps = np.array([s for _, s in foot_down], np.int64)
    handled = np.array([h for h, _ in foot_down], np.int64)
    # The report that put a foot down is the last one written at or before its stamp.
    idx = np.searchsorted(sent_ns, stamps, side="right") - 1
    ok = idx >= 0
    ev_start, ev_end = sent_ns[idx[ok]], handled[ok]
    event_ms = (ev_end - ev_start) / 1e6
    got = woke_ns > 0
    control_ms = (woke_ns[got] - sent_ns[got]) / 1e6
    # Paired: each event minus the control's wake on the very report that put the foot down
    # (same writer, same instant), so a stall that hit both cancels and one that hit only
    # penwalk counts against it.
    ev_idx = idx[ok]
    paired = got[ev_idx]
    delta_ms = event_ms[paired] - (woke_ns[ev_idx[paired]] - sent_ns[ev_idx[paired]]) / 1e6
    late = got & ((woke_ns - sent_ns) > STALL_MS * 1e6)
    stalled = _stalled(ev_start, ev_end, sent_ns[late], woke_ns[late])
    gc_n = min(len(gc_lo), len(gc_hi))
    gc_pauses = (np.array(gc_lo[:gc_n], np.int64), np.array(gc_hi[:gc_n], np.int64))
    during = gc_pauses[0] >= sent_ns[0]  # not the collection before the take (live_tuning)
    gc_pauses = (gc_pauses[0][during], gc_pauses[1][during])
    stages, blame = _stages(sent_ns, batches, (sent_ns[late], woke_ns[late]), gc_pauses)
    jiffies = max(int(machine.sum()), 1)
    return {
        "rate_hz": rate_hz,
        "window": window,
        "reports": len(reports),
        "footprint_event": _percentiles(event_ms),
        "delta": _percentiles(delta_ms),  # per event: penwalk minus the control on the same report
        # The same events without those that overlap a stall the control saw (shown beside, never instead).
        "footprint_event_outside_stalls": _percentiles(event_ms[~stalled]),
        "events_in_stalls": int(stalled.sum()),
        "control": _percentiles(control_ms),
        "control_stalls": int(late.sum()),
        "report_delivery": stages.get("total", _percentiles(np.zeros(0))),
        "stages": stages,
        "late_reports": blame,
        "gc_pauses": _percentiles((gc_pauses[1] - gc_pauses[0]) / 1e6),
        # The whole machine during the run (all tenants): busy and stolen shares of CPU time.
        "machine_busy": float((jiffies - machine[3] - machine[4]) / jiffies),
        "machine_steal": float(machine[7] / jiffies),
        "dropped": source.dropped(),
        "footprints": len(session.take.footprints),
    }


def measure_latency(n_reports: int, rate_hz: float, *, window: bool = False, frozen: bool = True,
                    handover: bool = True) -> dict[str, Any]:
    """One latency run (see the module docstring).

    With ``window`` the engine runs as ``penwalk record`` runs it with a window: on a thread
    of its own, the headless window stepping on this thread (``run_beside_window``).
    ``frozen`` and ``handover`` (with the window): ``penwalk record``'s process tuning for
    the take (``penwalk.cli._tuning.live_tuning``); False shows what each buys.
    """
    from ..cli._tuning import live_tuning

    handover = handover and window
    with live_tuning(freeze=frozen, handover=handover):
        if not window:
            result = asyncio.run(_measure(n_reports, rate_hz))
        else:
            from ..view.beside import run_beside_window
            from ..view.window import PenwalkWindow

            result = run_beside_window(lambda announce: _measure(n_reports, rate_hz, announce),
                                       lambda session: PenwalkWindow(session, headless=True))
    return {**result, "frozen_heap": frozen, "gil_handover": handover}


async def _idle(seconds: float) -> dict[str, Any]:
    idle_s = seconds
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    session = TakeSession(tablet_by_model("XD-0912-U"), TakeConfig(), device="socketpair", live=True)
    source = FdSource(ours.fileno())
    try:
        async with source:
            consumer = asyncio.create_task(session.consume(source))
            wall0, cpu0 = time.monotonic(), time.process_time()
            await asyncio.sleep(idle_s)  # the measurement itself: the engine left alone for idle_s
            cpu = time.process_time() - cpu0
            wall = time.monotonic() - wall0
            source.request_stop()
            await consumer
    finally:
        ours.close()
        theirs.close()
    return {"seconds": wall, "cpu_s": cpu, "core_share": cpu / wall}


def measure_idle(seconds: float) -> dict[str, Any]:
    """CPU of the whole process (reader thread and event loop) while the tablet sends nothing.

    The engine has nothing to do with no pen in proximity: the reader waits in ``poll()``
    and the loop in ``epoll``, so any CPU here is a polling timer or a busy wait (issue 13:
    at most 1 % of a core).
    """
    return asyncio.run(_idle(seconds))


async def _cpu(n_reports: int, rate_hz: float, tee: bool) -> dict[str, Any]:
    result = await _cpu_take(n_reports, rate_hz, tee, _cpu_run)
    result["loop_us_per_report_mean"] = await _cpu_take(n_reports, rate_hz, tee, _cpu_bare)
    return result


async def _cpu_take(n_reports: int, rate_hz: float, tee: bool, run: Callable[..., Any]) -> Any:
    """``run(rig, reports, spec, session, source, rate_hz, tee)`` on a take as ``penwalk record`` runs it."""
    reports = stepping_stream(n_reports, rate_hz)
    rig = _WriterAndControl(reports, rate_hz)
    spec = tablet_by_model("XD-0912-U")
    session = TakeSession(spec, TakeConfig(), device="socketpair", live=True)
    with contextlib.ExitStack() as stack:
        source = (stack.enter_context(_recording_source(rig.source_fd, spec, session)) if tee
                  else FdSource(rig.source_fd))
        return await run(rig, reports, spec, session, source, rate_hz, tee)


async def _cpu_bare(rig: _WriterAndControl, reports: list[bytes], spec: Any, session: TakeSession, source: FdSource,
                    rate_hz: float, tee: bool) -> float:
    """The take with nothing of the benchmark's on the loop: its thread CPU over the run per report, us.

    The headline: ``_cpu_run``'s marks (two clock reads, a list append and a copy per batch)
    would count against the engine, which the floor's wakes do not carry.
    """
    rig.start()
    rig.go()
    cpu0 = time.thread_time_ns()
    await run_take(source, spec, TakeConfig(), session=session)
    cpu = time.thread_time_ns() - cpu0
    rig.join()
    return cpu / max(session.samples_seen, 1) / 1e3


async def _cpu_run(rig: _WriterAndControl, reports: list[bytes], spec: Any, session: TakeSession, source: FdSource,
                   rate_hz: float, tee: bool) -> dict[str, Any]:
    n_reports = len(reports)
    # Per batch: this thread's CPU ns when the batch entered and left feed, and its records.
    marks: list[tuple[int, int, int]] = []
    kept: list[bytes] = []
    original_feed = session.feed

    def feed(batch: np.ndarray, **kwargs: Any) -> None:
        entered = time.thread_time_ns()
        original_feed(batch, **kwargs)
        marks.append((entered, time.thread_time_ns(), len(batch)))  # the only instrumentation: two clock reads
        # Its bytes, not the batch: a batch kept would keep the ring from handing its array
        # out again (``Ring.take``), which a take does not keep either.
        kept.append(batch.tobytes())

    session.feed = feed  # type: ignore[method-assign, assignment]
    rig.start()
    rig.go()
    cpu0, process0 = time.thread_time_ns(), time.process_time_ns()
    await run_take(source, spec, TakeConfig(), session=session)
    cpu, process = time.thread_time_ns() - cpu0, time.process_time_ns() - process0
    rig.join()
    m = np.array(marks, np.int64).reshape(-1, 3)
    records = m[1:, 2]
    per_report_us = np.diff(m[:, 1]) / records / 1e3  # one batch's end to the next: wake, drain, feed
    # That interval in two: from the previous batch leaving feed to this one entering it (the
    # event loop's wake, the source's drain and hand-off) and feed itself (the segmenter and the take).
    wake_us = (m[1:, 0] - m[:-1, 1]) / records / 1e3
    feed_us = (m[1:, 1] - m[1:, 0]) / records / 1e3
    # The same batches fed back to back on a fresh session: the code's own cost with warm caches.
    warm = TakeSession(spec, TakeConfig(), device="socketpair", live=True)
    warm_batches = [np.frombuffer(b, SAMPLE_DTYPE).copy() for b in kept]
    warm0 = time.thread_time_ns()
    for batch in warm_batches:
        warm.feed(batch)
    warm_us = (time.thread_time_ns() - warm0) / max(len(kept), 1) / 1e3
    n = max(session.samples_seen, 1)
    floor_reports = max(n_reports // 3, 200)
    floor_us = await _wake_floor(floor_reports, rate_hz)
    drain_p50_us, drain_mean_us = await _wake_and_drain(floor_reports, rate_hz, tee)
    return {
        "rate_hz": rate_hz,
        "capture_tee": tee,
        "capture_reports": source.tee.writer.reports_written if isinstance(source.tee, CaptureTee) else None,
        "reports": session.samples_seen,
        "batches": len(marks),
        "loop_us_per_report_p50": float(np.median(per_report_us)) if len(per_report_us) else float("nan"),
        "loop_us_per_report_mean": cpu / n / 1e3,  # replaced by _cpu with a run without these marks
        "marked_loop_us_per_report_mean": cpu / n / 1e3,
        "wake_us_per_report_p50": float(np.median(wake_us)) if len(wake_us) else float("nan"),
        "feed_us_per_report_p50": float(np.median(feed_us)) if len(feed_us) else float("nan"),
        "process_us_per_report_mean": process / n / 1e3,
        "warm_feed_us_per_batch": warm_us,
        "control_us_per_wake": rig.control_cpu_ns / max(len(reports), 1) / 1e3,
        "asyncio_floor_us_per_wake_mean": floor_us,
        "source_alone_us_per_report_p50": drain_p50_us,
        "source_alone_us_per_report_mean": drain_mean_us,
        "footprints": len(session.take.footprints),
    }


def _per_report_p50(marks: list[tuple[int, int]]) -> float:
    """p50 of the thread CPU from one mark to the next per record, marks (thread ns, records)."""
    m = np.array(marks, np.int64).reshape(-1, 2)[1:]  # the first interval holds the start
    if len(m) < 2:
        return float("nan")
    return float(np.median(np.diff(m[:, 0]) / np.maximum(m[1:, 1], 1) / 1e3))


async def _wake_floor(n_reports: int, rate_hz: float) -> float:
    """The event loop thread's CPU per wake with no Python code of penwalk's on the loop: mean, us.

    The same writer, socketpair and native reader thread as ``_cpu``, and the reader's
    eventfd watched by ``loop.add_reader`` as the live source watches it, but the callback
    is ``os.eventfd_read`` itself (a C function: no frame of ours): the cost of one asyncio
    wake per report (epoll, selector, handle dispatch, the eventfd read), which no change
    to the consumer can lower.  Its thread CPU over the run divided by the reader's wakes
    (no per-wake clock read, so a mean, not a p50).  The loop learns of the end from an
    executor thread joining the writer, which stays blocked until then.
    """
    reports = stepping_stream(n_reports, rate_hz)
    rig = _WriterAndControl(reports, rate_hz)
    ring = _native.make_ring(DEFAULT_RING_CAPACITY)  # room for every sample: nothing drains it
    wake_fd = os.eventfd(0, os.EFD_NONBLOCK | os.EFD_CLOEXEC)
    reader = _native.make_reader(rig.source_fd, ring, wake_fd)
    loop = asyncio.get_running_loop()
    rig.start()  # forked before the reader's (and the executor's) threads start
    loop.add_reader(wake_fd, os.eventfd_read, wake_fd)  # the readable eventfd never holds 0: no EAGAIN
    try:
        reader.start()
        rig.go()
        cpu0 = time.thread_time_ns()
        await loop.run_in_executor(None, rig.join)
        cpu = time.thread_time_ns() - cpu0
    finally:
        loop.remove_reader(wake_fd)
        reader.stop()
        os.close(wake_fd)
    return cpu / max(int(reader.stats()["wakeups"]), 1) / 1e3


async def _wake_and_drain(n_reports: int, rate_hz: float, tee: bool) -> tuple[float, float]:
    """The live source's consumer side alone: ``FdSource.consume_each`` into a sink that only notes the time.

    Everything between the loop thread waking and ``TakeSession.feed`` (the eventfd, the
    state, the drain, the hand-off; with ``tee`` the capture tee's drain and writes too, as
    ``penwalk record`` runs), without the segmenter: per report, p50 (from one clock read
    per batch) and mean (the run's thread CPU over its reports), us.
    """
    rig = _WriterAndControl(stepping_stream(n_reports, rate_hz), rate_hz)
    marks: list[tuple[int, int]] = []
    with contextlib.ExitStack() as stack:
        source = (stack.enter_context(_recording_source(rig.source_fd, tablet_by_model("XD-0912-U"))) if tee
                  else FdSource(rig.source_fd))
        rig.start()
        rig.go()
        cpu0 = time.thread_time_ns()
        async with source:
            await source.consume_each(lambda batch: marks.append((time.thread_time_ns(), len(batch))))
        cpu = time.thread_time_ns() - cpu0
    rig.join()
    return _per_report_p50(marks), cpu / max(source.drained, 1) / 1e3


def measure_cpu(n_reports: int, rate_hz: float = 200.0, *, tee: bool = True, loop: str = "asyncio") -> dict[str, Any]:
    """CPU per report while recording (issue 13: the engine loop's p50 at most 50 us at 200 reports/s).

    The engine loop thread's CPU (``CLOCK_THREAD_CPUTIME_ID``) from one batch leaving
    ``TakeSession.feed`` to the next, divided by the batch's records (one, at this rate):
    the wake, the drain and the feed; split at the batch entering feed into the wake and
    drain (event loop, eventfd, ring, hand-off) and feed (segmenter and take), the p50 of
    each part (so the two need not add up to the p50 of the whole).  Beside it, in the same run: the whole run's mean,
    the whole process's (the native reader thread included), the same batches fed back to
    back on a fresh session (warm caches: the code's own cost; on this loaded VM a wake every
    5 ms finds them cold, which multiplies it), and the CPU one wake costs the control
    process, which runs no penwalk code (the machine's floor for a wake).

    With ``tee`` (the default) the source runs as ``penwalk record`` runs it, its capture tee
    writing every report to a capture in a temporary folder (``_recording_source``); without,
    the source alone (no capture written: what no real recording does, shown for comparison).
    ``loop``: the event loop (``penwalk.run.engine_loop.available_loops``), the floors on the same one.
    The run, floors included, has ``penwalk record``'s process tuning (``penwalk.cli._tuning``).
    """
    from ..cli._tuning import live_tuning

    # penwalk record's process tuning for a headless take (the heap frozen), the floors inside it too.
    with live_tuning(freeze=True, handover=False):
        result = run_engine(_cpu(n_reports, rate_hz, tee), loop)
    result["loop"] = loop
    result["floor_ratio"] = result["loop_us_per_report_mean"] / result["asyncio_floor_us_per_wake_mean"]
    return result


def run(quick: bool = False) -> dict[str, Any]:
    """Latency at 200 and 1000 reports/s with and without the window, and CPU per report."""
    runs = []
    for window in (False, True):
        for rate in (200.0, 1000.0):
            if window and quick and rate == 200.0:
                continue
            n = 2000 if quick else reports_for_events(LATENCY_EVENTS, rate)
            runs.append(measure_latency(n, rate, window=window))
            if window and rate == 1000.0:  # beside it, the same run without each of penwalk record's tunings
                runs.append(measure_latency(n, rate, window=window, frozen=False))
                runs.append(measure_latency(n, rate, window=window, handover=False))
    idle = measure_idle(1.0 if quick else 5.0)
    # CPU per report as penwalk record runs (capture tee included), at each rate on each loop, each
    # beside its own loop's bare wake measured in the same run; the first is the headline.
    cpu_runs = [measure_cpu(2000 if quick else 6000, rate, loop=kind) for rate in CPU_RATES_HZ
                for kind in available_loops()]  # fmt: skip
    cpu = cpu_runs[0]
    cpu_no_tee = measure_cpu(2000 if quick else 6000, tee=False)  # beside it: the source alone, no capture
    targets_cpu = {
        f"cpu/report p50<={CPU_PER_REPORT_TARGET_US:g}us": cpu["loop_us_per_report_p50"] <= CPU_PER_REPORT_TARGET_US,
        **{f"{c['rate_hz']:.0f}/s {c['loop']} cpu<={FLOOR_RATIO_TARGET:g}x floor":
           c["floor_ratio"] <= FLOOR_RATIO_TARGET for c in cpu_runs},  # fmt: skip
        "idle<=1%core": idle["core_share"] <= IDLE_CORE_SHARE_TARGET,
    }
    floor_rows = [[f"{c['rate_hz']:.0f}/s", c["loop"], c["batches"], c["loop_us_per_report_mean"],
                   c["loop_us_per_report_p50"], c["wake_us_per_report_p50"], c["feed_us_per_report_p50"],
                   c["asyncio_floor_us_per_wake_mean"], c["source_alone_us_per_report_mean"],
                   f"{c['floor_ratio']:.2f}x"]
                  for c in cpu_runs]  # fmt: skip
    rows = []
    targets: dict[str, bool] = {}
    for r in runs:
        ev, ctl, clean = r["footprint_event"], r["control"], r["footprint_event_outside_stalls"]
        # The headline: penwalk's own share, the event's latency minus the control process's in the
        # same run (the VM's scheduling floor, which no code of ours can lower).
        r["delta_p50_ms"] = r["delta"]["p50_ms"]
        r["delta_p99_ms"] = r["delta"]["p99_ms"]
        # Beside it, for comparison: the difference of the two distributions' percentiles
        # (the control's over every report), which a stall of the control alone makes negative.
        r["delta_of_percentiles_ms"] = [ev["p50_ms"] - ctl["p50_ms"], ev["p99_ms"] - ctl["p99_ms"]]
        limit = DELTA_P99_TARGET_MS["window" if r["window"] else "headless"]
        if r["frozen_heap"] and (r["gil_handover"] or not r["window"]):  # runs without a tuning: comparisons
            targets[f"{_label(r).replace(' ', '')} dp99<={limit:.3g}ms"] = r["delta_p99_ms"] <= limit
        rows.append(
            [
                _label(r),
                ev["n"],
                r["delta_p50_ms"],
                r["delta_p99_ms"],
                ev["p50_ms"],
                ev["p99_ms"],
                ev["max_ms"],
                ctl["p50_ms"],
                ctl["p99_ms"],
                ctl["max_ms"],
                f"{r['events_in_stalls']}/{ev['n']}",
                clean["p50_ms"],
                clean["p99_ms"],
                clean["max_ms"],
                r["dropped"],
            ]
        )
    stage_names = ["write->stamp", "stamp->wake", "wake->feed", "feed", "total", "loop CPU"]
    stage_rows = [
        [_label(r)]
        + [f"{r['stages'][k]['p50_ms']:.3f}/{r['stages'][k]['p99_ms']:.2f}" for k in stage_names]
        + [r["late_reports"][k] for k in ("late", *CAUSES)]
        + [f"{r['gc_pauses']['max_ms']:.2f}", f"{r['machine_busy']:.0%}", f"{r['machine_steal']:.1%}"]
        for r in runs
        if r["stages"]
    ]
    return {
        "title": "end-to-end latency: report written into a socketpair -> footprint event in asyncio (ms); "
                 "every run as penwalk record runs, capture tee included",
        "columns": [
            "rate",
            "events",
            "Δp50",
            "Δp99",
            "p50",
            "p99",
            "max",
            "control p50",
            "control p99",
            "control max",
            "in stalls",
            "p50 outside",
            "p99 outside",
            "max outside",
            "dropped",
        ],
        "rows": rows,
        "notes": [
            "Δ = per footprint event, its latency minus the control process's wake on the same report "
            "(same writer, same instant: the VM's own floor taken out), p50 and p99 of those; "
            + targets_note(targets),
            f"control: a process woken by the same writer at the same instants, running no penwalk code; "
            f"a stall = a control wake later than {STALL_MS:g} ms; 'in stalls' = events whose interval overlaps "
            f"one; 'outside' = the percentiles of the other events",
            *format_table(
                f"where each report's time goes, p50/p99 ms; reports later than {STALL_MS:g} ms by "
                "first cause (penwalk.benchmarks.latency._stages); gc max pause ms; machine CPU busy "
                "(all tenants) and steal",
                ["rate", *stage_names, "late", *CAUSES, "gc max", "busy", "steal"],
                stage_rows,
            ).splitlines(),
            *format_table(
                "CPU per report on the engine loop thread (us), as penwalk record runs (capture tee on), beside "
                "the bare floor on the same loop in the same run (add_reader whose callback is os.eventfd_read)",
                ["rate", "loop", "batches", "mean", "p50", "wake+drain p50", "feed p50", "floor mean",
                 "source alone mean", "mean / floor"],
                floor_rows,
            ).splitlines(),
            _cpu_note(cpu, "with the capture tee, as penwalk record runs (the headline)"),
            _cpu_note(cpu_no_tee, "without the capture tee (no capture written: for comparison only)"),
            f"idle engine (no reports for {idle['seconds']:.1f} s): {idle['cpu_s'] * 1e3:.1f} ms CPU = "
            f"{idle['core_share']:.2%} of a core; " + targets_note(targets_cpu),
        ],
        "idle": idle,
        "cpu": cpu,
        "cpu_without_tee": cpu_no_tee,
        "cpu_vs_floor": cpu_runs,
        "latency": runs,
        "targets": {**targets, **targets_cpu},
    }


def _cpu_note(cpu: dict[str, Any], route: str) -> str:
    """The note of one ``measure_cpu`` run, ``route`` saying how the source ran."""
    return (
        f"CPU per report at {cpu['rate_hz']:.0f}/s {route} ({cpu['reports']} reports, {cpu['batches']} batches"
        + (f", {cpu['capture_reports']} written to the capture" if cpu["capture_tee"] else "") + "): "
        f"engine loop thread p50 {cpu['loop_us_per_report_p50']:.0f} us (wake and drain "
        f"{cpu['wake_us_per_report_p50']:.0f} us + TakeSession.feed {cpu['feed_us_per_report_p50']:.0f} us, "
        f"p50 each), mean {cpu['loop_us_per_report_mean']:.0f} us; "
        f"whole process (reader thread too) mean {cpu['process_us_per_report_mean']:.0f} us; the same batches "
        f"fed back to back (warm caches) {cpu['warm_feed_us_per_batch']:.0f} us; the control's CPU per wake "
        f"(no penwalk code) {cpu['control_us_per_wake']:.0f} us; in the same run, the loop thread per wake with "
        f"os.eventfd_read itself as the add_reader callback on the reader's eventfd (asyncio's floor: no Python "
        f"of ours) mean {cpu['asyncio_floor_us_per_wake_mean']:.0f} us, and with the live source's consumer into "
        f"an empty sink (wake and drain, no segmenter) p50 {cpu['source_alone_us_per_report_p50']:.0f} us, "
        f"mean {cpu['source_alone_us_per_report_mean']:.0f} us"
    )


def _label(r: dict[str, Any]) -> str:
    untuned = "" if r["frozen_heap"] else " no-gc-freeze"
    if r["window"] and not r["gil_handover"]:
        untuned += " no-gil-handover"
    return f"{r['rate_hz']:.0f}/s" + (" +window" if r["window"] else "") + untuned
