"""Write a simulated two-pen walk: a hid-recorder capture plus its ground truth.

``penwalk simulate -o walk.hid --path straight --steps 10 --seed 0`` writes
``walk.hid`` (the reports an Intuos2 9x12 would send for two pens walking that path,
with the real descriptor) and ``walk.truth.json`` (the intended footprints), each
atomically.  The same arguments always give the same files.  See
``penwalk.simulate`` for what is modelled.
"""

from __future__ import annotations

import argparse
import sys

from ..evsimulate import DEVICES
from ..simulate import PATHS, simulate_walk
from ..tablets import DEFAULT_TABLET_MODEL
from . import _evdevcli


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``penwalk simulate``."""
    p.add_argument("-o", "--output", required=True, metavar="CAPTURE", help="capture to write (e.g. walk.hid)")
    p.add_argument("--path", choices=PATHS, default="straight", help="what the walker does (default: straight)")
    p.add_argument("--steps", type=int, default=10, help="footprints to plant (default: 10)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--scale", type=float, default=25.0, help="floor-plan scale: 1 tablet mm = N world mm (default 25)")
    p.add_argument("--tablet", default=DEFAULT_TABLET_MODEL, metavar="MODEL", help="tablet model (%(default)s)")
    p.add_argument("--heading", type=float, default=0.0, metavar="DEG",
                   help="initial heading, 0 = toward the top edge, + = counterclockwise")  # fmt: skip
    p.add_argument(
        "--slide-threshold", type=float, default=5.0, metavar="MM", help="slide rule threshold for the truth"
    )
    p.add_argument("--press-on", type=float, default=0.08, metavar="P", help="contact threshold for the truth")
    p.add_argument("--press-off", type=float, default=0.04, metavar="P", help="release threshold for the truth")
    p.add_argument("--no-pause", action="store_true", help="no mid-walk pause with both pens lifted away")
    p.add_argument("--device", choices=("intuos2", *DEVICES), default="intuos2",
                   help="intuos2: a hid-recorder capture of two pens (default); touch: an evemu capture of two "
                        "fingers on a touch screen; pen-evdev: an evemu capture of one pen on a modern tablet")


def run(args: argparse.Namespace) -> int:
    """Simulate and write; 0 on success."""
    if args.device != "intuos2":
        return _evdevcli.simulate(args)
    walk = simulate_walk(
        args.path,
        args.steps,
        args.seed,
        tablet_model=args.tablet,
        scale=args.scale,
        heading_deg=args.heading,
        slide_threshold_mm=args.slide_threshold,
        press_on=args.press_on,
        press_off=args.press_off,
        pause=not args.no_pause,
    )
    capture_path, truth_path = walk.write(args.output)
    footprints = walk.truth["footprints"]
    print(
        f"penwalk simulate: wrote {capture_path} ({len(walk.events)} reports, {walk.duration_s:.1f} s, "
        f"{walk.spec.model}, pens left {walk.pens['left']} / right {walk.pens['right']}) and {truth_path} "
        f"({len(footprints)} footprints, {args.path} path, seed {args.seed})",
        file=sys.stderr,
    )
    return 0
