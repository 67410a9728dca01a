"""The take: footprints (the data model) and what is known and checked about them.

>>> from penwalk.take.footprints import Footprint, Take
>>> take = Take.new(scale=25)
>>> fp = take.add(Footprint(0, "left", 0.0, 0.6, 140.0, 150.0, 0.0, serial=1))
>>> len(take.footprints)
1

* ``footprints``: ``Take`` and ``Footprint``, the canonical footprints JSON (``load_take``, ``save_take``).
* ``checks``, ``stride``: the warnings a take carries (stride, reach), pauses; ``span``: the longest take.
* ``binding``, ``heading``, ``world``: feet binding, headings, tablet -> world.
* ``edits``, ``stance``, ``contacts``, ``status``, ``events``: edits and undo, the closing
  stance, contact numbers, the live status, events in pyglet's shape without pyglet.
"""
