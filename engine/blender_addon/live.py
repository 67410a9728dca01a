"""The Connect panel: a take walked in penwalk appears in Blender as it is walked (needs bpy).

In the 3D View's sidebar, tab penwalk, **Listen** starts a ``listener.Listener`` on loopback
and shows the ``--blender HOST:PORT:TOKEN`` to give penwalk (Copy puts it on the clipboard)::

    penwalk record -o walk --blender 127.0.0.1:40123:<token>

``tick`` runs on Blender's main thread by ``bpy.app.timers`` every ``TICK_S``: it applies what
the listener received, within ``TICK_BUDGET_S``, and returns at once.  A take builds what the
footprints import builds (``scene.build``), keys its empties as the keys arrive and adds a
marker per footprint; at the take's end it equals an import of ``TAKE.keyframes.json``.
Where Blender runs no event loop (``bpy`` as a module), call ``tick`` as the timers would:
``interval = tick()`` until it returns None (docs/blender-live.md).
"""

from __future__ import annotations

import contextlib
import math
import time
from typing import Any, Final

import bpy
from bpy.props import IntProperty

from . import listener, parse, scene

TICK_S: Final = listener.TICK_S
TICK_BUDGET_S: Final = 0.02  # the most a tick spends applying messages: the UI stays responsive
_state: dict[str, Any] = {"listener": None, "takes": {}, "latest": None}


class LiveTake:
    """One linked take in the scene: the import's collection, keyed as keys arrive, and the footprint markers."""

    def __init__(self, context: Any, hello: dict[str, Any]) -> None:
        self.name = parse.blender_name(hello["take"])
        self.fps, self.start_frame = hello["fps"], hello["start_frame"]
        self.params = parse.animation.ParamsRecord.from_json({**hello["params"], "fps": self.fps})
        self.keys: dict[str, list[dict[str, Any]]] = {name: [] for name in parse.TRACK_NAMES}
        self.ended = False
        self.paused = False
        self.footprints = 0
        empty = parse.read_animation({"params": self.params.to_json(),
                                      "tracks": {n: {"keys": []} for n in parse.TRACK_NAMES}})  # fmt: skip
        self.built = scene.build(context, self.name, empty, fps=self.fps, start_frame=self.start_frame, rig=True,
                                 footprints=[])  # fmt: skip
        self.markers = self.built.marker_of
        self.built.collection["penwalk_live"] = "linked"
        context.scene.render.fps, context.scene.render.fps_base = parse.scene_frame_rate(self.fps)

    def frame(self, t: float) -> float:
        """The frame of a take time."""
        return parse.frame_of(t, fps=self.fps, start_frame=self.start_frame)

    def apply(self, context: Any, message: dict[str, Any], dirty: dict[str, int]) -> None:
        """One message; ``dirty`` gets, per track whose keys changed, the first key that changed.

        Raises:
            listener.wire.LinkError: a message that does not hold what its type needs.
        """
        kind = message["type"]
        if kind == "footprint":
            self._marker(context, listener.check_footprint(message.get("fp")))
        elif kind == "removed":
            index = message.get("index")
            obj = self.markers.pop(index, None) if isinstance(index, int) else None
            if scene.alive(obj):
                bpy.data.objects.remove(obj)
        elif kind == "keys":
            track = message.get("track")
            if track not in self.keys:
                raise listener.wire.LinkError(f"unknown track {str(track)[:40]!r}")
            self.keys[track] = listener.wire.apply_keys(self.keys[track], message.get("keep"), message.get("keys"))
            dirty[track] = min(dirty.get(track, len(self.keys[track])), message["keep"])
        elif kind == "pause":
            self.paused = bool(message.get("paused"))
            self.built.collection["penwalk_live"] = "paused" if self.paused else "linked"
        elif kind == "end":
            self._end(context, message)

    def _marker(self, context: Any, fp: dict[str, Any]) -> None:
        index = fp["index"]
        new = not scene.alive(self.markers.get(index))
        scene.marker(self.built, self.name, fp)
        if new:
            self.footprints = max(self.footprints, index + 1)
            context.scene.frame_current = int(round(self.frame(fp["start"])))  # the figure on its latest step

    def rebuild(self, context: Any, dirty: dict[str, int]) -> None:
        """Key the tracks in ``dirty`` again from their first changed key on (the import's Bezier keys).

        A key's handles depend on its neighbours only (``parse.hermite_to_bezier``), so the F-curves
        keep their points before the key ahead of the first one changed, and the rest is made from
        the keys one further back on: a long take costs each tick its tail, not its whole.

        Raises:
            ValueError: keys that are not a track (times not increasing, bad values).
        """
        last = float(context.scene.frame_end)
        for name in sorted(dirty):
            keys, first = self.keys[name], min(dirty[name], len(self.keys[name]))
            if 0 < first < len(keys) and not keys[first]["t"] > keys[first - 1]["t"]:
                raise ValueError(f"{name}: key {first} is not after the key before it")
            start, keep = max(0, first - 2), max(0, first - 1)  # keys read, F-curve points kept
            tail = parse.read_animation({"params": self.params.to_json(), "tracks": {
                n: {"keys": keys[start:] if n == name else []} for n in parse.TRACK_NAMES}})  # fmt: skip
            channels = parse.bezier_channels(tail, fps=self.fps, start_frame=self.start_frame)[name]
            obj = self.built.empties[name]
            if obj.animation_data is None or obj.animation_data.action is None:
                action = bpy.data.actions.new(f"{self.name} {name}")
                self.built.ids.append(action)
                obj.animation_data_create().action = action
            action = obj.animation_data.action
            for (path, index), points in channels.items():
                fcurve = action.fcurve_ensure_for_datablock(obj, path, index=index)
                fcurve.extrapolation = "CONSTANT"
                _replace_tail(fcurve, keep, points[keep - start :])
                if keys:
                    last = max(last, fcurve.keyframe_points[-1].co[0])
            if keys and first == 0:
                obj.location = keys[0]["position"]
                obj.rotation_euler = (0.0, 0.0, math.radians(keys[0]["heading_deg"]))
        context.scene.frame_end = max(context.scene.frame_end, int(last + 0.999999))

    def _end(self, context: Any, message: dict[str, Any]) -> None:
        """The take ended: what the import records on the collection, from the take's final keys."""
        coll = self.built.collection
        params = parse.animation.ParamsRecord.from_json(message.get("params") or {})
        for key, value in (("params", params.to_json()), ("pauses", message.get("pauses", [])),
                           ("footsteps", message.get("footsteps", []))):  # fmt: skip
            coll[f"penwalk_{key}"] = parse.jsonfile.dumps_json(value, f"penwalk_{key}", compact=True)
        anim = parse.read_animation({"params": params.to_json(),
                                     "tracks": {n: {"keys": self.keys[n]} for n in parse.TRACK_NAMES}})
        coll["penwalk_unreachable_frames"] = parse.unreachable_frames(anim, params.legs, fps=self.fps,
                                                                      start_frame=self.start_frame)
        coll["penwalk_live"] = "ended"
        self.ended = True


def _replace_tail(fcurve: Any, keep: int, points: list[parse.BezierPoint]) -> None:
    """The F-curve's points from ``keep`` on become ``points`` (FREE Bezier handles, as the import sets them)."""
    kps = fcurve.keyframe_points
    while len(kps) > keep:
        kps.remove(kps[len(kps) - 1], fast=True)
    kps.add(len(points))
    for kp, p in zip(list(kps)[keep:], points, strict=True):
        kp.co = p.co
        kp.interpolation = "BEZIER"
        kp.handle_left_type = kp.handle_right_type = "FREE"
        kp.handle_left, kp.handle_right = p.left, p.right
    fcurve.update()


def _window_context() -> Any:
    """A window's context for what the import runs as an operator would (the rig's edit mode); none headless.

    A timer runs without a window in its context, where ``object.mode_set`` would not poll.
    """
    wm = bpy.context.window_manager
    windows = list(wm.windows) if wm is not None else []
    if not windows:
        return contextlib.nullcontext()
    return bpy.context.temp_override(window=windows[0], screen=windows[0].screen)


def _report(text: str) -> None:
    lst = _state["listener"]
    if lst is not None:
        lst.notes.append(f"{time.strftime('%H:%M:%S')} {text}")
    print(f"penwalk: {text}")


def tick() -> float | None:
    """Apply what arrived (``bpy.app.timers`` calls it); the seconds until the next call, None once stopped."""
    lst = _state["listener"]
    if lst is None:
        return None
    context = bpy.context
    takes: dict[int, LiveTake] = _state["takes"]
    until = time.monotonic() + TICK_BUDGET_S
    dirty: dict[int, tuple[LiveTake, dict[str, int]]] = {}  # rebuilt after the batch, even if its link closed
    while time.monotonic() < until:
        events = lst.take_events(limit=64)
        if not events:
            break
        for kind, link, payload in events:
            try:
                if kind == "linked":
                    with _window_context():
                        takes[link] = LiveTake(bpy.context, payload)
                    _state["latest"] = takes[link]
                elif kind == "closed":
                    take = takes.pop(link, None)
                    if take is not None and not take.ended:
                        take.built.collection["penwalk_live"] = f"disconnected: {payload}"
                elif link in takes:
                    takes[link].apply(context, payload, dirty.setdefault(link, (takes[link], {}))[1])
            except Exception as exc:  # noqa: BLE001 - a timer that raises is unregistered: end this link, not all
                _report(f"link {link}: {exc}; its take stops here")
                takes.pop(link, None)
    for link, (take, tracks) in dirty.items():
        if not tracks:
            continue
        try:
            take.rebuild(context, tracks)
        except Exception as exc:  # noqa: BLE001 - as above (the user deleted what the link keys, a bad key)
            _report(f"link {link}: {exc}; its take stops here")
            takes.pop(link, None)
    return TICK_S


def start_listening(port: int = 0) -> listener.Listener:
    """Listen (loopback, ``port``; 0: any free one) and register ``tick``; returns the listener."""
    stop_listening()
    _state["listener"] = listener.Listener(port=port)
    bpy.app.timers.register(tick, first_interval=0.0, persistent=True)
    return _state["listener"]


def stop_listening() -> None:
    """Close the listener and its links; ``tick`` unregisters itself."""
    lst, _state["listener"] = _state["listener"], None
    _state["takes"].clear()
    if lst is not None:
        lst.close()
    if bpy.app.timers.is_registered(tick):
        bpy.app.timers.unregister(tick)


class PENWALK_OT_live_listen(bpy.types.Operator):
    """Listen for penwalk on this machine: a take recorded with --blender appears here as it is walked."""

    bl_idname = "penwalk.live_listen"
    bl_label = "Listen"

    # Blender reads properties from the annotations (a call, not a type: given as a dict, as mypy reads it).
    __annotations__ = {"port": IntProperty(name="Port", description="TCP port (0: any free one)", default=0, min=0,
                                           max=65535)}  # fmt: skip

    def execute(self, context: Any) -> set[str]:
        """Start the listener, or report why not."""
        try:
            lst = start_listening(self.port)
        except OSError as exc:
            self.report({"ERROR"}, f"penwalk: cannot listen on port {self.port} ({exc.strerror or exc})")
            return {"CANCELLED"}
        self.report({"INFO"}, f"penwalk: listening; give penwalk --blender {lst.address}")
        return {"FINISHED"}


class PENWALK_OT_live_stop(bpy.types.Operator):
    """Stop listening and close the link."""

    bl_idname = "penwalk.live_stop"
    bl_label = "Stop"

    def execute(self, context: Any) -> set[str]:
        """Close the listener."""
        stop_listening()
        return {"FINISHED"}


class PENWALK_OT_live_copy(bpy.types.Operator):
    """Copy the --blender option for penwalk to the clipboard."""

    bl_idname = "penwalk.live_copy"
    bl_label = "Copy --blender"

    def execute(self, context: Any) -> set[str]:
        """Put ``--blender HOST:PORT:TOKEN`` on the clipboard."""
        lst = _state["listener"]
        if lst is None:
            return {"CANCELLED"}
        context.window_manager.clipboard = f"--blender {lst.address}"
        return {"FINISHED"}


class VIEW3D_PT_penwalk_connect(bpy.types.Panel):
    """The sidebar's Connect panel: listen, the address and token, the linked take."""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "penwalk"
    bl_label = "penwalk: Connect"

    def draw(self, context: Any) -> None:
        """Listen / Stop, the --blender string, the take's state and the last notes."""
        layout = self.layout
        lst = _state["listener"]
        if lst is None:
            layout.operator(PENWALK_OT_live_listen.bl_idname)
            return
        layout.label(text=f"Listening on {lst.host}:{lst.port}")
        layout.label(text=f"Token: {lst.token}")
        layout.label(text=f"--blender {lst.address}")
        row = layout.row()
        row.operator(PENWALK_OT_live_copy.bl_idname)
        row.operator(PENWALK_OT_live_stop.bl_idname)
        take = _state["latest"]
        if take is not None and scene.alive(take.built.collection):
            state = take.built.collection.get("penwalk_live", "")
            layout.label(text=f"{take.name}: {sum(map(scene.alive, take.markers.values()))} footprints, {state}")
        for note in list(lst.notes)[-3:]:
            layout.label(text=note)


CLASSES = (PENWALK_OT_live_listen, PENWALK_OT_live_stop, PENWALK_OT_live_copy, VIEW3D_PT_penwalk_connect)


def register() -> None:
    """Register the panel and its operators."""
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister() -> None:
    """Stop listening; remove the panel and its operators."""
    stop_listening()
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
