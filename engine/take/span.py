"""The longest take (docs/architecture.md, "The longest take"): its limit, a take's span, the refusal.

>>> from penwalk.take.span import MAX_TAKE_S, check_take_span, hours
>>> hours(MAX_TAKE_S)
'48 h'
>>> check_take_span(2 * MAX_TAKE_S, "walk.footprints.json", capture=False)
Traceback (most recent call last):
...
penwalk.errors.TakeFormatError: walk.footprints.json: spans 345600 s (96 h), longer than the longest take ...
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Final

from ..errors import CaptureFormatError, TakeFormatError

if TYPE_CHECKING:
    from .footprints import Take

MAX_TAKE_S: Final = 48 * 3600.0
"""The longest take, in seconds (two days): far beyond any session (hours), and a bound on what a
take may cost: a 200 Hz tablet's capture of it is about 1.7 GB, its full-frame samples 1.7 GB."""


def hours(seconds: float) -> str:
    """``48 h``, ``2.5 h``: a long duration for messages."""
    return f"{seconds / 3600:g} h"


def check_take_span(span_s: float, where: str, *, capture: bool) -> None:
    """Refuse a capture (``capture``) or a footprints file spanning more than ``MAX_TAKE_S``.

    Raises:
        CaptureFormatError / TakeFormatError: ``span_s`` is beyond the limit (exit status 2).
    """
    if span_s <= MAX_TAKE_S:
        return
    reason = (f"spans {span_s:.0f} s ({hours(span_s)}), longer than the longest take penwalk reads "
              f"({hours(MAX_TAKE_S)}, docs/architecture.md)")
    hint = "cut it into takes of at most that length" if capture else "re-record or split the take"
    if capture:
        raise CaptureFormatError(where, 0, reason, hint=hint)
    raise TakeFormatError(f"{where}: {reason}", hint=hint)


def take_span_s(take: Take) -> float:
    """How long a take lasts: from its start (or an earlier footprint) to its end or last footprint's end."""
    start = min((fp.start for fp in take.footprints), default=0.0)
    end = max((fp.end for fp in take.footprints), default=0.0)
    return max(take.duration, end) - min(0.0, start)
