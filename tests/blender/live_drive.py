"""Run by engine/blender_addon/headless.py ``--setup`` (tests/test_blender_live.py): the user's armature walks live.

A Mixamo-named armature (tests/blender/check_drive.py's) is driven with Drive Armature the
moment the live take ``hero`` appears in the scene, before any of its keys has arrived; the
report gives, at foot-flat (mid-stance) of every footprint marker, the armature's ankle.
"""

from __future__ import annotations

import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from check_drive import build_mixamo, feet  # noqa: E402 - beside this file
from foot_flat import mid_foot_flat  # noqa: E402 - beside this file

state: dict = {"armature": None, "drive": None}


def on_tick() -> None:
    """Build the armature once; drive it as soon as the live take is in the scene."""
    if state["armature"] is None:
        state["armature"] = build_mixamo()
    coll = bpy.data.collections.get("penwalk hero")
    if state["drive"] is None and coll is not None:
        bpy.context.view_layer.objects.active = state["armature"]
        state["drive"] = sorted(bpy.ops.penwalk.drive_armature(take=coll.name))
        state["state_when_driven"] = coll.get("penwalk_live")
        state["markers_when_driven"] = sum("penwalk_footprint" in o for c in coll.children for o in c.objects)


def report() -> dict:
    """The drive's result and the ankles at foot-flat of each footprint marker."""
    from penwalk_blender import drive

    obj = state["armature"]
    markers = sorted((o["penwalk_footprint"], o["penwalk_foot"], list(o.location), o["penwalk_start"], o["penwalk_end"])
                     for o in bpy.data.objects if "penwalk_footprint" in o)  # fmt: skip
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    frames = [round(1 + fps * mid_foot_flat(start, end)) for _, _, _, start, end in markers]
    found = drive.bone_map_of(obj)
    rest = drive.measure(obj, found)
    ankles = feet(obj, {"L": found.bones["foot.L"], "R": found.bones["foot.R"]}, frames)
    return {"drive": state["drive"], "state_when_driven": state.get("state_when_driven"),
            "markers_when_driven": state.get("markers_when_driven"), "warning": obj.get("penwalk_warning"),
            "ankle_height_m": rest["ankle_height_m"],
            "feet": [[foot, location, ankles["L" if foot == "left" else "R"][i]]
                     for i, (_, foot, location, _, _) in enumerate(markers)]}  # fmt: skip
