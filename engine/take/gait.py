"""Each step's gait from contact timing: walk, run, hop or jump (docs/segmentation.md section 11, "gait").

>>> from penwalk.take.gait import classify
>>> walk = [{"foot": "left", "start": 0.0, "end": 0.7}, {"foot": "right", "start": 0.55, "end": 1.25},
...         {"foot": "left", "start": 1.1, "end": 1.8}]
>>> classify(walk)
['walk', 'walk', 'walk']
>>> run = [{"foot": "left", "start": 0.0, "end": 0.2}, {"foot": "right", "start": 0.3, "end": 0.5},
...        {"foot": "left", "start": 0.6, "end": 0.8}]
>>> classify(run)
['run', 'run', 'run']

The rules (one per gait, in this order) and their constants are stated in
docs/segmentation.md section 11; the motion model, the stride check and the footprints JSON
use this one classification. Footprints are anything with ``foot``, ``start`` and ``end``
(attributes or keys) and optionally ``jump``; the result is in the order given.
"""

from __future__ import annotations

# The rule lives with the motion model (which may not import the take): one classification for both.
from ..motion.gait import GAITS, MAX_FLIGHT_S, TOGETHER_S, Gait, classify

__all__ = ["GAITS", "MAX_FLIGHT_S", "TOGETHER_S", "Gait", "classify"]
