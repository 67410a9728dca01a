"""What ``record``, ``replay`` and ``demo`` share: the take's outputs, the window, the take, the summary.

A take's files (``penwalk.run.fileio``, docs/outputs.md): every file the take may write is
checked before the take starts (``plan_take_outputs``): none may exist unless
``--force``, none may be an input; at the end the footprints JSON, the capture copy,
the samples, the exports and the screenshot are staged and renamed together
(``finish_outputs``), so a take is written whole or not at all, and a take replaced
with ``--force`` keeps none of the old take's files beside the new ones.  A take that
fails (an exception, a damaged input) writes nothing; a signal during its exports
saves the take without the exports not yet finished.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from ..errors import OutputError
from ..export.registry import BY_KIND, ON_REQUEST, default_exports
from ..run.engine_loop import run_engine
from ..run.fileio import OutputCollisionError, OutputPlan, check_output_name, same_file
from ..run.pipeline import TakeConfig, TakeSession, run_take
from ..sources.formats import CAPTURE_FORMATS
from ..tablets import TabletSpec
from ..take.edits import edits_path
from ._signals import Interrupted, SignalLog, exit_status, signals_deferred, signals_raise, take_stop_signals
from ._takeopts import display_available, take_params_from_args
from ._tuning import batch_tuning, live_tuning

# Files named after the take stem, besides the footprints JSON, the capture (TakeConfig.capture_suffix)
# and the exports.
SAMPLES_SUFFIX = ".samples.npz"


def add_output_arguments(p: argparse.ArgumentParser) -> None:
    """``--force``, ``--stp`` and ``--bvh``, the output options every take verb has besides the take options."""
    p.add_argument("--force", action="store_true",
                   help="replace an existing take of that name (its old files are all replaced or removed); "
                        "without it a take that exists is never overwritten")
    p.add_argument("--stp", action="store_true",
                   help="also write TAKE.stp (Character Studio footsteps; grammar UNVERIFIED against 3ds Max: "
                        "TAKE.ms is the route into 3ds Max)")
    p.add_argument("--bvh", action="store_true",
                   help="also write TAKE.bvh (the humanoid walking, one line per frame: large for long takes; "
                        "docs/character.md)")


def take_file(stem: str | os.PathLike[str], suffix: str) -> Path:
    """``stem`` + ``suffix`` (``walk`` + ``.hid`` -> ``walk.hid``)."""
    return Path(f"{os.fspath(stem)}{suffix}")


def plan_take_outputs(config: TakeConfig, args: Any, *, inputs: Iterable[str | os.PathLike[str]] = (),
                      force: bool | None = None, keeps_edits: bool = False) -> OutputPlan:
    """Check every file the take may write, before anything runs.

    Args:
        config: the take's configuration (``output`` is the stem).
        args: the verb's options (``footprints``, ``screenshot``, ``stp``, ``bvh``, ``force``).
        inputs: the take's input files (the capture, the floor plan).
        force: overrides ``args.force`` (the demo's own folder).
        keeps_edits: the take is the one ``TAKE.edits.json`` was made on (a replay), so the
            file stays and applies; else (a new performance) it is one of the take's outputs,
            refused when it exists without --force and, with it, removed unless the take writes it.

    Raises:
        OutputError: an output exists (without --force), is an input (a replay's edits
            too), is not a regular file, or cannot be written.
    """
    stem = check_output_name(os.fspath(config.output) if config.output is not None else "", "-o")
    inputs = [p for p in [*inputs, getattr(args, "character", None)] if p]  # a character file is never written over
    plan = OutputPlan(inputs=inputs, force=bool(args.force if force is None else force), stem=stem)
    if args.footprints is not None:
        plan.add(args.footprints, "--footprints")
    else:
        plan.add(take_file(stem, ".footprints.json"), "-o")
    # A take's capture in any format is part of it: an old take's TAKE.hid must not stay beside a new TAKE.evemu.
    captures = [config.capture_suffix, *(f.suffix for f in CAPTURE_FORMATS)]
    suffixes = list(dict.fromkeys([*captures, *(s for s, _ in default_exports()), SAMPLES_SUFFIX,
                                   *(s for s, _ in default_exports(full_frame=True))]))  # each once
    suffixes += [BY_KIND[kind].suffix for kind in ON_REQUEST if getattr(args, kind, False)]
    for suffix in suffixes:
        target = take_file(stem, suffix)
        if suffix in captures and any(same_file(target, p) for p in inputs):
            continue  # replaying a capture under its own name: the input is the take's capture, never written
        plan.add(target, "-o")
    if not keeps_edits:  # the old take's footstep edits (docs/edits.md) are not a new performance's
        plan.add(edits_path(stem), "-o")
    if getattr(args, "screenshot", None) is not None:
        plan.add(args.screenshot, "--screenshot")
    if keeps_edits:  # the take's own edits: read by the replay, written only by its window's editor
        _refuse_edits_as_output(edits_path(stem), [(args.footprints, "--footprints"),
                                                   (getattr(args, "screenshot", None), "--screenshot")])
    # Replaced as a whole: an old take's files the new one does not write go too.
    plan.remove_if_stale([*plan.outputs, *(take_file(stem, BY_KIND[kind].suffix) for kind in ON_REQUEST)])
    return plan


def _refuse_edits_as_output(edits: Path, named: Iterable[tuple[str | None, str]]) -> None:
    for path, option in named:
        if path is not None and (os.path.abspath(path) == os.path.abspath(edits) or same_file(path, edits)):
            raise OutputError(f"{option} {path} is the take's footstep edits {edits} (docs/edits.md)",
                              hint=f"write {option} under another name")


def capture_stem(capture: str | os.PathLike[str]) -> Path:
    """The take a capture is named for: ``walk.hid`` -> ``walk``, ``take.pointer.jsonl`` -> ``take``.

    Its format's suffix is dropped (any format's, whatever the content), else its last suffix.
    """
    path = Path(capture)
    for suffix in sorted((f.suffix for f in CAPTURE_FORMATS), key=len, reverse=True):
        if path.name.lower().endswith(suffix) and len(path.name) > len(suffix):
            return path.with_name(path.name[: -len(suffix)])
    return path.with_suffix("")


# The footprints JSON's ``source`` keys a replay of a capture under its own name fills:
# the capture, and, when the replay was ended early, how far it had fed it.
REPLAYED_CAPTURE = "capture"
REPLAYED_REPORTS = "replayed_reports"


def record_replay_extent(take: Any, capture: str | os.PathLike[str], source: Any, ended_early: bool) -> None:
    """Note in the take (its footprints JSON's ``source``) which capture it replayed, and how far.

    A take replayed under the capture's own name has no copy of its own cut where the
    replay stopped: an early end (Esc, Ctrl-C, a signal) records the reports fed
    (``source.reports``, what ``penwalk.run.record.copy_replayed_capture`` copies up to),
    so a later replay or export of the take stops there too (``replay_stop``).
    """
    take.source[REPLAYED_CAPTURE] = os.path.basename(os.fspath(capture))
    reports = getattr(source, "reports", None)
    if ended_early and isinstance(reports, int):
        take.source[REPLAYED_REPORTS] = reports
    else:
        take.source.pop(REPLAYED_REPORTS, None)


def replay_stop(capture: str | os.PathLike[str], stem: str | os.PathLike[str] | None = None) -> int | None:
    """How far the take of ``capture`` was replayed when it was ended early (None: all of it).

    Read from the footprints JSON of ``stem`` (default: the capture's own take,
    ``capture_stem``) when it names this capture; a missing or unreadable one says nothing.
    """
    from ..take.footprints import load_take

    footprints = take_file(stem if stem is not None else capture_stem(capture), ".footprints.json")
    if not footprints.is_file():
        return None
    try:
        take = load_take(footprints)
    except Exception:  # noqa: BLE001 - not a take of ours: it stops nothing
        return None
    reports = take.source.get(REPLAYED_REPORTS)
    named = take.source.get(REPLAYED_CAPTURE)
    if not isinstance(reports, int) or isinstance(reports, bool) or reports < 0 or not isinstance(named, str):
        return None
    if not same_file(footprints.parent / named, capture):
        return None
    return reports


@contextlib.contextmanager
def replayed_part(capture: str | os.PathLike[str], reports: int | None) -> Iterator[str]:
    """The capture as far as ``reports`` (a private temporary copy), or the capture itself when None.

    The copy is what ``penwalk.run.record.copy_replayed_capture`` makes of an interrupted
    replay, so replaying it feeds exactly what the interrupted replay fed.
    """
    if reports is None:
        yield os.fspath(capture)
        return
    import tempfile

    from ..run.record import copy_replayed_capture

    with tempfile.TemporaryDirectory(prefix="penwalk-replayed-") as folder:
        part = os.path.join(folder, Path(capture).name)
        with open(part, "xb") as out:
            copy_replayed_capture(capture, out, reports)
        yield part


def run_take_command(source: Any, spec: TabletSpec, config: TakeConfig, args: Any, *, device: str,
                     plan: OutputPlan, live: bool = False,
                     configure: Callable[[TakeSession], None] | None = None,
                     on_take_end: Callable[[TakeSession], None] | None = None) -> tuple[TakeSession, int]:
    """``run_verb_take`` with ``--blender``'s live link (``penwalk.run.blender_link``) when asked for.

    The link hears the take's events from its start; the take as it ended (its files written)
    is sent last, and the link is closed whatever ended the take.
    """
    links: list[Any] = []

    def configure_with_link(session: TakeSession) -> None:
        if configure is not None:
            configure(session)  # first: a recorder's pause marks are chained before the link's
        if getattr(args, "blender", None) is not None:
            from ..run.blender_link import link_for_session

            links.append(link_for_session(session, args.blender))

    try:
        session, status = run_verb_take(source, spec, config, args, device=device, plan=plan, live=live,
                                        configure=configure_with_link, on_take_end=on_take_end)
        for link in links:
            link.finish(session.take)
    finally:
        for link in links:
            link.close()
    return session, status


def run_verb_take(source: Any, spec: TabletSpec, config: TakeConfig, args: Any, *, device: str,
                  plan: OutputPlan, live: bool = False,
                  configure: Callable[[TakeSession], None] | None = None,
                  on_take_end: Callable[[TakeSession], None] | None = None) -> tuple[TakeSession, int]:
    """Run a take for a CLI verb: window if wanted and possible, then all its files, then the summary.

    With a window the engine runs on a thread of its own and the window on the main thread
    (``run_take_beside_window``), so frames never delay the engine; pyglet is imported only then.
    Ctrl-C, SIGTERM and SIGHUP end the take like Esc (``_signals``); the files are written
    whatever ended the take.  A take that fails (a damaged input, any exception) writes
    nothing: every file stays as it was, and a live take's growing capture is kept.

    Args:
        source: the take's source.
        spec: the tablet the reports come from.
        config: the take's configuration.
        args: the verb's options (window, screenshot, floor plan, --stp).
        device: name for the status line.
        plan: the checked outputs (``plan_take_outputs``); committed here.
        live: the source is a real tablet.
        configure: called with the new session before the take starts.
        on_take_end: called when the take has ended, before its files are written
            (the recorder closes its capture).

    Returns:
        The session and the exit status a signal asks for (0: none, or Ctrl-C ending the take).
    """
    session = TakeSession(spec, config, device=device, live=live)
    session.output_plan = plan  # type: ignore[attr-defined]  # Ctrl+S saves through it (write_take_files)
    session.take.params.update(take_params_from_args(args))  # the take records its motion options and character
    if configure is not None:
        configure(session)
    windowed = not args.no_window and display_available()
    if not windowed and not args.no_window and not args.screenshot:
        print("penwalk: no display; running headless (use --screenshot F.png to see the final frame)",
              file=sys.stderr)

    def stop(signum: int) -> None:
        print(f"penwalk: interrupted ({signal.Signals(signum).name}): ending the take and writing its files",
              file=sys.stderr)
        session.request_quit()
        if session._source is None:  # the take has not started consuming yet
            source.request_stop()

    signals = SignalLog()
    with contextlib.ExitStack() as batch:
        if not (live or windowed):  # a headless replay is batch work from its first report (cli._tuning)
            batch.enter_context(batch_tuning())
        try:
            with take_stop_signals(stop) as signals, live_tuning(freeze=live, handover=windowed):
                try:
                    if windowed:
                        from ..view.beside import run_take_beside_window
                        from ..view.window import PenwalkWindow

                        run_take_beside_window(source, spec, config, session=session, save=False,
                                               make_window=lambda s: PenwalkWindow(s, floorplan=args.floorplan),
                                               hold=bool(getattr(args, "keep_window", False)))
                    else:
                        run_engine(run_take(source, spec, config, session=session, save=False))
                except KeyboardInterrupt:
                    print("penwalk: interrupted", file=sys.stderr)
                    if not signals.received:
                        signals.received.append(2)  # Ctrl-C seen as KeyboardInterrupt (no handler of ours)
        except BaseException:
            # The take failed (a damaged input, a bug): none of its files is written, every file stays as it was.
            with signals_deferred(signals):
                if on_take_end is not None:
                    with contextlib.suppress(Exception):
                        on_take_end(session)
                plan.abort()
                say_kept(plan)
            raise
        with signals_deferred(signals):
            if on_take_end is not None:
                on_take_end(session)
            if getattr(args, "close_stance", None):
                close_take_stance(session.take)
        if live or windowed:
            batch.enter_context(batch_tuning())  # the take has ended: its files and summary are batch work
        try:
            written, cut = finish_outputs(session, args, plan, signals)
        except OutputCollisionError as exc:
            summarize(session, exc.written)  # saved, under another name: the error that follows says why
            raise
        except BaseException:
            summarize(session, [])  # what the take found, before the error that follows
            say_kept(plan)
            raise
        summarize(session, written, plan.removed)
        if cut is not None:
            print(f"penwalk: interrupted ({signal.Signals(cut).name}) while writing the exports: the take is saved; "
                  f"the exports not yet finished were dropped (`penwalk export {session.config.footprints_path}` "
                  "writes them)", file=sys.stderr)
            return session, exit_status(cut)
        first = signals.first
        return session, 0 if first in (None, 2) else exit_status(first)


def close_take_stance(take: Any) -> None:
    """``--close-stance``: the take ends with the feet together (``penwalk.take.stance``); says what it added."""
    from ..take.stance import close_stance

    closing = close_stance(take)
    if closing is not None:
        print(f"penwalk: --close-stance: a closing {closing.foot} footprint at {closing.start:.2f} s brings the feet "
              "together (marked synthetic)", file=sys.stderr)


def say_kept(plan: OutputPlan) -> None:
    """After a take failed: where its growing capture is (it is never thrown away)."""
    for kept in plan.kept:
        print(f"penwalk: the take failed; its capture is kept as {kept} (`penwalk replay {kept} -o TAKE` "
              "recovers it); none of its other files was written", file=sys.stderr)


def finish_outputs(session: TakeSession, args: Any, plan: OutputPlan,
                   signals: SignalLog | None = None) -> tuple[list[Path], int | None]:
    """All of the take's files, staged in ``plan`` and renamed together.

    The exports are skipped with a message when the take cannot fill them (no
    footprints, a frame rate 3ds Max cannot use); with --force the old take's files
    that this take does not write are removed, so the take's files never disagree.
    Stop signals wait while the take's own files are written and committed; one
    during the exports (or the screenshot) drops those not yet finished, and the take
    is committed without them (the old take's, with --force, are removed too).

    Args:
        session: the ended take.
        args: the verb's options (``--stp``, ``--screenshot``, ``--floorplan``).
        plan: the take's checked outputs (``plan_take_outputs``); committed here.
        signals: the take's signals so far (those received from now on are added).

    Returns:
        The files written, and the signal that cut the exports short (or None).

    Raises:
        OutputError: a file could not be written (disk full...): then none was.
    """
    from ..run.record import write_take_files

    signals = signals or SignalLog()
    before = len(signals.received)  # the signal that ended the take, if one did
    cut: int | None = None
    with signals_deferred(signals), plan:
        write_take_files(session)
        try:
            with signals_raise(signals):
                if len(signals.received) > before:  # one came while the take's own files were written
                    raise Interrupted(signals.received[-1])
                _write_exports(session, args)
        except Interrupted as exc:
            cut = exc.signum
    return plan.written, cut


def _write_exports(session: TakeSession, args: Any) -> None:
    """The take's default exports, full-frame exports and screenshot (staged in the active plan)."""
    from .export import write_default_exports

    cfg = session.config
    if cfg.output is not None:
        stem = Path(os.fspath(cfg.output))
        write_default_exports(session.take, stem, fps=cfg.fps, stp=bool(getattr(args, "stp", False)),
                              bvh=bool(getattr(args, "bvh", False)), bake=bool(getattr(args, "bake", False)))
        if session.has_samples:
            from ..fullframe.synthesis import write_fullframe_exports

            write_fullframe_exports(session, session.take, stem, cfg.fps)
    if getattr(args, "screenshot", None):
        from ..view.window import render_screenshot

        render_screenshot(session, args.screenshot, floorplan=args.floorplan,
                          view=getattr(args, "screenshot_view", None) or "board")


def check_summary(take: Any) -> str:
    """The take's warnings and pauses (``penwalk.take.checks``), e.g. ``2 warnings, 1 pause (1 held)``."""
    from ..take.checks import check_take

    return check_take(take).summary()


def summarize(session: TakeSession, written: list[Path], removed: Sequence[Path] = ()) -> None:
    """One-paragraph summary on stderr."""
    take = session.take
    n_left = len(take.of_foot("left"))
    n_right = len(take.of_foot("right"))
    print(f"penwalk: {len(take.footprints)} footprints ({n_left} left, {n_right} right) "
          f"in {take.duration:.1f} s from {session.samples_seen} samples; {check_summary(take)}", file=sys.stderr)
    if session.end_reason:
        print(f"penwalk: {session.end_reason}", file=sys.stderr)
    if session.lost:
        print(f"penwalk: the device was lost ({session.lost}); everything recorded so far is saved",
              file=sys.stderr)
    for path in written:
        print(f"  wrote {path}", file=sys.stderr)
    for path in removed:
        print(f"  removed {path} (of the take it replaced)", file=sys.stderr)

