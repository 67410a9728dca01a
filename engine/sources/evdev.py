"""The live evdev source: any Linux pen tablet, touch screen or touchpad, read with python-evdev.

>>> import asyncio
>>> from penwalk.sources.evdev import EvdevDeviceInfo, EvdevSource, choose_device, list_evdev_devices, open_input_device
>>> infos = [EvdevDeviceInfo("/dev/input/event5", "ELAN Touchscreen", "touchscreen", True),
...          EvdevDeviceInfo("/dev/input/event9", "Wacom Intuos S Pen", "pen", True)]
>>> choose_device(infos).node                 # what `penwalk record` takes: a pen tablet first
'/dev/input/event9'
>>> device = open_input_device(choose_device(list_evdev_devices()).node)  # doctest: +SKIP
>>> async def take(device):
...     async with EvdevSource(device) as source:
...         async for batch in source:
...             print(len(batch), "samples")
>>> asyncio.run(take(device))                  # doctest: +SKIP

How the fd is read and teed, the clock (``EVIOCSCLOCKID``), SYN_DROPPED, grab and unplug:
docs/evdev.md, "The live source".
"""

from __future__ import annotations

import asyncio
import contextlib
import errno as errno_mod
import glob
import os
import struct
import time
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from .._dtypes import SAMPLE_DTYPE
from ..devices import evcodes as ec
from ..devices.evframes import FrameDecoder, device_kind
from ..errors import DeviceNotFoundError, DevicePermissionError
from ..formats.evemu import AbsAxis, DeviceDescription
from .base import RingSource

EVIOCSCLOCKID: Final = 0x400445A0
"""``_IOW('E', 0xa0, int)``: set the clock of an evdev client's timestamps (include/uapi/linux/input.h)."""

INPUT_DIR: Final = "/dev/input"
UDEV_RULE: Final = (
    '# penwalk: let the logged-in user read pen tablets, touch screens and touchpads\n'
    'SUBSYSTEM=="input", KERNEL=="event*", ENV{ID_INPUT_TABLET}=="1", TAG+="uaccess"\n'
    'SUBSYSTEM=="input", KERNEL=="event*", ENV{ID_INPUT_TOUCHSCREEN}=="1", TAG+="uaccess"\n'
    'SUBSYSTEM=="input", KERNEL=="event*", ENV{ID_INPUT_TOUCHPAD}=="1", TAG+="uaccess"\n'
)
"""udev rule giving the seat's user access to these nodes (udev's ``uaccess`` tag; the
``ID_INPUT_*`` properties come from udev's input_id builtin)."""
UDEV_RULE_NAME: Final = "70-penwalk-evdev.rules"
PERMISSION_HINT: Final = ("add yourself to the 'input' group (sudo usermod -aG input $USER, then log in again) "
                          "or install the udev rule printed by `penwalk devices --udev-rule evdev`")
_KIND_ORDER: Final = {"pen": 0, "touchscreen": 1, "touchpad": 2}


def evdev_module() -> Any:
    """python-evdev, imported on first use (it is Linux-only).

    Raises:
        DeviceNotFoundError: python-evdev is not installed.
    """
    try:
        import evdev  # noqa: PLC0415 - Linux-only, lazily
    except ImportError:
        raise DeviceNotFoundError("python-evdev is not installed",
                                  hint="pip install 'evdev>=1.7' (Linux only)") from None
    return evdev


def describe(device: Any) -> DeviceDescription:
    """A python-evdev ``InputDevice`` (or an object with its methods) as a ``DeviceDescription``."""
    codes: dict[int, frozenset[int]] = {}
    absinfo: dict[int, AbsAxis] = {}
    for ev_type, entries in device.capabilities(absinfo=True).items():
        if ev_type == ec.EV_ABS:
            for code, info in entries:
                absinfo[code] = AbsAxis(info.min, info.max, info.fuzz, info.flat, info.resolution)
            codes[ev_type] = frozenset(absinfo)
        else:
            codes[ev_type] = frozenset(entries)
    info = device.info
    return DeviceDescription(name=device.name, bus=info.bustype, vendor=info.vendor, product=info.product,
                             version=info.version, properties=frozenset(device.input_props()), codes=codes,
                             absinfo=absinfo)  # fmt: skip


def use_monotonic_clock(fd: int) -> str:
    """Switch an evdev fd's timestamps to CLOCK_MONOTONIC; the clock in use, or why not."""
    import fcntl  # here, not at the top: the module imports where there is none (penwalk.sources)

    try:
        fcntl.ioctl(fd, EVIOCSCLOCKID, struct.pack("i", time.CLOCK_MONOTONIC))
    except OSError as exc:
        return f"kernel default (EVIOCSCLOCKID failed: {os.strerror(exc.errno or 0)})"
    return "CLOCK_MONOTONIC"


class EvdevSource(RingSource):
    """Live samples from an evdev node, read on the asyncio loop.

    Args:
        device: an open ``evdev.InputDevice`` (not closed here), or any object with its
            ``fileno()``, ``read()``, ``capabilities()``, ``input_props()``, ``info``,
            ``name``, ``active_keys()``, ``absinfo()``, ``grab()`` and ``ungrab()``.
        capture: a ``penwalk.formats.evemu.EvemuWriter`` receiving every event as read, or None.
        grab: take the device for penwalk alone while recording.

    Attributes:
        description: the device's description.
        frames: the frame decoder.
        spec: the tablet geometry the take records.
        clock: the timestamps' clock.
        first_report_ns: the first event's time (the take's t0).
    """

    def __init__(self, device: Any, *, capture: Any = None, grab: bool = False, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.device = device
        self.fd = device.fileno()
        self.description = describe(device)
        self.frames = FrameDecoder(self.description)
        self.spec = self.frames.spec
        self.capture = capture
        self.grab = grab
        self.clock = use_monotonic_clock(self.fd)
        self.first_report_ns: int | None = None
        self.resyncs = 0
        self.error: BaseException | None = None  # what ended the take inside the read callback
        self._resync_pending = False
        self._loop: asyncio.AbstractEventLoop | None = None
        self._reading = False
        self._grabbed = False
        self._stopped = False
        self._flush_handle: asyncio.TimerHandle | None = None

    # -- producer: runs on the loop -----------------------------------------------------

    def _start(self) -> None:
        self._loop = asyncio.get_running_loop()
        if self.grab:
            self.device.grab()
            self._grabbed = True
        self._loop.add_reader(self.fd, self._on_readable)  # once for the whole take, not per read
        self._reading = True

    def _on_readable(self) -> None:
        try:
            self._read()
        except Exception as exc:  # noqa: BLE001 - a callback's exception would only be logged: end the take with it
            self.error = exc
            self._end_reading()
            self.wake()

    def _read(self) -> None:
        try:
            events = [(e.sec * 1_000_000_000 + e.usec * 1000, e.type, e.code, e.value) for e in self.device.read()]
        except BlockingIOError:
            return
        except OSError as exc:
            self.lost = f"read error: {os.strerror(exc.errno)}" if exc.errno else "device closed (unplugged?)"
            self._end_reading()
            self.wake()
            return
        if not events:  # readable with nothing to read: end of file (evdev itself never returns 0)
            self.lost = "device closed (unplugged?)"
            self._end_reading()
            self.wake()
            return
        self.feed_events(events)

    def feed_events(self, events: list[tuple[int, int, int, int]]) -> None:
        """Tee, decode and publish events read from the device (the loop's read callback)."""
        if self.first_report_ns is None:
            self.first_report_ns = events[0][0]
        chunks: list[np.ndarray] = []
        lo = 0
        for i, (t_ns, ev_type, code, _value) in enumerate(events):
            if ev_type != ec.EV_SYN:
                continue
            if code == ec.SYN_DROPPED:
                self._resync_pending = True
            elif code == ec.SYN_REPORT and self._resync_pending:
                # The kernel's rule: after SYN_DROPPED, re-read the state once the next SYN_REPORT is in.
                chunks.append(self._decode(events[lo : i + 1]))
                chunks.append(self._resync(t_ns))
                lo = i + 1
        chunks.append(self._decode(events[lo:]))
        if len(chunks) == 1:
            records = chunks[0]
        else:  # into a SAMPLE_DTYPE array: a plain concatenate would pack the records (no padding)
            records = np.concatenate(chunks, out=np.zeros(sum(len(c) for c in chunks), SAMPLE_DTYPE))
        if len(records):
            self.ring.push(records)  # a full ring drops and counts: a live producer never blocks
        self.wake()
        if self.capture is not None:
            self._schedule_flush()

    def _decode(self, events: list[tuple[int, int, int, int]]) -> np.ndarray:
        if self.capture is not None:
            write = self.capture.write
            for event in events:
                write(*event)
        return self.frames.feed(events)

    def _resync(self, t_ns: int) -> np.ndarray:
        """Re-read the device state after a SYN_DROPPED and feed the differences as one frame."""
        self._resync_pending = False
        self.resyncs += 1
        keys = self.device.active_keys()
        values = {code: self.device.absinfo(code).value for code in self.description.absinfo}
        events = [(t_ns, *e) for e in self.frames.resync_events(keys, values)]
        events.append((t_ns, ec.EV_SYN, ec.SYN_REPORT, 0))
        if self.capture is not None:
            self.capture.comment("penwalk: device state re-read after SYN_DROPPED")
        return self._decode(events)

    def _schedule_flush(self) -> None:
        """Flush the capture at most ``flush_interval_s`` after a write, even if no event follows."""
        self.capture.flush_if_due()
        if self._flush_handle is None and self._loop is not None:
            def flush() -> None:
                self._flush_handle = None
                self.capture.flush()

            self._flush_handle = self._loop.call_later(self.capture.flush_interval_s, flush)

    def _end_reading(self) -> None:
        """Unregister the fd and release a grab (on the loop's thread)."""
        if self._reading and self._loop is not None:
            self._loop.remove_reader(self.fd)
            self._reading = False
        if self._flush_handle is not None:
            self._flush_handle.cancel()
            self._flush_handle = None
        if self._grabbed:
            self._grabbed = False
            with contextlib.suppress(OSError):
                self.device.ungrab()

    def _stop(self) -> None:
        self._stopped = True
        loop = self._loop
        if loop is not None and not loop.is_closed():
            try:
                running = asyncio.get_running_loop()
            except RuntimeError:
                running = None
            if running is loop:
                self._end_reading()
            else:
                with contextlib.suppress(RuntimeError):  # the loop closed meanwhile
                    loop.call_soon_threadsafe(self._end_reading)

    def _producer_done(self) -> bool:
        return self._stopped or self.lost is not None

    def stats(self) -> dict[str, Any]:
        """Ring counters plus the decoder's (frames, syn_dropped ...), resyncs and the clock."""
        out: dict[str, Any] = dict(self.frames.stats)
        out.update(super().stats())
        out.update(resyncs=self.resyncs, clock=self.clock)
        return out


# -- discovery ------------------------------------------------------------------------


@dataclass
class EvdevDeviceInfo:
    """One evdev node penwalk could read, as ``penwalk devices`` lists it.

    Attributes:
        node: ``/dev/input/eventN``.
        name: the device's name.
        kind: ``pen``, ``touchscreen`` or ``touchpad`` (None: unknown, the node is not readable).
        readable: whether this user may open it.
        axes: axis name -> resolution (units per mm; tilt: per radian), for the readable ones.
    """

    node: str
    name: str
    kind: str | None
    readable: bool
    axes: dict[str, int] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """The fields as a JSON object."""
        return {"node": self.node, "name": self.name, "kind": self.kind, "readable": self.readable,
                "axes": self.axes}  # fmt: skip


def _sysfs_name(node: str) -> str:
    try:
        with open(f"/sys/class/input/{os.path.basename(node)}/device/name", encoding="utf-8") as f:
            return f.read().strip()
    except OSError:
        return "?"


def _node_order(node: str) -> tuple[int, str]:
    tail = node.rsplit("event", 1)[-1]
    return (int(tail) if tail.isdigit() else 1 << 30, node)


def list_evdev_devices(input_dir: str = INPUT_DIR, *, opener: Any = None) -> list[EvdevDeviceInfo]:
    """Pen tablets, touch screens and touchpads among the evdev nodes (unreadable nodes too).

    Args:
        input_dir: where the nodes are.
        opener: ``opener(node)`` -> an InputDevice-like object (tests); python-evdev's by default.
    """
    out: list[EvdevDeviceInfo] = []
    nodes = sorted(glob.glob(os.path.join(input_dir, "event*")), key=_node_order)
    if not nodes:
        return out
    open_node = opener or evdev_module().InputDevice
    for node in nodes:
        try:
            device = open_node(node)
        except PermissionError:
            out.append(EvdevDeviceInfo(node, _sysfs_name(node), None, False))
            continue
        except OSError:
            continue
        try:
            desc = describe(device)
        finally:
            with contextlib.suppress(Exception):
                device.close()
        kind = device_kind(desc)
        if kind is None:
            continue
        axes = {ec.code_name(ec.EV_ABS, code) if ec.code_name(ec.EV_ABS, code) != "?" else f"ABS_{code:#x}":
                a.resolution for code, a in sorted(desc.absinfo.items())}  # fmt: skip
        out.append(EvdevDeviceInfo(node, desc.name, kind, True, axes))
    return out


def choose_device(infos: list[EvdevDeviceInfo], *, name: str | None = None) -> EvdevDeviceInfo | None:
    """The node ``record`` uses: a readable pen tablet first, then a touch screen, then a touchpad.

    Args:
        infos: ``list_evdev_devices()``.
        name: only devices whose name contains this (case-insensitive).
    """
    usable = [i for i in infos if i.readable and i.kind is not None]
    if name is not None:
        usable = [i for i in usable if name.lower() in i.name.lower()]
    usable.sort(key=lambda i: _KIND_ORDER[i.kind or "touchpad"])
    return usable[0] if usable else None


def open_input_device(node: str, *, opener: Any = None) -> Any:
    """Open an evdev node with python-evdev.

    Raises:
        DeviceNotFoundError: no such node, or not an input device.
        DevicePermissionError: this user may not read it (the message names the fix).
    """
    try:
        return (opener or evdev_module().InputDevice)(node)
    except PermissionError:
        raise DevicePermissionError(f"{node}: permission denied", hint=PERMISSION_HINT) from None
    except FileNotFoundError:
        raise DeviceNotFoundError(f"{node}: no such device", hint="see `penwalk devices`") from None
    except OSError as exc:
        if exc.errno in (errno_mod.ENOTTY, errno_mod.EINVAL):
            raise DeviceNotFoundError(f"{node}: not an evdev input node", hint="see `penwalk devices`") from None
        raise DeviceNotFoundError(f"{node}: {os.strerror(exc.errno or 0)}", hint="see `penwalk devices`") from None
