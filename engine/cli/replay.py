"""Replay a capture through the whole pipeline (footprints, exports, window).

Reads a hid-recorder capture (PROTOCOL.md section 8) at recorded speed, a factor or as
fast as possible, through the same ring, consumer and segmenter as a live tablet, and
writes TAKE.hid (a copy of the input), TAKE.footprints.json and the exports.
"""

from __future__ import annotations

import argparse
import sys

from ..capture import read_header, read_pause_spans
from ..sources import CaptureReplaySource, parse_speed
from ..tablets import DEFAULT_TABLET_MODEL, find_tablet, tablet_by_model
from ..web.pointerlog import is_pointer_log
from ._run import run_take_command
from ._takeopts import add_take_arguments, config_from_args, display_available


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``penwalk replay``."""
    p.add_argument("capture", metavar="CAPTURE", help="hid-recorder capture (.hid)")
    p.add_argument("--speed", default=None, metavar="realtime|max|FACTOR",
                   help="replay pace (default: realtime with a window, max without)")
    add_take_arguments(p)


def run(args: argparse.Namespace) -> int:
    """Replay the capture; 0 on success."""
    if is_pointer_log(args.capture):  # a browser take (penwalk.web), told by its content
        from ._web import run_pointer_replay

        return run_pointer_replay(args)
    header = read_header(args.capture)  # fails early, with the line, on a bad header
    spec = find_tablet(header.vendor_id, header.product_id) or tablet_by_model(DEFAULT_TABLET_MODEL)
    windowed = not args.no_window and display_available()
    speed = parse_speed(args.speed if args.speed is not None else ("realtime" if windowed else "max"))
    # Spans the recorder marked as paused (space): replaying honours them, so the take comes out the same.
    config = config_from_args(args, capture_copy_from=args.capture, paused=read_pause_spans(args.capture))
    source = CaptureReplaySource(args.capture, speed=speed)
    pace = "as fast as possible" if speed == 0 else ("at recorded speed" if speed == 1 else f"at {speed:g}x")
    print(f"penwalk: replaying {args.capture} {pace} (Ctrl-C stops and saves)", file=sys.stderr, flush=True)
    run_take_command(source, spec, config, args, device=f"replay of {args.capture}")
    return 0
