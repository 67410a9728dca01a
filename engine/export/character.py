"""A character's leg proportions, read from its skeleton (glTF or BVH): ``penwalk export --character F``.

>>> import os, tempfile
>>> from penwalk.export.bvh import write_bvh
>>> from penwalk.export.character import read_character
>>> from penwalk.motion.keyframes import KeyframeParams, synthesize
>>> anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.6, "x": -0.12, "y": 0.0, "heading_deg": 0.0}],
...                   KeyframeParams(leg_length_m=0.84, hip_width_m=0.24))
>>> path = os.path.join(tempfile.mkdtemp(), "hero.bvh")
>>> _ = write_bvh(anim, path)
>>> hero = read_character(path)
>>> round(hero.leg_length_m, 6), round(hero.hip_width_m, 6), round(hero.ankle_height_m, 6), hero.style
(0.84, 0.24, 0.066721, 'vrm')

What is measured (leg length, hip width, ankle height) on a glTF or BVH skeleton, and the
units: docs/character.md, "The character sets the proportions".  Raises ``CharacterError``.
"""

from __future__ import annotations

import json
import math
import os
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from ..blender_addon.retarget import map_bones
from ..errors import ParameterError

CENTIMETRE_FIGURE: Final = 3.0
"""A BVH skeleton taller than this (in its own units) is in centimetres."""
_HINT: Final = "give a glTF (.glb/.gltf) or BVH skeleton with hips, thighs, shins and feet (docs/character.md)"


class CharacterError(ParameterError):
    """A character file that cannot be read, or whose legs cannot be found."""


@dataclass(frozen=True)
class Character:
    """A character's legs as penwalk's motion needs them.

    Attributes:
        path: the file they were read from.
        leg_length_m: hip joint to ankle along the leg, metres.
        hip_width_m: between the hip joints, metres.
        ankle_height_m: the ankles above the floor of the rest pose, metres.
        style: the naming scheme its bones were recognised by.
        bones: role -> the bone used.
    """

    path: str
    leg_length_m: float
    hip_width_m: float
    ankle_height_m: float
    style: str
    bones: dict[str, str] = field(default_factory=dict)

    def motion_params(self) -> dict[str, float]:
        """The motion parameters it sets (``KeyframeParams`` fields)."""
        return {"leg_length_m": self.leg_length_m, "hip_width_m": self.hip_width_m}

    def to_json(self) -> dict[str, Any]:
        """What a take or an export records of it."""
        return {"file": os.path.basename(self.path), "leg_length_m": round(self.leg_length_m, 6),
                "hip_width_m": round(self.hip_width_m, 6), "ankle_height_m": round(self.ankle_height_m, 6),
                "bones": self.style}  # fmt: skip


def read_character(path: str | os.PathLike[str]) -> Character:
    """The legs of the skeleton in a glTF or BVH file (module docstring).

    Raises:
        CharacterError: not a file, an unknown kind, malformed, or no legs found.
    """
    where = os.fspath(path)
    if not os.path.isfile(where):
        raise CharacterError(f"--character {where}: no such file", hint=_HINT)
    lower = where.lower()
    try:
        if lower.endswith(".bvh"):
            positions, up = _bvh_rest(where)
        elif lower.endswith((".glb", ".gltf")):
            positions, up = _gltf_rest(where)
        else:
            raise CharacterError(f"--character {where}: not a .glb, .gltf or .bvh file", hint=_HINT)
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, IndexError, struct.error) as exc:
        if isinstance(exc, CharacterError):
            raise
        raise CharacterError(f"--character {where}: cannot read its skeleton ({exc})", hint=_HINT) from exc
    return measure(where, positions, up)


def measure(where: str, positions: Mapping[str, np.ndarray], up: int, floor: float | None = None) -> Character:
    """Leg length, hip width and ankle height of named rest positions (``up``: the vertical axis).

    Raises:
        CharacterError: a leg bone is missing, or a length is not positive and finite.
    """
    found = map_bones(name for name in positions if not name.startswith("\0"))
    missing = [r for r in found.missing() if not r.startswith(("toe", "hips"))]
    if missing:
        raise CharacterError(f"--character {where}: no bone for {', '.join(missing)} ({found.style} names)",
                             hint=_HINT)  # fmt: skip
    at = {role: positions[name] for role, name in found.bones.items()}
    legs = [float(np.linalg.norm(at[f"shin.{s}"] - at[f"thigh.{s}"]))
            + float(np.linalg.norm(at[f"foot.{s}"] - at[f"shin.{s}"])) for s in "LR"]  # fmt: skip
    lowest = min(float(p[up]) for p in positions.values()) if floor is None else floor
    character = Character(
        where,
        leg_length_m=sum(legs) / 2,
        hip_width_m=float(np.linalg.norm(at["thigh.L"] - at["thigh.R"])),
        ankle_height_m=max(0.0, (float(at["foot.L"][up]) + float(at["foot.R"][up])) / 2 - lowest),
        style=found.style,
        bones=found.bones,
    )
    if not (math.isfinite(character.leg_length_m) and character.leg_length_m > 0
            and math.isfinite(character.hip_width_m)):  # fmt: skip
        raise CharacterError(f"--character {where}: its legs measure {character.leg_length_m!r} m", hint=_HINT)
    return character


def _bvh_rest(path: str) -> tuple[dict[str, np.ndarray], int]:
    """Rest positions of a BVH's joints and end sites (end sites keyed by a NUL and a number), in metres; Y up."""
    with open(path, encoding="utf-8") as f:
        words = f.read().split("MOTION", 1)[0].split()
    if not words or words[0] != "HIERARCHY":
        raise CharacterError(f"--character {path}: not a BVH file (no HIERARCHY)", hint=_HINT)
    positions: dict[str, np.ndarray] = {}
    blocks: list[np.ndarray] = []  # each open joint's position, innermost last
    pending: str | None = None
    i = 1
    while i < len(words):
        word = words[i]
        if word in ("ROOT", "JOINT"):
            pending, i = words[i + 1], i + 2
        elif word == "End":  # End Site
            pending, i = f"\0{len(positions)}", i + 2
        elif word == "{":
            blocks.append(np.zeros(3))
            i += 1
        elif word == "}":
            blocks.pop()
            i += 1
        elif word == "OFFSET":
            if pending is None or not blocks:
                raise ValueError("OFFSET outside a joint")
            here = (blocks[-2] if len(blocks) > 1 else np.zeros(3)) + np.array([float(w) for w in words[i + 1:i + 4]])
            blocks[-1] = positions[pending] = here
            pending, i = None, i + 4
        elif word == "CHANNELS":
            i += 2 + int(words[i + 1])
        else:
            raise ValueError(f"unexpected {word!r} in the HIERARCHY")
    if not positions:
        raise ValueError("no joints")
    height = max(p[1] for p in positions.values()) - min(p[1] for p in positions.values())
    scale = 0.01 if height > CENTIMETRE_FIGURE else 1.0
    return {name: p * scale for name, p in positions.items()}, 1


def _gltf_rest(path: str) -> tuple[dict[str, np.ndarray], int]:
    """World rest positions of a glTF's named nodes, metres; Y up."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] == b"glTF":  # GLB: 12-byte header, then chunks; the first is the JSON (glTF 2.0, 4.4)
        length, kind = struct.unpack_from("<II", data, 12)
        if kind != 0x4E4F534A:
            raise ValueError("the GLB's first chunk is not JSON")
        doc = json.loads(data[20:20 + length].decode("utf-8"))
    else:
        doc = json.loads(data.decode("utf-8"))
    nodes = doc.get("nodes", [])
    parent = {child: i for i, node in enumerate(nodes) for child in node.get("children", [])}
    world: dict[int, np.ndarray] = {}

    def matrix(i: int) -> np.ndarray:
        if i in world:
            return world[i]
        node = nodes[i]
        if "matrix" in node:
            local = np.array(node["matrix"], dtype=float).reshape(4, 4).T  # column-major
        else:
            t = np.array(node.get("translation", [0.0, 0.0, 0.0]), dtype=float)
            x, y, z, w = node.get("rotation", [0.0, 0.0, 0.0, 1.0])
            r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                          [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                          [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])  # fmt: skip
            local = np.eye(4)
            local[:3, :3] = r * np.array(node.get("scale", [1.0, 1.0, 1.0]), dtype=float)
            local[:3, 3] = t
        world[i] = (matrix(parent[i]) @ local) if i in parent else local
        return world[i]

    joints = {j for skin in doc.get("skins", []) for j in skin.get("joints", [])} or set(range(len(nodes)))
    positions = {nodes[i].get("name", f"\0{i}"): matrix(i)[:3, 3] for i in sorted(joints)}
    return positions, 1
