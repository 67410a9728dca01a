"""Putting the walk on the user's own armature: bone names recognised, proportions compared (bpy-free).

>>> from penwalk.blender_addon.retarget import map_bones, proportions_warning
>>> found = map_bones(["mixamorig:Hips", "mixamorig:LeftUpLeg", "mixamorig:LeftLeg", "mixamorig:LeftFoot",
...                    "mixamorig:LeftToeBase", "mixamorig:RightUpLeg", "mixamorig:RightLeg",
...                    "mixamorig:RightFoot", "mixamorig:RightToeBase", "mixamorig:Spine"])
>>> found.style, found.bones["thigh.L"], found.bones["hips"], found.missing()
('mixamo', 'mixamorig:LeftUpLeg', 'mixamorig:Hips', [])
>>> print(proportions_warning({"leg_length_m": 0.9, "hip_width_m": 0.2}, leg_length_m=0.82, hip_width_m=0.2))
the armature's legs are 0.820 m (hip joint to ankle), the take was made for 0.900 m: export it with
--leg-length 0.820 so the feet do not slide

The roles, the naming schemes recognised (Mixamo, Rigify, VRM / Unity, Blender's .L/.R) and
the proportions check: docs/character.md, "Your own armature's bones".
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

ROLES: tuple[str, ...] = ("hips", "thigh.L", "shin.L", "foot.L", "toe.L", "thigh.R", "shin.R", "foot.R", "toe.R")
"""The bones the walk needs, in the panel's order."""
CONTROL_ROLES: tuple[str, ...] = ("hips_control", "foot_control.L", "foot_control.R")
"""IK controls that move instead of the bones (Rigify); empty: the bones themselves are driven."""
LEG_LENGTH_TOLERANCE = 0.02
"""Relative difference in leg length that is warned about."""
HIP_WIDTH_TOLERANCE_M = 0.02
"""Difference in hip width (metres) that is warned about."""

# Per style: role -> the names it may have (compared by ``_key``), best first.
_SIDES = {"L": ("Left", "left", "L"), "R": ("Right", "right", "R")}


def _key(name: str) -> str:
    """A bone name as compared: no ``prefix:``, no case, no separators."""
    name = name.rsplit(":", 1)[-1]
    return "".join(ch for ch in name.lower() if ch not in " _-.")


def _names(style: str, role: str) -> tuple[str, ...]:
    if role == "hips":
        return {"mixamo": ("Hips",), "rigify": ("DEF-spine", "ORG-spine"), "vrm": ("hips", "J_Bip_C_Hips"),
                "blender": ("hips", "pelvis", "spine")}[style]  # fmt: skip
    if role == "hips_control":
        return ("torso",) if style == "rigify" else ()
    part, side = role.split(".")
    word = _SIDES[side][0]
    if part == "foot_control":
        return (f"foot_ik.{side}",) if style == "rigify" else ()
    mixamo = {"thigh": "UpLeg", "shin": "Leg", "foot": "Foot", "toe": "ToeBase"}[part]
    vrm = {"thigh": "UpperLeg", "shin": "LowerLeg", "foot": "Foot", "toe": "Toes"}[part]
    return {
        "mixamo": (f"{word}{mixamo}",),
        "rigify": (f"DEF-{part}.{side}", f"ORG-{part}.{side}"),
        "vrm": (f"{word}{vrm}", f"J_Bip_{side}_{vrm}"),
        "blender": (f"{part}.{side}", f"{part}_{side}"),
    }[style]


STYLES: tuple[str, ...] = ("rigify", "mixamo", "vrm", "blender")
"""The naming schemes, in the order they are tried (the one that finds the most bones wins)."""


@dataclass
class BoneMap:
    """Which bone of an armature plays each role.

    Attributes:
        style: the naming scheme recognised (``STYLES``), or ``"custom"``.
        bones: role (``ROLES``) -> bone name; absent roles are unknown.
        controls: role (``CONTROL_ROLES``) -> IK control bone (Rigify).
    """

    style: str
    bones: dict[str, str] = field(default_factory=dict)
    controls: dict[str, str] = field(default_factory=dict)

    def missing(self) -> list[str]:
        """The roles no bone was found for."""
        return [r for r in ROLES if r not in self.bones]


def map_bones(names: Iterable[str]) -> BoneMap:
    """Recognise the roles among an armature's bone names (module docstring)."""
    by_key: dict[str, str] = {}
    for name in names:
        by_key.setdefault(_key(name), name)
    best = BoneMap("custom")
    for style in STYLES:
        found = BoneMap(style)
        for role in ROLES:
            hit = next((by_key[_key(n)] for n in _names(style, role) if _key(n) in by_key), None)
            if hit is not None:
                found.bones[role] = hit
        for role in CONTROL_ROLES:
            hit = next((by_key[_key(n)] for n in _names(style, role) if _key(n) in by_key), None)
            if hit is not None:
                found.controls[role] = hit
        if style == "rigify" and len(found.controls) < len(CONTROL_ROLES):
            continue  # a metarig or a rig without IK controls: not the generated rig
        if len(found.bones) > len(best.bones):
            best = found
    return best


def proportions_warning(params: Mapping[str, Any], *, leg_length_m: float, hip_width_m: float) -> str | None:
    """A one-line warning when the armature's legs are not those the take was made for (None: they are)."""
    take_leg = float(params.get("leg_length_m", 0.9))
    take_hips = float(params.get("hip_width_m", 0.2))
    said = []
    if abs(leg_length_m - take_leg) > LEG_LENGTH_TOLERANCE * take_leg:
        said.append((f"legs are {leg_length_m:.3f} m (hip joint to ankle), the take was made for {take_leg:.3f} m",
                     f"--leg-length {leg_length_m:.3f}"))  # fmt: skip
    if abs(hip_width_m - take_hips) > HIP_WIDTH_TOLERANCE_M:
        said.append((f"hips are {hip_width_m:.3f} m wide, the take was made for {take_hips:.3f} m",
                     f"--hip-width {hip_width_m:.3f}"))  # fmt: skip
    if not said:
        return None
    return (f"the armature's {'; its '.join(s for s, _ in said)}: export it with {' '.join(o for _, o in said)} "
            "so the feet do not slide")
