"""Write the installable Blender add-on zip (File > Import of penwalk footprints and keyframes).

Install it in Blender 5.0 with Edit > Preferences > Add-ons > Install from Disk, then
enable "penwalk".  The add-on needs no penwalk installation inside Blender.
"""

from __future__ import annotations

import argparse
import sys

from ..blender_addon.bundle import build_zip


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``penwalk blender-addon``."""
    parser.add_argument(
        "-o",
        "--output",
        default="penwalk_blender.zip",
        metavar="ZIP",
        help="the zip to write (default: penwalk_blender.zip)",
    )


def run(args: argparse.Namespace) -> int:
    """Write the zip and say where it went."""
    names = build_zip(args.output)
    print(
        f"penwalk: wrote {args.output} ({len(names)} files); in Blender: Edit > Preferences > "
        "Add-ons > Install from Disk, then enable 'penwalk'",
        file=sys.stderr,
    )
    return 0
