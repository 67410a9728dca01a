"""The motion model: footprints -> a walking figure's targets (docs/motion.md, docs/keyframes.md).

>>> from penwalk.motion.keyframes import KeyframeParams, synthesize
>>> anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.4, "x": 0.0, "y": 0.0, "heading_deg": 0.0}])
>>> sorted(anim.tracks)
['left_foot', 'pelvis', 'right_foot']

* ``keyframes``: the synthesis (feet, pelvis, pauses, reach) and the keyed curves it makes.
* ``animation``: the keys it makes: data model, keyframes JSON reader, evaluation (the add-on's copy).
* ``legs``: the leg model (hips, reach) the synthesis, the figures and the checks share.
* ``gait``: the rolling foot, the riding pelvis's spline and each change of support's gait.
* ``ik``: the targets sampled at instants and the two-bone leg IK that poses a figure on them.

Exporters (``penwalk.export``), the take checks (``penwalk.take.checks``), full-frame
takes and the window's preview import it; it imports none of them.
"""
