"""Export a take (footprints JSON or capture) as glTF, keyframes JSON, BVH, MAXScript, STP and a plot.

    penwalk export walk.footprints.json --gltf walk.glb --keyframes walk.keyframes.json
    penwalk export walk.hid --maxscript walk.ms --units cm --fps 25
    penwalk export walk.footprints.json          # every export beside the take
    penwalk export walk.footprints.json --full-frame   # per-frame motion from walk.samples.npz
    penwalk export walk.samples.npz --keyframes walk.fullframe.keyframes.json

A *.json input is read as a footprints JSON, anything else as a capture (segmented with
default parameters at --scale).  Without an output option every default export is written
beside the input: TAKE.glb, TAKE.keyframes.json and TAKE.ms (--stp F, --bvh F on request).
Outputs and options: docs/cli.md, "Outputs and export options"; every output checked, staged
and written all or none: docs/outputs.md; --full-frame: docs/fullframe.md section 4.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import math
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Final

from ..errors import ParameterError, TakeFormatError
from ..export.registry import BY_KIND, EXPORTERS, ExportContext, default_exports
from ..fullframe.samples import take_stem
from ..fullframe.synthesis import DEFAULT_FPS
from ..motion.keyframes import PELVIS_PHASE, Animation, KeyframeParams
from ..run.fileio import OutputPlan
from ..take.checks import check_take, motion_params, take_animation
from ..take.footprints import Take, load_take
from ..take.world import DEFAULT_SCALE
from ._capture_args import add_capture_arguments, open_capture
from ._takeopts import add_motion_arguments, motion_from_args, option_error, options_named
from ._tuning import batch_tuning
from ._validate import option_name, refuse_given

DEFAULT_UNITS: Final = "inches"
# Takes with at least this many footprints count as "long": the progress bar shows.
LONG_TAKE_FOOTPRINTS: Final = 500

# Default exports beside a take stem: (suffix, kind), from the registry.  The STP (grammar unverified) only on request.
DEFAULT_EXPORTS: Final = default_exports()
OUTPUT_KINDS: Final = tuple(e.kind for e in EXPORTERS)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the export options."""
    p.add_argument(
        "take",
        metavar="TAKE.footprints.json|TAKE.samples.npz|CAPTURE",
        help="footprints JSON, a full-frame sample table, or a capture to segment",
    )
    for exporter in EXPORTERS:  # one option per format (penwalk.export.registry)
        p.add_argument(f"--{exporter.kind}", metavar=exporter.metavar, help=exporter.help)
    p.add_argument(
        "--gltf-bin",
        action="store_true",
        help="with --gltf F.gltf: write the buffer to a side-car F.bin instead of embedding it",
    )
    p.add_argument("--rig", action=argparse.BooleanOptionalAction, default=None,
                   help="the glTF also holds a skinned two-leg figure posed on the targets (default; --no-rig: "
                        "the three target nodes only)")  # fmt: skip
    p.add_argument("--indent", type=int, default=None, metavar="N",
                   help="indent the keyframes JSON by N spaces per level, 0..16 (default: compact, no whitespace)")
    p.add_argument(
        "--pelvis-phase",
        type=float,
        default=None,
        metavar="F",
        help=f"pelvis key at start + F x duration of each footprint, 0..1 (default: the take's, else "
             f"{PELVIS_PHASE:g}, mid-stance; docs/motion.md)",
    )
    p.add_argument(
        "--pelvis-weight",
        type=float,
        default=None,
        metavar="W",
        help="weight of the current foot in the pelvis, 0 (other foot) .. 1 (current foot); default: the "
             "take's, else derived from its step time, the sway of a lateral inverted pendulum (docs/motion.md)",
    )
    p.add_argument("--pelvis-height", type=float, default=None, metavar="M",
                   help="pelvis height, metres (default: the take's, else the legs' standing height with a "
                        "20-degree knee flex over the ankle, 0.958 m for 0.9 m legs; docs/motion.md)")
    p.add_argument(
        "--lift",
        type=float,
        default=None,
        metavar="M",
        help="apex of a foot's swing over its ankle height, metres (default: the take's, else 0.12 of the foot's "
             "travel between footprints, 2-30 cm; docs/motion.md)",
    )
    p.add_argument("--fps", type=float, default=None, metavar="N", help="frame rate (default: the take's, else 30)")
    p.add_argument("--leg-length", type=float, default=None, metavar="M",
                   help="character leg length, metres (default: the take's, else 0.9)")
    p.add_argument("--character", metavar="F", help="a glTF or BVH skeleton whose leg length and hip width the motion "
                   "is made for (--leg-length/--hip-width win; docs/character.md)")
    add_motion_arguments(p)
    p.add_argument(
        "--units",
        default=None,
        metavar="U",
        help="3ds Max system unit for --maxscript/--stp: inches (default), feet, mm, cm, m",
    )
    p.add_argument(
        "--scale", type=float, default=None, metavar="N", help="for a capture: 1 tablet mm = N world mm (default 25)"
    )
    p.add_argument(
        "--full-frame",
        action="store_true",
        help="per-frame motion from the take's samples (TAKE.samples.npz beside it); --fps defaults to 60",
    )
    p.add_argument("--samples", metavar="F", help="with --full-frame: the sample table (default TAKE.samples.npz)")
    p.add_argument("--calibration", metavar="F", help="with --full-frame: height calibration JSON (docs/fullframe.md)")
    p.add_argument("--force", action="store_true", help="replace outputs that exist (never the inputs)")
    p.add_argument("--no-edits", action="store_true",
                   help="leave TAKE.edits.json out (footstep edits, docs/edits.md; applied by default, "
                        "not with --full-frame)")
    p.add_argument(
        "--progress",
        choices=("auto", "on", "off"),
        default="auto",
        help=f"progress bar on stderr: auto = on a terminal for takes of {LONG_TAKE_FOOTPRINTS}+ footprints",
    )
    add_capture_arguments(p)


def _check(cond: bool, message: str) -> None:
    if not cond:
        raise ParameterError(message)


def keyframe_params(args: argparse.Namespace, fps: float, take: Take | None = None,
                    character: Any = None) -> KeyframeParams:
    """Validate the synthesis options into ``KeyframeParams``.

    Raises:
        ParameterError: naming the option that is out of range.
    """
    finite = math.isfinite
    _check(args.pelvis_weight is None or 0 <= args.pelvis_weight <= 1,
           f"--pelvis-weight must be between 0 and 1, not {args.pelvis_weight}")
    _check(args.pelvis_phase is None or 0 <= args.pelvis_phase <= 1,
           f"--pelvis-phase must be between 0 and 1, not {args.pelvis_phase}")
    _check(args.lift is None or (finite(args.lift) and args.lift >= 0), f"--lift must be >= 0 metres, not {args.lift}")
    _check(args.pelvis_height is None or finite(args.pelvis_height),
           f"--pelvis-height must be a number of metres, not {args.pelvis_height}")
    _check(finite(fps) and fps > 0, f"--fps must be positive, not {fps}")
    motion = motion_from_args(args)  # the motion options given win over what the take recorded
    if character is not None:  # --character's legs (penwalk.export.character), under the options given
        motion = {**character.motion_params(), **motion}
    options = dict(lift_m=args.lift, pelvis_phase=args.pelvis_phase, pelvis_weight=args.pelvis_weight,
                   pelvis_height_m=args.pelvis_height, **motion)  # fmt: skip
    if take is None:  # options not given take their defaults
        return KeyframeParams(fps=fps, **{k: v for k, v in options.items() if v is not None})
    try:
        return motion_params(take, fps, **options)
    except ValueError as exc:
        try:
            own = motion_params(take, fps)  # the take's own params alone: are they at fault?
        except ValueError as recorded:
            raise TakeFormatError(f"the take's params: {recorded}") from exc
        raise option_error(exc, {**options, "leg_length_m": options.get("leg_length_m") or own.leg_length_m}) from exc


def _say_recovered(path: str) -> Callable[[int], None]:
    def say(reports: int) -> None:
        print(f"penwalk: {path}: the last line was cut off (the take ended mid-write); "
              f"recovered the {reports} whole reports before it", file=sys.stderr)

    return say


def load_input(path: str, scale: float = 25.0, fps: float | None = None, *, tablet: str | None = None,
               device_index: int | None = None, description: str | None = None) -> Take:
    """The take of a footprints JSON, or of a capture segmented by ``penwalk.run.pipeline``.

    A capture whose last line was cut off is segmented up to it (said on stderr).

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
    from ..run.pipeline import segment_capture

    with _as_replayed(path) as part:
        take = segment_capture(part, None, scale=scale, fps=fps if fps is not None else 30.0, tablet=tablet,
                               device_index=device_index, on_truncated=_say_recovered(path),
                               description=description)
    take.source["capture"] = path  # not the temporary part
    return take


@contextlib.contextmanager
def _as_replayed(path: str) -> Iterator[str]:
    """The capture as far as its own take was replayed, when that take was ended early (said on stderr)."""
    from ._run import replay_stop, replayed_part

    stop = replay_stop(path)
    if stop is not None:
        print(f"penwalk: {path}: its take was ended after {stop} reports; exporting up to there",
              file=sys.stderr)
    with replayed_part(path, stop) as part:
        yield part


def _synthesize(take: Take, params: KeyframeParams, where: str) -> Animation:
    try:
        return take_animation(take, params)  # the keys the take's check made, when it was checked
    except ValueError as exc:
        raise TakeFormatError(f"{where}: {exc}") from exc


def _baked(anim: Animation, where: str) -> Animation:
    from ..export.bake import bake

    try:
        return bake(anim)
    except ValueError as exc:
        raise ParameterError(f"--bake: {where}: {exc}") from exc


def _jobs(ctx: ExportContext, outputs: dict[str, str], fps: float) -> list[tuple[str, Callable[[], list[Path]]]]:
    """(label, writer) per requested output, each checked before anything is written."""
    jobs: list[tuple[str, Callable[[], list[Path]]]] = []
    for exporter in EXPORTERS:
        if exporter.kind not in outputs:
            continue
        path = outputs[exporter.kind]
        if exporter.needs_max_fps and ctx.max_fps is None:
            from ..export.biped import max_fps

            ctx.max_fps = max_fps(fps, ctx.units, option="--")  # before anything is written
        if exporter.check is not None:
            exporter.check(ctx, path)
        jobs.append((exporter.label, functools.partial(exporter.write, ctx, path)))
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
    animation: Callable[[], Animation] | None = None,
    source: dict[str, Any] | None = None,
    rig: bool = True,
    indent: int | None = None,
    bake: bool = False,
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
        animation: makes the animation instead of keyframe synthesis from the
            footprints (full-frame mode: one key per frame, glTF samplers LINEAR).
        source: extra provenance for the keyframes JSON.
        rig: the glTF also holds the skinned figure (``penwalk.export.rig``).
        indent: the keyframes JSON's indentation (None: compact).
        bake: one key per frame (``--bake``, ``penwalk.export.bake``); full-frame keys are already.

    Returns:
        The files written.

    Raises:
        ParameterError: bad options or an output the take cannot fill (e.g. no footprints).
        TakeFormatError: the footprints contradict themselves (e.g. one foot overlapping itself).
    """
    if not take.footprints:
        raise ParameterError(f"{where} has no footprints: nothing to export")
    cache: list[Animation] = []

    baked = bake and animation is None  # full-frame keys are one per frame already

    def anim() -> Animation:
        if not cache:
            made = animation() if animation is not None else _synthesize(take, params, where)
            cache.append(_baked(made, where) if baked else made)
        return cache[0]

    provenance = {"take": where, **(take.source or {}), **(source or {})}  # plus the capture it came from, if any
    if baked:
        provenance["interpolation"] = "one key per frame (--bake)"
    ctx = ExportContext(take, anim, params, units, gltf_bin=gltf_bin, sampled=animation is not None or baked,
                        rig=rig, source=provenance, indent=indent)  # fmt: skip
    jobs = _jobs(ctx, outputs, params.fps)
    from tqdm import tqdm

    written: list[Path] = []
    with tqdm(
        total=len(jobs) + 1, desc="export", unit="step", file=sys.stderr, disable=not progress, leave=False
    ) as bar:
        if any(BY_KIND[kind].uses_keys for kind in outputs):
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
    stp: bool = False,
    bvh: bool = False,
    bake: bool = False,
) -> list[Path]:
    """Every default export beside a take stem (``walk`` -> walk.glb, .keyframes.json, .ms; .stp, .bvh if asked).

    Used after ``record``/``replay``/``demo``: the take itself is already saved, so an
    export that cannot be made (no footprints, a frame rate 3ds Max cannot use, a
    take Biped's rules reject) is skipped with a message on stderr instead of failing.

    Returns:
        The files written.
    """
    fps = float(fps if fps is not None else take.fps)
    params = params or motion_params(take, fps)
    if not take.footprints:
        print("penwalk: no footprints recorded; no animation exports written", file=sys.stderr)
        return []
    stem = Path(stem)
    written: list[Path] = []
    for suffix, kind in default_exports(stp=stp, bvh=bvh):
        path = stem.with_name(stem.name + suffix)
        try:
            written += export_take(take, {kind: str(path)}, params, units=units, where=str(stem), bake=bake)
        except (ParameterError, TakeFormatError) as exc:
            print(f"penwalk: skipped {path.name}: {exc}", file=sys.stderr)
    return written


def _full_frame_input(args: argparse.Namespace) -> tuple[Take, Any, str]:
    """The take, its sample table and the samples' name for a full-frame export.

    Raises:
        ParameterError: a file is missing (with a hint), or the scale is bad.
        TakeFormatError: the footprints JSON or the sample table is malformed.
    """
    from ..fullframe.samples import load_samples, samples_path_for
    from ..fullframe.synthesis import record_capture

    path = args.take
    if not os.path.isfile(path):
        raise ParameterError(f"{path}: no such file", hint="give a TAKE.footprints.json, TAKE.samples.npz or capture")
    lower = path.lower()
    if lower.endswith(".samples.npz"):
        stem = take_stem(path)
        beside = stem.with_name(stem.name + ".footprints.json")
        if not beside.is_file():
            raise ParameterError(f"{path}: its take {beside} is missing",
                                 hint="export the TAKE.footprints.json written with it, with --full-frame")  # fmt: skip
        samples_path = Path(args.samples) if args.samples else Path(path)
        take = load_take(beside)
    elif lower.endswith(".json"):
        take = load_take(path)
        samples_path = Path(args.samples) if args.samples else samples_path_for(path)
    else:  # a capture: replay it in full-frame mode
        _check(math.isfinite(args.scale) and args.scale > 0, f"--scale must be positive, not {args.scale}")
        if args.samples:
            raise ParameterError("--samples goes with a footprints JSON, not with a capture (it is decoded again)")
        with _as_replayed(path) as part:
            take, table = record_capture(part, scale=args.scale, fps=args.fps or DEFAULT_FPS, tablet=args.tablet,
                                         device_index=args.device_index, description=args.description)
        return take, table, os.path.basename(path)
    table = load_samples(samples_path, take)
    return take, table, samples_path.name


def plan_outputs(args: argparse.Namespace, full_frame: bool) -> tuple[dict[str, str], OutputPlan]:
    """The requested (or default) outputs, each checked against the rules of ``penwalk.run.fileio``.

    Raises:
        ParameterError: an option that needs another is alone.
        OutputError: an output is empty, exists (without --force), is an input, or cannot be written.
    """
    from ..fullframe.samples import samples_path_for

    outputs = {kind: getattr(args, kind) for kind in OUTPUT_KINDS if getattr(args, kind) is not None}
    if args.gltf_bin and "gltf" not in outputs:
        raise ParameterError("--gltf-bin needs --gltf F.gltf")
    from ..take.edits import edits_path

    stem = take_stem(args.take)
    inputs = [args.take, args.samples, args.calibration, args.character, samples_path_for(args.take),
              stem.with_name(stem.name + ".footprints.json") if args.take.lower().endswith(".samples.npz") else None,
              edits_path(stem) if not (full_frame or args.no_edits) else None]  # the edits `run` applies
    plan = OutputPlan(inputs=[p for p in inputs if p], force=args.force, stem=stem)
    if outputs:
        for kind, path in outputs.items():
            plan.add(path, f"--{kind}")
    else:
        defaults = default_exports(full_frame=full_frame)
        outputs = {kind: str(stem.with_name(stem.name + suffix)) for suffix, kind in defaults}
        for path in outputs.values():
            plan.add(path, "export")
    if args.gltf_bin and Path(outputs["gltf"]).suffix.lower() == ".gltf":
        plan.add(Path(outputs["gltf"]).with_suffix(".bin"), "--gltf-bin")
    _refuse_unused_format_options(args, outputs)
    return outputs, plan


# An output format's own options, and the outputs that read them: given without one, they would do nothing.
_FORMAT_OPTIONS: Final = (("units", ("maxscript", "stp"), "--maxscript or --stp"),
                          ("indent", ("keyframes",), "--keyframes"),
                          ("rig", ("gltf",), "--gltf"))  # fmt: skip


def _refuse_unused_format_options(args: argparse.Namespace, outputs: dict[str, str]) -> None:
    """Refuse ``--units``, ``--indent`` or ``--[no-]rig`` when no output of this run reads it.

    Raises:
        ParameterError: naming the option and the outputs it goes with.
    """
    for dest, kinds, goes_with in _FORMAT_OPTIONS:
        if getattr(args, dest) is not None and not any(kind in outputs for kind in kinds):
            option = "--no-rig" if args.rig is False and dest == "rig" else option_name(dest)
            refuse_given([option], goes_with, hint=f"add {goes_with.split()[0]} F to write that output, or leave "
                                                   f"{option} out (the default exports write every format)")


def run(args: argparse.Namespace) -> int:
    """Check the outputs, load the take, validate the options, write the exports (all or none)."""
    with batch_tuning():  # nobody waits on it frame by frame (penwalk.cli._tuning)
        return _export(args)


def _export(args: argparse.Namespace) -> int:
    if args.take.lower().endswith((".json", ".npz")):  # a take keeps the scale and tablet it was recorded with
        refuse_given([option_name(dest) for dest in ("scale", "tablet", "device_index", "description")
                      if getattr(args, dest) is not None],
                     f"a capture, not with the take {args.take}",
                     hint="export the take's capture to segment it with them again")
    if args.scale is None:
        args.scale = DEFAULT_SCALE
    full_frame = bool(args.full_frame or args.samples or args.take.lower().endswith(".samples.npz"))
    if not args.take.lower().endswith((".json", ".npz")):
        open_capture(args.take, args)  # a capture: its device and tablet, refused early when unknown
    if args.calibration and not full_frame:
        raise ParameterError("--calibration needs --full-frame")
    given = options_named(motion_from_args(args)) + (["--character"] if args.character else [])
    if full_frame and given:
        raise ParameterError(
            f"the motion options ({', '.join(given)}) go with keyframe exports, not with --full-frame",
            hint="full-frame mode keys the recorded motion on the figure the take recorded (docs/fullframe.md "
                 "section 4); export without --full-frame to choose the motion",
        )  # fmt: skip
    outputs, plan = plan_outputs(args, full_frame)
    animation = None
    extra_source: dict[str, Any] = {}
    if full_frame:
        take, table, samples_name = _full_frame_input(args)
        fps = float(args.fps) if args.fps is not None else DEFAULT_FPS
    else:
        take = load_input(args.take, scale=args.scale, fps=args.fps, tablet=args.tablet,
                          device_index=args.device_index, description=args.description)
        if not args.no_edits:  # the take's footstep edits (docs/edits.md), unless its file already had them
            from ..take.edits import apply_edits_beside

            apply_edits_beside(take, take_stem(args.take), lambda line: print(f"penwalk: {line}", file=sys.stderr))
        fps = float(args.fps) if args.fps is not None else float(take.fps or 30.0)
    from ..take.span import check_take_span, take_span_s

    check_take_span(take_span_s(take), args.take, capture=False)  # a longer take is refused, nothing written
    character = None
    if args.character:
        from ..export.character import read_character

        character = read_character(args.character)
        extra_source["character"] = character.to_json()  # the exports record what the motion was made for
    params = keyframe_params(args, fps, take, character)
    if full_frame:
        from ..fullframe.calib import HeightCalibration
        from ..fullframe.synthesis import FullFrameParams, fullframe_source, synthesize_fullframe

        calibration = HeightCalibration.load(args.calibration) if args.calibration else HeightCalibration.default()
        ff = FullFrameParams.of_motion(params, calibration)
        extra_source = fullframe_source(ff, samples_name)

        def animation() -> Animation:
            return synthesize_fullframe(table, take, ff)

    if args.progress == "auto":
        progress = sys.stderr.isatty() and len(take.footprints) >= LONG_TAKE_FOOTPRINTS
    else:
        progress = args.progress == "on"
    # Staged: an error or an interrupt anywhere in here leaves every file as it was.
    with plan:
        export_take(
            take,
            outputs,
            params,
            units=DEFAULT_UNITS if args.units is None else args.units,
            gltf_bin=args.gltf_bin,
            progress=progress,
            where=args.take,
            animation=animation,
            source=extra_source,
            rig=args.rig is not False,
            indent=args.indent,
            bake=args.bake,
        )
    what = f"{len(take.footprints)} footprints" + (f" and every frame at {fps:g} fps" if full_frame else "")
    checked = check_take(take, params)  # the export's own warnings and pauses (the file is not changed)
    print(f"penwalk: exported {what} from {args.take}; {checked.summary()}", file=sys.stderr)
    for path in plan.written:
        print(f"  wrote {path}", file=sys.stderr)
    return 0
