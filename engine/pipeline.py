"""A take from start to finish: source -> segmenter -> footprints, capture and exports.

>>> import asyncio, tempfile, os
>>> from penwalk.simulate import simulate_walk
>>> from penwalk.pipeline import TakeConfig, run_take
>>> from penwalk.sources import MemoryReplaySource
>>> walk = simulate_walk(path="straight", steps=4, seed=3)
>>> out = os.path.join(tempfile.mkdtemp(), "walk")
>>> session = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, TakeConfig(output=out)))
>>> len(session.take.footprints)
4
>>> os.path.exists(out + ".footprints.json")
True

``TakeSession`` is the engine's face: it consumes a source's batches, feeds the
segmenter, checks strides, keeps the live status the window draws (it implements the
window's session protocol: ``tablet``, ``take``, ``pens``, ``status``, ``now`` and the
control methods the keys call) and re-dispatches every engine event to its own
subscribers.  ``run_take`` drives one take and always saves what was recorded, also
after an unplug, an error or Ctrl-C (SPEC section 10: nothing recorded is lost).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import gc
import os
import shutil
import sys
import threading
import time
from collections import deque
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from ._dtypes import Kind
from .errors import CaptureFormatError
from .events import ENGINE_EVENTS, EventDispatcher
from .footprints import Footprint, Take, save_take
from .segment import Segmenter, SegmenterParams
from .stride import StrideChecker
from .tablets import TabletSpec

RATE_WINDOW_S = 1.0  # reports/s per pen are counted over the last second
STATUS_PERIOD_S = 0.1  # the engine publishes the window's status this often (engine on its own thread)
CONTROL_TIMEOUT_S = 5.0  # a key's control waits at most this long for the engine's loop
SWITCH_INTERVAL_S = 0.0005  # with the window beside the engine: hand the GIL over within 0.5 ms
_RATE_WINDOW_NS = int(RATE_WINDOW_S * 1e9)
_DATA_KIND = np.zeros(256, bool)  # records that count as a pen's reports: data, not enter/exit
_DATA_KIND[int(Kind.PEN):] = True


@dataclass
class TakeConfig:
    """Everything a take needs besides its source and tablet.

    Attributes:
        output: path stem of the take (``TAKE`` -> ``TAKE.hid``, ``TAKE.footprints.json``); None keeps it in memory.
        footprints: explicit footprints JSON path (default ``<output>.footprints.json``).
        scale: floor-plan scale (1 tablet mm = scale world mm).
        fps: frame rate recorded in the take for the exporters.
        params: segmentation parameters.
        leg_length_m: character leg length for stride feedback.
        full_frame: keep every decoded sample (``TAKE.samples.npz``).
        capture_copy_from: for replays, the input capture copied to ``TAKE<capture_suffix>``.
        capture_suffix: the take's capture file (``.hid``; ``.evemu`` for an evdev take).
        paused: spans ``[start, end]`` (seconds since t0) when recording was paused, known up
            front (a replay reads them from the capture's ``# penwalk: paused at`` lines).
    """

    output: str | os.PathLike[str] | None = None
    footprints: str | os.PathLike[str] | None = None
    scale: float = 25.0
    fps: float = 30.0
    params: SegmenterParams = field(default_factory=SegmenterParams)
    leg_length_m: float = 0.9
    full_frame: bool = False
    capture_copy_from: str | os.PathLike[str] | None = None
    capture_suffix: str = ".hid"
    paused: list[list[float | None]] = field(default_factory=list)

    def path(self, suffix: str) -> Path | None:
        """``<output><suffix>`` or None without an output."""
        return None if self.output is None else Path(f"{os.fspath(self.output)}{suffix}")

    @property
    def footprints_path(self) -> Path | None:
        """Where the footprints JSON goes."""
        return Path(self.footprints) if self.footprints is not None else self.path(".footprints.json")


class TakeSession(EventDispatcher):
    """The running take: what the consumer updates and the window reads."""

    event_types = ENGINE_EVENTS

    def __init__(self, spec: TabletSpec, config: TakeConfig, *, device: str = "", live: bool = False) -> None:
        super().__init__()
        self.tablet = spec
        self.config = config
        self.device = device or spec.name
        self.live = live
        self.take = Take.new(spec=spec, scale=config.scale, fps=config.fps,
                             params=dataclasses.asdict(config.params))
        self.segmenter: Segmenter | None = None
        self.stride = StrideChecker(leg_length_m=config.leg_length_m)
        self.recording = True
        # [start, end] seconds since t0 (end None while paused); a replay starts with the capture's.
        self.paused: list[list[float | None]] = [list(span) for span in config.paused]
        if self.paused:
            self.take.source["paused"] = [list(span) for span in self.paused]
        # Told (paused, t) on each toggle: a recorder marks it in the capture, so replays agree.
        self.on_pause_change: Callable[[bool, float], None] | None = None
        self.full_frame = config.full_frame
        self.quit_requested = False
        self.lost: str | None = None
        self.samples_seen = 0
        self.t0_ns: int | None = None
        self.now = 0.0
        self.dropped = 0
        self._frames: list[np.ndarray] = []
        # Reports/s per pen: the batches fed since the status last asked, as (last stamp,
        # batch), are counted when it asks (per frame), not per batch; what is older than
        # RATE_WINDOW_S is let go as it comes.  Then per pen the stamps of its last second.
        self._recent: deque[tuple[int, np.ndarray]] = deque()
        self._rates: dict[int, np.ndarray] = {}
        self._rate_t_ns: int | None = None  # the newest stamp fed
        self._latency_ms: deque[float] = deque(maxlen=2000)
        self.on_save: Callable[[], None] | None = None
        self._source: Any = None
        # Set when the engine runs on a thread of its own beside the window (run_beside_window):
        # controls called from other threads then run on the engine's loop, and the status is
        # a snapshot the engine publishes, so the window never races the consumer.
        self._engine_loop: asyncio.AbstractEventLoop | None = None
        self._engine_thread: int | None = None
        self._status_snapshot: dict[str, Any] | None = None
        self._status_published = 0.0

    # -- engine side ------------------------------------------------------------------

    def _ensure_segmenter(self, t0_ns: int) -> Segmenter:
        if self.segmenter is None:
            self.t0_ns = t0_ns
            self.segmenter = Segmenter(self.take, self.config.params, t0_ns)
            self.segmenter.accept = self._recorded
            forward = {name: self._forwarder(name) for name in ENGINE_EVENTS}
            self.segmenter.push_handlers(**forward)
        return self.segmenter

    def _forwarder(self, name: str) -> Callable[..., None]:
        def forward(*args: Any) -> None:
            self.dispatch_event(name, *args)
            if name == "on_footprint":
                self._check_stride(args[0])

        return forward

    def _check_stride(self, fp: Footprint) -> None:
        result = self.stride.check(self.take, fp)
        if result is not None:
            self.dispatch_event("on_stride_warning", fp, result.stride_m, result.low_m, result.high_m)

    def feed(self, batch: np.ndarray, *, dropped_total: int = 0, t0_ns: int | None = None) -> None:
        """Consume one batch of samples (called by ``consume`` for each batch).

        Args:
            batch: ``SAMPLE_DTYPE`` records in order.
            dropped_total: the source's drop count so far (new drops close open footprints).
            t0_ns: the take's t0 (the first report's time) if the source knows it; else the
                first sample's time.
        """
        if not len(batch):
            return
        t = batch["t_ns"]
        t_first, t_last = int(t[0]), int(t[-1])
        seg = self.segmenter or self._ensure_segmenter(t_first if t0_ns is None else t0_ns)
        if dropped_total > self.dropped:
            seg.note_dropped(dropped_total - self.dropped, t_first)
            self.dropped = dropped_total
        seg.feed(batch)
        self.samples_seen += len(batch)
        self.now = (t_last - (self.t0_ns or 0)) / 1e9
        if self.live:
            self._latency_ms.append((time.monotonic_ns() - t_last) / 1e6)
        if self.full_frame:
            self._frames.append(batch)
        recent = self._recent
        recent.append((t_last, batch))
        self._rate_t_ns = t_last
        while recent[0][0] <= t_last - _RATE_WINDOW_NS:  # the newest batch always stays
            recent.popleft()
        if self._engine_thread is not None and time.monotonic() - self._status_published >= STATUS_PERIOD_S:
            self._publish_status()
        # Handler errors were deferred so the batch was finished; surface them now.
        seg.raise_deferred()
        self.raise_deferred()

    def bind_engine_loop(self, loop: asyncio.AbstractEventLoop) -> None:
        """The engine runs on ``loop`` in the calling thread; other threads are the window's."""
        self._engine_loop = loop
        self._engine_thread = threading.get_ident()

    def _foreign_thread(self) -> bool:
        return self._engine_thread is not None and threading.get_ident() != self._engine_thread

    def _on_engine(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Run a control on the engine's loop (waiting for it) when called from another thread."""
        loop = self._engine_loop
        if not self._foreign_thread() or loop is None or loop.is_closed() or not loop.is_running():
            return fn(*args)

        async def call() -> Any:
            return fn(*args)

        try:
            return asyncio.run_coroutine_threadsafe(call(), loop).result(timeout=CONTROL_TIMEOUT_S)
        except RuntimeError:  # the loop closed meanwhile: the take is over, run it here
            return fn(*args)

    def _publish_status(self) -> None:
        self._status_snapshot = self._compute_status()
        self._status_published = time.monotonic()

    def reports_per_s(self) -> dict[int, float]:
        """Data reports per second of each pen the segmenter knows, over the last RATE_WINDOW_S.

        Counted over the samples of the last second up to the newest one (enter/exit
        records do not count); a known pen with none has rate 0.
        """
        if self._rate_t_ns is None:
            return {}
        horizon = self._rate_t_ns - _RATE_WINDOW_NS
        if self._recent:
            batches = [b for _, b in self._recent]
            self._recent.clear()
            t = np.concatenate([b["t_ns"] for b in batches])
            mine = _DATA_KIND[np.concatenate([b["kind"] for b in batches])]
            serials = np.concatenate([b["serial"] for b in batches])[mine]
            t = t[mine]
            for serial in np.unique(serials).tolist():
                old = self._rates.get(serial)
                new = t[serials == serial]
                self._rates[serial] = new if old is None else np.concatenate((old, new))
        rates = dict.fromkeys(self.pens, 0.0)
        for serial, stamps in self._rates.items():
            stamps = self._rates[serial] = stamps[np.searchsorted(stamps, horizon, side="right"):]
            rates[serial] = len(stamps) / RATE_WINDOW_S
        return rates

    def finish(self) -> None:
        """Close open contacts at the end of the take."""
        if self.segmenter is not None:
            t_end = self.t0_ns + int(self.now * 1e9) if self.t0_ns is not None else 0
            self.segmenter.finish(t_end)
            self.segmenter.raise_deferred()
        self.take.duration = self.now

    async def consume(self, source: Any) -> None:
        """Drain ``source`` until it ends or ``request_quit`` is called."""
        self._source = source
        # The ring's drop counter alone: the full stats() dict costs more than a batch of one.
        dropped_of = getattr(source, "dropped", None) or (lambda: int(source.stats().get("dropped", 0)))
        async for batch in source:
            dropped = dropped_of() if self.live else 0
            self.feed(batch, dropped_total=dropped, t0_ns=getattr(source, "first_report_ns", None))
        if getattr(source, "lost", None):
            self.lost = source.lost
            self.dispatch_event("on_disconnect", source.lost)
            self.raise_deferred()
        error = getattr(source, "error", None)
        if error is not None:
            raise error

    # -- window-facing state ------------------------------------------------------------

    @property
    def pens(self) -> dict[int, Any]:
        """Live pen states by serial (the segmenter's ``PenState`` objects).

        A copy of the mapping, so a pen appearing meanwhile cannot disturb a reader on
        another thread.
        """
        return dict(self.segmenter.pens) if self.segmenter is not None else {}

    @property
    def status(self) -> dict[str, Any]:
        """Status line facts: device, reports/s per pen, drops, latency, recording, full-frame.

        From the window's thread (engine on its own thread) this is the snapshot the engine
        published last (every STATUS_PERIOD_S), with the control flags as they are now.
        """
        if self._foreign_thread():
            snap = dict(self._status_snapshot or {"device": self.device, "reports_per_s": {}, "dropped": 0,
                                                  "latency_p99_ms": None, "footprints": 0, "lost": None})
            snap.update(recording=self.recording, full_frame=self.full_frame, lost=self.lost)
            return snap
        return self._compute_status()

    def _compute_status(self) -> dict[str, Any]:
        rates = {}
        for serial, rate in self.reports_per_s().items():
            pen = self.pens.get(serial)
            label = getattr(pen, "foot", None) or f"{serial:#x}"
            rates[label] = rate
        lat = _p99(self._latency_ms) if self._latency_ms else None
        return {
            "device": self.device,
            "reports_per_s": rates,
            "dropped": self.dropped,
            "latency_p99_ms": lat,
            "recording": self.recording,
            "full_frame": self.full_frame,
            "footprints": len(self.take.footprints),
            "lost": self.lost,
        }

    # -- controls (keys) ----------------------------------------------------------------

    def toggle_recording(self) -> None:
        """Pause or resume recording (space).

        While paused the pens are still shown live and the raw capture still receives
        every report (nothing is ever lost), but footprints that touch down during the
        pause are not committed.  The paused spans (seconds since t0) are kept in the
        take (``source["paused"]``) so a re-segmentation of the capture can honour them.
        """
        self._on_engine(self._toggle_recording)

    def _toggle_recording(self) -> None:
        self.recording = not self.recording
        if not self.recording:
            self.paused.append([self.now, None])
        elif self.paused and self.paused[-1][1] is None:
            self.paused[-1][1] = self.now
        self.take.source["paused"] = [list(span) for span in self.paused]
        if self.on_pause_change is not None:
            self.on_pause_change(not self.recording, self.now)

    def _recorded(self, fp: Footprint) -> bool:
        """Whether a footprint touched down while recording (not in a paused span)."""
        return not any(a <= fp.start and (b is None or fp.start < b) for a, b in self.paused)

    def toggle_full_frame(self) -> None:
        """Switch full-frame sample keeping on or off (F)."""
        self._on_engine(self._toggle_full_frame)

    def _toggle_full_frame(self) -> None:
        self.full_frame = not self.full_frame

    def swap_feet(self) -> None:
        """Swap the left/right binding of the pens (S)."""
        if self.segmenter is not None:
            self._on_engine(self.segmenter.swap_feet)

    def undo(self) -> Footprint | None:
        """Remove the last footprint (backspace)."""
        if self.segmenter is None:
            return self._on_engine(self.take.remove_last)
        return self._on_engine(self.segmenter.undo)

    def save(self) -> list[Path]:
        """Write the footprints JSON (and samples in full-frame mode) now (Ctrl+S)."""
        return self._on_engine(write_take_files, self)

    def request_quit(self) -> None:
        """End the take (Esc): the producer stops, what it published is consumed, files are saved."""
        self.quit_requested = True
        if self._source is not None:
            self._on_engine(self._source.request_stop)

    @property
    def has_samples(self) -> bool:
        """Whether full-frame mode kept any samples in this take."""
        return bool(self._frames)

    def samples(self) -> np.ndarray:
        """Every sample kept in full-frame mode, in order."""
        from ._dtypes import SAMPLE_DTYPE

        out = np.zeros(sum(len(f) for f in self._frames), SAMPLE_DTYPE)
        if self._frames:
            # Into a SAMPLE_DTYPE array: a plain concatenate would pack the records (no padding).
            np.concatenate(self._frames, out=out)
        return out


def _p99(values: deque[float]) -> float:
    """99th percentile, linear between the closest ranks (np.percentile's default).

    By a partial sort: np.percentile costs 0.1 ms, too much for every frame.
    """
    a = np.fromiter(values, np.float64, len(values))
    pos = 0.99 * (len(a) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(a) - 1)
    a.partition((lo, hi))
    return float(a[lo] + (a[hi] - a[lo]) * (pos - lo))


def write_take_files(session: TakeSession) -> list[Path]:
    """Save what the take has so far; returns the paths written (all atomic)."""
    written: list[Path] = []
    cfg = session.config
    fp_path = cfg.footprints_path
    if fp_path is not None:
        save_take(session.take, fp_path)
        written.append(fp_path)
    hid = cfg.path(cfg.capture_suffix)
    if hid is not None and cfg.capture_copy_from is not None:
        src = Path(cfg.capture_copy_from)
        if src.resolve() != hid.resolve():
            tmp = hid.with_name(f".{hid.name}.tmp")
            shutil.copyfile(src, tmp)
            os.replace(tmp, hid)
        written.append(hid)
    if session.full_frame or session.has_samples:
        npz = cfg.path(".samples.npz")
        if npz is not None:
            from .fullframe_samples import save_samples

            save_samples(npz, session.samples(), t0_ns=session.t0_ns or 0, tablet=session.tablet.to_json())
            written.append(npz)
    if session.on_save is not None:
        session.on_save()
    return written


async def run_take(source: Any, spec: TabletSpec, config: TakeConfig, *, device: str = "", live: bool = False,
                   session: TakeSession | None = None, window: Any = None) -> TakeSession:
    """Run one take to its end and save it, whatever happens.

    Args:
        source: a ``penwalk.sources`` source (entered and closed here).
        spec: the tablet the reports come from.
        config: outputs and parameters.
        device: name for the status line.
        live: the source is a real-time device (latency and drops are measured).
        session: an existing session to drive (the window may already hold it).
        window: an optional object with ``async run(stop_event)`` stepped alongside.

    Returns:
        The finished session (its ``take`` holds the footprints).
    """
    session = session or TakeSession(spec, config, device=device, live=live)
    if session.live:
        # A full collection walks every tracked object (pyglet, NumPy, the window: 10-20 ms
        # here), in the middle of the take; frozen, what exists now is never walked again.
        gc.collect()
        gc.freeze()
    stop = asyncio.Event()
    window_task = asyncio.create_task(window.run(stop)) if window is not None else None
    input_error = False
    try:
        async with source:
            await session.consume(source)
    except CaptureFormatError:
        # The input capture is damaged: nothing was recorded, so write nothing (no half outputs).
        input_error = True
        raise
    finally:
        session.finish()
        if not input_error and (config.output is not None or config.footprints is not None):
            write_take_files(session)
        stop.set()
        if window_task is not None:
            with contextlib.suppress(asyncio.CancelledError):
                await window_task
        if session.live:
            gc.unfreeze()
    return session


T = TypeVar("T")


def run_beside_window(engine: Callable[[Callable[[TakeSession], None]], Awaitable[T]],
                      make_window: Callable[[TakeSession], Any], *, fps: float = 60.0,
                      before_close: Callable[[Any], None] | None = None) -> T:
    """Run the engine on a thread of its own (its own asyncio loop) and the window on this one.

    SPEC section 7: rendering never slows the engine.  On one loop every frame (a few
    milliseconds of drawing, more under software GL) holds up the reports that arrive
    meanwhile; here the consumer and segmenter run on the engine thread while this
    (main) thread draws: GL calls release the GIL, and the switch interval is lowered
    so the engine gets it back within SWITCH_INTERVAL_S of the window's Python work.
    The window reads the latest state (pens, footprint events queued by its handlers,
    the status snapshot); its keys' controls run on the engine's loop.

    Args:
        engine: ``engine(announce)`` is the engine's coroutine; it calls
            ``announce(session)`` once its session exists (the window is then created).
        make_window: builds the window for the session (on this thread).
        fps: the window's frame rate.
        before_close: passed to ``run_window`` (e.g. a final screenshot).

    Returns:
        What the engine's coroutine returned.  Its exception, if any, is raised here;
        Ctrl-C here ends the take (its files are saved) and is raised after it.
    """
    from .view.window import run_window

    announced = threading.Event()
    ended = threading.Event()
    holder: dict[str, Any] = {}
    ui: dict[str, Any] = {}

    def announce(session: TakeSession) -> None:
        session.bind_engine_loop(asyncio.get_running_loop())
        holder["session"] = session
        announced.set()

    def stop_window() -> None:
        ended.set()
        loop = ui.get("loop")
        if loop is not None:
            with contextlib.suppress(RuntimeError):  # the window's loop already closed
                loop.call_soon_threadsafe(ui["stop"].set)

    def run_engine() -> None:
        try:
            holder["result"] = asyncio.run(engine(announce))
        except BaseException as exc:  # noqa: BLE001 - re-raised on the calling thread
            holder["error"] = exc
        finally:
            announced.set()
            stop_window()

    thread = threading.Thread(target=run_engine, name="penwalk-engine", daemon=True)
    thread.start()
    announced.wait()
    session = holder.get("session")

    async def run_ui() -> None:
        ui["stop"] = asyncio.Event()
        ui["loop"] = asyncio.get_running_loop()
        if ended.is_set():  # the engine was done before this loop existed
            ui["stop"].set()
        await run_window(make_window(session), ui["stop"], fps=fps, before_close=before_close)
        if not ended.is_set():  # the user closed the window: end the take as well
            session.request_quit()

    interval = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        if session is not None:
            asyncio.run(run_ui())
    except KeyboardInterrupt:
        if session is not None:
            session.request_quit()
        thread.join()
        raise
    finally:
        sys.setswitchinterval(interval)
        thread.join()
    if "error" in holder:
        raise holder["error"]
    return holder["result"]


def run_take_beside_window(source: Any, spec: TabletSpec, config: TakeConfig, *, session: TakeSession,
                           make_window: Callable[[TakeSession], Any], **kwargs: Any) -> TakeSession:
    """``run_take`` on an engine thread with the window on this thread (``run_beside_window``)."""

    async def engine(announce: Callable[[TakeSession], None]) -> TakeSession:
        announce(session)
        return await run_take(source, spec, config, session=session)

    return run_beside_window(engine, make_window, **kwargs)


def segment_capture(path: str | os.PathLike[str], params: SegmenterParams | None = None, *,
                    scale: float = 25.0, fps: float = 30.0) -> Take:
    """Segment a capture file flat out, with no window and no outputs; returns its take."""
    from .sources.formats import capture_format

    fmt = capture_format(path)  # evemu or hid-recorder, told by content
    spec = fmt.spec(path)
    cfg = TakeConfig(scale=scale, fps=fps, params=params or SegmenterParams(), paused=fmt.pause_spans(path))
    session = asyncio.run(run_take(fmt.source(path, speed="max"), spec, cfg))
    session.take.source = {"capture": os.fspath(path)}
    return session.take
