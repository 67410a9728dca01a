"""What ``record``, ``replay`` and ``demo`` share: the window, the take, the exports, the summary."""

from __future__ import annotations

import asyncio
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..pipeline import TakeConfig, TakeSession, run_take
from ..tablets import TabletSpec
from ._takeopts import display_available, motion_from_args


def run_take_command(source: Any, spec: TabletSpec, config: TakeConfig, args: Any, *, device: str,
                     live: bool = False, configure: Callable[[TakeSession], None] | None = None) -> TakeSession:
    """Run a take for a CLI verb: window if wanted and possible, files, exports, screenshot, summary.

    With a window the engine runs on a thread of its own and the window on the main thread
    (``run_take_beside_window``), so frames never delay the engine; pyglet is imported only then.
    """
    session = TakeSession(spec, config, device=device, live=live)
    session.take.params.update(motion_from_args(args))  # the take records its motion options
    if configure is not None:
        configure(session)
    windowed = not args.no_window and display_available()
    if not windowed and not args.no_window and not args.screenshot:
        print("penwalk: no display; running headless (use --screenshot F.png to see the final frame)",
              file=sys.stderr)
    try:
        if windowed:
            from ..view.beside import run_take_beside_window
            from ..view.window import PenwalkWindow

            run_take_beside_window(source, spec, config, session=session,
                                   make_window=lambda s: PenwalkWindow(s, floorplan=args.floorplan))
        else:
            asyncio.run(run_take(source, spec, config, session=session))
    except KeyboardInterrupt:
        # run_take saved the files in its finally block; make the exports too.
        print("penwalk: interrupted", file=sys.stderr)
    written = finish_outputs(session, args)
    summarize(session, written)
    return session


def finish_outputs(session: TakeSession, args: Any) -> list[Path]:
    """Exports next to the take and the optional screenshot; returns what was written."""
    written: list[Path] = []
    cfg = session.config
    if cfg.footprints_path is not None:
        written.append(cfg.footprints_path)
    hid = cfg.path(".hid")
    if hid is not None and hid.exists():
        written.append(hid)
    if cfg.output is not None:
        from .export import write_default_exports

        stem = Path(os.fspath(cfg.output))
        written.extend(write_default_exports(session.take, stem, fps=cfg.fps))
        npz = cfg.path(".samples.npz")
        if npz is not None and npz.exists():
            written.append(npz)
        if session.has_samples:
            from ..fullframe import write_fullframe_exports

            written.extend(write_fullframe_exports(session, session.take, stem, cfg.fps))
    if getattr(args, "screenshot", None):
        from ..view.window import render_screenshot

        render_screenshot(session, args.screenshot, floorplan=args.floorplan)
        written.append(Path(args.screenshot))
    return written


def check_summary(take: Any) -> str:
    """The take's warnings and pauses (``penwalk.takecheck``), e.g. ``2 warnings, 1 pause (1 held)``."""
    from ..takecheck import check_take

    return check_take(take).summary()


def summarize(session: TakeSession, written: list[Path]) -> None:
    """One-paragraph summary on stderr."""
    take = session.take
    n_left = len(take.of_foot("left"))
    n_right = len(take.of_foot("right"))
    print(f"penwalk: {len(take.footprints)} footprints ({n_left} left, {n_right} right) "
          f"in {take.duration:.1f} s from {session.samples_seen} samples; {check_summary(take)}", file=sys.stderr)
    if session.lost:
        print(f"penwalk: the device was lost ({session.lost}); everything recorded so far is saved",
              file=sys.stderr)
    for path in written:
        print(f"  wrote {path}", file=sys.stderr)
