"""The add-on's import operators and File > Import menu entries (needs bpy).

Both operators parse and check the whole file first (``parse``, no bpy) and touch the
scene only when that succeeded; if building fails half-way, what was built is removed.
So an error leaves the scene unchanged, and a success is one undo step
(``bl_options = {'REGISTER', 'UNDO'}``).  Errors are reported with
``self.report({'ERROR'}, message)`` and the operator returns ``{'CANCELLED'}``.

Frame rate: by default (``fps`` 0) the take's own (the footprints JSON's ``fps``, the
keyframes JSON's), set on the scene (``render.fps`` / ``render.fps_base``).  After a
successful import the frames at which a leg of the leg model cannot reach its foot
target are reported (``{'WARNING'}``, and the collection's ``penwalk_unreachable_frames``).
"""

from __future__ import annotations

from typing import Any

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from . import parse, scene


def _frame_rate(fps: int, take_fps: float) -> float:
    """The frame rate to use: the option's, or the take's when the option is 0."""
    return float(fps) if fps > 0 else float(take_fps)


class _PenwalkImport(ImportHelper):
    start_frame: IntProperty(name="Start Frame", description="Frame of the take's time 0", default=1)
    fps: IntProperty(
        name="Frame Rate",
        description="Frames per second, also set on the scene (0: the take's own frame rate)",
        default=0,
        min=0,
        max=1000,
    )
    create_rig: BoolProperty(
        name="Create Leg Rig",
        description="Add an armature that follows the pelvis, with two IK legs targeting the foot empties",
        default=True,  # a first import shows legs walking, not three empties alone
    )

    def _finish(self, context: Any, name: str, anim: Any, fps: float, pelvis_height: float) -> set[str]:
        try:
            built = scene.build(
                context,
                name,
                anim,
                fps=fps,
                start_frame=float(self.start_frame),
                rig=self.create_rig,
                pelvis_height_m=pelvis_height,
            )
        except Exception as exc:  # noqa: BLE001 - any Blender failure becomes a report, not a traceback
            self.report({"ERROR"}, f"penwalk: could not build the scene ({type(exc).__name__}: {exc})")
            return {"CANCELLED"}
        # Only now: a failed import leaves the scene's frame rate alone.
        context.scene.render.fps, context.scene.render.fps_base = parse.scene_frame_rate(fps)
        keys = sum(len(t.keys) for t in anim.tracks.values())
        held = sum(p.held for p in anim.pauses)
        self.report({"INFO"}, f"penwalk: imported {name} ({keys} keys on 3 empties, {fps:g} fps, "
                              f"pelvis {anim.params.pelvis_mode}, {len(anim.pauses)} pauses, {held} held)")  # fmt: skip
        unreachable = parse.unreachable_frames(anim, anim.params.legs, fps=fps, start_frame=float(self.start_frame))
        built.collection["penwalk_unreachable_frames"] = unreachable
        if unreachable:
            frames = parse.frame_list(unreachable)
            self.report({"WARNING"}, f"penwalk: the IK cannot reach the foot targets at {len(unreachable)} "
                                     f"frames ({frames}); Pelvis: Reach lowers the pelvis to reach")  # fmt: skip
        return {"FINISHED"}


class IMPORT_ANIM_OT_penwalk_footprints(bpy.types.Operator, _PenwalkImport):
    """Import a penwalk take (.footprints.json) as keyed foot and pelvis empties."""

    bl_idname = "import_anim.penwalk_footprints"
    bl_label = "Import penwalk footprints"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.footprints.json;*.json", options={"HIDDEN"})

    scale: FloatProperty(
        name="Floor-Plan Scale",
        description="1 tablet mm = this many world mm (0: the take's own scale)",
        default=0.0,
        min=0.0,
    )
    lift: FloatProperty(
        name="Lift", description="Apex of every swing over the ankle height (with Lift From Step off)", default=0.08,
        min=0.0, unit="LENGTH",
    )
    lift_from_step: BoolProperty(
        name="Lift From Step", default=True,
        description="Each swing's apex follows its step (0.12 of the foot's travel; docs/motion.md)",
    )
    pelvis_phase: FloatProperty(
        name="Pelvis Phase", description="Where in each footprint the pelvis key falls (0.5: mid-stance)",
        default=0.5, min=0.0, max=1.0
    )
    pelvis_weight: FloatProperty(
        name="Pelvis Weight",
        description="Weight of the current foot in the pelvis position (0.625: a 5 cm sway; 0.5 none)",
        default=0.625,
        min=0.0,
        max=1.0,
    )
    pelvis_height: FloatProperty(
        name="Pelvis Height",
        description="Height of the pelvis (ride, reach: at most); 0.958: 0.9 m legs standing on their ankles",
        default=0.9578137394217816, min=0.0,
        unit="LENGTH",
    )
    pelvis_mode: EnumProperty(
        name="Pelvis",
        items=(("ride", "Ride", "Ride over the support: an inverted-pendulum walk, a ballistic run (docs/motion.md)"),
               ("reach", "Reach", "Lower the pelvis smoothly where a leg would not reach its foot"),
               ("fixed", "Fixed", "The paper's fixed pelvis height")),
        default="ride",
    )  # fmt: skip
    leg_length: FloatProperty(
        name="Leg Length", description="Hip joint to ankle (0: the take's, else 0.9 m)", default=0.0, min=0.0,
        unit="LENGTH",
    )
    hip_width: FloatProperty(
        name="Hip Width", description="Distance between the hip joints", default=0.2, min=0.0, unit="LENGTH"
    )
    pause: EnumProperty(
        name="Pauses",
        items=(("hold", "Hold", "Feet stay planted while both are in the air longer than Max Flight"),
               ("flight", "Flight", "Keyed as walked")),
        default="hold",
    )  # fmt: skip
    max_flight: FloatProperty(
        name="Max Flight", description="Both feet in the air longer than this is a pause (seconds)", default=0.25,
        min=0.0,
    )
    weight_dip: FloatProperty(
        name="Weight Dip", description="Pelvis dip at a footstep pressed twice the median pressure", default=0.03,
        min=0.0, unit="LENGTH",
    )
    jump_lift: FloatProperty(
        name="Jump Lift", description="Apex of the swing into a jump landing", default=0.3, min=0.0, unit="LENGTH"
    )

    def execute(self, context: Any) -> set[str]:
        """Parse, synthesise, then build; report errors instead of raising."""
        try:
            take = parse.load_footprints(self.filepath)
            fps = _frame_rate(self.fps, take.fps)
            recorded_leg = (take.params or {}).get("leg_length_m")
            leg = self.leg_length if self.leg_length > 0 else recorded_leg
            anim = parse.synthesize_footprints(
                parse.world_footprints(take, self.scale),
                lift_m=None if self.lift_from_step else self.lift,
                pelvis_phase=self.pelvis_phase,
                pelvis_weight=self.pelvis_weight,
                pelvis_height_m=self.pelvis_height,
                fps=fps,
                pelvis_mode=self.pelvis_mode,
                leg_length_m=leg if isinstance(leg, int | float) and not isinstance(leg, bool) and leg > 0 else 0.9,
                hip_width_m=self.hip_width,
                pause=self.pause,
                max_flight_s=self.max_flight,
                weight_dip_m=self.weight_dip,
                jump_lift_m=self.jump_lift,
            )
        except parse.ParseError as exc:
            self.report({"ERROR"}, f"penwalk: {exc}")
            return {"CANCELLED"}
        return self._finish(context, take.name, anim, fps, self.pelvis_height)


class IMPORT_ANIM_OT_penwalk_keyframes(bpy.types.Operator, _PenwalkImport):
    """Import penwalk keyframes (.keyframes.json) as keyed foot and pelvis empties."""

    bl_idname = "import_anim.penwalk_keyframes"
    bl_label = "Import penwalk keyframes"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.keyframes.json;*.json", options={"HIDDEN"})

    def execute(self, context: Any) -> set[str]:
        """Parse, then build; report errors instead of raising."""
        try:
            anim = parse.load_keyframes(self.filepath)
        except parse.ParseError as exc:
            self.report({"ERROR"}, f"penwalk: {exc}")
            return {"CANCELLED"}
        fps = _frame_rate(self.fps, anim.params.fps)
        return self._finish(context, parse.take_name(self.filepath), anim, fps, anim.params.pelvis_height_m)


def _menu_footprints(self: Any, context: Any) -> None:
    self.layout.operator(IMPORT_ANIM_OT_penwalk_footprints.bl_idname, text="penwalk footprints (.footprints.json)")


def _menu_keyframes(self: Any, context: Any) -> None:
    self.layout.operator(IMPORT_ANIM_OT_penwalk_keyframes.bl_idname, text="penwalk keyframes (.keyframes.json)")


CLASSES = (IMPORT_ANIM_OT_penwalk_footprints, IMPORT_ANIM_OT_penwalk_keyframes)


def register() -> None:
    """Register the operators and append them to File > Import."""
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(_menu_footprints)
    bpy.types.TOPBAR_MT_file_import.append(_menu_keyframes)


def unregister() -> None:
    """Remove the menu entries and the operators."""
    bpy.types.TOPBAR_MT_file_import.remove(_menu_keyframes)
    bpy.types.TOPBAR_MT_file_import.remove(_menu_footprints)
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
