"""Run the Connect panel's listener in a headless Blender (PyPI ``bpy``), for the tests and ``penwalk bench``.

    .venv-blender/bin/python engine/blender_addon/headless.py --zip penwalk_blender.zip --dir RUN

installs the add-on zip, listens (``live.start_listening``), writes ``RUN/address`` (the
``--blender`` string) and then does what Blender's event loop does for ``bpy.app.timers``,
which ``bpy`` as a module never runs: it calls the registered ``live.tick`` and sleeps the
interval it returns.  After each tick it stamps new footprint markers (``CLOCK_MONOTONIC``)
and rewrites ``RUN/progress.json``; ``RUN/dump.json`` (``{"out": F, "import": [keyframes]}``)
asks for the scene's keys (after importing those files) in ``F``; ``RUN/stop`` ends it;
``--setup FILE`` runs a test's own scene on top (its ``on_tick()``, its ``report()`` in a dump).
Not part of the add-on zip (docs/blender-live.md).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
import traceback
from typing import Any

import bpy
from bpy_extras import anim_utils

ADDON = "penwalk_blender"
TRACKS = ("left_foot", "right_foot", "pelvis")


def _write(path: str, data: Any) -> None:
    """``data`` as strict JSON (the add-on's own writer), renamed into place: a reader never sees half a file."""
    jsonfile = importlib.import_module(f"{ADDON}.jsonfile")  # installed by main() before anything is written
    with open(path + ".tmp", "w", encoding="utf-8") as f:
        f.write(jsonfile.dumps_json(data, os.path.basename(path)))
    os.replace(path + ".tmp", path)


def scene_keys() -> dict[str, Any]:
    """Every penwalk collection's keys (its three empties' F-curves), recorded properties and markers."""
    out: dict[str, Any] = {"fps": bpy.context.scene.render.fps / bpy.context.scene.render.fps_base}
    for coll in bpy.data.collections:
        if "penwalk_params" not in coll:
            continue
        empties = {o["penwalk_track"]: o for o in coll.objects if "penwalk_track" in o}
        tracks = {}
        for name in TRACKS:
            ad = empties[name].animation_data
            curves = []
            if ad is not None and ad.action is not None:
                bag = anim_utils.action_get_channelbag_for_slot(ad.action, ad.action_slot)
                for fc in bag.fcurves if bag is not None else ():
                    points = [[list(k.co), list(k.handle_left), list(k.handle_right), k.interpolation,
                               k.handle_left_type, k.handle_right_type] for k in fc.keyframe_points]
                    if points:
                        curves.append([fc.data_path, fc.array_index, points])
            tracks[name] = sorted(curves, key=lambda c: (c[0], c[1]))
        markers = sorted([[o["penwalk_footprint"], o["penwalk_foot"], list(o.location), o.rotation_euler[2]]
                          for child in coll.children for o in child.objects if "penwalk_footprint" in o])
        out[coll.name] = {
            "live": coll.get("penwalk_live"),
            "props": {k: coll[k] for k in ("penwalk_params", "penwalk_pauses", "penwalk_footsteps") if k in coll},
            "unreachable": list(coll.get("penwalk_unreachable_frames", [])),
            "rig": any(o.type == "ARMATURE" for o in coll.objects),
            "tracks": tracks,
            "markers": markers,
        }
    return out


def serve(args: argparse.Namespace) -> None:
    """Listen and run the timers until ``RUN/stop`` or the deadline (module docstring)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.extensions.package_install_files(filepath=args.zip, repo="user_default", enable_on_install=True)
    live = sys.modules[f"{ADDON}.live"] if f"{ADDON}.live" in sys.modules else __import__(f"{ADDON}.live").live
    listener = live.start_listening(args.port)
    assert bpy.app.timers.is_registered(live.tick), "the Connect panel registers its timer"
    with open(os.path.join(args.dir, "address.tmp"), "w", encoding="utf-8") as f:
        f.write(str(listener.address))
    os.replace(os.path.join(args.dir, "address.tmp"), os.path.join(args.dir, "address"))
    setup: dict[str, Any] = {"bpy": bpy, "live": live, "__file__": args.setup, "__name__": "penwalk_setup"}
    if args.setup:  # a test's own scene on top (tests/blender/live_drive.py: an armature driven live)
        with open(args.setup, encoding="utf-8") as f:
            exec(compile(f.read(), args.setup, "exec"), setup)  # noqa: S102 - the caller's own script
    stamps: dict[str, int] = {}
    progress: dict[str, Any] = {}
    deadline = time.monotonic() + args.deadline
    while time.monotonic() < deadline and not os.path.exists(os.path.join(args.dir, "stop")):
        interval = live.tick()  # what Blender's event loop would call, when the timer falls due
        if "on_tick" in setup:
            setup["on_tick"]()
        now = time.monotonic_ns()
        for obj in bpy.data.objects:
            if "penwalk_footprint" in obj and obj.name not in stamps:
                stamps[obj.name] = now
        state = {c.name: {"state": c.get("penwalk_live"), "markers": sum(
            "penwalk_footprint" in o for ch in c.children for o in ch.objects)}
            for c in bpy.data.collections if "penwalk_live" in c}  # fmt: skip
        if state != progress:
            progress = state
            _write(os.path.join(args.dir, "progress.json"), {"takes": state, "notes": list(listener.notes)})
        request = os.path.join(args.dir, "dump.json")
        if os.path.exists(request):
            with open(request, encoding="utf-8") as f:
                asked = json.load(f)
            os.remove(request)
            for path in asked.get("import", []):
                bpy.ops.import_anim.penwalk_keyframes(filepath=path)
            _write(asked["out"], {**scene_keys(), **({"setup": setup["report"]()} if "report" in setup else {})})
        if interval is None:
            break
        time.sleep(interval)
    _write(os.path.join(args.dir, "stamps.json"), stamps)
    live.stop_listening()


def main(argv: list[str]) -> int:
    """Parse the options, serve; a failure is written to ``RUN/error`` and exits 1."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--zip", required=True)
    ap.add_argument("--dir", required=True)
    ap.add_argument("--port", type=int, default=0)
    ap.add_argument("--deadline", type=float, default=600.0)
    ap.add_argument("--setup", help="a Python file run once listening; its on_tick() after each tick, "
                                    "its report() into each dump")
    args = ap.parse_args(argv)
    try:
        serve(args)
    except Exception:  # noqa: BLE001 - the test or bench reads it
        with open(os.path.join(args.dir, "error"), "w", encoding="utf-8") as f:
            f.write(traceback.format_exc())
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
