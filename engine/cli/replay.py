"""Replay a capture through the whole pipeline (footprints, exports, window).

Reads a hid-recorder capture (PROTOCOL.md section 8) at recorded speed, a factor or as
fast as possible, through the same ring, consumer and segmenter as a live tablet, and
writes TAKE.hid (a copy of the input), TAKE.footprints.json and the exports.
"""

from __future__ import annotations

import argparse
import sys

from ..sources import capture_format, parse_speed
from ._run import run_take_command
from ._takeopts import add_take_arguments, config_from_args, display_available


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``penwalk replay``."""
    p.add_argument("capture", metavar="CAPTURE", help="hid-recorder (.hid) or evemu-record capture")
    p.add_argument("--speed", default=None, metavar="realtime|max|FACTOR",
                   help="replay pace (default: realtime with a window, max without)")
    add_take_arguments(p)


def run(args: argparse.Namespace) -> int:
    """Replay the capture; 0 on success."""
    fmt = capture_format(args.capture)  # evemu or hid-recorder, told by content
    spec = fmt.spec(args.capture)  # fails early, with the line, on a bad header
    windowed = not args.no_window and display_available()
    speed = parse_speed(args.speed if args.speed is not None else ("realtime" if windowed else "max"))
    # Spans the recorder marked as paused (space): replaying honours them, so the take comes out the same.
    config = config_from_args(args, capture_copy_from=args.capture, paused=fmt.pause_spans(args.capture),
                              capture_suffix=fmt.suffix)
    source = fmt.source(args.capture, speed=speed)
    pace = "as fast as possible" if speed == 0 else ("at recorded speed" if speed == 1 else f"at {speed:g}x")
    print(f"penwalk: replaying {args.capture} {pace} (Ctrl-C stops and saves)", file=sys.stderr, flush=True)
    run_take_command(source, spec, config, args, device=f"replay of {args.capture}")
    return 0
