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

from collections.abc import Iterable, Sequence
from typing import Any, Final, Literal

Gait = Literal["walk", "run", "hop", "jump"]
GAITS: Final = ("walk", "run", "hop", "jump")

# Two feet touching down this close together land together (one frame at 30 fps).
TOGETHER_S: Final = 1.0 / 30.0
# Both feet up longer than this is a pause, not a run's flight: the motion model's default
# ``max_flight_s`` (penwalk.motion.keyframes.KeyframeParams, docs/keyframes.md "Pauses").
MAX_FLIGHT_S: Final = 0.25
_SAME_INSTANT_S: Final = 1e-9


def _get(fp: Any, name: str, default: Any = None) -> Any:
    if isinstance(fp, dict):
        return fp.get(name, default)
    return getattr(fp, name, default)


def classify(footprints: Iterable[Any], max_flight_s: float = MAX_FLIGHT_S) -> list[Gait]:
    """The gait of each footprint's step, in the order given.

    Args:
        footprints: footprints (``foot``, ``start``, ``end``, optional ``jump``), any order.
        max_flight_s: both feet up longer than this before a touch-down is a pause; the
            step after it walks (a take's ``params.max_flight_s``).
    """
    items: Sequence[Any] = list(footprints)
    n = len(items)
    start = [float(_get(fp, "start")) for fp in items]
    end = [float(_get(fp, "end")) for fp in items]
    foot = [_get(fp, "foot") for fp in items]
    order = sorted(range(n), key=lambda i: (start[i], i))
    gaits: list[Gait | None] = [None] * n
    support_end = float("-inf")  # the latest lift-off of the footprints begun before the window
    last_foot: Any = None  # the foot of the latest of those touch-downs
    k = 0  # order[:k] began more than TOGETHER_S before the footprint at hand
    for rank, i in enumerate(order):
        while k < rank and start[order[k]] < start[i] - TOGETHER_S:
            support_end = max(support_end, end[order[k]])
            last_foot = foot[order[k]]
            k += 1
        together = any(foot[j] != foot[i] and abs(start[j] - start[i]) <= TOGETHER_S
                       for j in order[max(rank - 3, 0):rank + 4] if j != i)  # fmt: skip
        if _get(items[i], "jump", False):
            gaits[i] = "jump"
        elif support_end >= start[i] - _SAME_INSTANT_S:
            gaits[i] = "walk"  # a foot is still down: double support
        elif k == 0:
            gaits[i] = None  # nothing before it (a take's first steps): its successor's gait, below
        elif together:
            gaits[i] = "jump"  # both feet land together after a flight
        elif start[i] - support_end > max_flight_s:
            gaits[i] = "walk"  # a pause, not a flight
        elif last_foot == foot[i]:
            gaits[i] = "hop"
        else:
            gaits[i] = "run"
    for rank, i in enumerate(order):
        if gaits[i] is None:
            following = next((gaits[j] for j in order[rank + 1:] if gaits[j] is not None), None)
            gaits[i] = following if following in ("run", "hop") else "walk"
    return [g if g is not None else "walk" for g in gaits]
