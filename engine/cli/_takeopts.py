"""Options shared by ``record``, ``replay`` and ``demo`` (docs/cli.md), and what they build."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..motion.keyframes import FOOT_MODES, PAUSE_MODES, PELVIS_MODES, KeyframeParams
from ..run.pipeline import TakeConfig
from ..segment import SegmenterParams
from ..take.binding import FEET_MODES


def add_take_arguments(p: argparse.ArgumentParser, *, output_required: bool = True) -> None:
    """Add the take options: output, segmentation, world, window and full-frame."""
    p.add_argument("-o", "--output", required=output_required, metavar="TAKE",
                   help="path stem of the take: writes TAKE.hid, TAKE.footprints.json and the exports")
    p.add_argument("--footprints", metavar="F", help="footprints JSON path (default TAKE.footprints.json)")
    p.add_argument("--floorplan", metavar="IMG", help="floor plan image (PNG/JPEG) shown on the tablet's area")
    p.add_argument("--scale", type=float, default=25.0, metavar="N",
                   help="1 tablet mm = N world mm, 0 < N <= 100000 (default 25)")
    p.add_argument("--fps", type=float, default=None, metavar="N",
                   help="frame rate of the exports, 1..1000 (default 30; 60 in full-frame mode)")
    p.add_argument("--slide-threshold", type=float, default=5.0, metavar="MM",
                   help="slide rule distance in tablet mm (default 5)")
    p.add_argument("--press-on", type=float, default=0.08, metavar="P", help="contact begins at pressure >= P (0.08)")
    p.add_argument("--press-off", type=float, default=0.04, metavar="P", help="contact ends at pressure < P (0.04)")
    p.add_argument("--left-serial", default=None, metavar="SERIAL",
                   help="serial (decimal or 0x hex) of the pen that is the left foot")
    p.add_argument("--feet", choices=FEET_MODES, default="auto",
                   help="which foot a footprint is: serial (each pen is a foot), alternate (one pen or fingers: "
                        "feet take turns) or auto (serial when the take has two pens; default)")
    p.add_argument("--tilt", choices=("forward", "backward"), default="forward",
                   help="the pen leans toward the toes (forward, default) or the heel (backward)")
    p.add_argument("--leg-length", type=float, default=None, metavar="M",
                   help="character leg length in metres for stride feedback and the leg model "
                        "(default: --character's, else 0.9)")
    p.add_argument("--character", metavar="F",
                   help="a glTF or BVH skeleton whose leg length and hip width the take's motion is made for "
                        "(--leg-length/--hip-width win; recorded in the take; docs/character.md)")
    p.add_argument("--close-stance", action=argparse.BooleanOptionalAction, default=None,
                   help="end the take with the feet together: one closing footprint (marked synthetic) brings the "
                        "trailing foot beside the last one, so an exported walk ends standing (default: on for "
                        "the demo, off otherwise)")
    p.add_argument("--no-edits", action="store_true",
                   help="replay and export leave TAKE.edits.json out (footstep edits, docs/edits.md)")
    add_motion_arguments(p)
    p.add_argument("--full-frame", action="store_true", help="keep every sample (TAKE.samples.npz)")
    p.add_argument("--no-window", action="store_true", help="run headless, without the window")
    p.add_argument("--keep-window", action="store_true",
                   help="keep the window open when the take ends, to fix footsteps in it (docs/edits.md); "
                        "Esc saves the take and closes it")
    p.add_argument("--screenshot", metavar="F.png", help="render the take's final frame to a PNG (name ends in .png)")
    p.add_argument("--screenshot-view", choices=("board", "3d"),  # None when not given: board (_run)
                   help="what --screenshot shows: the board with the take framed (default) or the 3D preview "
                        "(V in the window); both render headless")


def add_motion_arguments(p: argparse.ArgumentParser) -> None:
    """Add the motion options (docs/keyframes.md) shared by the take verbs and ``export``.

    Their defaults are None: a take keeps what it recorded, else the synthesis defaults.
    """
    p.add_argument("--pelvis", choices=PELVIS_MODES, default=None,
                   help="ride: the pelvis rides over the support, an inverted-pendulum walk and a ballistic run "
                        "(default; docs/motion.md); reach: the earlier constant height, lowered smoothly where a "
                        "leg would not reach; fixed: the paper's fixed --pelvis-height")
    p.add_argument("--foot", choices=FOOT_MODES, default=None, dest="foot_mode",
                   help="roll: each foot rolls heel to toe (default; docs/motion.md, \"Feet\"); flat: the paper's "
                        "foot, the ankle on the floor from strike to toe-off")
    p.add_argument("--ankle-height", type=float, default=None, metavar="M",
                   help="the ankle above the sole at foot flat, metres (default 0.039 / 0.491 of the leg: "
                        "0.0715 for 0.9 m legs; docs/motion.md)")
    p.add_argument("--hip-width", type=float, default=None, metavar="M",
                   help="distance between the hip joints, metres (default 0.2)")
    p.add_argument("--max-flight", type=float, default=None, metavar="S",
                   help="both feet in the air longer than S seconds is a pause (default 0.25)")
    p.add_argument("--pause", choices=PAUSE_MODES, default=None,
                   help="hold: feet stay planted through a pause (default); flight: keyed as walked")
    p.add_argument("--weight-dip", type=float, default=None, metavar="M",
                   help="pelvis dip at a footstep pressed twice the median pressure, metres (default 0.03)")
    p.add_argument("--jump-lift", type=float, default=None, metavar="M",
                   help="apex of the swing into a jump landing (lower switch held), metres (default 0.3)")
    p.add_argument("--bake", action="store_true",
                   help="the glTF and keyframes JSON get one key per frame, for tools that want that (default: "
                        "the fewest keys that reproduce the motion within 1 mm and 0.5 degrees; docs/keyframes.md)")


def motion_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The motion options given, as ``KeyframeParams`` fields (absent ones left out).

    Raises:
        ParameterError: naming the option that is out of range.
    """
    from ._validate import check_range

    values: dict[str, Any] = {}
    for option, name in (("hip_width", "hip_width_m"), ("max_flight", "max_flight_s"),
                         ("weight_dip", "weight_dip_m"), ("jump_lift", "jump_lift_m"),
                         ("ankle_height", "ankle_height_m")):  # fmt: skip
        value = getattr(args, option, None)
        if value is not None:
            check_range(option, value)  # the one range of each option (penwalk.cli._validate.RANGES)
            values[name] = float(value)
    if getattr(args, "pelvis", None) is not None:
        values["pelvis_mode"] = args.pelvis
    if getattr(args, "pause", None) is not None:
        values["pause"] = args.pause
    if getattr(args, "foot_mode", None) is not None:
        values["foot_mode"] = args.foot_mode
    leg = getattr(args, "leg_length", None)
    if leg is not None:
        check_range("leg_length", leg)
        values["leg_length_m"] = float(leg)
    if "leg_length_m" in values:  # each in its range (above); together, KeyframeParams's rules (the ankle
        try:  # below the leg; without --leg-length, export checks them against the take's legs)
            KeyframeParams(**values)
        except ValueError as exc:
            raise option_error(exc, values) from None
    return values


# The motion options by the KeyframeParams field they set, for messages naming what the user typed.
_OPTION_OF = {"hip_width_m": "--hip-width", "max_flight_s": "--max-flight", "weight_dip_m": "--weight-dip",
              "jump_lift_m": "--jump-lift", "ankle_height_m": "--ankle-height", "leg_length_m": "--leg-length",
              "lift_m": "--lift", "pelvis_phase": "--pelvis-phase", "pelvis_weight": "--pelvis-weight",
              "pelvis_height_m": "--pelvis-height", "pelvis_mode": "--pelvis", "pause": "--pause",
              "foot_mode": "--foot"}  # fmt: skip


def options_named(values: dict[str, Any]) -> list[str]:
    """The options (as typed) of ``motion_from_args``'s values."""
    return [_OPTION_OF[field] for field in values]


def option_error(exc: ValueError, values: dict[str, Any]) -> ParameterError:
    """``KeyframeParams``'s refusal of motion options given together, naming the options as typed."""
    message = str(exc)
    for field, option in _OPTION_OF.items():
        message = message.replace(f"KeyframeParams.{field}", option)
    return ParameterError(message, hint=f"the legs are {values['leg_length_m']:g} m (--leg-length); the ankle stands "
                                        "below the hip (docs/motion.md, \"The figure\")")


DEFAULT_LEG_LENGTH_M = 0.9
"""The take verbs' leg length without ``--leg-length`` or ``--character``."""


def apply_character(args: argparse.Namespace) -> None:
    """Read ``--character`` (if given) into the take options it sets, before the take starts.

    The character's leg length and hip width (``penwalk.export.character``) become
    ``args.leg_length`` (stride feedback and the motion) and ``args.hip_width`` unless those
    were given; ``args.character_used`` keeps the character for ``take_params_from_args``.
    Without ``--character`` the leg length is ``DEFAULT_LEG_LENGTH_M``.  Called once by
    ``config_from_args``.

    Raises:
        ParameterError: a character file that cannot be read or has no legs (``CharacterError``),
            or legs outside --leg-length's or --hip-width's range.
    """
    from ._validate import check_range

    character = None
    if getattr(args, "character", None) is not None and getattr(args, "character_used", None) is None:
        from ..export.character import read_character

        character = read_character(args.character)
        for option, value in (("leg_length", character.leg_length_m), ("hip_width", character.hip_width_m)):
            if getattr(args, option, None) is None:
                try:
                    check_range(option, value)
                except ParameterError as exc:
                    raise ParameterError(f"--character {args.character}: its {option.replace('_', ' ')}: {exc}",
                                         hint="check the skeleton's unit and its leg bones (docs/character.md), "
                                              "or give --leg-length and --hip-width") from None  # fmt: skip
                setattr(args, option, value)
        args.character_used = character
    if getattr(args, "leg_length", None) is None:
        args.leg_length = DEFAULT_LEG_LENGTH_M


def take_params_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """What a take records of its options in ``take.params``: the motion options and the character used.

    The character (``--character``) is recorded flat, as a take's ``params`` holds scalars:
    ``character`` (the file's name), ``character_bones`` (the naming its bones were found by)
    and its ``character_leg_length_m``, ``character_hip_width_m``, ``character_ankle_height_m``.
    """
    values = motion_from_args(args)
    character = getattr(args, "character_used", None)
    if character is not None:
        record = character.to_json()
        values["character"] = record.pop("file")
        values["character_bones"] = record.pop("bones")
        values |= {f"character_{k}": v for k, v in record.items()}
    return values


def parse_serial(text: str | None) -> int | None:
    """A tool serial given in decimal or 0x hex."""
    if text is None:
        return None
    try:
        value = int(text, 0)
    except ValueError:
        raise ParameterError(f"--left-serial must be a decimal or 0x-hex serial, not {text!r}") from None
    if not 0 <= value < 2**32:
        raise ParameterError(f"--left-serial must fit 32 bits, not {text!r}")
    return value


def _check(cond: bool, message: str) -> None:
    if not cond:
        raise ParameterError(message)


def config_from_args(args: argparse.Namespace, **overrides: Any) -> TakeConfig:
    """Validate the take options and build the TakeConfig.

    The ranges of ``--scale``, ``--fps``, ``--slide-threshold``, ``--leg-length`` and the
    input files were checked by ``penwalk.cli._validate`` before the verb ran; the
    thresholds, which depend on each other, are checked here, and ``--character`` is
    read (``apply_character``).

    Raises:
        ParameterError: naming the option that is out of range.
    """
    # Options that only work with another: refused rather than left out without a word.
    _check(not (args.keep_window and args.no_window), "--keep-window keeps the window open, and --no-window has none")
    from ._validate import refuse_given

    if not args.screenshot:
        refuse_given(["--screenshot-view"] if args.screenshot_view is not None else [],
                     "--screenshot, which is not given", hint="add --screenshot F.png, or leave --screenshot-view out")
    apply_character(args)  # its legs set --leg-length and --hip-width where not given
    _check(0 < args.press_on <= 1, f"--press-on must be in (0, 1], not {args.press_on}")
    _check(0 < args.press_off <= args.press_on,
           f"--press-off must be in (0, --press-on={args.press_on}], not {args.press_off}")
    motion_from_args(args)  # validated before anything is written
    fps = args.fps if args.fps is not None else (60.0 if args.full_frame else 30.0)
    params = SegmenterParams(
        press_on=args.press_on,
        press_off=args.press_off,
        slide_threshold_mm=args.slide_threshold,
        tilt=args.tilt,
        left_serial=parse_serial(args.left_serial),
        feet=args.feet,
    )
    values: dict[str, Any] = dict(
        output=args.output,
        footprints=args.footprints,
        scale=args.scale,
        fps=fps,
        params=params,
        leg_length_m=args.leg_length,
        full_frame=args.full_frame,
    )
    values.update(overrides)
    return TakeConfig(**values)


def display_available() -> bool:
    """True when a window can be shown on a real screen (PENWALK_HEADLESS=1 forces no)."""
    from ..view.glsetup import want_headless  # pure: does not import pyglet

    return not want_headless()


def _serials_text(serials: set[int]) -> str:
    return ", ".join(f"{s} (0x{s:x})" for s in sorted(serials)) or "none"


def capture_serials(capture: Any) -> set[int]:
    """The tool serials of a capture's pens (``penwalk.sources.OpenedCapture``; a decoding pass, no take)."""
    serials: set[int] = set()
    for records in capture.samples():
        serials.update(int(s) for s in np.unique(records["serial"]) if s)
    return serials


def check_left_serial(args: argparse.Namespace, capture: Any) -> None:
    """Refuse a ``--left-serial`` that no pen of the capture has, before the take runs.

    Without this, the serial binds nothing and both pens become the right foot.

    Raises:
        ParameterError: listing the capture's serials.
    """
    wanted = parse_serial(getattr(args, "left_serial", None))
    if wanted is None:
        return
    serials = capture_serials(capture)
    if wanted not in serials:
        raise ParameterError(f"--left-serial {args.left_serial}: no pen in {capture.path} has that serial; "
                             f"its pens are {_serials_text(serials)}",
                             hint="give one of those serials (`penwalk decode` lists every report's serial), "
                                  "or leave --left-serial out to bind by walking direction")


def warn_unknown_left_serial(args: argparse.Namespace, take: Any) -> None:
    """After a live take: say so on stderr if ``--left-serial`` matched none of its pens."""
    wanted = parse_serial(getattr(args, "left_serial", None))
    serials = {int(fp.serial) for fp in take.footprints} | {int(s) for s in take.bindings}
    if wanted is not None and serials and wanted not in serials:
        print(f"penwalk: warning: --left-serial {args.left_serial} matched no pen of this take; "
              f"its pens are {_serials_text(serials)} (every footprint went to the right foot)", file=sys.stderr)
