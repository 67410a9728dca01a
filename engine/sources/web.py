"""The browser as an input: Pointer Events from the page, as samples, through the same consumer.

>>> import asyncio
>>> from penwalk.sources.web import WebSource, virtual_tablet
>>> def frame(t, kind, p):                  # one animation frame's message: one touch event
...     return {"type": "pointers", "t": t, "ev": [[kind, 7, "touch", t, 0.5, 0.5, p, 0, 0]]}
>>> async def take():
...     async with WebSource(virtual_tablet()) as source:
...         source.connect(5_000_000_000, {"ua": "doctest"})
...         source.message(frame(1000.0, "down", 0.5), 5_001_000_000)
...         source.message(frame(1100.0, "up", 0.0), 5_101_000_000)
...         source.request_stop()
...         return [r for batch in [b async for b in source] for r in batch[["kind", "x", "pressure"]].tolist()]
>>> asyncio.run(take())                     # ENTER, down at full pressure, up, EXIT
[(1, 15240, 0), (3, 15240, 1023), (3, 15240, 0), (2, 15240, 0)]

``PointerDecoder``, ``WebSource`` (a live take) and ``PointerLogReplaySource`` (its pointer
log); the rules: docs/web.md, "Geometry and units", "Contacts, pressure, tilt, feet", "Time".
"""

from __future__ import annotations

import asyncio
import dataclasses
import os
import time
from collections import deque
from collections.abc import AsyncIterator, Callable, Iterator
from typing import Any, Final

import numpy as np

from .._dtypes import SAMPLE_DTYPE, Kind, ToolClass
from ..tablets import DEFAULT_TABLET_MODEL, TabletSpec, tablet_by_model
from ..take.edits import Edit
from ..take.events import index_change
from ..web.clock import ClockOffset, PageClock
from .base import RingSource

NS_PER_MS: Final = 1_000_000
MIN_STEP_NS: Final = 1_000  # a tool's records are at least 1 us apart (a capture's resolution)
TILT_MIN, TILT_MAX = -64, 63  # the Intuos range of the records' tilt fields (ext/sample.h)
PLACEHOLDER_PRESSURES: Final = (0.0, 0.5)  # W3C: 0.5 while down, 0 otherwise, without a sensor
_REPLAYED_ACTIONS: Final = {"pause": "paused", "resume": "recording"}  # log line -> state to set
TOOL_IDS: Final = {"touch": 0x001, "mouse": 0x002, "pen": 0x003}
"""Tool ids of the records by pointer type (informative only; the tool class is PEN for all)."""


def virtual_tablet(spec: TabletSpec | None = None) -> TabletSpec:
    """The tablet a browser take's positions are in: the default tablet's area, no device.

    The model stays the default tablet's, so a take's tablet is one penwalk knows
    (the window and the exporters look it up); the name says it is the page.
    """
    base = spec or tablet_by_model(DEFAULT_TABLET_MODEL)
    return dataclasses.replace(base, name=f"web page (virtual {base.model} area)", dual_track=False,
                               source="penwalk.sources.web: the floor plan in a browser")


@dataclasses.dataclass
class _Pointer:
    serial: int
    kind: str  # pointer type
    down: bool = False
    real_pressure: bool = False
    last: tuple[int, int, int, int, int] = (0, 0, 0, 0, 0)  # t_ns, x, y, tilt_x, tilt_y
    t_last: int = -(1 << 62)  # time of its latest position record


class PointerDecoder:
    """Validated page messages -> ``SAMPLE_DTYPE`` records (the rules are in the module docstring).

    Args:
        spec: the virtual tablet.
        clock: the page-clock mapping (a new ``ClockOffset`` by default).
    """

    def __init__(self, spec: TabletSpec, clock: ClockOffset | None = None) -> None:
        self.spec = spec
        self.clock = clock or ClockOffset()
        self.pressure_max = spec.pressure_max
        self._pointers: dict[tuple[str, int], _Pointer] = {}
        self._next_serial = 1
        self._rows: list[tuple[Any, ...]] = []
        self._t_last = -(1 << 62)
        self.events = 0

    @property
    def pointers_down(self) -> int:
        """Pointers currently in contact."""
        return sum(p.down for p in self._pointers.values())

    def _row(self, t: int, p: _Pointer, kind: Kind, x: int, y: int, pressure: int, tx: int, ty: int) -> None:
        # A tool's position records are strictly later than its previous one (by the 1 us of a
        # capture's resolution if need be: two coalesced samples, or a contact's last record and
        # its lift, may carry one time), and the stream never goes back in time.
        if kind == Kind.PEN and t <= p.t_last:
            t = p.t_last + MIN_STEP_NS
        t = max(t, self._t_last)
        if kind == Kind.PEN:
            p.t_last = t
        self._t_last = t
        # SAMPLE_DTYPE field order: t_ns serial tool_id x y pressure tilt_x tilt_y wheel rotation
        # buttons channel kind tool_class distance proximity flags
        self._rows.append((t, p.serial, TOOL_IDS[p.kind], x, y, pressure, tx, ty, 0, 0, 0, 0, int(kind),
                           int(ToolClass.PEN), 0, 0 if kind == Kind.EXIT else 1, 1 if pressure else 0))

    def _records(self) -> np.ndarray:
        rows, self._rows = self._rows, []
        out = np.zeros(len(rows), SAMPLE_DTYPE)  # zeroed: the reserved bytes too (ext/sample.h)
        if rows:
            out[:] = rows
        return out

    def connect(self) -> None:
        """A new connection: its page's clock is estimated afresh (``ClockOffset.restart``)."""
        self.clock.restart()

    def observe(self, msg: dict[str, Any], arrival_ns: int) -> None:
        """A message's send time, for the clock offset."""
        self.clock.observe(round(msg["t"] * NS_PER_MS), arrival_ns)

    def decode(self, msg: dict[str, Any], arrival_ns: int) -> np.ndarray:
        """The records of one validated message (none for other types than ``pointers``)."""
        self.observe(msg, arrival_ns)
        if msg["type"] != "pointers":
            return np.zeros(0, SAMPLE_DTYPE)
        sx, sy = self.spec.x_max, self.spec.y_max
        for kind, pid, ptype, t_ms, fx, fy, pressure, tilt_x, tilt_y in sorted(msg["ev"], key=lambda e: e[3]):
            self.events += 1
            t = self.clock.to_engine(round(t_ms * NS_PER_MS))
            x = min(max(round(fx * sx), 0), sx)  # a finger beyond the plan is at its edge
            y = min(max(round(fy * sy), 0), sy)
            tx = min(max(round(tilt_x), TILT_MIN), TILT_MAX)
            ty = min(max(round(tilt_y), TILT_MIN), TILT_MAX)
            key = (ptype, pid)
            p = self._pointers.get(key)
            if ptype == "pen":
                self._pen(kind, key, p, t, x, y, pressure, tx, ty)
            else:
                self._touch(kind, key, p, t, x, y)
        return self._records()

    def _new(self, key: tuple[str, int], t: int, x: int, y: int, tx: int, ty: int) -> _Pointer:
        p = _Pointer(self._next_serial, key[0])
        self._next_serial += 1
        self._pointers[key] = p
        self._row(t, p, Kind.ENTER, x, y, 0, tx, ty)
        return p

    def _lift(self, key: tuple[str, int], p: _Pointer, t: int, x: int, y: int, tx: int, ty: int) -> None:
        if p.down:
            self._row(t, p, Kind.PEN, x, y, 0, tx, ty)
        self._row(t, p, Kind.EXIT, x, y, 0, tx, ty)
        del self._pointers[key]

    def _touch(self, kind: str, key: tuple[str, int], p: _Pointer | None, t: int, x: int, y: int) -> None:
        full = self.pressure_max
        if kind == "down":
            if p is not None:  # a down without the up before it (lost): close that contact first
                self._lift(key, p, t, *p.last[1:3], 0, 0)
            p = self._new(key, t, x, y, 0, 0)
            p.down = True
            self._row(t, p, Kind.PEN, x, y, full, 0, 0)
        elif p is None:
            return  # a mouse hovering, or a move of a touch we never saw go down: not a contact
        elif kind == "move":
            self._row(t, p, Kind.PEN, x, y, full, 0, 0)
        else:  # up, cancel, leave: lifted now (the contact lasts until this record: segmentation.md section 3)
            self._lift(key, p, t, x, y, 0, 0)
            return
        p.last = (t, x, y, 0, 0)

    def _pen(self, kind: str, key: tuple[str, int], p: _Pointer | None, t: int, x: int, y: int,
             pressure: float, tx: int, ty: int) -> None:
        if p is None:
            if kind in ("up", "cancel", "leave"):
                return
            p = self._new(key, t, x, y, tx, ty)
        if kind in ("cancel", "leave"):
            self._lift(key, p, t, x, y, tx, ty)
            return
        if kind == "down":
            p.down = True
        elif kind == "up":  # the zero-pressure record below ends the contact, at this time
            p.down = False
        if p.down and pressure not in PLACEHOLDER_PRESSURES:
            p.real_pressure = True
        if not p.down:
            raw = 0
        elif p.real_pressure:
            raw = max(1, round(pressure * self.pressure_max))
        else:
            raw = self.pressure_max
        self._row(t, p, Kind.PEN, x, y, raw, tx, ty)
        p.last = (t, x, y, tx, ty)

    def disconnect(self) -> np.ndarray:
        """Lift every pointer still down or in range, at its last time and place."""
        for key, p in list(self._pointers.items()):
            t, x, y, tx, ty = p.last
            self._lift(key, p, t, x, y, tx, ty)
        return self._records()


class WebSource(RingSource):
    """A live browser take: the page's messages, decoded into the ring (see the module docstring).

    Args:
        spec: the virtual tablet (``virtual_tablet()``).
        server: an object with ``async start(source)`` and ``async stop()`` (the
            ``penwalk.web.server.WebServer``), run on the engine's loop; None for a
            source fed by hand (tests, replay).
        log: a ``PointerLogWriter`` receiving every accepted input, or None.  When a line
            cannot be written (a full disk) the log stops, the take goes on in memory and
            the page is told (``log_stopped``: the reason, the messages the log holds).
    """

    def __init__(self, spec: TabletSpec, *, server: Any = None, log: Any = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.spec = spec
        self.server = server
        self.log = log
        self.decoder = PointerDecoder(spec)
        self._page_clock = PageClock()  # what a pointer log may hold is what this route takes
        self.pushed = 0  # records pushed into the ring
        self.delivered = 0  # records handed to the consumer
        self.messages = 0
        self._stopped = False
        self._actions: deque[tuple[int, str]] = deque()  # (after records, action) not yet applied
        self.on_action: Callable[[str], None] | None = None  # the take's controls (bind_session)
        self.on_output: Callable[[dict[str, Any]], None] | None = None  # what the page is told
        self.on_edit: Callable[[Edit], None] | None = None  # the page's footstep edits (bind_session)
        self.session: Any = None  # the take it drives (bind_session)
        self.serving = asyncio.Event()  # set once the server accepts connections
        self.log_stopped: dict[str, Any] | None = None  # why the log stopped (a full disk) and what it kept

    # -- inputs (the server's calls, on the engine's loop) ------------------------------

    def _push(self, records: np.ndarray) -> None:
        if len(records):
            self.ring.push(records)
            self.pushed += len(records)
            self.wake()

    def _log(self, entry: dict[str, Any]) -> None:
        """Log an input the take has decoded; the first that cannot be written stops the log (page told)."""
        if self.log is None or self.log.write(entry) or self.log_stopped is not None:
            return
        error = self.log.error
        self.log_stopped = {"reason": error.strerror if error is not None else "the log could not be written",
                            "messages": self.log.messages}
        self._tell({"type": "log_stopped", **self.log_stopped})

    def connect(self, arrival_ns: int, hello: dict[str, Any]) -> None:
        """A performer's connection was accepted."""
        self.decoder.connect()
        self._page_clock.restart()
        self._log({"at": arrival_ns, "open": hello})

    def message(self, msg: dict[str, Any], arrival_ns: int) -> None:
        """One validated message from the performer's page: decoded, then logged (the log holds what the take has).

        A footstep edit is the take's editor's (``bind_session``), applied now and never logged:
        edits live in ``TAKE.edits.json``, so a replay of the log does not make them again (nor
        does its time count for the page's clock: the log's reader checks the clock without it).

        Raises:
            MessageError: its time comes from no clock of its page (``PageClock``): nothing of it is taken.
        """
        if msg["type"] == "edit":
            # At once, not queued as the controls are: it edits a footprint already committed, and
            # a queued one would cut the batches where a replay of the log (which has no edit) does not.
            if self.on_edit is not None:
                self.on_edit(Edit(msg["op"], msg["foot"], msg["start"]))
            return
        try:
            self._page_clock.check(msg, arrival_ns, self.messages + 1)
        except ValueError as exc:
            from ..web.messages import MessageError  # the web stage's refusal: the server closes that connection

            raise MessageError(str(exc)) from None
        self.messages += 1
        records = self.decoder.decode(msg, arrival_ns)
        self._log({"at": arrival_ns, "msg": msg})
        self._push(records)
        if msg["type"] == "control":
            self.queue_action(msg["action"])

    def disconnect(self, arrival_ns: int, reason: str) -> None:
        """The performer's connection ended: lift what is still down."""
        self._log({"at": arrival_ns, "close": reason})
        self._push(self.decoder.disconnect())

    # -- controls -------------------------------------------------------------------------

    def queue_action(self, action: str, after: int | None = None) -> None:
        """Apply ``action`` once the records pushed so far (or ``after``) are delivered."""
        self._actions.append((self.pushed if after is None else after, action))
        self.wake()

    def _apply_due(self) -> None:
        while self._actions and self._actions[0][0] <= self.delivered:
            after, action = self._actions.popleft()
            self._apply(action, after)

    def _apply(self, action: str, after: int) -> None:
        if action == "finish":
            self._log({"at": time.monotonic_ns(), "action": "finish", "after": after})
            self._stop()
            return
        if action in ("undo", "swap"):
            self._log({"at": time.monotonic_ns(), "action": action, "after": after})
        # Pauses are logged by the session's on_pause_change (bind_session), which also
        # sees the window's space key; a replay sets the logged state ("paused" / "recording").
        if self.on_action is not None:
            self.on_action(action)

    def bind_session(self, session: Any) -> None:
        """Let the page's controls drive ``session`` and its events reach the page."""

        def act(action: str) -> None:
            if action == "undo":
                session.undo()
            elif action == "swap":
                session.swap_feet()
            elif action == "save":
                written = session.save()
                self._tell({"type": "saved", "files": [str(p) for p in written]})
            elif action == "pause":  # the page's button: pause or resume
                session.toggle_recording()
            elif action in ("paused", "recording"):  # a replayed pause / resume: that state
                if session.recording != (action == "recording"):
                    session.toggle_recording()

        self.on_action = act

        def edit(operation: Edit) -> None:
            reason = session.edit(operation)  # the window's own route: penwalk.take.editor, TAKE.edits.json
            if reason is not None:
                self._tell({"type": "edit_refused", "reason": reason})

        self.on_edit = edit
        previous = session.on_pause_change

        def pause_changed(paused: bool, t: float) -> None:
            self._log({"at": time.monotonic_ns(), "action": "pause" if paused else "resume",
                       "after": self.delivered})
            self._tell({"type": "state", "recording": not paused})
            if previous is not None:
                previous(paused, t)

        session.on_pause_change = pause_changed

        def footprint(fp: Any) -> None:
            self._tell({"type": "footprint", "fp": footprint_message(fp)})

        def changed(fp: Any, change: str, before: int | None = None) -> None:
            out, into = index_change(fp, change, before)  # the page renumbers its copy by the same rule
            self._tell({"type": "removed", "index": out} if into is None
                       else {"type": "footprint", "fp": footprint_message(fp), "change": change, "before": out})

        session.push_handlers(
            on_footprint=footprint,
            on_footprint_changed=changed,
            on_stride_warning=lambda fp, stride, lo, hi: self._tell(
                {"type": "stride", "index": fp.index, "stride_m": round(stride, 4), "low_m": lo, "high_m": hi}),
            on_foot_down=lambda fp: self._tell({"type": "foot_down", "serial": fp.serial, "foot": fp.foot}),
        )
        self.session = session

    def welcome(self) -> dict[str, Any]:
        """The take's state for a page that (re)connects: recording or paused, the footprints so far."""
        session = self.session
        state: dict[str, Any] = {"recording": True, "footprints": [], "log_stopped": self.log_stopped}
        if session is not None:
            state.update(recording=session.recording,
                         footprints=[footprint_message(fp) for fp in session.take.footprints])
        return state

    def _tell(self, payload: dict[str, Any]) -> None:
        if self.on_output is not None:
            self.on_output(payload)

    # -- the consumer side ----------------------------------------------------------------

    def _start(self) -> None:
        """Nothing to start: the server (entered with the source) produces."""

    def _stop(self) -> None:
        self._stopped = True
        self.wake()

    def _producer_done(self) -> bool:
        return self._stopped

    def _on_wake(self) -> None:
        self._apply_due()  # a control with no samples after it: apply it now

    def __aiter__(self) -> AsyncIterator[np.ndarray]:
        return self._split_at_actions()

    async def _split_at_actions(self) -> AsyncIterator[np.ndarray]:
        """The ring's batches, cut where a control takes effect (replays cut at the same places)."""
        async for batch in self.batches():
            start, lo, n = self.delivered, 0, len(batch)
            self._apply_due()  # afterwards every queued action lies after ``delivered``
            while lo < n:
                cut = n if not self._actions else min(n, self._actions[0][0] - start)
                self.delivered = start + cut
                yield batch[lo:cut]
                lo = cut
                self._apply_due()
        self._apply_due()

    def stats(self) -> dict[str, Any]:
        """Ring counters plus messages, pointer events and records delivered."""
        out = super().stats()
        out.update(messages=self.messages, pointer_events=self.decoder.events, delivered=self.delivered)
        return out

    async def __aenter__(self) -> WebSource:
        if self.server is not None:
            await self.server.start(self)
            self.serving.set()
        return self

    async def aclose(self) -> None:
        """Stop the server (its connection is closed), then the ring."""
        if self.server is not None:
            await self.server.stop()
        await super().aclose()


def pointer_log_spec(header: dict[str, Any]) -> TabletSpec:
    """The virtual tablet a pointer log's positions are in (its header's ``tablet``)."""
    tablet = header["tablet"]
    spec = virtual_tablet()
    if (tablet.get("x_max"), tablet.get("y_max")) != (spec.x_max, spec.y_max):
        spec = dataclasses.replace(spec, x_max=int(tablet["x_max"]), y_max=int(tablet["y_max"]))
    return spec


def iter_pointer_log_samples(path: str | os.PathLike[str]) -> Iterator[np.ndarray]:
    """A pointer log's samples, decoded without a take (message by message, as the replay does)."""
    from ..formats.pointerlog import read_pointer_log

    header, entries = read_pointer_log(path)
    decoder = PointerDecoder(pointer_log_spec(header))
    for entry in entries:
        if "open" in entry:
            decoder.connect()
            continue
        if "msg" in entry:
            records = decoder.decode(entry["msg"], entry["at"])
        elif "close" in entry:
            records = decoder.disconnect()
        else:
            continue
        if len(records):
            yield records


class PointerLogReplaySource(WebSource):
    """Replays a ``TAKE.pointer.jsonl`` through the same decoder and consumer.

    Args:
        path: the pointer log.
        speed: ``"realtime"``, ``"max"`` or a factor (``penwalk.sources.parse_speed``).

    Attributes:
        fed_end: how many bytes of the file the take was fed: the header line, then whole
            lines (a replay stopped early ends after the line it was feeding; the take's
            copy of the log is the file up to there).
    """

    def __init__(self, path: str | os.PathLike[str], *, speed: str | float = "max", **kwargs: Any) -> None:
        from ..formats.input_files import open_input
        from ..formats.pointerlog import read_pointer_log
        from .replay import InputLines, parse_speed

        self.path = os.fspath(path)
        # Bytes: the reader checks each line as UTF-8 and names the line that is not.
        self._lines = InputLines(open_input(path, "pointer log"), path)
        try:
            self.header, self._entries = read_pointer_log(self._lines)  # type: ignore[arg-type]  # reads by lines
        except BaseException:
            self._lines.close()
            raise
        self.fed_end = self._lines.end  # the header line
        super().__init__(pointer_log_spec(self.header), **kwargs)
        self.speed = parse_speed(speed)
        self._task: asyncio.Task[None] | None = None
        self.error: BaseException | None = None

    def _start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._produce())

    async def _produce(self) -> None:
        try:
            start_wall = time.monotonic_ns()
            first: int | None = None
            for entry in self._entries:
                at = entry["at"]
                if first is None:
                    first = at
                if self.speed > 0:
                    delay = start_wall + (at - first) / self.speed - time.monotonic_ns()
                    if delay > 0:
                        await asyncio.sleep(delay / 1e9)
                while self.ring.fill() > self.ring.capacity // 2 and not self._stopped:
                    await asyncio.sleep(0)  # let the consumer drain: a replay waits, never drops
                if self._stopped:  # asked after every wait: nothing is fed once the take has ended
                    return
                if "open" in entry:
                    self.decoder.connect()
                elif "msg" in entry:
                    self.messages += 1
                    self._push(self.decoder.decode(entry["msg"], at))
                elif "close" in entry:
                    self._push(self.decoder.disconnect())
                elif "action" in entry and entry["action"] != "finish":
                    action = _REPLAYED_ACTIONS.get(entry["action"], entry["action"])
                    self.queue_action(action, after=entry["after"])
                self.fed_end = self._lines.end
                await asyncio.sleep(0)
        except BaseException as exc:  # noqa: BLE001 - handed to the consumer via .error
            self.error = exc
        finally:
            self._stopped = True
            self._lines.close()
            self.wake()

    def _stop(self) -> None:
        self._stopped = True
        self.wake()

    async def aclose(self) -> None:
        """Stop reading the file, then the ring."""
        self._stopped = True
        if self._task is not None and not self._task.done():
            self._task.cancel()
        self._lines.close()
        await super().aclose()


def footprint_message(fp: Any) -> dict[str, Any]:
    """What the page draws of a committed footprint."""
    return {"index": fp.index, "foot": fp.foot, "x_mm": round(fp.x_mm, 3), "y_mm": round(fp.y_mm, 3),
            "heading_deg": round(fp.heading_deg, 2), "start": round(fp.start, 4), "end": round(fp.end, 4),
            "slide": fp.slide}
