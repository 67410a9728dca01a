"""The add-on's import operators and File > Import menu entries (needs bpy).

File > Import > penwalk footprints (``walk.footprints.json``) places a marker per footprint and
keys the take's animation from ``walk.keyframes.json`` beside it (``penwalk export`` makes it;
without it, the markers alone and a warning naming the command); penwalk keyframes imports a
keyframes file alone.  Each parses the whole file first (``parse``), then builds (``scene``): an
error leaves the scene unchanged and is one ERROR report; a success is one undo step.  Options:
start frame, frame rate (0: the file's, set on the scene), the leg rig (docs/character.md,
"The Blender add-on").
"""

from __future__ import annotations

import os
from typing import Any

import bpy
from bpy.props import BoolProperty, IntProperty, StringProperty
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

    def _finish(self, context: Any, name: str, anim: Any, fps: float,
                footprints: list[dict[str, Any]] | None = None) -> set[str]:  # fmt: skip
        """Build ``anim`` (None: the markers of ``footprints`` alone) and report; a failure reports and cancels."""
        try:
            built = scene.build(context, name, anim, fps=fps, start_frame=float(self.start_frame),
                                rig=self.create_rig, footprints=footprints)  # fmt: skip
        except Exception as exc:  # noqa: BLE001 - any Blender failure becomes a report, not a traceback
            self.report({"ERROR"}, f"penwalk: could not build the scene ({type(exc).__name__}: {exc})")
            return {"CANCELLED"}
        # Only now: a failed import leaves the scene's frame rate alone.
        context.scene.render.fps, context.scene.render.fps_base = parse.scene_frame_rate(fps)
        if anim is None:
            return {"FINISHED"}
        keys = sum(len(t.keys) for t in anim.tracks.values())
        held = sum(p.held for p in anim.pauses)
        marks = f"{len(footprints)} footprint markers, " if footprints is not None else ""
        self.report({"INFO"}, f"penwalk: imported {name} ({marks}{keys} keys on 3 empties, {fps:g} fps, "
                              f"pelvis {anim.params.get('pelvis_mode', 'as recorded')}, {len(anim.pauses)} pauses, "
                              f"{held} held)")  # fmt: skip
        unreachable = parse.unreachable_frames(anim, anim.params.legs, fps=fps, start_frame=float(self.start_frame))
        built.collection["penwalk_unreachable_frames"] = unreachable
        if unreachable:
            frames = parse.frame_list(unreachable)
            self.report({"WARNING"}, f"penwalk: the IK cannot reach the foot targets at {len(unreachable)} "
                                     f"frames ({frames}); Pelvis: Reach lowers the pelvis to reach")  # fmt: skip
        return {"FINISHED"}


class IMPORT_ANIM_OT_penwalk_footprints(bpy.types.Operator, _PenwalkImport):
    """Import a penwalk take (.footprints.json): its footprint markers and its .keyframes.json animation."""

    bl_idname = "import_anim.penwalk_footprints"
    bl_label = "Import penwalk footprints"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.footprints.json;*.json", options={"HIDDEN"})

    def execute(self, context: Any) -> set[str]:
        """Parse the footprints and the keyframes beside them, then build; report errors instead of raising."""
        keyframes = parse.keyframes_beside(self.filepath)
        try:
            take = parse.load_footprints(self.filepath)
            anim = parse.load_keyframes(keyframes) if os.path.isfile(keyframes) else None
        except parse.ParseError as exc:
            self.report({"ERROR"}, f"penwalk: {exc}")
            return {"CANCELLED"}
        fps = _frame_rate(self.fps, (anim.params.fps or take.fps) if anim is not None else take.fps)
        if anim is None:
            warning = parse.missing_keyframes(self.filepath, len(take.footprints))
        elif (differ := parse.footprints_differ(take, anim)) is not None:
            warning = (f"penwalk: {parse.jsonfile.one_line(os.path.basename(keyframes))} does not match these "
                       f"footprints ({differ}: edits applied by penwalk export, or another take); the markers are "
                       f"this file's footprints, the animation that file's")  # fmt: skip
        else:
            warning = None
        done = self._finish(context, take.name, anim, fps, take.footprints)
        if warning is not None and done == {"FINISHED"}:
            self.report({"WARNING"}, warning)
        return done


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
        fps = _frame_rate(self.fps, anim.params.fps or context.scene.render.fps / context.scene.render.fps_base)
        return self._finish(context, parse.take_name(self.filepath), anim, fps)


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
