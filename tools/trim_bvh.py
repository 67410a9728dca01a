"""Trim a CMU BVH conversion to a gait bench clip: the root and the legs, every Nth frame.

Usage (from the repository root, on a BVH downloaded from una-dinosauria/cmu-mocap):

    .venv/bin/python tools/trim_bvh.py 16_58.bvh engine/data/mocap/16_58.bvh --stride 4
    .venv/bin/python tools/trim_bvh.py 35_05.bvh out.bvh --stride 4 --last 273

What is kept and why is engine/data/mocap/README.md's: the root (``Hips``) and the two legs with
their offsets and channels as converted, the conversion's rest pose (its first frame) left out,
the trial's frames ``--first``..``--last`` at a fixed stride, the kept channel values copied as
written (tokens, never reformatted). The hierarchy must be CMU's: the legs first, with the joints
and channel order of the shipped clips, or nothing is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from penwalk.benchmarks.mocap import read_bvh

ROTATIONS = ["Zrotation", "Yrotation", "Xrotation"]
ROOT_CHANNELS = ["Xposition", "Yposition", "Zposition", *ROTATIONS]
LEG = ("HipJoint", "UpLeg", "Leg", "Foot", "ToeBase")
# The clips' joints in hierarchy order; their channels are the first ones of every frame line.
JOINTS = ("Hips", *(f"L{LEG[0]}", *(f"Left{j}" for j in LEG[1:])), *(f"R{LEG[0]}", *(f"Right{j}" for j in LEG[1:])))
KEPT_CHANNELS = len(ROOT_CHANNELS) + len(ROTATIONS) * (len(JOINTS) - 1)


def _blocks(lines: list[str]) -> tuple[list[str], int]:
    """The hierarchy lines of the root and its first two children (the legs), and the MOTION line's index.

    Lines are normalised (tabs for depth, single spaces), their tokens kept as written.
    """
    kept: list[str] = []
    depth = 0
    child = 0  # the root's child being read: 1 and 2 are the legs, 3 on are left out
    for i, raw in enumerate(lines):
        tokens = raw.split()
        if not tokens:
            continue
        if tokens[0] == "MOTION":
            return kept, i
        if tokens[0] == "JOINT" and depth == 1:
            child += 1
        in_child = depth >= 2 or (depth == 1 and tokens[0] in ("JOINT", "{"))
        if not in_child or child <= 2:
            kept.append("\t" * (depth - (tokens[0] == "}")) + " ".join(tokens))
        depth += tokens.count("{") - tokens.count("}")
    raise ValueError("BVH: no MOTION section")


def trim(text: str, stride: int = 4, first: int = 1, last: int | None = None) -> str:
    """The trimmed clip of a full BVH text: root and legs, trial frames ``first``..``last`` every ``stride``-th.

    Frames are numbered as the trial's, 1 the first after the conversion's rest pose (frame 0).

    Raises:
        ValueError: a malformed file, a hierarchy unlike CMU's, or frames out of range.
    """
    full = read_bvh(text)
    lines = text.splitlines()
    hierarchy, motion = _blocks(lines)
    legs = read_bvh("\n".join([*hierarchy, "MOTION", "Frames: 0", "Frame Time: 1"]))
    if tuple(j.name for j in legs.joints) != JOINTS or [j.name for j in full.joints][: len(JOINTS)] != list(JOINTS):
        raise ValueError(f"BVH: the root and legs must be {', '.join(JOINTS)}, in that order")
    if legs.joints[0].channels != ROOT_CHANNELS or any(j.channels != ROTATIONS for j in legs.joints[1:]):
        raise ValueError("BVH: the root must have 6 channels and each leg joint Zrotation Yrotation Xrotation")
    if any(legs.joints[JOINTS.index(f"{side}ToeBase")].end is None for side in ("Left", "Right")):
        raise ValueError("BVH: the toes need their End Site")
    frames = [line.split() for line in lines[motion + 3 :] if line.split()]
    width = sum(len(j.channels) for j in full.joints)
    if len(frames) != len(full.values) or any(len(f) != width for f in frames):
        raise ValueError(f"BVH: every frame line must hold {width} values")
    last = len(frames) - 1 if last is None else last
    if not 1 <= first <= last < len(frames) or stride < 1:
        raise ValueError(f"frames {first}..{last} every {stride}: the trial has frames 1..{len(frames) - 1}")
    kept = [" ".join(f[:KEPT_CHANNELS]) for f in frames[first : last + 1 : stride]]
    fps = round(1.0 / full.frame_time_s)
    return "\n".join([*hierarchy, "MOTION", f"Frames: {len(kept)}", f"Frame Time: {stride / fps:.7f}", *kept]) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Trim one downloaded BVH; exit 2 with a hint on a bad input, writing nothing."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("source", type=Path, help="a CMU BVH conversion (una-dinosauria/cmu-mocap)")
    parser.add_argument("output", type=Path, help="the trimmed clip to write (refused if it exists)")
    parser.add_argument("--stride", type=int, default=4, help="keep every Nth frame (4: 120 fps -> 30 fps)")
    parser.add_argument("--first", type=int, default=1, help="the trial's first kept frame (1: after the rest pose)")
    parser.add_argument("--last", type=int, default=None, help="the trial's last frame considered (default: its last)")
    args = parser.parse_args(argv)
    try:
        clip = trim(args.source.read_text(encoding="ascii"), args.stride, args.first, args.last)
        with args.output.open("x", encoding="ascii") as out:  # never overwrite a clip
            out.write(clip)
    except (OSError, ValueError) as error:
        print(f"trim_bvh: {error}\nhint: give a complete BVH of the CMU skeleton and a new output path",
              file=sys.stderr)  # fmt: skip
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
