"""Replay a capture through the whole pipeline (footprints, exports, window).

    penwalk replay walk.hid                     # walk.footprints.json and the exports beside it
    penwalk replay take.evemu --speed max -o again --no-window

Reads a capture (any format ``penwalk.sources.formats`` tells apart) at recorded speed, a
factor or flat out, through the same ring, consumer and segmenter as a live tablet, and
writes the take's capture, footprints and exports.  Naming, --force, interrupts and a
replay ended early: docs/cli.md; every output all or none: docs/outputs.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from typing import Any

from ..run.fileio import same_file
from ..sources import parse_speed
from ..take.edits import edits_path, load_edits
from ._blender import add_blender_argument, check_blender_speed
from ._capture_args import add_capture_arguments, open_capture
from ._run import (
    add_output_arguments,
    capture_stem,
    plan_take_outputs,
    record_replay_extent,
    replay_stop,
    replayed_part,
    run_take_command,
    take_file,
)
from ._takeopts import add_take_arguments, check_left_serial, config_from_args, display_available


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``penwalk replay``."""
    p.add_argument("capture", metavar="CAPTURE", help="hid-recorder (.hid) or evemu-record capture")
    p.add_argument("--speed", default=None, metavar="realtime|max|FACTOR",
                   help="replay pace (default: realtime with a window or --blender, max without)")
    add_take_arguments(p, output_required=False)
    add_capture_arguments(p)
    add_output_arguments(p)
    add_blender_argument(p)


def run(args: argparse.Namespace) -> int:
    """Replay the capture; 0 on success."""
    capture = open_capture(args.capture, args)  # format by content; fails early on a bad header or unknown tablet
    spec = capture.spec
    check_left_serial(args, capture)
    own_take = capture_stem(args.capture)
    if args.output is None:
        args.output = os.fspath(own_take)  # walk.hid -> walk.footprints.json and the exports beside it
    windowed = not args.no_window and display_available()
    paced = windowed or args.blender is not None  # Blender sees the walk as it was walked
    speed = parse_speed(args.speed if args.speed is not None else ("realtime" if paced else "max"))
    check_blender_speed(args, speed)
    copy_to = take_file(args.output, capture.format.suffix)
    in_place = same_file(copy_to, args.capture)  # the take's capture is the input itself: never copied onto itself
    # Spans the recorder marked as paused (space): replaying honours them, so the take comes out the same.
    config = config_from_args(args, capture_copy_from=None if in_place else args.capture, paused=capture.paused,
                              capture_suffix=capture.format.suffix)
    config = dataclasses.replace(config, params=dataclasses.replace(config.params,
                                                                    feet=capture.feet_for(config.params.feet)))
    plan = plan_take_outputs(config, args, inputs=[args.capture, args.floorplan], keeps_edits=True)
    if not args.no_edits and edits_path(args.output).is_file():
        load_edits(edits_path(args.output))  # a malformed edits file is refused before the take runs
    # Re-replaying a take that was ended early (its capture kept whole) stops where it stopped.
    stop = replay_stop(args.capture) if in_place else None
    with replayed_part(args.capture, stop) as path:
        if stop is not None:
            print(f"penwalk: {take_file(own_take, '.footprints.json')} was ended after {stop} reports of "
                  f"{args.capture}; replaying up to there (-o ANOTHER replays the whole capture)",
                  file=sys.stderr)
            capture = open_capture(path, args)
        source = capture.source(speed)  # a take cut off mid-write replays up to its last whole line
        pace = "as fast as possible" if speed == 0 else ("at recorded speed" if speed == 1 else f"at {speed:g}x")
        print(f"penwalk: replaying {args.capture} {pace} (Ctrl-C stops and saves)", file=sys.stderr, flush=True)

        def take_ended(session: Any) -> None:
            report_truncation(source, args.capture)
            if in_place:
                record_replay_extent(session.take, args.capture, source,
                                     ended_early=session.quit_requested or stop is not None)

        def configure(session: Any) -> None:
            bind = getattr(source, "bind_session", None)  # a browser take's actions
            if bind is not None:
                bind(session)
            if not args.no_edits and edits_path(args.output).is_file():
                # The take's footstep edits (docs/edits.md), applied when the replay ends (the capture stays
                # as it was); the window's follow them.
                session.editor.load_base(edits_path(args.output), lambda line: print(f"penwalk: {line}",
                                                                                      file=sys.stderr))

        _, status = run_take_command(source, spec, config, args, device=f"replay of {args.capture}", plan=plan,
                                     configure=configure, on_take_end=take_ended)
    return status


def report_truncation(source: Any, name: str) -> None:
    """Say so when the capture's last line was cut off and dropped."""
    if getattr(source, "truncated_tail", False):
        print(f"penwalk: {name}: the last line was cut off (the take ended mid-write); "
              f"recovered the {source.reports} whole reports before it", file=sys.stderr)
