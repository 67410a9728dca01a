"""Benchmark: penwalk's motion against real human motion capture (issue 22.8), ``penwalk bench --only gait``.

>>> from penwalk.benchmarks.gait import compare_clip
>>> row = compare_clip("35_05")
>>> row["human"]["correlation"], row["gaits"][:2]
(1.0, ['walk', 'walk'])

For each clip of ``penwalk.benchmarks.mocap.CLIPS`` (CMU walks of five performers and a run):
the footprints a walker's pens would have marked are extracted from the capture, made a take
(``penwalk.take.footprints``) and exported with penwalk's motion for the performer's own leg
length, pelvis height and hip width (``penwalk.motion.keyframes``: ``synthesize``,
``evaluate_many``); both pelvis tracks and the feet are then compared at every 30 fps frame
(``penwalk.benchmarks.gaitmetrics``). The table has a human and a penwalk column per clip and
the notes say which of issue 22's targets each clip meets. The measures and their rules:
docs/motion.md, "Measured against human motion capture". Run: ``python -m
penwalk.benchmarks.gait``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Final

import numpy as np

from . import command_line
from .gaitmetrics import (
    along_path_leads,
    along_path_offsets,
    correlation,
    low_times,
    peak_vertical_acceleration,
    rise_and_fall,
    sway_offsets,
    swing_rises,
)
from .mocap import CLIPS, Clip, FootPrint, load_clip
from .table import targets_note

FPS: Final = 30.0  # both tracks are compared at every frame of this rate
WALK_CORRELATION: Final = 0.8  # issue 22.3's targets; a run's correlation target is issue 22.4's
RUN_CORRELATION: Final = 0.6
RISE_RATIO: Final = (0.6, 1.6)
SWAY_RATIO: Final = (0.5, 1.5)
ACCEL_RATIO: Final = 2.0
OFFSET_M: Final = 0.05
LOW_S: Final = 0.060
# The direction of travel a pelvis is measured along: the human's over half a stride either way.
PATH_HALF_WINDOW_S: Final = 0.5
# Issue 22's targets: (measure, the rule as printed, applies to runs). Walks: 22.3; runs: 22.4.
TARGETS: Final = (
    ("rise", f"{RISE_RATIO[0]}-{RISE_RATIO[1]}x the human's", False),
    ("accel", f"at most {ACCEL_RATIO:g}x the human's", True),
    ("correlation", "at least {minimum}", True),
    ("offset", f"within {OFFSET_M * 100:g} cm of the human's", False),
    ("sway", f"{SWAY_RATIO[0]}-{SWAY_RATIO[1]}x the human's", False),
    ("low", f"within {LOW_S * 1000:g} ms of the human's", False),
)
ROWS: Final = (
    ("speed", "speed, m/s", 1.0),
    ("rise", "pelvis rise and fall per step, cm", 100.0),
    ("accel", "peak vertical acceleration of the pelvis, m/s^2", 1.0),
    ("correlation", "correlation of pelvis height with the human's", 1.0),
    ("offset", "pelvis along the path, ahead of the human's (per frame, mean), cm", 100.0),
    ("ahead", "pelvis ahead of the stance ankle at mid-contact, cm", 100.0),
    ("sway", "pelvis side-to-side sway, cm", 100.0),
    ("low", "pelvis low from heel strike (+ after), ms", 1000.0),
    ("ankle", "ankle rise in swing, cm", 100.0),
    ("pitch_strike", "foot pitch at heel strike, deg", 1.0),
    ("pitch_off", "foot pitch at toe-off, deg", 1.0),
)


def _turn_deg(clip: Clip) -> float:
    """The turn (degrees, counterclockwise) that points the clip's direction of travel along penwalk's forward, +Y."""
    d = clip.pelvis[-1, :2] - clip.pelvis[0, :2]
    return math.degrees(math.atan2(d[0], d[1]))


def _turned_xy(clip: Clip, xy: np.ndarray) -> np.ndarray:
    """World positions (N x 2) turned by ``_turn_deg`` about the clip's first pelvis position."""
    a = math.radians(_turn_deg(clip))
    rotation = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    return (np.asarray(xy, dtype=np.float64).reshape(-1, 2) - clip.pelvis[0, :2]) @ rotation.T


def turned_footprints(clip: Clip) -> list[FootPrint]:
    """The clip's footprints turned to travel along +Y from its first pelvis position: positions and headings alike."""
    xy = _turned_xy(clip, np.array([[f.x, f.y] for f in clip.footprints]))
    turn = _turn_deg(clip)
    return [dataclasses.replace(f, x=float(x), y=float(y), heading_deg=f.heading_deg + turn)
            for f, (x, y) in zip(clip.footprints, xy, strict=True)]  # fmt: skip


def take_of(clip: Clip, footprints: list[FootPrint]) -> Any:
    """The (turned) footprints as a penwalk take (tablet mm at the default scale), as the segmenter makes one."""
    from ..take.footprints import Footprint, Take

    take = Take.new(fps=FPS, source={"capture": f"CMU mocap {clip.name}"})
    for fp in footprints:
        x_mm, y_mm = take.mapping.to_tablet(fp.x, fp.y)
        take.add(Footprint(0, fp.foot, fp.start, fp.end, x_mm, y_mm, fp.heading_deg,  # type: ignore[arg-type]
                           serial=1 if fp.foot == "left" else 2))  # fmt: skip
    take.bindings = {1: "left", 2: "right"}
    take.duration = float(clip.times[-1])
    return take


def motion_params(clip: Clip) -> Any:
    """The motion parameters of penwalk with the performer's proportions (fields the model has, at its defaults)."""
    from ..motion.keyframes import KeyframeParams

    names = {f.name for f in dataclasses.fields(KeyframeParams)}
    values: dict[str, Any] = {"leg_length_m": clip.leg_length_m, "hip_width_m": clip.hip_width_m, "fps": FPS}
    pelvis = clip.pelvis_height_m  # the hips above the ankles' foot-flat level
    if "ankle_height_m" in names:  # a model whose ankles stand above the floor: the hips are too
        pelvis += KeyframeParams(**values).ankle_height_m  # type: ignore[attr-defined]
    values["pelvis_height_m"] = pelvis
    return KeyframeParams(**{k: v for k, v in values.items() if k in names})


def _pitch(track: Any, times: np.ndarray) -> np.ndarray | None:
    """A foot track's pitch (degrees, toes up positive) at ``times``, or None when the model carries none.

    A model with a pitch channel offers ``evaluate_pitch_many`` (or a fifth column of ``evaluate_many``).
    """
    from ..motion import keyframes

    pitch_many = getattr(keyframes, "evaluate_pitch_many", None)
    if pitch_many is not None:
        return np.asarray(pitch_many(track, times), dtype=np.float64).reshape(-1)
    values = keyframes.evaluate_many(track, times)
    return values[:, 4] if values.shape[1] > 4 else None


def _measures(t: np.ndarray, pelvis: np.ndarray, feet_z: dict[str, np.ndarray], footprints: list[FootPrint],
              complete: list[FootPrint], strikes: list[float], xy: np.ndarray,
              pitch: tuple[float, float]) -> dict[str, float]:  # fmt: skip
    """The table's measures of one pelvis track and its feet (``xy``: the footprints' positions, start order)."""
    mids = np.array([f.mid for f in complete]) if complete else np.zeros(0)
    at_mid = np.column_stack([np.interp(mids, t, pelvis[:, 0]), np.interp(mids, t, pelvis[:, 1])])
    every = np.array([f.mid for f in footprints])
    every_mid = np.column_stack([np.interp(every, t, pelvis[:, 0]), np.interp(every, t, pelvis[:, 1])])
    index = {id(f): i for i, f in enumerate(footprints)}
    complete_xy = np.array([xy[index[id(f)]] for f in complete]).reshape(-1, 2)
    headings = np.array([f.heading_deg for f in complete])
    ankle = [swing_rises(t, feet_z[foot], [(f.start, f.end) for f in footprints if f.foot == foot]) for foot in feet_z]
    rises = np.concatenate(ankle) if ankle else np.zeros(0)
    window = (t >= strikes[0]) & (t <= strikes[-1]) if len(strikes) > 1 else np.ones(len(t), dtype=bool)
    return {
        "rise": float(np.median(rise_and_fall(t, pelvis[:, 2], strikes))),
        "accel": peak_vertical_acceleration(pelvis[window, 2], FPS),
        "ahead": float(np.mean(along_path_offsets(at_mid, complete_xy, headings))),
        "sway": 2.0 * float(np.mean(sway_offsets(every_mid, xy))) if len(footprints) > 2 else float("nan"),
        "low": float(np.mean(low_times(t, pelvis[:, 2], strikes))),
        "ankle": float(np.median(rises)) if len(rises) else float("nan"),
        "pitch_strike": pitch[0],
        "pitch_off": pitch[1],
    }


def _ratio(ours: float, human: float) -> float:
    """``ours / human``, NaN when the human's value is not positive (no ratio target can be met then)."""
    return ours / human if human > 0 else float("nan")


def target_met(key: str, human: float, ours: float, run: bool) -> bool:
    """Whether penwalk's value of one measure meets issue 22's target against the human's (NaN never does)."""
    if key == "rise":
        return RISE_RATIO[0] <= _ratio(ours, human) <= RISE_RATIO[1]
    if key == "accel":
        return ours <= ACCEL_RATIO * human
    if key == "correlation":
        return ours >= (RUN_CORRELATION if run else WALK_CORRELATION)
    if key == "offset":
        return abs(ours - human) <= OFFSET_M
    if key == "sway":
        return SWAY_RATIO[0] <= _ratio(ours, human) <= SWAY_RATIO[1]
    if key == "low":
        return abs(ours - human) <= LOW_S
    raise KeyError(key)


def verdicts(human: dict[str, float], ours: dict[str, float], run: bool) -> list[dict[str, Any]]:
    """Per target of issue 22 that applies to the clip's gait: the rule, both values and met or not."""
    minimum = RUN_CORRELATION if run else WALK_CORRELATION
    return [{"target": key, "rule": rule.format(minimum=minimum), "human": human[key], "penwalk": ours[key],
             "met": target_met(key, human[key], ours[key], run)}
            for key, rule, for_runs in TARGETS if for_runs or not run]  # fmt: skip


def summary(results: list[dict[str, Any]]) -> dict[str, Any]:
    """How many clips meet each target, and how many of all the verdicts are met."""
    per: dict[str, list[bool]] = {}
    for r in results:
        for v in r["verdicts"]:
            per.setdefault(v["target"], []).append(v["met"])
    every = [m for ms in per.values() for m in ms]
    return {"targets": {k: {"met": sum(ms), "of": len(ms)} for k, ms in per.items()},
            "met": sum(every), "of": len(every), "all_met": all(every)}  # fmt: skip


def compare_clip(name: str) -> dict[str, Any]:
    """One clip: the human's measures, penwalk's, and which targets penwalk meets."""
    from ..motion.keyframes import evaluate_many, synthesize
    from ..take.gait import classify

    clip = load_clip(name)
    step = max(1, round(clip.fps / FPS))
    t = clip.times[::step]
    footprints = turned_footprints(clip)
    end = float(clip.times[-1])
    # Contacts cut by the clip's ends give the take its support but are not measured.
    complete = [f for f in footprints if f.start > 0 and f.end < end]
    strikes = sorted(f.start for f in footprints if f.start > 0)
    xy = np.array([[f.x, f.y] for f in footprints])
    human_pelvis = np.column_stack([_turned_xy(clip, clip.pelvis[:, :2]), clip.pelvis[:, 2]])[::step]
    human_feet = {foot: clip.feet[foot]["ankle"][::step, 2] for foot in clip.feet}
    strike_pitch = [f.pitch_strike_deg for f in complete] or [float("nan")]
    off_pitch = [f.pitch_off_deg for f in complete] or [float("nan")]
    human = _measures(t, human_pelvis, human_feet, footprints, complete, strikes, xy,
                      (float(np.mean(strike_pitch)), float(np.mean(off_pitch))))  # fmt: skip
    human["speed"] = clip.speed_m_s
    human["correlation"] = 1.0

    take = take_of(clip, footprints)
    params = motion_params(clip)
    anim = synthesize(take, params)
    pelvis = evaluate_many(anim.tracks["pelvis"], t)[:, :3]
    feet_z = {foot: evaluate_many(anim.tracks[f"{foot}_foot"], t)[:, 2] for foot in ("left", "right")}
    pitches = {foot: _pitch(anim.tracks[f"{foot}_foot"], np.array([[f.start, f.end] for f in complete
                                                                    if f.foot == foot]).reshape(-1))
               for foot in ("left", "right")}  # fmt: skip
    carried = all(p is not None for p in pitches.values())
    if carried and complete:
        values = np.concatenate([np.asarray(p).reshape(-1, 2) for p in pitches.values()])
        pitch = (float(np.mean(values[:, 0])), float(np.mean(values[:, 1])))
    else:
        pitch = (0.0, 0.0)  # the model keeps the foot flat from strike to toe-off
    ours = _measures(t, pelvis, feet_z, footprints, complete, strikes, xy, pitch)
    ours["speed"] = clip.speed_m_s
    window = (t >= strikes[0]) & (t <= strikes[-1]) if len(strikes) > 1 else np.ones(len(t), dtype=bool)
    ours["correlation"] = correlation(human_pelvis[window, 2], pelvis[window, 2])
    # Along the path: penwalk's pelvis against the human's at the same frame (docs/motion.md).
    human["offset"] = 0.0
    ours["offset"] = float(np.mean(along_path_leads(t[window], pelvis[window, :2], human_pelvis[window, :2],
                                                    PATH_HALF_WINDOW_S)))  # fmt: skip
    gaits = classify(take.footprints)
    run = gaits.count("run") > len(gaits) / 2
    judged = verdicts(human, ours, run)
    return {"clip": name, "gait": "run" if run else "walk", "human": human, "penwalk": ours, "gaits": gaits,
            "pitch_carried": carried, "steps": max(len(strikes) - 1, 0), "verdicts": judged,
            "targets": {v["target"]: v["met"] for v in judged}}  # fmt: skip


def run(quick: bool = False) -> dict[str, Any]:
    """Every clip side by side (``quick`` changes nothing: the clips are short)."""
    del quick
    results = [compare_clip(name) for name in CLIPS]
    columns = ["measure"] + [f"{r['clip']} {who}" for r in results for who in ("human", "penwalk")]
    rows = []
    for key, label, scale in ROWS:
        row: list[Any] = [label]
        for r in results:
            row += [round(r["human"][key] * scale, 3), round(r["penwalk"][key] * scale, 3)]
        rows.append(row)
    scales = {key: scale for key, _, scale in ROWS}
    verdict_rows: list[list[Any]] = [
        [r["clip"], r["gait"], v["target"], v["rule"], round(v["human"] * scales[v["target"]], 3),
         round(v["penwalk"] * scales[v["target"]], 3), "met" if v["met"] else "MISSED"]
        for r in results for v in r["verdicts"]]  # fmt: skip
    total = summary(results)
    verdict_rows.append(["all clips", "", "summary", f"{total['met']} of {total['of']} met", "", "",
                         " ".join(f"{k} {c['met']}/{c['of']}" for k, c in total["targets"].items())])  # fmt: skip
    notes = [f"{r['clip']} ({r['gait']}, {r['steps']} steps, gaits {' '.join(r['gaits'])}): "
             f"{targets_note(r['targets'])}" for r in results]  # fmt: skip
    if not all(r["pitch_carried"] for r in results):
        notes.append("penwalk's foot tracks carry no pitch channel: its pitch is 0 (flat from strike to toe-off)")
    notes.append("CMU Graphics Lab Motion Capture Database (mocap.cs.cmu.edu; funded by NSF EIA-0196217), "
                 "clips in penwalk/data/mocap")  # fmt: skip
    return {"name": "gait", "title": "gait: penwalk's motion against human motion capture (30 fps)",
            "columns": columns, "rows": rows, "notes": notes, "clips": results, "summary": total,
            "tables": [{"title": "gait targets (issue 22.3, 22.4): per clip, the human's value, penwalk's, the verdict",
                        "columns": ["clip", "gait", "target", "rule", "human", "penwalk", "verdict"],
                        "rows": verdict_rows}]}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """``python -m penwalk.benchmarks.gait``."""
    return command_line(run, "penwalk's motion against human motion capture", "no effect (the clips are short)", argv)


if __name__ == "__main__":
    raise SystemExit(main())
