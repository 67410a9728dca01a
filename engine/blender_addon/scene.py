"""Scene building for the Blender add-on: empties with Bezier F-curves and the leg rig (needs bpy).

Everything created is collected in ``Built.ids`` so a failure half-way can remove it
again (``Built.remove``): the operator then leaves the scene as it found it.

F-curves are made with ``Action.fcurve_ensure_for_datablock`` (Blender 4.4+ layered
actions: it creates the action's layer, strip, slot and channelbag as needed) and filled
with ``keyframe_points.add``; every key is BEZIER with FREE handles placed by
``parse.bezier_channels``, so Blender keeps them where the Hermite tangents put them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import bpy

from . import parse

EMPTY_DISPLAY = {"left_foot": "SINGLE_ARROW", "right_foot": "SINGLE_ARROW", "pelvis": "CUBE"}
HIP_HALF_WIDTH_M = 0.1  # leg rig: half the distance between the hip joints
LEG_REACH = 1.05  # leg length / pelvis height: a little slack so the IK reaches the floor mid-stride
KNEE_FORWARD_M = 0.05  # rest-pose knee offset (+Y): the IK bends knees forward


@dataclass
class Built:
    """What one import created."""

    collection: Any = None
    empties: dict[str, Any] = field(default_factory=dict)
    rig: Any = None
    ids: list[Any] = field(default_factory=list)

    def remove(self) -> None:
        """Delete every datablock this import created (newest first)."""
        for idb in reversed(self.ids):
            try:
                coll = {
                    bpy.types.Object: bpy.data.objects,
                    bpy.types.Action: bpy.data.actions,
                    bpy.types.Armature: bpy.data.armatures,
                    bpy.types.Collection: bpy.data.collections,
                }[type(idb)]
                coll.remove(idb)
            except (KeyError, ReferenceError, RuntimeError):
                pass
        self.ids.clear()


def _fill_fcurve(fcurve: Any, points: list[parse.BezierPoint]) -> None:
    fcurve.keyframe_points.add(len(points))
    for kp, p in zip(fcurve.keyframe_points, points, strict=True):
        kp.co = p.co
        kp.interpolation = "BEZIER"
        kp.handle_left_type = "FREE"
        kp.handle_right_type = "FREE"
        kp.handle_left = p.left
        kp.handle_right = p.right
    fcurve.extrapolation = "CONSTANT"
    fcurve.update()


def build(
    context: Any, name: str, anim: Any, *, fps: float, start_frame: float, rig: bool, pelvis_height_m: float
) -> Built:
    """Create the collection, the three keyed empties and optionally the leg rig.

    Raises:
        Exception: whatever Blender raises; the caller removes ``Built.ids`` then.
    """
    built = Built()
    try:
        scene = context.scene
        built.collection = bpy.data.collections.new(f"penwalk {name}")
        built.ids.append(built.collection)
        scene.collection.children.link(built.collection)
        channels = parse.bezier_channels(anim, fps=fps, start_frame=start_frame)
        last = start_frame
        for track_name in parse.TRACK_NAMES:
            obj = bpy.data.objects.new(track_name, None)
            built.ids.append(obj)
            obj.empty_display_type = EMPTY_DISPLAY[track_name]
            obj.empty_display_size = 0.15
            obj["penwalk_track"] = track_name
            built.collection.objects.link(obj)
            built.empties[track_name] = obj
            if not anim.tracks[track_name].keys:
                continue
            action = bpy.data.actions.new(f"{name} {track_name}")
            built.ids.append(action)
            obj.animation_data_create().action = action
            for (path, index), points in channels[track_name].items():
                _fill_fcurve(action.fcurve_ensure_for_datablock(obj, path, index=index), points)
                last = max(last, points[-1].co[0])
            first = anim.tracks[track_name].keys[0]
            obj.location = first.position
            obj.rotation_euler = (0.0, 0.0, first.heading_deg * 3.141592653589793 / 180.0)
        if rig:
            built.rig = _build_rig(context, built, name, pelvis_height_m)
        scene.frame_end = max(scene.frame_end, int(last + 0.999999))
        return built
    except Exception:
        built.remove()
        raise


def _build_rig(context: Any, built: Built, name: str, height: float) -> Any:
    """An armature parented to the pelvis empty, two legs with IK on the foot empties."""
    arm = bpy.data.armatures.new(f"{name} legs")
    built.ids.append(arm)
    obj = bpy.data.objects.new("penwalk_rig", arm)
    built.ids.append(obj)
    built.collection.objects.link(obj)
    # The armature object rides on the pelvis: its origin is the pelvis, bones hang below.
    obj.parent = built.empties["pelvis"]
    view_layer = context.view_layer
    previous = view_layer.objects.active
    view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        bones = arm.edit_bones
        hips = bones.new("hips")
        hips.head, hips.tail = (0.0, 0.0, 0.0), (0.0, 0.0, 0.15)
        leg = LEG_REACH * height
        for side, x in (("L", -HIP_HALF_WIDTH_M), ("R", HIP_HALF_WIDTH_M)):  # left foot is -X
            knee = (x, KNEE_FORWARD_M, -leg / 2)
            thigh = bones.new(f"thigh.{side}")
            thigh.head, thigh.tail = (x, 0.0, 0.0), knee
            thigh.parent = hips
            shin = bones.new(f"shin.{side}")
            shin.head, shin.tail = knee, (x, 0.0, -leg)
            shin.parent = thigh
            shin.use_connect = True
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
        view_layer.objects.active = previous
    for side, foot in (("L", "left_foot"), ("R", "right_foot")):
        ik = obj.pose.bones[f"shin.{side}"].constraints.new("IK")
        ik.name = f"IK {foot}"
        ik.target = built.empties[foot]
        ik.chain_count = 2
    return obj
