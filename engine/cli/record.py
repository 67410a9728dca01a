"""Record a take on a real tablet: footprints live, every report kept.

Opens the Wacom Intuos/Intuos2 (``-d NODE``, or the only one connected), switches it to
Wacom mode, and runs the native reader thread on its hidraw node: the window shows the
pens and footprints live; TAKE.hid receives every report as it arrives (flushed at
least once a second, so a crash loses at most a second); TAKE.footprints.json and the
exports are written when the take ends: Esc or Ctrl-C, --duration, or an unplug (the
take so far is saved and you are told).  With --web the take comes from a page on a
touch screen instead (penwalk.cli._web; docs/web.md).
"""

from __future__ import annotations

import argparse
import json
import os
import stat
import sys
import threading
from typing import Any

from ..capture import CaptureWriter, pause_comment
from ..errors import ParameterError
from ..hidraw_info import device_header_for
from ..sources import FdSource, HidapiSource
from ._run import run_take_command
from ._takeopts import add_take_arguments, config_from_args
from ._web import add_web_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``penwalk record``."""
    p.add_argument("-d", "--device", metavar="NODE", help="the tablet's node (default: the only one connected)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds (default: Esc / Ctrl-C)")
    p.add_argument("--hidapi", action="store_true",
                   help="read through hidapi on a thread instead of the native reader on the hidraw node "
                        "(the default where there is no hidraw node)")
    p.add_argument("--fast-rate", action="store_true",
                   help="also send OpenTabletDriver's 04 00 init (UNVERIFIED: may trade dual track for rate)")
    add_web_arguments(p)
    add_take_arguments(p)


def _is_hidraw(fd: int) -> bool:
    """A character device: the native reader may issue HIDIOCGFEATURE on it itself."""
    try:
        return stat.S_ISCHR(os.fstat(fd).st_mode)
    except OSError:
        return False


def device_service(tablet: Any) -> Any:
    """Upkeep run on each wake: answer GET_FEATURE 5 requests, redo a lost mode switch."""

    def service(source: FdSource) -> None:
        reader = source.reader
        if reader.take_mode_lost():
            print("penwalk: the tablet fell back to boot-mouse mode; switching it back", file=sys.stderr)
            tablet.redo_mode_switch()
        if not source.reader.hidraw and hasattr(reader, "take_feature5_requests"):
            tablet.recover_tools(reader)

    return service


def run(args: argparse.Namespace) -> int:
    """Record until the user stops, the duration ends or the tablet goes away."""
    from .. import device

    if args.web:  # the take comes from a page on a touch screen, not from a tablet
        from ._web import run_web

        return run_web(args)
    if args.duration is not None and not args.duration > 0:
        raise ParameterError(f"--duration must be positive seconds, not {args.duration}")
    config = config_from_args(args)
    tablet = device.open_tablet(args.device, fast_rate=args.fast_rate)
    try:
        native_path = not args.hidapi and sys.platform.startswith("linux")
        fd = tablet.fileno() if native_path else None
        hidraw = fd is not None and _is_hidraw(fd)
        header = device_header_for(fd if hidraw else None, tablet.spec)
        hid_path = config.path(".hid")
        assert hid_path is not None  # -o is required
        hid_path.parent.mkdir(parents=True, exist_ok=True)
        # Not atomic on purpose: the capture grows as the take goes, so a crash keeps it.
        with CaptureWriter(hid_path, header.descriptor, header.name, header.bus, header.vendor_id,
                           header.product_id, header.phys) as writer:
            writer.comment("penwalk record " + json.dumps(tablet.describe(), sort_keys=True))
            source: Any
            if fd is not None:
                source = FdSource(fd, hidraw=hidraw, capture=writer, service=device_service(tablet))
            else:
                source = HidapiSource(tablet, capture=writer)
            timer = None
            if args.duration is not None:
                # Ends the take as a normal stop: the reader stops, the consumer drains and finishes.
                timer = threading.Timer(args.duration, source.request_stop)
                timer.daemon = True
                timer.start()
            print(f"penwalk: recording from {tablet.spec.model} on {tablet.node} into {hid_path} "
                  "(Esc or Ctrl-C to stop)", file=sys.stderr)
            try:
                def mark_pauses(session: Any) -> None:
                    # Space pauses/resumes: mark it in the capture so a replay reproduces the take.
                    session.on_pause_change = lambda paused, t: writer.comment(pause_comment(paused, t))

                session = run_take_command(source, tablet.spec, config, args,
                                           device=f"{tablet.spec.model} {tablet.node}", live=True,
                                           configure=mark_pauses)
            finally:
                if timer is not None:
                    timer.cancel()
    finally:
        tablet.close()
    return 1 if session.lost else 0
