"""The live link's sender: a running take streamed to the Blender add-on's Connect panel, on its own thread.

>>> from penwalk.formats.livelink import parse_address
>>> from penwalk.run.blender_link import BlenderLink
>>> link = BlenderLink(parse_address("127.0.0.1:9123:Zm9vYmFyYmF6cXV1eA"), take_name="walk", params=None)
>>> link.state
'idle'

``attach(session)`` subscribes to the take's events (footprint committed, changed, undone,
pause); ``finish(take)`` sends the take as it ended; ``close()`` waits a bounded time for the
last messages.  The take's thread only copies a footprint into a bounded queue: the link's
thread keeps its own copy of the footprints, synthesises their keys (``penwalk.motion.keyframes``)
and sends what changed.  A Blender that is slow, gone or refusing is said once on stderr and the
link stops; the take never waits for it (docs/blender-live.md).
"""

from __future__ import annotations

import bisect
import contextlib
import math
import os
import queue
import socket
import sys
import threading
from pathlib import Path
from typing import Any, Final, TextIO

from ..formats import livelink as wire
from ..motion import keyframes as kf
from ..take.events import index_change

QUEUE_SIZE: Final = 10_000  # events the take may be ahead of the link (a footprint is one)
CONNECT_TIMEOUT_S: Final = 2.0
SEND_TIMEOUT_S: Final = 5.0  # a Blender that takes no data this long is gone
CLOSE_TIMEOUT_S: Final = 30.0  # how long the end of a take waits for the last messages (a long take's keys)
TAIL_FOOTPRINTS: Final = 12  # a change synthesises again from this many footprints before it ...
CUT_FOOTPRINTS: Final = 4  # ... and replaces the keys from the touch-down this many before it on
START_FRAME: Final = 1.0  # the take's t = 0, as the add-on's import puts it (Start Frame 1)


def footprint_snapshot(fp: Any) -> dict[str, Any]:
    """What the link keeps and sends of a footprint: the fields the synthesis reads, and its marker's pose."""
    return {"index": int(fp.index), "foot": fp.foot, "start": float(fp.start), "end": float(fp.end),
            "world": {"x": float(fp.world.x), "y": float(fp.world.y), "heading_deg": float(fp.world.heading_deg)},
            "pressure_peak": fp.pressure_peak, "slide": bool(fp.slide), "jump": bool(fp.jump)}  # fmt: skip


class BlenderLink:
    """One take's link to a Blender listener (module docstring).

    Args:
        address: the listener's ``HOST:PORT:TOKEN``.
        take_name: the take's name (the add-on's collection is ``penwalk NAME``).
        params: the take's synthesis parameters (``penwalk.take.checks.motion_params``); None: the defaults.
        out: where the link says what happened to it.
        on_sent: told ``(message type, index)`` after each footprint message went out (the bench's clock).
    """

    def __init__(self, address: wire.Address, *, take_name: str, params: kf.KeyframeParams | None,
                 out: TextIO | None = None, on_sent: Any = None) -> None:  # fmt: skip
        self.address = address
        self.take_name = take_name
        self.params = params or kf.KeyframeParams()
        self.out = out
        self.on_sent = on_sent
        self.state = "idle"  # idle, connecting, linked, ended, failed
        self.problem: str | None = None
        self.sent_messages = 0
        self._queue: queue.Queue[tuple[Any, ...]] = queue.Queue(QUEUE_SIZE)
        self._thread: threading.Thread | None = None
        self._sock: socket.socket | None = None
        self._dead = threading.Event()
        self._rate = wire.Rate(wire.SEND_RATE_PER_S)
        self._mirror: dict[int, dict[str, Any]] = {}  # the take's footprints as the link knows them
        self._sent_fps: dict[int, dict[str, Any]] = {}  # ... and as Blender has them
        self._sent_keys: dict[str, list[dict[str, Any]]] = {name: [] for name in kf.TRACK_NAMES}
        self._touched: set[int] = set()  # footprints changed since the last sync

    # -- the take's side: cheap, never blocking ---------------------------------------------------

    def attach(self, session: Any) -> None:
        """Hear ``session``'s footprints and pauses, and start the link's thread."""
        session.push_handlers(on_footprint=self._committed, on_footprint_changed=self._changed)
        previous = session.on_pause_change

        def pause_changed(paused: bool, t: float) -> None:
            self._put(("pause", bool(paused), float(t)))
            if previous is not None:
                previous(paused, t)

        session.on_pause_change = pause_changed
        self.start()

    def start(self) -> None:
        """Start the link's thread (``attach`` does)."""
        self.state = "connecting"
        self._thread = threading.Thread(target=self._run, name="penwalk-blender-link", daemon=True)
        self._thread.start()

    def _committed(self, fp: Any) -> None:
        self._put(("footprint", footprint_snapshot(fp)))

    def _changed(self, fp: Any, change: str, before: int | None = None) -> None:
        out, into = index_change(fp, change, before)
        if into is None and out is not None:
            self._put(("removed", out))
        elif out == into:
            self._put(("footprint", footprint_snapshot(fp)))
        else:  # an edit renumbered the take (penwalk.take.events.index_change)
            self._put(("moved", out, footprint_snapshot(fp)))

    def _put(self, event: tuple[Any, ...]) -> None:
        if self._dead.is_set():
            return
        try:
            self._queue.put_nowait(event)
        except queue.Full:
            self._fail(f"the Blender link fell behind ({QUEUE_SIZE} updates waiting): it stops here, Blender "
                       "keeps what it has; the take and its files are unaffected")

    def finish(self, take: Any) -> None:
        """The take ended: send it as its footprints JSON reads back (edits and a closing step included), then the end.

        Read back, as an import of the take's files reads it: a browser take's times are not whole
        microseconds, and the file keeps six decimals, so the last keys are exactly the file's.
        """
        if self._dead.is_set():
            return
        from ..errors import TakeFormatError
        from ..take.footprints import take_from_json

        try:
            footprints = take_from_json(take.to_json(), "the take").footprints
        except TakeFormatError:  # a take its own file would refuse (none penwalk makes): sent as it is
            footprints = take.footprints
        with contextlib.suppress(queue.Full):
            self._queue.put(("end", [footprint_snapshot(fp) for fp in footprints]), timeout=1.0)

    def close(self, timeout: float = CLOSE_TIMEOUT_S) -> None:
        """Wait up to ``timeout`` for the link's last messages, then close it."""
        if self._thread is not None:
            if not self._dead.is_set():
                with contextlib.suppress(queue.Full):
                    self._queue.put_nowait(("close",))
            try:
                self._thread.join(timeout)
            except KeyboardInterrupt:  # Ctrl-C while waiting: the take's files are written already
                self._fail("the Blender link was closed before the take's end was sent (interrupted)")
            if self._thread.is_alive():
                self._fail(f"the Blender link did not send the take's end within {timeout:g} s: closed")
        self._close_socket()

    # -- the link's thread --------------------------------------------------------------------------

    def _say(self, text: str) -> None:
        print(f"penwalk: {text}", file=self.out or sys.stderr, flush=True)

    def _fail(self, problem: str) -> None:
        if self._dead.is_set():
            return
        self._dead.set()
        self.state, self.problem = "failed", problem
        self._say(problem)
        self._close_socket()

    def _close_socket(self) -> None:
        sock, self._sock = self._sock, None
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.close()

    def _run(self) -> None:
        try:
            self._connect()
            while not self._dead.is_set():
                events = [self._queue.get()]
                with contextlib.suppress(queue.Empty):
                    while len(events) < QUEUE_SIZE:
                        events.append(self._queue.get_nowait())
                ended = self._apply(events)
                anim = self._sync(whole=bool(ended))
                if ended is not None:
                    if ended:
                        self._send_end(anim)
                    self.state = "ended"
                    self._dead.set()
        except (OSError, wire.LinkError) as exc:
            self._fail(self._lost(exc))
        except Exception as exc:  # noqa: BLE001 - the link's own failure is said once, never a traceback
            self._fail(f"the Blender link stopped ({type(exc).__name__}: {exc}): the take goes on without it; "
                       "its files are unaffected")

    def _lost(self, exc: BaseException) -> str:
        if self.state == "connecting":
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else (str(exc) or type(exc).__name__)
            return (f"cannot link to Blender at {self.address.host}:{self.address.port} ({why}): the take goes on "
                    "without it (is the add-on's Connect panel listening?)")
        why = "timed out" if isinstance(exc, TimeoutError) else (str(exc) or type(exc).__name__)
        return f"the Blender link was lost ({why}): the take goes on without it; its files are unaffected"

    def _connect(self) -> None:
        sock = socket.create_connection((self.address.host, self.address.port), timeout=CONNECT_TIMEOUT_S)
        self._sock = sock
        sock.settimeout(wire.HELLO_TIMEOUT_S)
        self._send({"type": "hello", "token": self.address.token, "take": self.take_name,
                    "fps": self.params.fps, "start_frame": START_FRAME, "params": self.params.to_json()})  # fmt: skip
        reader = wire.Reader(wire.FROM_BLENDER)
        while True:
            data = sock.recv(4096)
            if not data:
                raise ConnectionResetError("Blender closed the link")
            replies = reader.feed(data)
            if replies:
                break
        if replies[0]["type"] == "refused":
            reason = str(replies[0].get("reason", ""))[:200]
            self._fail(f"Blender refused the link ({reason}): the take goes on without it; check --blender "
                       "against the add-on's Connect panel")
            return
        sock.settimeout(SEND_TIMEOUT_S)
        self.state = "linked"
        self._say(f"linked to Blender at {self.address.host}:{self.address.port}")

    def _send(self, message: dict[str, Any]) -> None:
        frame = wire.encode(message)
        while not self._rate.take():
            if self._dead.wait(self._rate.wait_s()):
                return
        sock = self._sock
        if sock is None:
            raise ConnectionResetError("closed")
        sock.sendall(frame)
        self.sent_messages += 1

    def _apply(self, events: list[tuple[Any, ...]]) -> bool | None:
        """Bring the link's copy of the take up to date; True: the take ended, False: closed without an end."""
        for event in events:
            kind = event[0]
            if kind == "footprint":
                self._mirror[event[1]["index"]] = event[1]
                self._touched.add(event[1]["index"])
            elif kind == "removed":
                self._move(event[1], None)
            elif kind == "moved":
                self._move(event[1], event[2])
            elif kind == "pause":
                self._send({"type": "pause", "paused": event[1], "t": event[2]})
            elif kind == "end":
                self._mirror = {fp["index"]: fp for fp in event[1]}
                self._touched |= set(self._mirror) | set(self._sent_fps)
                return True
            elif kind == "close":
                return False
        return None

    def _move(self, out: int | None, fp: dict[str, Any] | None) -> None:
        """The take renumbered (``index_change``): ``fp`` left index ``out`` (None: it is new) for ``fp["index"]``.

        Blender's markers are by index: every index from the first that moved is touched, so
        ``_sync`` sends those whose footprint is another now (and removes the last, if the take shrank).
        """
        order = [self._mirror[i] for i in sorted(self._mirror)]
        length = len(order)
        if out is not None and out < len(order):
            del order[out]
        into = None if fp is None else min(fp["index"], len(order))
        if fp is not None and into is not None:
            order.insert(into, fp)
        first = min(i for i in (out, into) if i is not None)
        self._mirror = {i: s if s["index"] == i else {**s, "index": i} for i, s in enumerate(order)}
        self._touched |= set(range(first, max(length, len(order))))

    def _sync(self, *, whole: bool = False) -> kf.Animation | None:
        """Send the footprints that changed, then the keys that changed; the animation synthesised.

        During the take only the keys from a few footprints before the earliest change are made
        again (``TAIL_FOOTPRINTS``, kept from ``CUT_FOOTPRINTS`` before it on), so a long take costs
        each footprint the same; ``whole`` synthesises the whole take (its end: the file's keys).
        """
        touched, self._touched = sorted(self._touched), set()
        for index in touched:
            fp = self._mirror.get(index)
            if fp is not None and self._sent_fps.get(index) != fp:
                change = "edited" if index in self._sent_fps else "committed"
                self._send({"type": "footprint", "change": change, "fp": fp})
                self._sent_fps[index] = fp
                if self.on_sent is not None:
                    self.on_sent(change, index)
        for index in reversed(touched):
            if index not in self._mirror and index in self._sent_fps:
                self._send({"type": "removed", "index": index})
                del self._sent_fps[index]
        if not touched and not whole:
            return None
        order = sorted(self._mirror)
        changed_at = bisect.bisect_left(order, touched[0]) if touched else len(order)
        first = 0 if whole else max(0, changed_at - TAIL_FOOTPRINTS)
        steps = [self._mirror[i] for i in order[first:]]
        anim = kf.synthesize(steps, self.params) if steps else None
        cut = self._mirror[order[changed_at - CUT_FOOTPRINTS]]["start"] if first > 0 else -math.inf
        for name in kf.TRACK_NAMES:
            made = [k.to_json() for k in anim.tracks[name].keys if k.time_s >= cut] if anim is not None else []
            now = [k for k in self._sent_keys[name] if k["t"] < cut] + made if first > 0 else made
            keep, new = wire.keys_diff(self._sent_keys[name], now)
            if keep == len(self._sent_keys[name]) and not new:
                continue
            for at in range(0, max(len(new), 1), wire.KEYS_PER_MESSAGE):
                self._send({"type": "keys", "track": name, "keep": keep + at,
                            "keys": new[at : at + wire.KEYS_PER_MESSAGE]})  # fmt: skip
            self._sent_keys[name] = now
        return anim

    def _send_end(self, anim: kf.Animation | None) -> None:
        pauses = [p.to_json() for p in anim.pauses] if anim is not None else []
        footsteps = [dict(f) for f in anim.footsteps] if anim is not None else []
        self._send({"type": "end", "footprints": len(self._mirror), "params": self.params.to_json(),
                    "pauses": pauses, "footsteps": footsteps})  # fmt: skip


def link_for_session(session: Any, text: str, *, out: TextIO | None = None) -> BlenderLink:
    """The link ``--blender HOST:PORT:TOKEN`` asks for, attached to ``session`` (the take's params and name)."""
    from ..take.checks import motion_params

    config = session.config
    name = Path(os.fspath(config.output)).name if config.output is not None else "take"
    fps = float(config.fps) if config.fps and math.isfinite(config.fps) else None
    link = BlenderLink(wire.parse_address(text), take_name=name or "take", params=motion_params(session.take, fps),
                       out=out)
    link.attach(session)
    return link
