"""Exporters: one output format per module (README "Outputs").

>>> from penwalk.export import KeyframeParams, synthesize
>>> anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.4, "x": 0.0, "y": 0.0, "heading_deg": 0.0}])
>>> sorted(anim.tracks)
['left_foot', 'pelvis', 'right_foot']

* ``keyframes``: footprints -> keyed foot targets and pelvis (pure, standard library only).
* ``gltf``: those keys as glTF 2.0 (.gltf embedded or with a .bin, and .glb).
* ``keyframes_json``: those keys as the documented keyframes JSON.
* ``plot``: a PNG picture of the foot curves (side and top view).
"""

from __future__ import annotations

from .keyframes import Animation, Key, KeyframeParams, Track, evaluate, synthesize

__all__ = ["Animation", "Key", "KeyframeParams", "Track", "evaluate", "synthesize"]
