"""penwalk's Blender add-on: File > Import of penwalk footprints and keyframes.

>>> from penwalk.blender_addon import ADDON_MODULE, bl_info
>>> ADDON_MODULE, bl_info["category"], bl_info["blender"]
('penwalk_blender', 'Import-Export', (5, 0, 0))

Install (a legacy add-on zip: ``penwalk blender-addon``), what File > Import makes and the
armature drive: docs/character.md, "The Blender add-on".  No bpy at module level.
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
