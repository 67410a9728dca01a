"""Tablet I/O through hidapi: find, open, mode-switch and read a Wacom Intuos / Intuos2.

>>> from penwalk.devices.wacom import udev_rule_path, MODE_SWITCH_RETRIES
>>> udev_rule_path().name, MODE_SWITCH_RETRIES
('99-penwalk-wacom.rules', 5)
>>> from penwalk.devices.wacom import list_tablets, open_tablet
>>> for info in list_tablets():  # doctest: +SKIP
...     print(info.model, info.node, info.readable)
XD-0912-U /dev/hidraw3 True
>>> with open_tablet() as tablet:  # doctest: +SKIP
...     report = tablet.read(timeout_ms=100)

On Linux hidapi's hidraw backend (every function takes ``backend=`` for tests' fakes); the
backend, the mode switch on open, reading, unplug and permissions: docs/protocol.md
sections 1, 2 and 7.
"""

from __future__ import annotations

import os
import sys
import textwrap
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import ModuleType
from typing import Any, Final, Protocol

import numpy as np

from .._dtypes import SAMPLE_DTYPE
from ..errors import (
    DeviceDisconnectedError,
    DeviceNotFoundError,
    DevicePermissionError,
    ModeSwitchError,
    ParameterError,
)
from ..tablets import WACOM_VENDOR_ID, TabletSpec, all_tablets, find_tablet

MODE_SWITCH_RETRIES: Final = 5
"""Retries after the first attempt (kernel ``WAC_MSG_RETRIES``, docs/protocol.md section 2)."""

SETTLE_S: Final = 1.0
"""Delay between a device appearing and the mode switch (kernel ``wacom_query_tablet_data``)."""

FAST_RATE_FEATURE: Final = (0x04, 0x00)
"""OpenTabletDriver's extra init (docs/protocol.md section 2, UNVERIFIED); opt-in only."""

FEATURE_CURRENT_TOOL: Final = 0x05
FEATURE_CURRENT_TOOL_LENGTH: Final = 9  # report id + 8 bytes laid out like an enter packet
BOOT_MOUSE_REPORT: Final = (0x01, 5)  # (report id, length): the tablet is not in Wacom mode
READ_SIZE: Final = 64  # larger than any report, so a read never truncates one
UDEV_RULE_NAME: Final = "99-penwalk-wacom.rules"
UDEV_RULES_DIR: Final = "/etc/udev/rules.d"


class Feature5Target(Protocol):
    """What :meth:`Tablet.recover_tools` answers: a decoder, or the native reader.

    A decoder (reference or native) has ``take_feature5_requests`` and
    ``feed_feature5(reply, t_ns)``.  The native reader (``penwalk._intuos.Reader``) qualifies too: it has
    ``take_feature5_requests`` and ``inject_feature5(reply)`` instead of ``feed_feature5``.
    """

    def take_feature5_requests(self) -> int: ...  # noqa: D102


# -- backend and udev rule ------------------------------------------------------------------


def _backend(platform: str | None = None) -> ModuleType:
    """The hidapi module to use on this platform: ``hidraw`` on Linux, ``hid`` elsewhere.

    Tests replace this function (or pass ``backend=``) to inject ``tests/fakehid.py``.
    """
    platform = sys.platform if platform is None else platform
    if platform.startswith("linux"):
        import hidraw  # hidapi's hidraw backend: leaves the kernel driver bound

        return hidraw
    import hid

    return hid


def udev_rule_path() -> Path:
    """Where the shipped udev rule lives inside the installed package."""
    return Path(str(resources.files("penwalk").joinpath("data", UDEV_RULE_NAME)))


_UDEV_RULE_HEAD: Final = f"""\
# penwalk: let the person at the seat (and the group "plugdev") read and write the hidraw
# node of a Wacom Intuos (GD-xxxx) or Intuos2 (XD-xxxx), so penwalk can switch it to Wacom
# mode (feature report 02 02) and read its reports without root.
#
# Install:  sudo cp {UDEV_RULE_NAME} {UDEV_RULES_DIR}/ && sudo udevadm control --reload && sudo udevadm trigger
# (penwalk devices --udev-rule prints this file and that command.)
#
# Generated from penwalk's tablet table (penwalk/tablets/wacom/*.json, read from the Linux
# wacom driver's wacom_features_0x.. entries in wacom_wac.c); do not edit by hand.
#
# Why RUN{{builtin}}+="uaccess" as well as the tag: systemd's 73-seat-late.rules turns the
# "uaccess" tag into the ACL, and this file sorts after it (99-), so the builtin is called
# here directly; the tag lets logind move the ACL when the active session changes.
# The kernel wacom driver stays bound: hidraw hands every report to every reader.
"""


def udev_rule_text(tablets: Iterable[TabletSpec] | None = None) -> str:
    """The udev rule that lets the logged-in user open the hidraw nodes of these tablets.

    Built from the tablet table (all of it by default): one rule line per vendor,
    matching every product id of that vendor.  The shipped
    ``penwalk/data/99-penwalk-wacom.rules`` is this text (tests/test_tablets.py).

    >>> from penwalk.tablets import tablet_by_model
    >>> print(udev_rule_text([tablet_by_model("XD-0912-U")]).splitlines()[-1])  # doctest: +NORMALIZE_WHITESPACE
    SUBSYSTEM=="hidraw", ATTRS{idVendor}=="056a", ATTRS{idProduct}=="0043", MODE="0660", GROUP="plugdev",
    TAG+="uaccess", RUN{builtin}+="uaccess"
    """
    specs = all_tablets() if tablets is None else tuple(tablets)
    models = sorted({spec.model for spec in specs})
    lines = [_UDEV_RULE_HEAD.rstrip("\n"), "#"]
    lines += textwrap.wrap("Models: " + ", ".join(models), 90, initial_indent="# ", subsequent_indent="#   ")
    lines.append("")
    for vendor in sorted({spec.vendor_id for spec in specs}):
        products = "|".join(f"{pid:04x}" for pid in sorted({s.product_id for s in specs if s.vendor_id == vendor}))
        lines.append(
            f'SUBSYSTEM=="hidraw", ATTRS{{idVendor}}=="{vendor:04x}", ATTRS{{idProduct}}=="{products}", '
            'MODE="0660", GROUP="plugdev", TAG+="uaccess", RUN{builtin}+="uaccess"'
        )
    return "\n".join(lines) + "\n"


def install_commands() -> str:
    """The shell commands that install the udev rule and apply it to plugged tablets."""
    return (
        f"sudo cp {udev_rule_path()} {UDEV_RULES_DIR}/ && sudo udevadm control --reload && sudo udevadm trigger"
    )


def _permission_hint() -> str:
    return (
        f"install the udev rule shipped with penwalk: {install_commands()} "
        f"(or: penwalk devices --udev-rule | sudo tee {UDEV_RULES_DIR}/{UDEV_RULE_NAME}), then replug the tablet"
    )


# -- enumeration ----------------------------------------------------------------------------


@dataclass(frozen=True)
class TabletInfo:
    """One Wacom tablet as enumerated (supported or not).

    Attributes:
        node: device node (``/dev/hidrawN`` on Linux; the backend's path string elsewhere).
        path: the backend's raw path, as ``open_path`` wants it.
        vendor_id: USB vendor id (always Wacom here).
        product_id: USB product id.
        spec: the tablet table entry, or None for a Wacom model penwalk does not support.
        readable: this process may open the node for reading and writing.
        interface: USB interface number (-1 when the backend does not know).
        serial_number: USB serial number string (Intuos2 has none: empty).
        manufacturer: USB manufacturer string.
        product: USB product string.
    """

    node: str
    path: bytes
    vendor_id: int
    product_id: int
    spec: TabletSpec | None
    readable: bool
    interface: int = -1
    serial_number: str = ""
    manufacturer: str = ""
    product: str = ""

    @property
    def supported(self) -> bool:
        """True for the Intuos / Intuos2 models of the tablet table."""
        return self.spec is not None

    @property
    def model(self) -> str:
        """Model name such as ``XD-0912-U``, or ``unsupported 056a:00b9``."""
        if self.spec is not None:
            return self.spec.model
        return f"unsupported {self.vendor_id:04x}:{self.product_id:04x}"

    @property
    def dual_track(self) -> bool:
        """The model tracks two tools at once."""
        return bool(self.spec and self.spec.dual_track)

    @property
    def name(self) -> str:
        """Human name: the table's name plus the USB strings when present."""
        usb = " ".join(s for s in (self.manufacturer, self.product) if s)
        if self.spec is None:
            return usb or "Wacom tablet"
        return f"{self.spec.name} ({usb})" if usb else self.spec.name

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready description (``penwalk devices --json``)."""
        return {
            "model": self.model,
            "node": self.node,
            "readable": self.readable,
            "supported": self.supported,
            "dual_track": self.dual_track,
            "name": self.name,
            "vendor_id": f"0x{self.vendor_id:04x}",
            "product_id": f"0x{self.product_id:04x}",
            "interface": self.interface,
            "serial_number": self.serial_number,
            "manufacturer": self.manufacturer,
            "product": self.product,
        }


def _is_fs_node(node: str) -> bool:
    """Whether a backend path names a file-system node (Linux hidraw) we can check."""
    return node.startswith("/") and os.path.lexists(node)


def node_accessible(node: str) -> bool:
    """Whether this process may open ``node`` read-write.

    Uses ``os.access`` with the effective ids (as ``open`` does), so ACLs from udev's
    ``uaccess`` tag count.  Paths that are not file-system nodes (macOS, Windows) are
    left to the backend and reported accessible.
    """
    if not _is_fs_node(node):
        return True
    effective = os.access in os.supports_effective_ids
    return os.access(node, os.R_OK | os.W_OK, effective_ids=effective)


def list_tablets(*, backend: Any = None) -> list[TabletInfo]:
    """Every Wacom tablet the backend sees; Intuos / Intuos2 by the tablet table.

    Unknown Wacom product ids are listed as unsupported (``spec`` None), not dropped.
    hidapi lists a device once per top-level collection (libusb/hidapi issue 298); the
    Intuos2 has two (boot mouse and digitizer), so entries are merged by path.

    Args:
        backend: a hidapi-like module; default :func:`_backend`.

    Returns:
        The tablets, sorted by node.
    """
    be = backend if backend is not None else _backend()
    seen: dict[bytes, TabletInfo] = {}
    for entry in be.enumerate(WACOM_VENDOR_ID, 0):
        if int(entry.get("vendor_id", 0)) != WACOM_VENDOR_ID:
            continue  # a backend that ignores the filter
        raw = entry["path"]
        path = raw if isinstance(raw, bytes) else str(raw).encode()
        if path in seen:
            continue
        node = path.decode(errors="replace")
        pid = int(entry["product_id"])
        seen[path] = TabletInfo(
            node=node,
            path=path,
            vendor_id=WACOM_VENDOR_ID,
            product_id=pid,
            spec=find_tablet(WACOM_VENDOR_ID, pid),
            readable=node_accessible(node),
            interface=int(entry.get("interface_number", -1)),
            serial_number=entry.get("serial_number") or "",
            manufacturer=entry.get("manufacturer_string") or "",
            product=entry.get("product_string") or "",
        )
    return sorted(seen.values(), key=lambda info: info.node)


def _same_node(a: str, b: str) -> bool:
    if a == b:
        return True
    # udev symlinks (e.g. /dev/input/by-id/...) name the same node.
    return a.startswith("/") and b.startswith("/") and os.path.realpath(a) == os.path.realpath(b)


def _still_listed(node: str, backend: Any) -> bool:
    """Whether the backend still enumerates a tablet at ``node``."""
    try:
        return any(_same_node(info.node, node) for info in list_tablets(backend=backend))
    except Exception:  # noqa: BLE001 - a failing enumeration says nothing is there
        return False


def _describe(infos: Sequence[TabletInfo]) -> str:
    return ", ".join(f"{i.model} at {i.node}" for i in infos) or "none"


def select_tablet(node: str | None = None, *, backend: Any = None) -> TabletInfo:
    """The tablet to open: the one at ``node``, or the only supported one.

    Raises:
        DeviceNotFoundError: no supported tablet, or none at ``node``.
        ParameterError: several supported tablets and no ``node`` to choose one.
    """
    infos = list_tablets(backend=backend)
    supported = [i for i in infos if i.supported]
    if node is not None:
        for info in infos:
            if _same_node(info.node, node):
                if not info.supported:
                    raise DeviceNotFoundError(
                        f"{node} is a Wacom tablet penwalk does not support ({info.model}); "
                        "penwalk needs a dual-track Intuos (GD-xxxx) or Intuos2 (XD-xxxx)"
                    )
                return info
        raise DeviceNotFoundError(f"no supported tablet at {node} (found: {_describe(infos)})")
    if not supported:
        extra = f"; unsupported Wacom tablets: {_describe(infos)}" if infos else ""
        raise DeviceNotFoundError(f"no Wacom Intuos / Intuos2 tablet found{extra}")
    if len(supported) > 1:
        raise ParameterError(
            f"several tablets found: {_describe(supported)}",
            hint=f"choose one by its node, e.g. -d {supported[0].node}",
        )
    return supported[0]


def check_permission(node: str) -> None:
    """Raise if ``node`` exists but this process may not open it read-write.

    Raises:
        DevicePermissionError: names the node and the udev rule that fixes it.
    """
    if not node.startswith("/"):
        return
    try:
        os.stat(node)
    except PermissionError:
        pass  # a directory on the way is closed to us: same fix
    except OSError:
        return  # absent: the backend's open reports it
    else:
        if node_accessible(node):
            return
    raise DevicePermissionError(f"{node}: permission denied (cannot open the tablet for reading and writing)",
                                hint=_permission_hint())


# -- the open tablet ------------------------------------------------------------------------


def _handle_error(handle: Any) -> str:
    """The last error text hidapi gives for a handle ('' when it has none)."""
    try:
        return str(handle.error() or "")
    except Exception:  # noqa: BLE001 - hid.pyx raises ValueError on a closed handle
        return ""


def _default_open_fd(node: str) -> int:
    """A non-blocking descriptor on the hidraw node for the native reader.

    Read-write like hidapi's own (``hid_open_path``), so the reader's ``HIDIOCGFEATURE``
    ioctl (GET_FEATURE 5 in ``hidraw=True`` mode) is allowed whatever the kernel checks.
    """
    return os.open(node, os.O_RDWR | os.O_NONBLOCK | os.O_CLOEXEC)


class Tablet:
    """An open, mode-switched tablet.

    Attributes:
        info: what enumeration said about it.
        spec: its tablet table entry.
        node: its node path.
        fast_rate: ``04 00`` was sent after the mode switch.
        feature4: feature 4 read back after ``04 00`` (None when not sent or unreadable).
        mode_attempts: SET/GET rounds the last mode switch needed (1 = first try).
        mode_switches: completed mode switches (1 after open; more after mode losses).
        lost: the disconnect, once the device is gone; every I/O then raises it.
    """

    def __init__(self, info: TabletInfo, handle: Any, backend: Any, *, fast_rate: bool = False) -> None:
        if info.spec is None:
            raise DeviceNotFoundError(f"{info.node} is not a supported tablet ({info.model})")
        self.info = info
        self.spec: TabletSpec = info.spec
        self.node = info.node
        self.fast_rate = fast_rate
        self.feature4: int | None = None
        self.mode_attempts = 0
        self.mode_switches = 0
        self.lost: DeviceDisconnectedError | None = None
        self._handle = handle
        self._backend = backend
        self._fd: int | None = None
        self._open_fd: Callable[[str], int] = getattr(backend, "open_fd", None) or _default_open_fd
        # Feature reports may come from the consumer while a read thread reads: keep each
        # SET/GET round whole.
        self._lock = threading.Lock()

    # -- lifetime

    def __enter__(self) -> Tablet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the descriptor and the hidapi handle; never raises."""
        fd, self._fd = self._fd, None
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass
        handle, self._handle = self._handle, None
        if handle is not None:
            try:
                handle.close()
            except Exception:  # noqa: BLE001 - closing a vanished device must not raise
                pass

    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return self._handle is None

    def describe(self) -> dict[str, Any]:
        """Facts to record with a capture: model, node, mode switch, ``04 00`` read-back."""
        return {
            "model": self.spec.model,
            "node": self.node,
            "fast_rate": self.fast_rate,
            "feature4": self.feature4,
            "mode_attempts": self.mode_attempts,
            "mode_switches": self.mode_switches,
        }

    # -- errors

    def _mark_lost(self, what: str, exc: BaseException | None = None) -> DeviceDisconnectedError:
        if self.lost is None:
            detail = f": {exc}" if exc is not None and str(exc) else ""
            self.lost = DeviceDisconnectedError(
                f"{self.node}: tablet disconnected ({what} failed{detail})",
                hint="replug the tablet; the take recorded so far is saved",
            )
        return self.lost

    def _live_handle(self) -> Any:
        if self.lost is not None:
            raise self.lost
        if self._handle is None:
            raise DeviceDisconnectedError(f"{self.node}: tablet is closed")
        return self._handle

    def _gone(self) -> bool:
        """The tablet vanished (unplug), as opposed to a refused request: enumeration tells."""
        return not _still_listed(self.node, self._backend)

    # -- feature reports

    def _get_feature(self, report_id: int, length: int) -> bytes:
        return bytes(self._live_handle().get_feature_report(report_id, length))

    def switch_mode(self, *, settle_s: float = 0.0, sleep: Callable[[float], None] = time.sleep) -> None:
        """Put the tablet in Wacom mode (docs/protocol.md section 2); ``04 00`` if ``fast_rate``.

        Args:
            settle_s: seconds to wait first (:data:`SETTLE_S` right after the device appeared).
            sleep: the sleep function (tests record the delay instead of waiting).

        Raises:
            ModeSwitchError: a read-back never confirmed the value.
            DeviceDisconnectedError: the device went away meanwhile.
        """
        if settle_s > 0:
            sleep(settle_s)
        with self._lock:
            for feature in self.spec.init_features:
                self.mode_attempts = self._set_and_confirm(bytes(feature))
            if self.fast_rate:
                self._send_fast_rate()
            self.mode_switches += 1

    def redo_mode_switch(self) -> None:
        """Switch again after a boot-mouse report showed the mode was lost (no settle delay)."""
        self.switch_mode()

    def _set_and_confirm(self, feature: bytes) -> int:
        """SET_FEATURE then GET_FEATURE until ``buf[1]`` matches; returns the attempts used."""
        report_id, value = feature[0], feature[1]
        last = "nothing"
        for attempt in range(1, MODE_SWITCH_RETRIES + 2):
            handle = self._live_handle()
            try:
                sent = handle.send_feature_report(list(feature))
                if sent is not None and sent < 0:  # hidapi returns -1, it does not raise
                    last = f"SET_FEATURE failed ({_handle_error(handle)})"
                    continue
                buf = bytes(handle.get_feature_report(report_id, len(feature)))
            except (OSError, ValueError) as exc:
                if self._gone():
                    raise self._mark_lost("mode switch", exc) from exc
                last = f"GET_FEATURE failed ({exc})"
                continue
            if len(buf) >= 2 and buf[0] == report_id and buf[1] == value:
                return attempt
            last = f"read back {buf.hex(' ') or 'nothing'}"
        if self._gone():
            raise self._mark_lost("mode switch")
        raise ModeSwitchError(
            f"{self.node}: the tablet did not confirm Wacom mode (feature {report_id:02x} {value:02x}: {last}, "
            f"{MODE_SWITCH_RETRIES + 1} attempts)",
            hint="unplug the tablet, plug it in again, wait a second and retry; "
            "make sure no other tablet driver (e.g. OpenTabletDriver) holds it",
        )

    def _send_fast_rate(self) -> None:
        """SET_FEATURE ``04 00``, then record what feature 4 reads back."""
        handle = self._live_handle()
        report_id = FAST_RATE_FEATURE[0]
        try:
            sent = handle.send_feature_report(list(FAST_RATE_FEATURE))
        except (OSError, ValueError) as exc:
            if self._gone():
                raise self._mark_lost("SET_FEATURE 04 00", exc) from exc
            sent, detail = -1, f" ({exc})"
        else:
            detail = f" ({_handle_error(handle)})"
        if sent is not None and sent < 0:
            raise ModeSwitchError(f"{self.node}: SET_FEATURE 04 00 failed{detail}", hint="retry without fast_rate")
        try:
            buf = bytes(handle.get_feature_report(report_id, len(FAST_RATE_FEATURE)))
        except (OSError, ValueError):
            buf = b""
        # Recorded, not required: what report 4 means is unknown (docs/protocol.md section 2).
        self.feature4 = buf[1] if len(buf) >= 2 and buf[0] == report_id else None

    def get_current_tool(self) -> bytes:
        """GET_FEATURE 5: the current-tool record (``05`` + 8 bytes laid out like an enter packet).

        The reply is returned as read; the decoder's ``feed_feature5`` validates and counts it.

        Raises:
            DeviceDisconnectedError: the device is gone.
        """
        with self._lock:
            try:
                return self._get_feature(FEATURE_CURRENT_TOOL, FEATURE_CURRENT_TOOL_LENGTH)
            except (OSError, ValueError) as exc:
                raise self._mark_lost("GET_FEATURE 5", exc) from exc

    def recover_tools(self, target: Feature5Target, t_ns: int = 0) -> np.ndarray:
        """Answer GET_FEATURE 5 requests (one reply per requesting channel).

        Which channel a reply describes comes from the reply itself (docs/protocol.md section 2).

        Args:
            target: a decoder (``feed_feature5``: the records are returned) or the native
                reader (``inject_feature5``: its thread decodes the reply and publishes the
                record through the ring).  A reader in ``hidraw=True`` mode issues the
                ioctl itself and never asks.
            t_ns: time stamp for the recovered records (decoders only).

        Returns:
            The recovered enter records (``SAMPLE_DTYPE``; empty when nothing was asked or
            the target is a reader).
        """
        wanted = target.take_feature5_requests()
        parts = []
        for bit in (1, 2):
            if not wanted & bit:
                continue
            reply = self.get_current_tool()
            feed = getattr(target, "feed_feature5", None)
            if feed is not None:
                parts.append(feed(reply, t_ns))
            else:
                target.inject_feature5(reply)  # type: ignore[attr-defined]
        return np.concatenate(parts) if parts else np.zeros(0, SAMPLE_DTYPE)

    # -- input reports

    def read(self, timeout_ms: int = 100) -> bytes:
        """One input report through hidapi, or ``b""`` when none came within the timeout.

        Raises:
            DeviceDisconnectedError: unplug or read error (also kept in :attr:`lost`).
        """
        if timeout_ms < 1:
            # hidapi's read() with timeout 0 blocks forever (cython-hidapi hid.pyx).
            raise ParameterError(f"read timeout must be at least 1 ms, not {timeout_ms}")
        handle = self._live_handle()
        try:
            data = handle.read(READ_SIZE, timeout_ms)
        except (OSError, ValueError) as exc:
            raise self._mark_lost("read", exc) from exc
        return bytes(data)

    def fileno(self) -> int:
        """A non-blocking read-write descriptor on the node, for the native reader (opened once).

        The tablet owns it: :meth:`close` closes it, so stop the reader first.  On real
        hidraw an unplug makes ``read`` fail with ``EIO`` and ``poll`` report
        ``POLLHUP | POLLERR`` (kernel drivers/hid/hidraw.c); the fake's socketpair
        gives end of file instead.  Readers must treat all three as a disconnect.

        Raises:
            DevicePermissionError: the node may not be opened.
            DeviceDisconnectedError: it is gone.
        """
        if self._fd is None:
            self._live_handle()
            try:
                self._fd = self._open_fd(self.node)
            except PermissionError as exc:
                raise DevicePermissionError(f"{self.node}: permission denied ({exc.strerror})",
                                            hint=_permission_hint()) from exc
            except OSError as exc:
                raise self._mark_lost("open", exc) from exc
        return self._fd


def settle_delay(node: str, *, now: float | None = None) -> float:
    """Seconds still to wait before switching a tablet whose node appeared recently.

    The kernel defers its own switch by 1 s after probe (docs/protocol.md section 2).  The
    node's modification time is when devtmpfs created it (udev's chmod and ACLs change
    only its ctime); a path that is not a file-system node gives 0.
    """
    if not _is_fs_node(node):
        return 0.0
    try:
        born = os.stat(node).st_mtime
    except OSError:
        return 0.0
    age = (time.time() if now is None else now) - born
    return min(SETTLE_S, max(0.0, SETTLE_S - age))


def open_tablet(
    node: str | None = None,
    *,
    backend: Any = None,
    fast_rate: bool = False,
    settle_s: float | None = None,
    sleep: Callable[[float], None] = time.sleep,
) -> Tablet:
    """Find, open and mode-switch a tablet.

    Args:
        node: the node to open (``/dev/hidrawN`` or a symlink to it); default: the only
            supported tablet.
        backend: a hidapi-like module; default :func:`_backend`.
        fast_rate: also send OpenTabletDriver's ``04 00`` (UNVERIFIED; may cost dual track).
        settle_s: wait this long before the mode switch; None (default): whatever is left
            of :data:`SETTLE_S` since the node appeared (:func:`settle_delay`), so a tablet
            plugged in a moment ago gets the kernel's one second and an old one none.
        sleep: the sleep function.

    Returns:
        The open tablet in Wacom mode.

    Raises:
        DeviceNotFoundError: no (supported) tablet, or none at ``node``.
        ParameterError: several tablets and no ``node``.
        DevicePermissionError: the node may not be opened; names the udev fix.
        ModeSwitchError: the tablet did not confirm Wacom mode.
        DeviceDisconnectedError: it went away while opening.
    """
    be = backend if backend is not None else _backend()
    info = select_tablet(node, backend=be)
    check_permission(info.node)
    handle = be.device()
    try:
        handle.open_path(info.path)
    except (OSError, ValueError) as exc:
        check_permission(info.node)
        if not _still_listed(info.node, be):
            raise DeviceNotFoundError(f"{info.node} disappeared before it could be opened") from exc
        raise DeviceNotFoundError(f"{info.node}: hidapi could not open the tablet ({exc})") from exc
    tablet = Tablet(info, handle, be, fast_rate=fast_rate)
    try:
        tablet.switch_mode(settle_s=settle_delay(info.node) if settle_s is None else settle_s, sleep=sleep)
    except BaseException:
        tablet.close()
        raise
    return tablet


# -- portable read thread -------------------------------------------------------------------


class HidapiReadLoop(threading.Thread):
    """Reads a tablet through hidapi on a thread; the fallback where there is no hidraw fd.

    Each report is stamped with ``clock()`` (``time.monotonic_ns``, the reader's
    CLOCK_MONOTONIC) right after ``read`` returns and handed to ``on_report(t_ns, report)``
    on this thread.  A boot-mouse report (mode lost) is handed on, so the decoder forgets
    its tools, and then the mode switch is redone here.  A disconnect ends the loop: it
    is kept in :attr:`error` and passed to ``on_lost``; so is any exception from a
    callback, which also ends the loop.

    Attributes:
        reports: reports handed to ``on_report``.
        mode_losses: boot-mouse reports that triggered a new mode switch.
        error: why the loop ended early (None after a normal stop).
    """

    def __init__(
        self,
        tablet: Tablet,
        on_report: Callable[[int, bytes], object],
        stop_event: threading.Event,
        *,
        on_lost: Callable[[BaseException], object] | None = None,
        timeout_ms: int = 50,
        clock: Callable[[], int] = time.monotonic_ns,
        redo_mode_switch: bool = True,
    ) -> None:
        super().__init__(name=f"penwalk-hidapi-{tablet.node}", daemon=True)
        self.tablet = tablet
        self.on_report = on_report
        self.stop_event = stop_event
        self.on_lost = on_lost
        self.timeout_ms = timeout_ms
        self.clock = clock
        self.redo = redo_mode_switch
        self.reports = 0
        self.mode_losses = 0
        self.error: BaseException | None = None

    def run(self) -> None:
        """Read until ``stop_event`` is set or the device is lost."""
        try:
            while not self.stop_event.is_set():
                report = self.tablet.read(self.timeout_ms)
                if not report:
                    continue
                t_ns = self.clock()
                self.on_report(t_ns, report)
                self.reports += 1
                if self.redo and report[0] == BOOT_MOUSE_REPORT[0] and len(report) == BOOT_MOUSE_REPORT[1]:
                    self.mode_losses += 1
                    self.tablet.redo_mode_switch()
        except BaseException as exc:  # noqa: BLE001 - a thread's exception cannot reach its owner otherwise
            self.error = exc
            if self.on_lost is not None:
                self.on_lost(exc)
