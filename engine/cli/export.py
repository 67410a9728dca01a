"""Export a take (footprints JSON or capture) as glTF, keyframes JSON, MAXScript, STP and a plot.

    penwalk export walk.footprints.json --gltf walk.glb --keyframes walk.keyframes.json
    penwalk export walk.hid --maxscript walk.ms --units cm --fps 25
    penwalk export walk.footprints.json          # every export beside the take

A *.json input is read as a footprints JSON; anything else is a capture
(hid-recorder text, PROTOCOL.md section 8) segmented with default parameters at
--scale.  Without any output option every default export is written beside
the input: TAKE.glb, TAKE.keyframes.json, TAKE.ms and TAKE.stp.  The STP grammar
is UNVERIFIED against files saved by 3ds Max (see penwalk.export.stp); the
MAXScript path builds the footsteps through documented calls and can save a
native .stp from inside 3ds Max.  All files are written atomically.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

from ..errors import ParameterError, TakeFormatError
from ..export.keyframes import Animation, KeyframeParams, synthesize
from ..footprints import Take, load_take

DEFAULT_UNITS: Final = "inches"
# Takes with at least this many footprints count as "long": the progress bar shows (SPEC section 8).
LONG_TAKE_FOOTPRINTS: Final = 500

# Default exports beside a take stem: (suffix, what).
DEFAULT_EXPORTS: Final = ((".glb", "gltf"), (".keyframes.json", "keyframes"), (".ms", "maxscript"), (".stp", "stp"))


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the export options."""
    p.add_argument("take", metavar="TAKE.footprints.json|CAPTURE", help="footprints JSON, or a capture to segment")
    p.add_argument("--gltf", metavar="F", help="glTF 2.0: F.glb (binary) or F.gltf (JSON, buffer embedded)")
    p.add_argument(
        "--gltf-bin",
        action="store_true",
        help="with --gltf F.gltf: write the buffer to a side-car F.bin instead of embedding it",
    )
    p.add_argument("--keyframes", metavar="F", help="keyframes JSON (docs/keyframes.md)")
    p.add_argument("--maxscript", metavar="F", help="3ds Max script that builds the footsteps on a selected Biped")
    p.add_argument("--stp", metavar="F", help="Character Studio STP file (grammar UNVERIFIED against 3ds Max)")
    p.add_argument("--plot", metavar="F.png", help="PNG plot: feet height over time and paths from above")
    p.add_argument(
        "--pelvis-phase",
        type=float,
        default=0.2,
        metavar="F",
        help="pelvis key at start + F x duration of each footprint, 0..1 (default 0.2)",
    )
    p.add_argument(
        "--pelvis-weight",
        type=float,
        default=0.5,
        metavar="W",
        help="weight of the current foot in the pelvis, 0 (other foot) .. 1 (current foot); default 0.5",
    )
    p.add_argument("--pelvis-height", type=float, default=0.9, metavar="M", help="pelvis height, metres (0.9)")
    p.add_argument(
        "--lift",
        type=float,
        default=0.08,
        metavar="M",
        help="apex height of a foot between footprints, metres (default 0.08)",
    )
    p.add_argument("--fps", type=float, default=None, metavar="N", help="frame rate (default: the take's, else 30)")
    p.add_argument(
        "--units",
        default=DEFAULT_UNITS,
        metavar="U",
        help="3ds Max system unit for --maxscript/--stp: inches (default), feet, mm, cm, m",
    )
    p.add_argument(
        "--scale", type=float, default=25.0, metavar="N", help="for a capture: 1 tablet mm = N world mm (default 25)"
    )
    p.add_argument(
        "--progress",
        choices=("auto", "on", "off"),
        default="auto",
        help=f"progress bar on stderr: auto = on a terminal for takes of {LONG_TAKE_FOOTPRINTS}+ footprints",
    )


def _check(cond: bool, message: str) -> None:
    if not cond:
        raise ParameterError(message)


def keyframe_params(args: argparse.Namespace, fps: float) -> KeyframeParams:
    """Validate the synthesis options into ``KeyframeParams``.

    Raises:
        ParameterError: naming the option that is out of range.
    """
    finite = math.isfinite
    _check(0 <= args.pelvis_weight <= 1, f"--pelvis-weight must be between 0 and 1, not {args.pelvis_weight}")
    _check(0 <= args.pelvis_phase <= 1, f"--pelvis-phase must be between 0 and 1, not {args.pelvis_phase}")
    _check(finite(args.lift) and args.lift >= 0, f"--lift must be >= 0 metres, not {args.lift}")
    _check(finite(args.pelvis_height), f"--pelvis-height must be a number of metres, not {args.pelvis_height}")
    _check(finite(fps) and fps > 0, f"--fps must be positive, not {fps}")
    return KeyframeParams(
        lift_m=args.lift,
        pelvis_phase=args.pelvis_phase,
        pelvis_weight=args.pelvis_weight,
        pelvis_height_m=args.pelvis_height,
        fps=fps,
    )


def load_input(path: str, scale: float = 25.0, fps: float | None = None) -> Take:
    """The take of a footprints JSON, or of a capture segmented by ``penwalk.pipeline``.

    Raises:
        ParameterError: the file does not exist, or the scale is not positive.
        TakeFormatError: the footprints JSON is malformed.
        CaptureFormatError: the capture is malformed.
    """
    if not os.path.isfile(path):
        raise ParameterError(f"{path}: no such file", hint="give a TAKE.footprints.json or a .hid capture")
    if path.lower().endswith(".json"):
        return load_take(path)
    _check(math.isfinite(scale) and scale > 0, f"--scale must be positive, not {scale}")
    from ..pipeline import segment_capture

    return segment_capture(path, None, scale=scale, fps=fps if fps is not None else 30.0)


def take_stem(path: str | os.PathLike[str]) -> Path:
    """The path stem of a take file: ``walk.footprints.json`` / ``walk.hid`` -> ``walk``."""
    p = Path(path)
    for suffix in (".footprints.json", ".json", ".hid"):
        if p.name.lower().endswith(suffix) and len(p.name) > len(suffix):
            return p.with_name(p.name[: -len(suffix)])
    return p.with_suffix("")


def _synthesize(take: Take, params: KeyframeParams, where: str) -> Animation:
    try:
        return synthesize(take, params)
    except ValueError as exc:
        raise TakeFormatError(f"{where}: {exc}") from exc


def _check_units(units: str) -> None:
    from ..export.maxscript import UNITS

    _check(units in UNITS, f"--units must be one of {', '.join(UNITS)}, not {units!r}")


def _whole_fps(fps: float) -> int:
    _check(float(fps).is_integer(), f"--fps must be a whole number for --maxscript/--stp (3ds Max), not {fps}")
    return int(fps)


def _jobs(
    take: Take,
    outputs: dict[str, str],
    *,
    fps: float,
    units: str,
    gltf_bin: bool,
    anim: Callable[[], Animation],
    source: dict[str, Any],
) -> list[tuple[str, Callable[[], list[Path]]]]:
    """(label, writer) per requested output; each writer returns the files it wrote."""
    jobs: list[tuple[str, Callable[[], list[Path]]]] = []
    if "gltf" in outputs:
        from ..export.gltf import write_gltf

        path = outputs["gltf"]
        if Path(path).suffix.lower() not in (".gltf", ".glb"):
            raise ParameterError(f"--gltf {path!r}: the file name must end in .gltf or .glb")
        if gltf_bin and Path(path).suffix.lower() != ".gltf":
            raise ParameterError("--gltf-bin needs --gltf F.gltf (a .glb holds its buffer itself)")

        def gltf() -> list[Path]:
            try:
                return write_gltf(anim(), path, separate_buffer=gltf_bin)
            except ValueError as exc:
                raise ParameterError(f"--gltf {path}: {exc}") from exc

        jobs.append(("glTF", gltf))
    if "keyframes" in outputs:
        from ..export.keyframes_json import write_keyframes

        def keyframes() -> list[Path]:
            write_keyframes(anim(), outputs["keyframes"], source=source)
            return [Path(outputs["keyframes"])]

        jobs.append(("keyframes", keyframes))
    if "maxscript" in outputs or "stp" in outputs:
        _check_units(units)
        whole = _whole_fps(fps)
    if "maxscript" in outputs:
        from ..export.maxscript import write_maxscript

        def maxscript() -> list[Path]:
            write_maxscript(take, outputs["maxscript"], fps=whole, units=units)
            return [Path(outputs["maxscript"])]

        jobs.append(("MAXScript", maxscript))
    if "stp" in outputs:
        from ..export.stp import write_stp

        def stp() -> list[Path]:
            write_stp(take, outputs["stp"], fps=whole, units=units)
            return [Path(outputs["stp"])]

        jobs.append(("STP", stp))
    if "plot" in outputs:
        from ..export.plot import render_plot

        def plot() -> list[Path]:
            render_plot(anim(), outputs["plot"])
            return [Path(outputs["plot"])]

        jobs.append(("plot", plot))
    return jobs


def export_take(
    take: Take,
    outputs: dict[str, str],
    params: KeyframeParams,
    *,
    units: str = DEFAULT_UNITS,
    gltf_bin: bool = False,
    progress: bool = False,
    where: str = "take",
) -> list[Path]:
    """Write the requested exports of a take.

    Args:
        take: the take.
        outputs: export kind (``gltf``, ``keyframes``, ``maxscript``, ``stp``, ``plot``) -> file path.
        params: synthesis parameters (``params.fps`` is also the Character Studio frame rate).
        units: 3ds Max system unit for MAXScript and STP.
        gltf_bin: a ``.gltf`` gets a side-car ``.bin``.
        progress: show a tqdm progress bar on stderr.
        where: the take's name for error messages.

    Returns:
        The files written.

    Raises:
        ParameterError: bad options or an output the take cannot fill (e.g. no footprints).
        TakeFormatError: the footprints contradict themselves (e.g. one foot overlapping itself).
    """
    if not take.footprints:
        raise ParameterError(f"{where} has no footprints: nothing to export")
    cache: list[Animation] = []

    def anim() -> Animation:
        if not cache:
            cache.append(_synthesize(take, params, where))
        return cache[0]

    source = {"take": where, **(take.source or {})}  # plus the capture it came from, if any
    jobs = _jobs(take, outputs, fps=params.fps, units=units, gltf_bin=gltf_bin, anim=anim, source=source)
    from tqdm import tqdm

    written: list[Path] = []
    with tqdm(
        total=len(jobs) + 1, desc="export", unit="step", file=sys.stderr, disable=not progress, leave=False
    ) as bar:
        if any(label in ("glTF", "keyframes", "plot") for label, _ in jobs):
            bar.set_postfix_str("keyframes")
            anim()
        bar.update(1)
        for label, job in jobs:
            bar.set_postfix_str(label)
            written.extend(job())
            bar.update(1)
    return written


def write_default_exports(
    take: Take,
    stem: str | os.PathLike[str],
    *,
    fps: float | None = None,
    params: KeyframeParams | None = None,
    units: str = DEFAULT_UNITS,
) -> list[Path]:
    """Every default export beside a take stem (``walk`` -> walk.glb, .keyframes.json, .ms, .stp).

    Used after ``record``/``replay``/``demo``: the take itself is already saved, so an
    export that cannot be made (no footprints, a frame rate 3ds Max cannot use, a
    take Biped's rules reject) is skipped with a message on stderr instead of failing.

    Returns:
        The files written.
    """
    fps = float(fps if fps is not None else take.fps)
    params = params or KeyframeParams(fps=fps)
    if not take.footprints:
        print("penwalk: no footprints recorded; no animation exports written", file=sys.stderr)
        return []
    stem = Path(stem)
    written: list[Path] = []
    for suffix, kind in DEFAULT_EXPORTS:
        path = stem.with_name(stem.name + suffix)
        try:
            written += export_take(take, {kind: str(path)}, params, units=units, where=str(stem))
        except (ParameterError, TakeFormatError) as exc:
            print(f"penwalk: skipped {path.name}: {exc}", file=sys.stderr)
    return written


def run(args: argparse.Namespace) -> int:
    """Load the take, validate the options, write the exports; report them on stderr."""
    take = load_input(args.take, scale=args.scale, fps=args.fps)
    fps = float(args.fps) if args.fps is not None else float(take.fps or 30.0)
    params = keyframe_params(args, fps)
    outputs = {k: getattr(args, k) for k in ("gltf", "keyframes", "maxscript", "stp", "plot") if getattr(args, k)}
    if args.gltf_bin and "gltf" not in outputs:
        raise ParameterError("--gltf-bin needs --gltf F.gltf")
    if not outputs:
        stem = take_stem(args.take)
        outputs = {kind: str(stem.with_name(stem.name + suffix)) for suffix, kind in DEFAULT_EXPORTS}
    if args.progress == "auto":
        progress = sys.stderr.isatty() and len(take.footprints) >= LONG_TAKE_FOOTPRINTS
    else:
        progress = args.progress == "on"
    written = export_take(
        take, outputs, params, units=args.units, gltf_bin=args.gltf_bin, progress=progress, where=args.take
    )
    print(f"penwalk: exported {len(take.footprints)} footprints from {args.take}", file=sys.stderr)
    for path in written:
        print(f"  wrote {path}", file=sys.stderr)
    return 0
