"""A take from start to finish: source -> segmenter -> footprints, capture and exports.

>>> import asyncio, tempfile, os
>>> from penwalk.simulate.intuos import simulate_walk
>>> from penwalk.run.pipeline import TakeConfig, run_take
>>> from penwalk.sources import MemoryReplaySource
>>> walk = simulate_walk(path="straight", steps=4, seed=3)
>>> out = os.path.join(tempfile.mkdtemp(), "walk")
>>> session = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, TakeConfig(output=out)))
>>> len(session.take.footprints)
4
>>> os.path.exists(out + ".footprints.json")
True

``TakeSession`` is the engine's face (the window's session protocol: docs/window.md, "The
session the window reads"); ``run_take`` drives one take and always saves what was recorded,
also after an unplug, an error or Ctrl-C.  A take is at most ``MAX_TAKE_S`` long (live takes
end ``RECORD_END_MARGIN_S`` before it): docs/architecture.md, "The longest take".
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np

from .._dtypes import SAMPLE_DTYPE
from ..errors import CaptureFormatError
from ..segment import Segmenter, SegmenterParams
from ..tablets import TabletSpec
from ..take.editor import TakeEditor
from ..take.edits import Edit, edits_path
from ..take.events import ENGINE_EVENTS, EventDispatcher
from ..take.footprints import Footprint, Take
from ..take.span import MAX_TAKE_S, check_take_span, hours
from ..take.status import LiveStatus
from ..take.stride import StrideChecker
from .engine_loop import EngineLoop, run_engine

if os.environ.get("PENWALK_PUREPYTHON") == "1":  # the pure build, even where the native one is installed
    from .._native import load_source_twin

    load_source_twin(f"{__package__}.livefeed", os.path.join(os.path.dirname(__file__), "livefeed.py"))
from .livefeed import LiveFeed  # noqa: E402  (compiled by the native build: it shadows livefeed.py)
from .record import write_take_files

RECORD_END_MARGIN_S: Final = 60.0
"""A live take ends this much before ``MAX_TAKE_S``: the reports read meanwhile fit under the limit."""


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


class TakeSession(LiveFeed, EventDispatcher):
    """The running take: what the consumer updates and the window reads (``feed``: ``LiveFeed``'s)."""

    event_types = ENGINE_EVENTS

    def __init__(self, spec: TabletSpec, config: TakeConfig, *, device: str = "", live: bool = False) -> None:
        LiveFeed.__init__(self)
        EventDispatcher.__init__(self)
        self.tablet = spec
        self.config = config
        self.device = device or spec.name
        self.live = live
        self.take = Take.new(spec=spec, scale=config.scale, fps=config.fps,
                             params=dataclasses.asdict(config.params))
        self.segmenter: Segmenter | None = None
        self._forwarded: set[str] = set()  # the segmenter's events passed on to this session's handlers (_forward)
        self._forwarding = threading.Lock()
        self.stride = StrideChecker(leg_length_m=config.leg_length_m)
        # Footstep edits made in the window (docs/edits.md), saved with the take as TAKE.edits.json.
        self.editor = TakeEditor(self.take, self.dispatch_event, stem=config.output)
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
        self.t0_ns: int | None = None
        # Past this (seconds since t0) a live take ends by itself and a replay is refused (MAX_TAKE_S).
        self._end_s = MAX_TAKE_S - RECORD_END_MARGIN_S if live else MAX_TAKE_S
        self.end_reason: str | None = None  # why the take ended by itself (its longest duration), for the summary
        self.live_status = LiveStatus()
        self._note = self.live_status.note
        self.on_save: Callable[[], None] | None = None
        self._source: Any = None
        # Bound when the engine runs on a thread of its own beside the window (penwalk.view.beside):
        # controls called from other threads then run on the engine's loop, and the status is
        # a snapshot the engine publishes, so the window never races the consumer.
        self.engine = EngineLoop()
        self._status_snapshot: dict[str, Any] | None = None
        # What ``feed`` asks the live source ``consume`` drains when not told (set by ``consume``).
        self._dropped_of: Callable[[], int] = lambda: self.dropped
        self._t0_of: Callable[[], int | None] = lambda: None

    # -- engine side ------------------------------------------------------------------

    def _ensure_segmenter(self, t0_ns: int | None, t_first: int) -> Segmenter:
        if self.segmenter is None:
            if t0_ns is None:
                t0_ns = self._t0_of()  # a live source's first report, if it knows it
            if t0_ns is None:
                t0_ns = t_first
            self.t0_ns = self._t0 = t0_ns
            self.segmenter = Segmenter(self.take, self.config.params, t0_ns)
            self.segmenter.accept = self._recorded
            for name, handlers in list(self._handlers.items()):  # a copy: the window's thread may add one
                if handlers:
                    self._forward(name)
        return self.segmenter

    def _add(self, name: str, fn: Callable[..., Any]) -> None:
        """Register a handler (``EventDispatcher``'s), and forward the segmenter's events of its name."""
        super()._add(name, fn)
        if self.segmenter is not None:
            self._forward(name)

    def _forward(self, name: str) -> None:
        """From now on, pass the segmenter's ``name`` events on to this session's handlers.

        Only once the session has a handler for them: a take nobody listens to (a headless
        record or replay) then dispatches each of the segmenter's events to no one, with no
        forwarder's call (several events per footprint).  A stride warning's handler needs
        the committed footprints (``_check_stride``).
        """
        name = "on_footprint" if name == "on_stride_warning" else name
        with self._forwarding:  # once, whichever thread adds a handler first (the engine's, the window's)
            if name not in self._forwarded:
                assert self.segmenter is not None
                self._forwarded.add(name)
                self.segmenter.push_handlers(**{name: self._forwarder(name)})

    def _forwarder(self, name: str) -> Callable[..., None]:
        # A handler may be removed meanwhile: a segmenter event then costs a dict lookup here, not a dispatch.
        if name == "on_footprint":
            def forward_footprint(fp: Footprint) -> None:
                if self._handlers.get(name):
                    self.dispatch_event(name, fp)
                self._check_stride(fp)

            return forward_footprint

        def forward(*args: Any) -> None:
            if self._handlers.get(name):
                self.dispatch_event(name, *args)

        return forward

    def _check_stride(self, fp: Footprint) -> None:
        if not self._handlers.get("on_stride_warning"):
            return  # the check only tells its handlers (a headless replay has none): nothing to measure
        result = self.stride.check(self.take, fp)
        if result is not None:
            self.dispatch_event("on_stride_warning", fp, result.stride_m, result.low_m, result.high_m)

    def _before_batch(self, batch: np.ndarray, dropped_total: int, t0_ns: int | None) -> Segmenter:
        """What a batch needs first, now and then: the segmenter (the first batch), drops noted; the segmenter."""
        t_first = int(batch["t_ns"][0])
        seg = self.segmenter or self._ensure_segmenter(t0_ns, t_first)
        if dropped_total > self.dropped:
            seg.note_dropped(dropped_total - self.dropped, t_first)
            self.dropped = dropped_total
        return seg

    def _raise_deferred(self, seg: Segmenter) -> None:
        """Handler errors were deferred so the batch was finished; surface them now."""
        seg.raise_deferred()
        self.raise_deferred()

    def _past_longest_take(self) -> None:
        """A live take ends here (and is saved); a replay's capture is refused (nothing is written).

        A replay's capture was checked up front from its first and last events; this also
        refuses one whose samples run longer than its events say (a browser take's page times).
        """
        if not self.live:
            where = getattr(self._source, "path", None) or "the capture"
            check_take_span(self.now, os.fspath(where), capture=True)
        if self.end_reason is None:
            self.end_reason = (f"the take reached the longest a take may be ({hours(MAX_TAKE_S)} less a "
                               f"minute, docs/architecture.md): recording stopped there and the take is saved")
            self.request_quit()

    def bind_engine_loop(self, loop: asyncio.AbstractEventLoop) -> None:
        """The engine runs on ``loop`` in the calling thread; other threads are the window's."""
        self.engine.bind(loop)

    def _publish_status(self) -> None:
        self._status_snapshot = self._compute_status()
        self._status_published = time.monotonic()

    def reports_per_s(self) -> dict[int, float]:
        """Data reports per second of each pen the segmenter knows, over the last second."""
        return self.live_status.reports_per_s(self.pens)

    def finish(self) -> None:
        """Close open contacts at the end of the take."""
        if self.segmenter is not None:
            t_end = self.t0_ns + int(self.now * 1e9) if self.t0_ns is not None else 0
            self.segmenter.finish(t_end)
            self.segmenter.raise_deferred()
        self.editor.apply_base()  # a replayed take's edits made before (docs/edits.md)
        if self.editor.edits:  # a footstep inserted or retimed while the take ran: its footprints in time order again
            self.editor.sort_take()
        self.take.duration = max(self.now, self.take.duration)  # an inserted footprint may end later

    async def consume(self, source: Any) -> None:
        """Drain ``source`` until it ends or ``request_quit`` is called."""
        self._source = source
        # The ring's drop counter alone: the full stats() dict costs more than a batch of one.
        dropped_of = getattr(source, "dropped", None) or (lambda: int(source.stats().get("dropped", 0)))
        consume_each = getattr(source, "consume_each", None) if self.live else None
        if consume_each is not None:
            # Live: each batch fed from the wake callback itself (no task switch per report),
            # ``feed`` asking the source's drop count, and its t0 for the first batch.
            self._dropped_of = dropped_of
            self._t0_of = lambda: getattr(source, "first_report_ns", None)
            await consume_each(self.feed)
        else:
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
        if self.engine.foreign_thread():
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
        lat = self.live_status.latency_p99_ms()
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
        self.engine.call(self._toggle_recording)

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
        if not self.paused:  # the usual case: asked at every footprint
            return True
        return not any(a is not None and a <= fp.start and (b is None or fp.start < b) for a, b in self.paused)

    def toggle_full_frame(self) -> None:
        """Switch full-frame sample keeping on or off (F)."""
        self.engine.call(self._toggle_full_frame)

    def _toggle_full_frame(self) -> None:
        self.full_frame = not self.full_frame

    def swap_feet(self) -> None:
        """Swap the left/right binding of the pens (S)."""
        if self.segmenter is not None:
            self.engine.call(self.segmenter.swap_feet)

    def undo(self) -> Footprint | None:
        """Remove the last footprint (backspace); an edit's goes by a ``delete`` edit (docs/edits.md)."""
        return self.engine.call(self._undo)

    def _undo(self) -> Footprint | None:
        held = self.segmenter is not None and self.segmenter.holding  # a step walked after it: undone first
        edit = None if held else self.editor.backspace()
        if edit is not None:
            last = self.take.footprints[-1]
            return last if self._edit(edit) is None else None
        if self.segmenter is None:
            return self._undo_without_segmenter()
        return self.segmenter.undo()

    def _undo_without_segmenter(self) -> Footprint | None:
        """Undo before any sample made a segmenter: the take's own change, told as the segmenter tells its."""
        fp = self.take.remove_last()
        if fp is not None:
            self.dispatch_event("on_footprint_changed", fp, "removed")
        return fp

    def edit(self, edit: Edit) -> str | None:
        """Apply a footstep edit (the window's controls); returns why it was not applied, or None."""
        return self.engine.call(self._edit, edit)

    def _edit(self, edit: Edit) -> str | None:
        stem, editor = self.config.output, self.editor
        if editor.waiting:
            return (f"{editor.base} applies when the replay ends: edit then (--keep-window keeps the window open)")
        force = getattr(getattr(self, "output_plan", None), "force", True)  # no plan: a library caller's take
        if not editor.changed and stem is not None and edits_path(stem).exists() and not force:
            return f"{edits_path(stem)} exists (edits made before); it is replaced only with --force"
        return editor.apply(edit)

    def undo_edit(self) -> bool:
        """Take the last footstep edit back (Ctrl+Z); False when there is none."""
        return bool(self.engine.call(self.editor.undo))

    def redo_edit(self) -> bool:
        """Apply the last undone footstep edit again (Ctrl+Shift+Z, Ctrl+Y); False when there is none."""
        return bool(self.engine.call(self.editor.redo))

    def save(self) -> list[Path]:
        """Write the footprints JSON (and samples in full-frame mode) now (Ctrl+S)."""
        return self.engine.call(write_take_files, self)

    def request_quit(self) -> None:
        """End the take (Esc): the producer stops, what it published is consumed, files are saved."""
        self.quit_requested = True
        if self._source is not None:
            self.engine.call(self._source.request_stop)

    @property
    def has_samples(self) -> bool:
        """Whether full-frame mode kept any samples in this take."""
        return bool(self._frames)

    def samples(self) -> np.ndarray:
        """Every sample kept in full-frame mode, in order."""
        out = np.zeros(sum(len(f) for f in self._frames), SAMPLE_DTYPE)
        if self._frames:
            # Into a SAMPLE_DTYPE array: a plain concatenate would pack the records (no padding).
            np.concatenate(self._frames, out=out)
        return out


async def run_take(source: Any, spec: TabletSpec, config: TakeConfig, *, device: str = "", live: bool = False,
                   session: TakeSession | None = None, window: Any = None, save: bool = True) -> TakeSession:
    """Run one take to its end and save it, whatever happens.

    Args:
        source: a ``penwalk.sources`` source (entered and closed here).
        spec: the tablet the reports come from.
        config: outputs and parameters.
        device: name for the status line.
        live: the source is a real-time device (latency and drops are measured).
        session: an existing session to drive (the window may already hold it).
        window: an optional object with ``async run(stop_event)`` stepped alongside.
        save: write the take's files at the end (``write_take_files``); the CLI passes
            False and writes them with its exports, all or none, on its own thread.

    Returns:
        The finished session (its ``take`` holds the footprints).
    """
    session = session or TakeSession(spec, config, device=device, live=live)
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
        if save and not input_error and (config.output is not None or config.footprints is not None):
            write_take_files(session)
        stop.set()
        if window_task is not None:
            with contextlib.suppress(asyncio.CancelledError):
                await window_task
    return session


def segment_capture(path: str | os.PathLike[str], params: SegmenterParams | None = None, *,
                    scale: float = 25.0, fps: float = 30.0, tablet: str | None = None,
                    device_index: int | None = None, on_truncated: Callable[[int], None] | None = None,
                    note: Callable[[str], None] | None = None, description: str | None = None) -> Take:
    """Segment a capture file flat out, with no window and no outputs; returns its take.

    ``replay_capture`` with default settings (see there).
    """
    # Without parameters, the CLI's defaults: feet by serial for two pens, alternating for one pen or fingers.
    config = TakeConfig(scale=scale, fps=fps, params=params or SegmenterParams(feet="auto"))
    session = replay_capture(path, config, tablet=tablet, device_index=device_index, on_truncated=on_truncated,
                             note=note, description=description)
    return session.take


def replay_capture(path: str | os.PathLike[str], config: TakeConfig, *, tablet: str | None = None,
                   device_index: int | None = None, on_truncated: Callable[[int], None] | None = None,
                   note: Callable[[str], None] | None = None, description: str | None = None) -> TakeSession:
    """Replay a capture of any format flat out through a take; the one way every caller re-segments one.

    ``penwalk export`` and full-frame exports of a capture go through here (``penwalk
    replay`` opens it the same way, ``penwalk.sources.open_capture``): the capture's
    format is told by its content, its tablet by its device (``tablet`` forces a model,
    ``device_index`` chooses the device of a multi-device capture), and the spans
    ``penwalk record`` marked as paused are honoured, so every route gives the same
    footprints.  ``config.paused`` is replaced by the capture's spans.  A last line cut
    off without its newline (a take that ended mid-write, e.g. on a full disk) is dropped
    and the rest replayed; ``on_truncated(reports)`` is then told how many reports were
    recovered.  Nothing is written unless ``config`` names outputs.
    """
    from ..sources import open_capture

    capture = open_capture(path, tablet=tablet, device_index=device_index, note=note, description=description)
    params = dataclasses.replace(config.params, feet=capture.feet_for(config.params.feet))
    config = dataclasses.replace(config, paused=capture.paused, params=params)
    source = capture.source(speed="max")
    session = TakeSession(capture.spec, config)
    bind = getattr(source, "bind_session", None)  # a browser take's page actions (undo, swap, pause)
    if bind is not None:
        bind(session)
    session = run_engine(run_take(source, capture.spec, config, session=session))
    if getattr(source, "truncated_tail", False) and on_truncated is not None:
        on_truncated(source.reports)
    session.take.source = {"capture": os.fspath(path)}
    return session
