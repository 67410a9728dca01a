"""Write a simulated two-pen walk: a hid-recorder capture plus its ground truth.

``penwalk simulate -o walk.hid --path straight --steps 10 --seed 0`` writes
``walk.hid`` (the reports an Intuos2 9x12 would send for two pens walking that path,
with the real descriptor) and ``walk.truth.json`` (the intended footprints);
``--device touch|pen-evdev`` writes an evemu capture (``walk.evemu``) instead.  The
same arguments always give the same files.  See ``penwalk.simulate.intuos`` for what is
modelled.

Outputs (docs/outputs.md): the capture's name must end in its format's suffix (.hid,
or .evemu for the evdev devices); a file that exists is refused unless --force; the
capture and its truth are written together or not at all.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import OutputError
from ..formats.evemu import SUFFIX as EVEMU_SUFFIX
from ..run.fileio import OutputPlan, check_output_name
from ..simulate.evdev import DEVICES
from ..simulate.intuos import PATHS, simulate_walk, truth_path_for
from ..tablets import DEFAULT_TABLET_MODEL
from ..take.world import DEFAULT_SCALE
from . import _evdevcli
from ._validate import option_name, refuse_given

HID_SUFFIX = ".hid"  # a hid-recorder capture (sources.formats: hid-recorder)

# The options of the Intuos2 walk alone (penwalk.simulate.intuos), by argparse destination, with their
# defaults (and --tablet's, DEFAULT_TABLET_MODEL): the evdev walks (penwalk.simulate.evdev) take --steps
# and --seed only.  The options themselves default to None, so one given with its default's value is
# seen as given (and refused with another device); ``run`` fills the defaults in.
INTUOS2_DEFAULTS = {"path": "straight", "scale": DEFAULT_SCALE, "heading": 0.0, "slide_threshold": 5.0,
                    "press_on": 0.08, "press_off": 0.04, "no_pause": False, "tablet": DEFAULT_TABLET_MODEL}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``penwalk simulate``."""
    p.add_argument("-o", "--output", required=True, metavar="CAPTURE", help="capture to write (e.g. walk.hid)")
    only = INTUOS2_DEFAULTS  # their defaults, applied by ``run``
    p.add_argument("--path", choices=PATHS, default=None, help=f"what the walker does (default: {only['path']})")
    p.add_argument("--steps", type=int, default=10, help="footprints to plant (default: 10)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--scale", type=float, default=None,
                   help=f"floor-plan scale: 1 tablet mm = N world mm (default {only['scale']:g})")
    p.add_argument("--tablet", default=None, metavar="MODEL", help=f"tablet model ({DEFAULT_TABLET_MODEL})")
    p.add_argument("--heading", type=float, default=None, metavar="DEG",
                   help="initial heading, 0 = toward the top edge, + = counterclockwise")  # fmt: skip
    p.add_argument("--slide-threshold", type=float, default=None, metavar="MM",
                   help="slide rule threshold for the truth")
    p.add_argument("--press-on", type=float, default=None, metavar="P",
                   help="contact threshold for the truth")
    p.add_argument("--press-off", type=float, default=None, metavar="P",
                   help="release threshold for the truth")
    p.add_argument("--no-pause", action="store_true", default=None, help="no mid-walk pause with both pens lifted away")
    p.add_argument("--device", choices=("intuos2", *DEVICES), default="intuos2",
                   help="intuos2: a hid-recorder capture of two pens (default); touch: an evemu capture of two "
                        "fingers on a touch screen; pen-evdev: an evemu capture of one pen on a modern tablet")
    p.add_argument("--force", action="store_true", help="replace the capture and its truth if they exist")


def plan_outputs(args: argparse.Namespace) -> OutputPlan:
    """The capture and its truth, checked: the capture's suffix fits its format, neither exists unless --force.

    Raises:
        OutputError: a name that does not fit, an existing file, a folder that cannot be written.
    """
    capture = check_output_name(args.output, "-o")
    suffix = HID_SUFFIX if args.device == "intuos2" else EVEMU_SUFFIX
    what = "a hid-recorder capture" if args.device == "intuos2" else "an evemu capture"
    if capture.suffix.lower() != suffix:
        raise OutputError(f"-o {capture}: --device {args.device} writes {what}, whose name ends in {suffix}",
                          hint=f"name it e.g. -o {capture.with_name(capture.name.split('.')[0] or 'walk')}{suffix}")
    plan = OutputPlan(force=args.force)
    plan.add(capture, "-o")
    plan.add(truth_path_for(capture), "-o (its truth)")
    return plan


def run(args: argparse.Namespace) -> int:
    """Simulate and write; 0 on success."""
    refuse_given([option_name(dest) for dest in INTUOS2_DEFAULTS
                  if args.device != "intuos2" and getattr(args, dest) is not None],
                 f"the Intuos2 walk, not with --device {args.device}",
                 hint=f"--device {args.device} takes --steps and --seed (docs/simulation.md)")
    for dest, default in INTUOS2_DEFAULTS.items():
        if getattr(args, dest) is None:
            setattr(args, dest, default)
    plan = plan_outputs(args)
    if args.device != "intuos2":
        return _evdevcli.simulate(args, plan)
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
    with plan:
        capture_path, truth_path = walk.write(args.output)
    footprints = walk.truth["footprints"]
    print(
        f"penwalk simulate: wrote {capture_path} ({len(walk.events)} reports, {walk.duration_s:.1f} s, "
        f"{walk.spec.model}, pens left {walk.pens['left']} / right {walk.pens['right']}) and {truth_path} "
        f"({len(footprints)} footprints, {args.path} path, seed {args.seed})",
        file=sys.stderr,
    )
    return 0
