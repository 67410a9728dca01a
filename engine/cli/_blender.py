"""``--blender HOST:PORT:TOKEN`` of ``record`` and ``replay``: the take streamed live to Blender (docs/blender-live.md).

>>> from penwalk.cli._blender import check_blender
>>> check_blender("127.0.0.1:9123:Zm9vYmFyYmF6cXV1eA").port
9123
"""

from __future__ import annotations

import argparse
from typing import Any

from ..errors import ParameterError
from ..formats.livelink import Address, LinkError, parse_address

HINT = ("copy the --blender string the add-on's Connect panel shows (3D View sidebar, penwalk tab; "
        "docs/blender-live.md)")


def add_blender_argument(p: argparse.ArgumentParser) -> None:
    """The ``--blender`` option."""
    p.add_argument("--blender", metavar="HOST:PORT:TOKEN",
                   help="stream the take to a running Blender whose penwalk add-on is listening (its Connect "
                        "panel shows this string); replay only at --speed realtime (docs/blender-live.md)")


def check_blender(text: str) -> Address:
    """The listener's address, or one line and a hint.

    Raises:
        ParameterError: not ``HOST:PORT:TOKEN`` as the panel shows it.
    """
    try:
        return parse_address(text)
    except LinkError as exc:
        raise ParameterError(f"--blender {exc}", hint=HINT) from None


def check_blender_speed(args: Any, speed: float) -> None:
    """``replay --blender`` streams at recorded speed only: Blender sees the walk as it was walked.

    Raises:
        ParameterError: another speed.
    """
    if getattr(args, "blender", None) is not None and speed != 1:
        raise ParameterError(f"--blender streams a replay at --speed realtime only, not {args.speed}",
                             hint="leave --speed out or give --speed realtime with --blender")
