"""penwalk's Blender add-on: File > Import of penwalk footprints and keyframes.

>>> from penwalk.blender_addon import ADDON_MODULE, bl_info
>>> ADDON_MODULE, bl_info["category"], bl_info["blender"]
('penwalk_blender', 'Import-Export', (5, 0, 0))

Install: ``penwalk blender-addon -o penwalk_blender.zip``, then in Blender Edit >
Preferences > Add-ons > Install from Disk (the zip), and enable "penwalk".  It is a
legacy add-on (a ``bl_info`` dictionary, no ``blender_manifest.toml``), which Blender
4.2 and later still install from a zip ("Installing Legacy Add-ons", Blender manual,
Preferences > Add-ons); it was tested with Blender 5.0.1 (PyPI ``bpy``).

File > Import then offers:

* **penwalk footprints (.footprints.json)**: synthesises the keyframes from the
  footprints (``penwalk.motion.keyframes``, vendored into the zip) with the operator's
  options - floor-plan scale, start frame, fps (0: the take's own, set on the scene), lift,
  pelvis phase, pelvis weight, pelvis height, the motion controls (pelvis reach/fixed, leg
  length, hip width, pauses hold/flight, max flight, weight dip, jump lift; docs/keyframes.md)
  and "create leg rig" (on by default, so a first import shows the legs walking);
* **penwalk keyframes (.keyframes.json)**: takes the keys of a keyframes JSON as they are
  (start frame, fps, leg rig) -- also full-frame mode's ``TAKE.fullframe.keyframes.json``
  (``penwalk.fullframe.synthesis``: one key per frame, the pens' recorded motion; docs/fullframe.md).

Both create a collection with three empties, ``left_foot``, ``right_foot`` and
``pelvis``, whose Bezier keyframes carry the bent tangents, and an arrow on each foot
empty pointing along its toes; the leg rig is an armature following the pelvis, built
from the leg model (``penwalk.motion.legs``), with two IK legs targeting the foot
empties, knee pole targets ahead of the feet and foot bones turning with the feet.
After an import the frames at which a leg cannot reach its target are reported (a
warning) and kept on the collection (``penwalk_unreachable_frames``), with the pauses
and the per-footprint pressure, dip and jump (``penwalk_pauses``, ``penwalk_footsteps``).  The operators are
undoable (``bl_options = {'REGISTER', 'UNDO'}``); a file that cannot be read is reported
with ``self.report({'ERROR'}, ...)`` and nothing is added to the scene.

**Your own armature** (``drive``, the 3D View sidebar's penwalk tab): with an armature
active, Map Bones recognises its hips, thighs, shins, feet and toes by name (Mixamo, Rigify's
generated rig, VRM/Unity, Blender's .L/.R; ``retarget``) or the user picks them; Drive
Armature puts IK on the foot targets and the hips on the pelvis (Rigify: its own IK
controls), warning when the armature's legs are not those the take was made for; Bake keys
it (docs/character.md, "From a take to your character in Blender").

This package's ``__init__`` imports no bpy at module level, so ``penwalk.blender_addon``
imports anywhere; ``register`` loads the bpy parts.  ``parse`` and ``retarget`` are bpy-free.
"""

from __future__ import annotations

ADDON_MODULE = "penwalk_blender"  # the package name inside the zip, and in Blender

bl_info = {
    "name": "penwalk",
    "author": "penwalk",
    "version": (0, 1, 0),
    "blender": (5, 0, 0),
    "location": "File > Import > penwalk footprints (.footprints.json) / penwalk keyframes (.keyframes.json)",
    "description": "Import footprints walked with two pens on a Wacom tablet as foot and pelvis animation",
    "category": "Import-Export",
}


def register() -> None:
    """Register the import operators, their File > Import menu entries and the drive panel (Blender)."""
    from . import drive, live, operators

    operators.register()
    drive.register()
    live.register()  # the Connect panel (docs/blender-live.md)


def unregister() -> None:
    """Remove the import operators, menu entries and the drive panel (Blender)."""
    from . import drive, live, operators

    live.unregister()
    drive.unregister()
    operators.unregister()
