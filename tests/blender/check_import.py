"""Run inside real Blender (PyPI bpy): install the penwalk add-on zip and import files.

Usage (from tests/test_blender_addon.py)::

    .venv-blender/bin/python tests/blender/check_import.py --zip penwalk_blender.zip \
        --footprints walk.footprints.json --keyframes walk.keyframes.json --gltf walk.gltf \
        --malformed bad1.json bad2.json --markers-only alone/walk.footprints.json --out results.json

and from tests/test_hostile_strings.py (files with hostile names and strings; the
data-block names each import made are reported)::

    .venv-blender/bin/python tests/blender/check_import.py --zip penwalk_blender.zip \
        --hostile 'a"b.footprints.json' --hostile-keyframes 'a"b.keyframes.json' \
        --malformed nan.footprints.json --out results.json

and from tests/test_fullframe_blender.py (full-frame keyframes, one key per frame)::

    .venv-blender/bin/python tests/blender/check_import.py --zip penwalk_blender.zip \
        --fullframe walk.fullframe.keyframes.json --probe-times times.json --out results.json

Prints nothing on success but writes one JSON object of measurements to ``--out``; the
pytest side makes the assertions.  Each import starts from a factory-empty scene.
Positions are read from the evaluated depsgraph after ``scene.frame_set`` at the
(fractional) frame, i.e. what Blender itself shows at that instant.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import traceback

import bpy
from foot_flat import mid_foot_flat  # the script's folder is on sys.path

ADDON = "penwalk_blender"
TRACKS = ("left_foot", "right_foot", "pelvis")


def fresh_scene() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if ADDON not in bpy.context.preferences.addons:
        bpy.ops.preferences.addon_enable(module=ADDON)


def snapshot() -> dict[str, list[str]]:
    return {
        "objects": sorted(o.name for o in bpy.data.objects),
        "actions": sorted(a.name for a in bpy.data.actions),
        "collections": sorted(c.name for c in bpy.data.collections),
        "armatures": sorted(a.name for a in bpy.data.armatures),
    }


def world_position(obj, frame: float) -> list[float]:
    scene = bpy.context.scene
    whole = math.floor(frame)
    scene.frame_set(int(whole), subframe=frame - whole)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return list(obj.evaluated_get(depsgraph).matrix_world.translation)


def find_tracks(by_property: bool) -> dict[str, object]:
    found = {}
    for obj in bpy.data.objects:
        name = obj.get("penwalk_track") if by_property else obj.name
        if name in TRACKS:
            found[name] = obj
    return found


def sample_keys(objs: dict[str, object], key_times: dict[str, list[float]], fps: float, offset: float) -> dict:
    """Each track's position at each of its own key times."""
    return {
        name: [world_position(objs[name], offset + t * fps) for t in times]
        for name, times in key_times.items()
        if name in objs
    }


def sample(objs: dict[str, object], footprints: list[dict], fps: float, offset: float) -> dict[str, list]:
    """Positions in the middle of each footprint's foot flat and at the middle of each same-foot gap.

    Foot flat by penwalk's own rule (``foot_flat.py`` beside this script): the heel rises before mid-stance.
    """
    mids, swings = [], []
    for i, f in enumerate(footprints):
        obj = objs.get(f"{f['foot']}_foot")
        mid = mid_foot_flat(f["start"], f["end"])
        if obj is not None:
            mids.append(
                {
                    "footprint": i,
                    "foot": f["foot"],
                    "expected": [f["world"]["x"], f["world"]["y"], 0.0],
                    "got": world_position(obj, offset + mid * fps),
                }
            )
    for foot in ("left", "right"):
        mine = [f for f in footprints if f["foot"] == foot]
        obj = objs.get(f"{foot}_foot")
        for a, b in zip(mine, mine[1:], strict=False):
            t = 0.5 * (a["end"] + b["start"])
            if obj is not None and not b.get("slide"):
                swings.append({"foot": foot, "time": t, "got": world_position(obj, offset + t * fps)})
    return {"mids": mids, "swings": swings}


def reported(call) -> tuple[object, list[list[str]]]:
    """``call()``'s result and the reports its operator made ([types, message] each).

    ``bpy.ops`` writes an operator's reports other than errors to the process's stdout
    (``Warning: ...``, ``Info: ...``): that file descriptor goes to a file while ``call`` runs.
    """
    import ctypes
    import os
    import tempfile

    libc = ctypes.CDLL(None)
    with tempfile.TemporaryFile("w+", encoding="utf-8") as f:
        sys.stdout.flush()
        libc.fflush(None)
        saved = os.dup(1)
        os.dup2(f.fileno(), 1)
        try:
            result = call()
        finally:
            sys.stdout.flush()
            libc.fflush(None)
            os.dup2(saved, 1)
            os.close(saved)
        f.seek(0)
        lines = f.read().splitlines()
    kinds = {"Warning": "WARNING", "Info": "INFO", "Error": "ERROR"}
    said = [[[kinds[k]], text] for k, _, text in (line.partition(": ") for line in lines) if k in kinds]
    return result, said


def markers() -> list[dict]:
    """The footprint markers in the scene, by footprint index."""
    found = [o for o in bpy.data.objects if "penwalk_footprint" in o]
    return [{"index": o["penwalk_footprint"], "foot": o["penwalk_foot"], "start": o["penwalk_start"],
             "end": o["penwalk_end"], "location": list(o.location), "heading": o.rotation_euler[2],
             "collection": o.users_collection[0].name, "parent": next(
                 (c.name for c in bpy.data.collections if o.users_collection[0].name in c.children), None)}
            for o in sorted(found, key=lambda o: o["penwalk_footprint"])]  # fmt: skip


def check_footprints(path: str, footprints: list[dict], fps: float, start_frame: int, key_times: dict) -> dict:
    fresh_scene()
    before = snapshot()
    result, said = reported(lambda: bpy.ops.import_anim.penwalk_footprints(
        filepath=path, create_rig=True, fps=int(fps), start_frame=start_frame))  # fmt: skip
    objs = find_tracks(by_property=True)
    out = {
        "result": sorted(result),
        "reports": said,
        "markers": markers(),
        "before": before,
        "after": snapshot(),
        "tracks": sorted(objs),
        "scene_fps": bpy.context.scene.render.fps,
    }
    out.update(sample(objs, footprints, fps, start_frame))
    out["at_keys"] = sample_keys(objs, key_times, fps, start_frame)
    # handles really are FREE Bezier handles at a third of each segment
    fcurves = []
    for obj in objs.values():
        anim = obj.animation_data
        if anim and anim.action:
            from bpy_extras import anim_utils

            bag = anim_utils.action_get_channelbag_for_slot(anim.action, anim.action_slot)
            for fc in bag.fcurves:
                kps = fc.keyframe_points
                fcurves.append(
                    {
                        "path": fc.data_path,
                        "index": fc.array_index,
                        "interpolation": sorted({k.interpolation for k in kps}),
                        "handle_types": sorted({k.handle_left_type for k in kps} | {k.handle_right_type for k in kps}),
                        "thirds": [
                            [
                                (kps[j].handle_right[0] - kps[j].co[0]) / (kps[j + 1].co[0] - kps[j].co[0]),
                                (kps[j + 1].co[0] - kps[j + 1].handle_left[0]) / (kps[j + 1].co[0] - kps[j].co[0]),
                            ]
                            for j in range(len(kps) - 1)
                        ],
                    }
                )
    out["fcurves"] = fcurves
    rigs = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    out["rig"] = [
        {
            "name": rig.name,
            "parent": rig.parent.get("penwalk_track") if rig.parent else None,
            "constraints": [
                {
                    "bone": pb.name,
                    "type": c.type,
                    "target": c.target.get("penwalk_track") if c.target else None,
                    "chain_count": getattr(c, "chain_count", None),
                }
                for pb in rig.pose.bones
                for c in pb.constraints
            ],
        }
        for rig in rigs
    ]
    # the rig follows: at a footprint's foot flat the IK'd shin ends where the foot target is
    if rigs:
        rig = rigs[0]
        f = footprints[len(footprints) // 2]
        side = "L" if f["foot"] == "left" else "R"
        frame = start_frame + mid_foot_flat(f["start"], f["end"]) * fps
        world_position(rig, frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        ev = rig.evaluated_get(depsgraph)
        tail = ev.matrix_world @ ev.pose.bones[f"shin.{side}"].tail
        out["rig_foot"] = {"expected": [f["world"]["x"], f["world"]["y"], 0.0], "got": list(tail)}
    return out


def check_options(path: str, footprints: list[dict], *, start_frame: int, fps: int) -> dict:
    """Import again with non-default options and no rig; positions in the pytest side's terms."""
    fresh_scene()
    op = bpy.ops.import_anim.penwalk_footprints
    props = sorted(p.identifier for p in op.get_rna_type().properties if p.identifier != "rna_type")
    result = op(filepath=path, start_frame=start_frame, fps=fps, create_rig=False)
    objs = find_tracks(by_property=True)
    out = {
        "result": sorted(result),
        "bl_options": sorted(op.bl_options),
        "properties": props,
        "scene_fps": bpy.context.scene.render.fps,
        "frame_end": bpy.context.scene.frame_end,
        "armatures": sorted(a.name for a in bpy.data.armatures),
    }
    out.update(sample(objs, footprints, fps, start_frame))
    return out


def check_markers_only(path: str) -> dict:
    """Import a footprints JSON that has no keyframes JSON beside it: the markers alone, and a warning."""
    fresh_scene()
    before = snapshot()
    result, said = reported(lambda: bpy.ops.import_anim.penwalk_footprints(filepath=path, create_rig=True))
    return {"result": sorted(result), "reports": said, "markers": markers(), "before": before, "after": snapshot()}


def check_malformed(paths: list[str]) -> list[dict]:
    fresh_scene()
    outcomes = []
    for path in paths:
        before = snapshot()
        message, result = "", None
        try:
            result = sorted(bpy.ops.import_anim.penwalk_footprints(filepath=path))
        except RuntimeError as exc:  # bpy.ops turns an ERROR report into RuntimeError
            message = str(exc)
        outcomes.append({"path": path, "result": result, "message": message, "same": before == snapshot()})
    return outcomes


def check_hostile(footprints: list[str], keyframes: list[str]) -> list[dict]:
    """Import files whose names and strings are hostile; report every data-block name made."""
    outcomes = []
    for kind, paths in (("footprints", footprints), ("keyframes", keyframes)):
        op = getattr(bpy.ops.import_anim, f"penwalk_{kind}")
        for path in paths:
            fresh_scene()
            message, result = "", None
            try:
                result = sorted(op(filepath=path, create_rig=True))
            except RuntimeError as exc:
                message = str(exc)
            outcomes.append({"path": path, "kind": kind, "result": result, "message": message, "after": snapshot()})
    return outcomes


def check_build_failure(path: str) -> dict:
    """A failure half-way through building (injected into the rig step) must undo itself."""
    fresh_scene()
    import importlib

    scene_mod = importlib.import_module(f"{ADDON}.scene")
    real = scene_mod._build_rig

    def broken(*args, **kwargs):
        raise RuntimeError("injected rig failure")

    scene_mod._build_rig = broken
    before = snapshot()
    message = ""
    try:
        bpy.ops.import_anim.penwalk_footprints(filepath=path, create_rig=True)
    except RuntimeError as exc:
        message = str(exc)
    finally:
        scene_mod._build_rig = real
    return {"message": message, "same": before == snapshot(), "after": snapshot()}


def check_keyframes(path: str, footprints: list[dict], fps: float) -> dict:
    fresh_scene()
    result = bpy.ops.import_anim.penwalk_keyframes(filepath=path, fps=int(fps), start_frame=1)
    objs = find_tracks(by_property=True)
    out = {"result": sorted(result), "tracks": sorted(objs)}
    out.update(sample(objs, footprints, fps, 1))
    return out


def check_gltf(path: str, footprints: list[dict], fps: float, key_times: dict) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = int(fps)
    result = bpy.ops.import_scene.gltf(filepath=path)
    objs = find_tracks(by_property=False)
    # The importer keys glTF time t at frame t * fps (scene fps); find its offset from
    # the first key of the left foot, whose glTF time is the first footprint's start.
    first_key = None
    obj = objs.get("left_foot")
    if obj is not None and obj.animation_data and obj.animation_data.action:
        first_key = min(obj.animation_data.action.frame_range)
    lefts = [f for f in footprints if f["foot"] == "left"]
    offset = (first_key - lefts[0]["start"] * fps) if first_key is not None else 0.0
    out = {"result": sorted(result), "tracks": sorted(objs), "offset": offset}
    # Blender's importer keeps the CUBICSPLINE key values but not their tangents (it gives
    # the keys AUTO handles: io_scene_gltf2/blender/imp/animation_node.py, "TODO manage
    # tangent?"), so the glTF and the add-on agree at the keys, not between them.
    out["at_keys"] = sample_keys(objs, key_times, fps, offset)
    return out


def check_fullframe(path: str, probe_times: list[float]) -> dict:
    """Import full-frame keyframes (one key per frame) and read each empty at ``probe_times`` (s)."""
    fresh_scene()
    with open(path, encoding="utf-8") as f:
        fps = float(json.load(f)["fps"])
    result = bpy.ops.import_anim.penwalk_keyframes(filepath=path, fps=int(fps), start_frame=1)
    objs = find_tracks(by_property=True)
    keys = {}
    for name, obj in objs.items():
        anim = obj.animation_data
        if anim and anim.action:
            from bpy_extras import anim_utils

            bag = anim_utils.action_get_channelbag_for_slot(anim.action, anim.action_slot)
            keys[name] = {f"{fc.data_path}[{fc.array_index}]": len(fc.keyframe_points) for fc in bag.fcurves}
    return {
        "result": sorted(result),
        "tracks": sorted(objs),
        "scene_fps": bpy.context.scene.render.fps,
        "keys": keys,
        "poses": {name: [world_pose(obj, 1 + t * fps) for t in probe_times] for name, obj in objs.items()},
    }


def check_fullframe_gltf(path: str, fps: float, probe_times: list[float]) -> dict:
    """Import a sampled (LINEAR, one key per frame) glTF with Blender's own importer; read it at probe times."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = int(fps)
    result = bpy.ops.import_scene.gltf(filepath=path)
    objs = find_tracks(by_property=False)
    # The importer keys glTF time t at frame t * fps plus an offset: its first key is time 0.
    obj = objs["left_foot"]
    offset = min(obj.animation_data.action.frame_range)
    return {
        "result": sorted(result),
        "tracks": sorted(objs),
        "offset": offset,
        "poses": {name: [world_pose(o, offset + t * fps) for t in probe_times] for name, o in objs.items()},
    }


def check_motion(path: str, probe_times: list[float]) -> dict:
    """Import a take with a pause and a jump with the rig at the take's own frame rate; read the rig."""
    fresh_scene()
    bpy.context.scene.render.fps = 60  # the import must replace it with the take's
    result = bpy.ops.import_anim.penwalk_footprints(filepath=path, create_rig=True)
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    objs = find_tracks(by_property=True)
    (rig,) = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    coll = objs["pelvis"].users_collection[0]
    out = {
        "result": sorted(result),
        "scene_fps": [scene.render.fps, scene.render.fps_base],
        "bones": sorted(b.name for b in rig.data.bones),
        "constraints": sorted(
            [pb.name, c.type, c.target.name if c.target else None,
             getattr(c, "pole_target", None).name if getattr(c, "pole_target", None) else None]
            for pb in rig.pose.bones for c in pb.constraints),  # fmt: skip
        "arrows": {o.name: [o.empty_display_type, o.parent.name if o.parent else None]
                   for o in bpy.data.objects if o.get("penwalk_role") == "heading"},  # fmt: skip
        "unreachable": list(coll["penwalk_unreachable_frames"]),
        "params": json.loads(coll["penwalk_params"]),
        "pauses": json.loads(coll["penwalk_pauses"]),
        "footsteps": json.loads(coll["penwalk_footsteps"]),
        "probes": [],
    }
    for t in probe_times:
        frame = 1 + t * fps
        world_position(rig, frame)  # sets the frame
        depsgraph = bpy.context.evaluated_depsgraph_get()
        ev = rig.evaluated_get(depsgraph)
        probe = {"t": t}
        for side, foot in (("L", "left_foot"), ("R", "right_foot")):
            target = objs[foot].evaluated_get(depsgraph)
            arrow = bpy.data.objects[f"{objs[foot].name}.toes"].evaluated_get(depsgraph)
            bones = {n: ev.pose.bones[f"{n}.{side}"] for n in ("thigh", "shin", "foot")}
            mw = ev.matrix_world
            probe[foot] = {
                "target": list(target.matrix_world.translation),
                "target_heading": target.matrix_world.to_euler()[2],
                "arrow_axis": list(arrow.matrix_world.to_3x3().col[2].normalized()),  # drawn along local +Z
                "hip": list(mw @ bones["thigh"].head),
                "knee": list(mw @ bones["thigh"].tail),
                "ankle": list(mw @ bones["shin"].tail),
                "toe": list(mw @ bones["foot"].tail),
            }
        out["probes"].append(probe)
    return out


def world_pose(obj, frame: float) -> list[float]:
    """Evaluated world (x, y, z) and rotation about Z (radians) at a fractional frame."""
    location = world_position(obj, frame)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    return [*location, ev.matrix_world.to_euler()[2]]


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--zip", required=True)
    ap.add_argument("--footprints")
    ap.add_argument("--fullframe", help="full-frame keyframes JSON (one key per frame) to import")
    ap.add_argument("--probe-times", help="JSON list of take times (s) at which to read the full-frame import")
    ap.add_argument("--fullframe-gltf", help="full-frame sampled glTF to import with Blender's glTF importer")
    ap.add_argument("--keyframes")
    ap.add_argument("--gltf")
    ap.add_argument("--malformed", nargs="*", default=[])
    ap.add_argument("--hostile", nargs="*", default=[], help="footprints JSONs with hostile names or strings")
    ap.add_argument("--hostile-keyframes", nargs="*", default=[], help="keyframes JSONs with hostile names or strings")
    ap.add_argument("--markers-only", help="footprints JSON without a keyframes JSON beside it")
    ap.add_argument("--motion", help="footprints JSON with a pause and a jump, imported with the rig")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--start-frame", type=int, default=1)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    footprints = []
    if args.footprints:
        with open(args.footprints, encoding="utf-8") as f:
            footprints = json.load(f)["footprints"]
    key_times: dict[str, list[float]] = {}
    if args.keyframes:
        with open(args.keyframes, encoding="utf-8") as f:
            tracks = json.load(f)["tracks"]
        key_times = {name: [k["t"] for k in tracks[name]["keys"]] for name in TRACKS}
    results: dict = {"blender": bpy.app.version_string}
    try:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        # What Preferences > Add-ons > Install from Disk runs in Blender 4.2+: it sees a zip
        # without blender_manifest.toml and installs it as a legacy add-on, enabled.
        bpy.ops.extensions.package_install_files(filepath=args.zip, repo="user_default", enable_on_install=True)
        results["enabled"] = ADDON in bpy.context.preferences.addons
        results["menu"] = [getattr(f, "__name__", "") for f in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()]
        if args.footprints:
            results["footprints"] = check_footprints(args.footprints, footprints, args.fps, args.start_frame, key_times)
            results["malformed"] = check_malformed(args.malformed)
            results["build_failure"] = check_build_failure(args.footprints)
            results["options"] = check_options(args.footprints, footprints, start_frame=101, fps=24)
        if args.markers_only:
            results["markers_only"] = check_markers_only(args.markers_only)
        if args.hostile or args.hostile_keyframes:
            results["hostile"] = check_hostile(args.hostile, args.hostile_keyframes)
        if args.malformed and not args.footprints:
            results["malformed"] = check_malformed(args.malformed)
        if args.keyframes:
            results["keyframes"] = check_keyframes(args.keyframes, footprints, args.fps)
        if args.gltf:
            results["gltf"] = check_gltf(args.gltf, footprints, args.fps, key_times)
        if args.motion:
            with open(args.probe_times, encoding="utf-8") as f:
                probe_times = json.load(f)
            results["motion"] = check_motion(args.motion, probe_times)
        if args.fullframe:
            with open(args.probe_times, encoding="utf-8") as f:
                probe_times = json.load(f)
            results["fullframe"] = check_fullframe(args.fullframe, probe_times)
            if args.fullframe_gltf:
                fps = results["fullframe"]["scene_fps"]
                results["fullframe_gltf"] = check_fullframe_gltf(args.fullframe_gltf, fps, probe_times)
    except Exception:  # report, so the pytest side shows what failed inside Blender
        results["error"] = traceback.format_exc()
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
