"""Drive the user's own armature with an imported take: IK on the foot targets, hips on the pelvis (needs bpy).

The 3D View sidebar's **penwalk** tab (``VIEW3D_PT_penwalk``) with three operators:
``penwalk.map_bones`` (roles by bone name, ``retarget.map_bones``), ``penwalk.drive_armature``
(followers, IK on the shins, hips on the pelvis; Rigify through its own IK controls) and
``penwalk.bake_armature`` (visual keying, then the drive removed).  What each does and what the
armature needs: docs/character.md, "From a take to your character in Blender".
"""

from __future__ import annotations

import json
import math
from typing import Any

import bpy
from bpy.props import BoolProperty, PointerProperty, StringProperty
from mathutils import Matrix, Vector

from . import retarget

FOLLOWER_PREFIX = "penwalk drive"
CONSTRAINT_PREFIX = "penwalk drive"
POLE_AHEAD_M = 1.0  # the knee's pole: this far ahead of the foot, along its toes ...
POLE_UP = 0.5  # ... and this fraction of the leg length above it


def _prop_name(role: str) -> str:
    return role.replace(".", "_")


class PenwalkBoneMap(bpy.types.PropertyGroup):
    """Per armature: the bone of each role and the take it follows (filled by Map Bones, editable)."""

    __annotations__ = {
        **{_prop_name(r): StringProperty(name=r, description=f"The armature's bone for {r}")
           for r in retarget.ROLES + retarget.CONTROL_ROLES},  # fmt: skip
        "style": StringProperty(name="Recognised", default=""),
        "take": StringProperty(name="Take", description="The collection of a penwalk import to follow"),
    }


def bone_map_of(obj: Any) -> retarget.BoneMap:
    """The map stored on an armature object."""
    props = obj.penwalk_bones
    found = retarget.BoneMap(props.style or "custom")
    for role in retarget.ROLES:
        if getattr(props, _prop_name(role)):
            found.bones[role] = getattr(props, _prop_name(role))
    for role in retarget.CONTROL_ROLES:
        if getattr(props, _prop_name(role)):
            found.controls[role] = getattr(props, _prop_name(role))
    return found


def store_bone_map(obj: Any, found: retarget.BoneMap) -> None:
    """Write a map onto the armature object's ``penwalk_bones``."""
    props = obj.penwalk_bones
    props.style = found.style
    for role in retarget.ROLES:
        setattr(props, _prop_name(role), found.bones.get(role, ""))
    for role in retarget.CONTROL_ROLES:
        setattr(props, _prop_name(role), found.controls.get(role, ""))


def penwalk_takes(scene: Any) -> list[Any]:
    """The collections of penwalk imports in the scene, newest last."""
    out = []

    def walk(coll: Any) -> None:
        for child in coll.children:
            if "penwalk_params" in child:
                out.append(child)
            walk(child)

    walk(scene.collection)
    return out


def _empties(coll: Any) -> dict[str, Any]:
    return {o["penwalk_track"]: o for o in coll.objects if "penwalk_track" in o}


def measure(obj: Any, found: retarget.BoneMap) -> dict[str, Any]:
    """The armature's rest legs in world space: hip joints, ankles, toes, leg length, hip width, facing."""
    m = obj.matrix_world
    bones = obj.data.bones

    def head(role: str) -> Vector:
        return m @ bones[found.bones[role]].head_local

    out: dict[str, Any] = {}
    lengths = []
    for side in ("L", "R"):
        thigh, shin = head(f"thigh.{side}"), head(f"shin.{side}")
        ankle = head(f"foot.{side}")
        out[f"hip.{side}"], out[f"ankle.{side}"], out[f"toe.{side}"] = thigh, ankle, head(f"toe.{side}")
        lengths.append((shin - thigh).length + (ankle - shin).length)
    out["leg_length_m"] = sum(lengths) / 2
    out["hip_width_m"] = (out["hip.L"] - out["hip.R"]).length
    toes = (out["toe.L"] - out["ankle.L"]) + (out["toe.R"] - out["ankle.R"])
    out["facing_rad"] = math.atan2(toes.y, toes.x)  # the rest pose's forward, about +Z from +X
    out["ankle_height_m"] = (out["ankle.L"].z + out["ankle.R"].z) / 2
    return out


def clear_drive(obj: Any) -> None:
    """Remove what Drive Armature added to an armature (its constraints and followers)."""
    for pb in obj.pose.bones:
        for c in [c for c in pb.constraints if c.name.startswith(CONSTRAINT_PREFIX)]:
            pb.constraints.remove(c)
    for follower in [o for o in bpy.data.objects if o.get("penwalk_drives") == obj.name]:
        bpy.data.objects.remove(follower)


def _follower(coll: Any, parent: Any, rest_parent: Matrix, rest_world: Matrix, name: str, obj: Any) -> Any:
    """An empty, child of ``parent``, whose world matrix is ``rest_world`` when ``parent``'s is ``rest_parent``."""
    empty = bpy.data.objects.new(f"{FOLLOWER_PREFIX} {name}", None)
    empty.empty_display_type = "PLAIN_AXES"
    empty.empty_display_size = 0.05
    empty["penwalk_drives"] = obj.name
    coll.objects.link(empty)
    empty.parent = parent
    empty.matrix_parent_inverse = Matrix.Identity(4)
    empty.matrix_basis = rest_parent.inverted() @ rest_world
    return empty


def _pole_angle(hip: Vector, ankle: Vector, x_axis: Vector, pole: Vector) -> float:
    """Blender's IK pole angle that puts the knee toward ``pole`` (rest pose, world space).

    The pole angle turns the chain about the root-to-target axis from the root bone's X
    axis to the pole's direction (Blender manual, "Inverse Kinematics Constraint": Pole
    Angle), both projected onto the plane across the leg.
    """
    axis = (ankle - hip).normalized()
    toward = pole - hip
    toward = (toward - axis * toward.dot(axis)).normalized()
    x = (x_axis - axis * x_axis.dot(axis)).normalized()
    angle = x.angle(toward)
    return -angle if x.cross(toward).dot(axis) >= 0 else angle  # tests pin the knee ahead, toward the toes


def drive(context: Any, obj: Any, coll: Any, found: retarget.BoneMap) -> str | None:
    """Make ``obj`` walk the take of ``coll`` (module docstring); returns the proportions warning, if any.

    Raises:
        ValueError: a role has no bone, a bone does not exist, or the take has no empties.
    """
    missing = found.missing()
    if missing:
        raise ValueError(f"no bone for {', '.join(missing)}: pick them in the penwalk panel")
    for name in [*found.bones.values(), *found.controls.values()]:
        if name not in obj.data.bones:
            raise ValueError(f"the armature has no bone {name!r}")
    empties = _empties(coll)
    if set(empties) != {"pelvis", "left_foot", "right_foot"}:
        raise ValueError(f"{coll.name} has no pelvis and foot empties: import a take first")
    params = json.loads(coll["penwalk_params"])
    clear_drive(obj)
    context.view_layer.update()
    rest = measure(obj, found)
    lift = rest["ankle_height_m"] - float(params.get("ankle_height_m", 0.0))  # the ankle above the foot target
    turn = Matrix.Rotation(rest["facing_rad"] - math.pi / 2, 4, "Z")  # penwalk's heading 0 (+Y) -> the rest facing
    up = Vector((0.0, 0.0, lift))
    m = obj.matrix_world
    bones, pose = obj.data.bones, obj.pose.bones

    def at(point: Vector) -> Matrix:
        return Matrix.Translation(point - up) @ turn

    def rest_of(name: str) -> Matrix:
        return m @ bones[name].matrix_local

    rigify = len(found.controls) == len(retarget.CONTROL_ROLES)
    mid = (rest["hip.L"] + rest["hip.R"]) / 2
    hips = found.controls["hips_control"] if rigify else found.bones["hips"]
    follow = _follower(coll, empties["pelvis"], at(mid), rest_of(hips), "hips", obj)
    c = pose[hips].constraints.new("COPY_TRANSFORMS")
    c.name, c.target = f"{CONSTRAINT_PREFIX} hips", follow
    for side, track in (("L", "left_foot"), ("R", "right_foot")):
        foot_empty = empties[track]
        ankle = rest[f"ankle.{side}"]
        if rigify:
            control = found.controls[f"foot_control.{side}"]
            follow = _follower(coll, foot_empty, at(ankle), rest_of(control), f"foot_ik.{side}", obj)
            c = pose[control].constraints.new("COPY_TRANSFORMS")
            c.name, c.target = f"{CONSTRAINT_PREFIX} foot {side}", follow
            _rigify_leg_to_ik(obj, side)
            continue
        shin, foot = found.bones[f"shin.{side}"], found.bones[f"foot.{side}"]
        follow = _follower(coll, foot_empty, at(ankle), rest_of(foot), f"foot.{side}", obj)
        shin_end = m @ bones[shin].tail_local  # what the IK puts on its target (the ankle, in a connected leg)
        target = _follower(coll, foot_empty, at(ankle), Matrix.Translation(shin_end), f"ankle.{side}", obj)
        pole_local = Vector((0.0, POLE_AHEAD_M, POLE_UP * rest["leg_length_m"]))
        pole = _follower(coll, foot_empty, Matrix.Identity(4), Matrix.Translation(pole_local), f"knee pole.{side}", obj)
        ik = pose[shin].constraints.new("IK")
        ik.name, ik.target, ik.pole_target, ik.chain_count = f"{CONSTRAINT_PREFIX} IK {side}", target, pole, 2
        thigh = bones[found.bones[f"thigh.{side}"]]
        pole_rest = at(ankle) @ pole_local
        ik.pole_angle = _pole_angle(rest[f"hip.{side}"], shin_end, (m.to_3x3() @ thigh.x_axis), pole_rest)
        turn_foot = pose[foot].constraints.new("COPY_ROTATION")
        turn_foot.name, turn_foot.target = f"{CONSTRAINT_PREFIX} foot {side}", follow
    obj["penwalk_take"] = coll.name
    warning = retarget.proportions_warning(params, leg_length_m=rest["leg_length_m"], hip_width_m=rest["hip_width_m"])
    obj["penwalk_warning"] = warning or ""  # kept on the armature, beside the take it walks
    return warning


def _rigify_leg_to_ik(obj: Any, side: str) -> None:
    """Switch a Rigify leg to IK (its ``IK_FK`` property: 0 is IK), whichever bone holds it."""
    for pb in obj.pose.bones:
        if pb.name.endswith(f".{side}") and "thigh_parent" in pb.name and "IK_FK" in pb:
            pb["IK_FK"] = 0.0


def bake(context: Any, obj: Any) -> int:
    """Key the driven bones at every frame of the scene (visual keying), then remove the drive; returns the frames."""
    names = [pb.name for pb in obj.pose.bones if any(c.name.startswith(CONSTRAINT_PREFIX) for c in pb.constraints)]
    if not names:
        raise ValueError("the armature is not driven by a penwalk take: Drive Armature first")
    chains = set(names)
    for name in names:  # an IK constraint moves its chain: bake the chain
        pb = obj.pose.bones[name]
        for c in pb.constraints:
            if c.type == "IK" and c.name.startswith(CONSTRAINT_PREFIX):
                parent = pb.parent
                for _ in range(c.chain_count - 1):
                    if parent is not None:
                        chains.add(parent.name)
                        parent = parent.parent
    scene = context.scene
    view_layer = context.view_layer
    previous = view_layer.objects.active
    view_layer.objects.active = obj
    obj.select_set(True)
    bpy.ops.object.mode_set(mode="POSE")
    try:
        for pb in obj.pose.bones:
            _select(obj, pb, pb.name in chains)
        bpy.ops.nla.bake(frame_start=scene.frame_start, frame_end=scene.frame_end, only_selected=True,
                         visual_keying=True, clear_constraints=False, bake_types={"POSE"})  # fmt: skip
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
        view_layer.objects.active = previous
    clear_drive(obj)
    return scene.frame_end - scene.frame_start + 1


def _select(obj: Any, pb: Any, on: bool) -> None:
    """Select a pose bone (Blender 5.0 keeps selection on the pose bone; older ones on the bone)."""
    if hasattr(pb, "select"):
        pb.select = on
    else:
        obj.data.bones[pb.name].select = on


def _active_armature(context: Any) -> Any:
    obj = context.active_object
    return obj if obj is not None and obj.type == "ARMATURE" else None


class _OnArmature:
    """Operators that work on the active armature."""

    @classmethod
    def poll(cls, context: Any) -> bool:
        """Only with an armature active."""
        return _active_armature(context) is not None


class PENWALK_OT_map_bones(_OnArmature, bpy.types.Operator):
    """Find the hips, thighs, shins, feet and toes of the active armature by their names."""

    bl_idname = "penwalk.map_bones"
    bl_label = "Map Bones"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: Any) -> set[str]:
        """Recognise the roles; report what was not found."""
        obj = _active_armature(context)
        found = retarget.map_bones(b.name for b in obj.data.bones)
        store_bone_map(obj, found)
        missing = found.missing()
        if missing:
            self.report({"WARNING"}, f"penwalk: no bone found for {', '.join(missing)}: pick them in the panel")
        else:
            self.report({"INFO"}, f"penwalk: mapped {len(found.bones)} bones ({found.style} names)")
        return {"FINISHED"}


class PENWALK_OT_drive_armature(_OnArmature, bpy.types.Operator):
    """Make the active armature walk a penwalk take: IK to the foot targets, hips on the pelvis."""

    bl_idname = "penwalk.drive_armature"
    bl_label = "Drive Armature"
    bl_options = {"REGISTER", "UNDO"}

    take: StringProperty(name="Take", description="The penwalk import to follow (empty: the panel's, else the newest)")
    bake: BoolProperty(name="Bake", description="Bake to keyframes right away", default=False)

    def execute(self, context: Any) -> set[str]:
        """Map what is not mapped, drive, optionally bake; errors are reported, nothing half-made is left."""
        obj = _active_armature(context)
        takes = penwalk_takes(context.scene)
        name = self.take or obj.penwalk_bones.take
        coll = next((c for c in takes if c.name == name), None) if name else (takes[-1] if takes else None)
        if coll is None:
            self.report({"ERROR"}, f"penwalk: no penwalk take {name!r} in the scene: import one first" if name else
                        "penwalk: no penwalk take in the scene: import a .footprints.json or .keyframes.json first")
            return {"CANCELLED"}
        found = bone_map_of(obj)
        if not found.bones:
            found = retarget.map_bones(b.name for b in obj.data.bones)
            store_bone_map(obj, found)
        obj.penwalk_bones.take = coll.name
        try:
            warning = drive(context, obj, coll, found)
            frames = bake(context, obj) if self.bake else 0
        except (ValueError, KeyError, RuntimeError) as exc:
            clear_drive(obj)
            self.report({"ERROR"}, f"penwalk: {exc}")
            return {"CANCELLED"}
        if warning:
            self.report({"WARNING"}, f"penwalk: {warning}")
        baked = f", baked {frames} frames" if frames else ""
        self.report({"INFO"}, f"penwalk: {obj.name} walks {coll.name} ({found.style} names{baked})")
        return {"FINISHED"}


class PENWALK_OT_bake_armature(_OnArmature, bpy.types.Operator):
    """Bake the driven armature's walk to keyframes over the scene's frames and remove the drive."""

    bl_idname = "penwalk.bake_armature"
    bl_label = "Bake"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: Any) -> set[str]:
        """Bake, or report why not."""
        try:
            frames = bake(context, _active_armature(context))
        except (ValueError, RuntimeError) as exc:
            self.report({"ERROR"}, f"penwalk: {exc}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"penwalk: baked {frames} frames")
        return {"FINISHED"}


class VIEW3D_PT_penwalk(bpy.types.Panel):
    """The sidebar's penwalk tab: the bone roles of the active armature, the take, and the buttons."""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "penwalk"
    bl_label = "penwalk: drive an armature"

    def draw(self, context: Any) -> None:
        """Roles with bone pickers, the take picker, and Map / Drive / Bake."""
        layout = self.layout
        obj = _active_armature(context)
        if obj is None:
            layout.label(text="Select an armature")
            return
        props = obj.penwalk_bones
        layout.operator(PENWALK_OT_map_bones.bl_idname)
        if props.style:
            layout.label(text=f"Names: {props.style}")
        for role in retarget.ROLES + retarget.CONTROL_ROLES:
            layout.prop_search(props, _prop_name(role), obj.data, "bones", text=role)
        layout.prop_search(props, "take", bpy.data, "collections", text="Take")
        row = layout.row()
        row.operator(PENWALK_OT_drive_armature.bl_idname)
        row.operator(PENWALK_OT_bake_armature.bl_idname)


CLASSES = (PenwalkBoneMap, PENWALK_OT_map_bones, PENWALK_OT_drive_armature, PENWALK_OT_bake_armature,
           VIEW3D_PT_penwalk)  # fmt: skip


def register() -> None:
    """Register the classes and the armature objects' ``penwalk_bones``."""
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Object.penwalk_bones = PointerProperty(type=PenwalkBoneMap)


def unregister() -> None:
    """Remove them."""
    del bpy.types.Object.penwalk_bones
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
