"""Headless checks of a whole take: stride and reach warnings, pauses (issue 12, docs/keyframes.md).

>>> from penwalk.take.footprints import Footprint, Take
>>> from penwalk.take.checks import check_take, motion_params
>>> take = Take.new(scale=25)
>>> for i, (foot, t, y_mm) in enumerate((("left", 0.0, 150.0), ("right", 0.5, 90.0), ("left", 2.0, 70.0))):
...     _ = take.add(Footprint(i, foot, t, t + 0.6, 140.0 + 20 * (foot == "right"), y_mm, 0.0, serial=1 + i % 2))
>>> result = check_take(take, motion_params(take))
>>> take.footprints[1].warnings                     # a stride no 0.9 m legs can reach across
['stride: 1.58 m, longer than 0.90 m', 'reach: right leg 0.1 cm short at 0.46 s']
>>> result.warnings, len(take.pauses), result.summary()
(3, 1, '3 warnings, 1 pause (1 held)')

``check_take`` sets each footprint's ``warnings`` afresh (stride, reach on the take's keyframes)
and the take's ``pauses``, and records the motion parameters it used; the recorder stage runs
it before every save (``penwalk.run.record.save_checked_take``).  Rules: docs/keyframes.md, "Warnings".
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from itertools import chain, compress, repeat
from operator import attrgetter, is_
from typing import Any

from ..motion.keyframes import (
    IDLE_SPAN_S,
    IMMUTABLE_TYPES,
    Animation,
    KeyframeParams,
    ReachFailure,
    SynthesisCache,
    idle_spans,
    reach_check,
)
from .footprints import Footprint, Take, WorldPose
from .gait import classify
from .stride import StrideChecker

# The synthesis parameters a take records (its own ``fps`` is the take's).
MOTION_KEYS = tuple(f.name for f in dataclasses.fields(KeyframeParams) if f.name != "fps")

# The take's keys, made once for its check, its saved footprints JSON's check and its exports.
TAKE_KEYS = SynthesisCache()


def take_animation(take: Take, params: KeyframeParams) -> Animation:
    """The take's synthesised keys, shared with every other reader of the same take and parameters.

    Raises:
        ValueError: footprints the synthesis refuses (naming the footprint).
    """
    return TAKE_KEYS.synthesize(take, params)


# The reach failures of the last animation checked: a take is checked when saved and again
# for the CLI's summary, on the same shared keys (``take_animation``).
_last_reach: list[tuple[Animation, list[ReachFailure]]] = []


def _reach_failures(anim: Animation) -> list[ReachFailure]:
    if not _last_reach or _last_reach[0][0] is not anim:
        _last_reach[:] = [(anim, reach_check(anim))]
    return _last_reach[0][1]


# Every field of a footprint but the warnings and the gait a check writes: whatever a check may read of it.
_FOOTPRINT_STATE = attrgetter(*(f.name for f in dataclasses.fields(Footprint) if f.name not in ("warnings", "gait")))
_POSE_FIELDS = tuple(f.name for f in dataclasses.fields(WorldPose))

# The last check: (the state of the take it checked, its counts, the warnings and pauses it set,
# the footprints' gaits).  A take saved is checked again for the CLI's summary: unchanged, it is
# not checked twice.
_last_check: list[tuple[tuple[Any, ...], TakeCheck, dict[int, list[str]], list[dict[str, Any]], list[Any]] | None]
_last_check = [None]


def _check_state(take: Take, params: KeyframeParams) -> tuple[Any, ...] | None:
    """What a check of ``take`` reads (its footprints, tablet, scale; the parameters), as values; None: not so readable.

    Only takes of ``Footprint`` s whose every field (but the warnings) is a plain value and
    whose world pose is one of plain values: nothing in it can change unseen in place.  The
    footprints' fields and the poses' are kept in two flat lists (no tuple per footprint: the
    state is kept for a whole replay).
    """
    values = chain.from_iterable  # every value, and the types of each, at C speed: a long take's footprints are many
    try:
        fields = list(values(map(_FOOTPRINT_STATE, take.footprints)))
        types = list(map(type, fields))
        pose_objects = list(compress(fields, map(is_, types, repeat(WorldPose))))
        # Field by field (no tuple per pose: a long take's many would set the cyclic collector walking the heap).
        poses = list(values([map(attrgetter(name), pose_objects) for name in _POSE_FIELDS]))
    except AttributeError:
        return None
    tablet = tuple(take.tablet.items())
    pose_and_tablet_types = set(map(type, poses)) | set(map(type, values(tablet)))
    if not (set(types) <= IMMUTABLE_TYPES | {WorldPose}
            and pose_and_tablet_types <= IMMUTABLE_TYPES and type(take.scale) in IMMUTABLE_TYPES):  # fmt: skip
        return None
    return (params, take.scale, tablet, fields, poses)


def motion_params(take: Take, fps: float | None = None, **overrides: Any) -> KeyframeParams:
    """The synthesis parameters a take recorded (defaults for those it lacks), with overrides.

    Args:
        take: the take; its ``params`` may hold ``MOTION_KEYS`` (older takes hold none).
        fps: the frame rate (default the take's).
        overrides: parameters that win (None values are ignored); a leg length given without a
            pelvis height re-derives the standing pelvis height from it; a foot mode other than the
            take's re-derives the ankle height, and the standing height where the take's was derived.

    Raises:
        ValueError: a recorded or overriding value is out of range, naming it.
    """
    recorded = {k: take.params[k] for k in MOTION_KEYS if k in take.params}
    params = KeyframeParams.from_json(recorded, "params")
    values = params.to_json()
    given = {k: v for k, v in overrides.items() if v is not None}
    other_feet = given.get("foot_mode", params.foot_mode) != params.foot_mode
    derived = params.pelvis_height_m == dataclasses.replace(params, pelvis_height_m=None).pelvis_height_m  # type: ignore[arg-type]
    if ("leg_length_m" in given or (other_feet and derived)) and "pelvis_height_m" not in given:
        del values["pelvis_height_m"]  # other legs or feet: their own standing height (KeyframeParams derives it)
    if ("leg_length_m" in given or other_feet) and "ankle_height_m" not in given:
        del values["ankle_height_m"]  # and their own ankle height (0 for the paper's flat feet)
    values.update(given)
    values["fps"] = float(fps if fps is not None else take.fps or 30.0)
    return KeyframeParams.from_json(values)


@dataclass(frozen=True)
class TakeCheck:
    """What ``check_take`` found.

    Attributes:
        stride: footprints with a stride warning.
        reach: footprints with a reach warning.
        warnings: footprints with any warning.
        pauses: pauses found.
        held: of those, held.
        idle: idle spans of the take's keys (``keyframes.idle_spans``: longer than ``IDLE_SPAN_S``).
    """

    stride: int
    reach: int
    warnings: int
    pauses: int
    held: int
    idle: int = 0

    def summary(self) -> str:
        """For the CLI's summary line, e.g. ``2 warnings, 1 pause (1 held)``; idle spans said when there are any.

        >>> TakeCheck(0, 0, 0, 1, 1, idle=1).summary()
        '0 warnings, 1 pause (1 held), 1 idle span over 10 s (held by keys at its ends; per-frame exports shorten it)'
        """
        def count(n: int, word: str) -> str:
            return f"{n} {word}{'' if n == 1 else 's'}"

        text = f"{count(self.warnings, 'warning')}, {count(self.pauses, 'pause')} ({self.held} held)"
        if self.idle:
            its = "its" if self.idle == 1 else "their"
            text += (f", {count(self.idle, 'idle span')} over {IDLE_SPAN_S:g} s (held by keys at {its} ends; "
                     f"per-frame exports shorten {'it' if self.idle == 1 else 'them'})")
        return text


def check_take(take: Take, params: KeyframeParams | None = None) -> TakeCheck:
    """Set the take's footprint warnings and pauses from its footprints; returns the counts.

    Args:
        take: the take (changed in place: ``fp.warnings``, ``take.pauses``, ``take.params``).
        params: the motion parameters; default ``motion_params(take)``.
    """
    params = params or motion_params(take)
    state = _check_state(take, params)  # the gaits follow from it (start, end, foot, jump; the flight limit)
    last = _last_check[0]  # one read: another thread may replace it meanwhile
    if state is not None and last is not None and last[0] == state:
        _, found, warnings, pauses, gaits = last
        for fp, gait in zip(take.footprints, gaits, strict=True):
            fp.gait = gait
    else:
        gaits = classify(take.footprints, params.max_flight_s)
        for fp, gait in zip(take.footprints, gaits, strict=True):
            fp.gait = gait  # before the stride check, whose limits follow the gait
        warnings, pauses, counts = _find(take, params)
        flagged = sum(1 for fp in take.footprints if warnings.get(fp.index))
        found = TakeCheck(counts[0], counts[1], flagged, len(pauses), sum(p["held"] for p in pauses), counts[2])
        _last_check[0] = None if state is None else (state, found, warnings, pauses, gaits)
    for fp in take.footprints:
        fp.warnings = list(warnings.get(fp.index, []))  # each its own list, as a footprint's warnings are
    take.pauses = [dict(p) for p in pauses]
    take.params.update({k: v for k, v in params.to_json().items() if k in MOTION_KEYS})
    return found


def _find(take: Take, params: KeyframeParams
          ) -> tuple[dict[int, list[str]], list[dict[str, Any]], tuple[int, int, int]]:  # fmt: skip
    """``check_take``'s findings: warnings per footprint index, the pauses (JSON), (stride, reach, idle) counts.

    Only footprints with a warning are in the dict (it is kept for the next check: no empty list per footprint).
    """
    warnings: dict[int, list[str]] = {}
    stride = StrideChecker(leg_length_m=params.leg_length_m).check_all(take)
    for result in stride:
        warnings.setdefault(result.footprint.index, []).append(result.warning())
    reach = []
    pauses = []
    idle = 0
    try:
        anim = take_animation(take, params) if take.footprints else None
    except ValueError:  # footprints the synthesis refuses (exports name them): no keys to check
        anim = None
    if anim is not None:
        reach = _reach_failures(anim)
        for failure in reach:
            warnings.setdefault(failure.footprint, []).append(failure.describe())
        pauses = anim.pauses
        idle = len(idle_spans(anim.tracks.values())[0])
    return warnings, [p.to_json() for p in pauses], (len(stride), len(reach), idle)
