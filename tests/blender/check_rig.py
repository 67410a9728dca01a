"""Run inside real Blender (PyPI bpy): import a glTF with the figure through Blender's own importer.

Usage (from tests/test_rig.py)::

    .venv-blender/bin/python tests/blender/check_rig.py --gltf figure.glb --fps 24 --out results.json

No add-on is involved: this is what a user who only has Blender sees.  Writes one JSON
object to ``--out``: the importer's result, the armature's bone names, the scene frame
the first glTF key landed on, and at every whole frame of the action the world
positions of the bone heads (Blender's world is Z-up, as penwalk's); the pytest side
compares them with penwalk's own curves.
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback

import bpy


def read(path: str, fps: float) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = int(fps)
    result = bpy.ops.import_scene.gltf(filepath=path)
    arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    first, last = (int(round(f)) for f in arm.animation_data.action.frame_range)
    heads: dict[str, list[list[float]]] = {b.name: [] for b in arm.pose.bones}
    scene = bpy.context.scene
    for frame in range(first, last + 1):
        scene.frame_set(frame)
        ev = arm.evaluated_get(bpy.context.evaluated_depsgraph_get())
        for bone in ev.pose.bones:
            heads[bone.name].append(list(ev.matrix_world @ bone.head))
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    return {
        "result": sorted(result),
        "bones": sorted(heads),
        "first_frame": first,
        "heads": heads,
        "skinned_meshes": [o.name for o in meshes if any(m.type == "ARMATURE" for m in o.modifiers)],
    }


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--gltf", required=True)
    ap.add_argument("--fps", type=float, required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    try:
        results = read(args.gltf, args.fps)
    except Exception:  # report, so the pytest side shows what failed inside Blender
        results = {"error": traceback.format_exc()}
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(results, f)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
