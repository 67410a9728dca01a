"""Scene building for the Blender add-on: empties with Bezier F-curves, the leg rig, footprint markers (needs bpy).

``build(context, "walk", anim, fps=30, start_frame=1, rig=True, footprints=take.footprints)`` makes
the collection ``penwalk walk``: the empties (with an arrow along the toes), their Bezier F-curves,
the leg rig and a child collection of one marker per footprint (``marker``, also the live link's);
``anim`` None: the markers alone.  Every object is collected in ``Built.ids``, so a failed import
removes what it made: docs/character.md, "What an import builds".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Final

import bpy

from . import parse

EMPTY_DISPLAY = {"left_foot": "PLAIN_AXES", "right_foot": "PLAIN_AXES", "pelvis": "CUBE"}
KNEE_FORWARD_M = 0.05  # rest-pose knee offset (+Y): the IK bends knees forward
FOOT_BONE_M = 0.15  # ankle to toes
POLE_AHEAD_M = 1.0  # pole target: this far ahead of the foot (along the toes) ...
POLE_UP = 0.5  # ... at this fraction of the leg length above it
# Blender's IK pole angle turns the chain about its root-to-target axis relative to the
# pole; for these bones (hanging along -Z, rest X axes along +X) +90 degrees puts the
# knee on the pole's side, ahead: tests/test_blender_addon.py pins the knee ahead of the
# hip-ankle line, toward the toes, on every frame.
POLE_ANGLE = math.pi / 2
SIDES = (("L", "left_foot"), ("R", "right_foot"))
MARKER_SIZE: Final = 0.06  # a footprint marker's circle, metres across


@dataclass
class Built:
    """What one import created."""

    collection: Any = None
    empties: dict[str, Any] = field(default_factory=dict)
    rig: Any = None
    ids: list[Any] = field(default_factory=list)
    markers: Any = None  # the child collection of the footprint markers
    marker_of: dict[int, Any] = field(default_factory=dict)  # footprint index -> its marker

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


def build(context: Any, name: str, anim: Any, *, fps: float, start_frame: float, rig: bool,
          footprints: list[dict[str, Any]] | None = None) -> Built:  # fmt: skip
    """Create the collection, the three keyed empties, their heading arrows and optionally the leg rig.

    The collection records the synthesis parameters (``penwalk_params``, with the pelvis
    mode), the pauses and what the motion controls did per footprint (``penwalk_pauses``,
    ``penwalk_footsteps``: JSON texts, as in the keyframes JSON).  ``footprints`` (not None):
    the child collection ``NAME footprints`` with a marker per footprint; ``anim`` None:
    those markers only (no empties, no parameters).

    Raises:
        Exception: whatever Blender raises; the removal of ``Built.ids`` is done here then.
    """
    built = Built()
    try:
        scene = context.scene
        built.collection = bpy.data.collections.new(f"penwalk {name}")
        built.ids.append(built.collection)
        scene.collection.children.link(built.collection)
        if footprints is not None:
            built.markers = bpy.data.collections.new(f"{name} footprints")  # as long as "{name} right_foot"
            built.ids.append(built.markers)
            built.collection.children.link(built.markers)
            for fp in footprints:
                marker(built, name, fp)
        if anim is None:
            return built
        for key, value in (("params", anim.params.to_json()), ("pauses", [p.to_json() for p in anim.pauses]),
                           ("footsteps", anim.footsteps)):  # fmt: skip
            built.collection[f"penwalk_{key}"] = parse.jsonfile.dumps_json(value, f"penwalk_{key}", compact=True)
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
            if track_name != "pelvis":
                _heading_arrow(built, obj)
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
            obj.rotation_euler = (first.pitch_deg * 3.141592653589793 / 180.0, 0.0,
                                  first.heading_deg * 3.141592653589793 / 180.0)  # fmt: skip
        if rig:
            built.rig = _build_rig(context, built, name, anim.params.legs)
        scene.frame_end = max(scene.frame_end, int(last + 0.999999))
        return built
    except Exception:
        built.remove()
        raise


def marker(built: Built, name: str, fp: dict[str, Any]) -> Any:
    """The marker of footprint ``fp`` (``index``, ``foot``, ``start``, ``end``, ``world``), made or moved in ``built``.

    A circle on the floor at the footprint's world position, turned to its heading, with the
    footprint's index, foot and take seconds as properties (``penwalk_footprint``, ...).
    """
    index = fp["index"]
    obj = built.marker_of.get(index)
    if obj is None or not alive(obj):
        obj = bpy.data.objects.new(f"{name} step {index}", None)
        built.ids.append(obj)
        obj.empty_display_type = "CIRCLE"
        obj.empty_display_size = MARKER_SIZE
        obj["penwalk_footprint"] = index
        built.markers.objects.link(obj)
        built.marker_of[index] = obj
    obj["penwalk_foot"] = fp["foot"]
    obj["penwalk_start"], obj["penwalk_end"] = float(fp["start"]), float(fp["end"])  # seconds of the take
    world = fp["world"]
    obj.location = (world["x"], world["y"], 0.0)
    obj.rotation_euler = (0.0, 0.0, math.radians(world["heading_deg"]))
    return obj


def alive(obj: Any) -> bool:
    """Whether a data-block the add-on made still exists (the user may delete it, or undo past it)."""
    try:
        return obj is not None and obj.name is not None
    except ReferenceError:
        return False


def _heading_arrow(built: Built, foot: Any) -> Any:
    """A child arrow of a foot empty pointing along its toes (local +Y)."""
    arrow = bpy.data.objects.new(f"{foot.name}.toes", None)
    built.ids.append(arrow)
    arrow.empty_display_type = "SINGLE_ARROW"  # drawn along its local +Z ...
    arrow.empty_display_size = 0.2
    arrow.rotation_euler = (-math.pi / 2, 0.0, 0.0)  # ... which this turns onto the parent's +Y
    arrow.parent = foot
    arrow["penwalk_role"] = "heading"
    built.collection.objects.link(arrow)
    return arrow


def _pole_target(built: Built, foot: Any, leg_length_m: float) -> Any:
    """An empty ahead of a foot and up at knee height, child of the foot empty: the knee's pole."""
    pole = bpy.data.objects.new(f"{foot.name}.knee_pole", None)
    built.ids.append(pole)
    pole.empty_display_type = "SPHERE"
    pole.empty_display_size = 0.05
    pole.location = (0.0, POLE_AHEAD_M, POLE_UP * leg_length_m)
    pole.parent = foot
    pole["penwalk_role"] = "pole"
    built.collection.objects.link(pole)
    return pole


def _build_rig(context: Any, built: Built, name: str, model: Any) -> Any:
    """An armature parented to the pelvis empty: two legs with IK and pole targets, foot bones."""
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
        half = model.leg_length_m / 2  # thigh and shin: the chain straightened is the leg length
        drop = math.sqrt(half * half - KNEE_FORWARD_M * KNEE_FORWARD_M)
        for (side, _foot), hip in zip(SIDES, legs_at(model), strict=True):  # left hip is -X
            x = hip[0]
            knee = (x, KNEE_FORWARD_M, -drop)
            ankle = (x, 0.0, -2 * drop)
            thigh = bones.new(f"thigh.{side}")
            thigh.head, thigh.tail = (x, 0.0, 0.0), knee
            thigh.parent = hips
            shin = bones.new(f"shin.{side}")
            shin.head, shin.tail = knee, ankle
            shin.parent = thigh
            shin.use_connect = True
            foot_bone = bones.new(f"foot.{side}")
            foot_bone.head, foot_bone.tail = ankle, (x, FOOT_BONE_M, -2 * drop)
            foot_bone.parent = shin
            foot_bone.use_connect = True
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
        view_layer.objects.active = previous
    obj["penwalk_leg_length_m"] = model.leg_length_m
    obj["penwalk_hip_width_m"] = model.hip_width_m
    for side, foot in SIDES:
        ik = obj.pose.bones[f"shin.{side}"].constraints.new("IK")
        ik.name = f"IK {foot}"
        ik.target = built.empties[foot]
        ik.pole_target = _pole_target(built, built.empties[foot], model.leg_length_m)
        ik.pole_angle = POLE_ANGLE
        ik.chain_count = 2
        turn = obj.pose.bones[f"foot.{side}"].constraints.new("COPY_ROTATION")
        turn.name = f"Heading {foot}"
        turn.target = built.empties[foot]  # world space: the foot bone turns with the foot's heading
    return obj


def legs_at(model: Any) -> tuple[Any, Any]:
    """The rest-pose hip joints in the armature (the pelvis's frame: heading 0, origin 0)."""
    return parse.legs.hip_positions((0.0, 0.0, 0.0), 0.0, model)
