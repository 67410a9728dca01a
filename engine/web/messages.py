"""The page's messages to the engine: schema, limits and validation (docs/web.md).

>>> from penwalk.web.messages import MessageError, parse_message
>>> msg = parse_message('{"type": "pointers", "t": 1000.0, '
...                     '"ev": [["down", 3, "touch", 999.5, 0.25, 0.5, 0.5, 0, 0]]}')
>>> msg["type"], msg["ev"][0][0], msg["ev"][0][4]
('pointers', 'down', 0.25)
>>> try:
...     parse_message('{"type": "pointers", "t": 1000.0, "ev": [["down", 3, "touch", 999.5, 7, 0.5, 0.5, 0, 0]]}')
... except MessageError as exc:
...     print(exc.code, exc)
1008 event 0: x 7 outside [-1, 2]

The message types, their fields and ranges, and the close code (``MessageError.code``,
RFC 6455 7.4.1) a message breaking a rule gets: docs/web.md, "Messages" and "Security".
"""

from __future__ import annotations

import json
import math
from typing import Any, Final

from ..take.footprints import FEET
from ..take.span import MAX_TAKE_S

PROTOCOL_VERSION: Final = 1
MAX_MESSAGE_BYTES: Final = 64 * 1024
"""A message larger than this closes the connection (one frame of ten fingers is ~3 KiB)."""
MAX_EVENTS: Final = 1024
"""Pointer events in one message at most (a frame at 60 Hz of 10 pointers at 1 kHz is ~170)."""
RATE_MESSAGES_PER_S: Final = 500.0
"""Sustained messages per second allowed (the page sends one per animation frame while fingers
move, 60-240 Hz, and one more per finger down and lift: a brisk walk of two fingers adds ~8)."""
RATE_BURST: Final = 250
"""Messages allowed at once above the sustained rate (a tab that was throttled catching up)."""
EVENT_TYPES: Final = frozenset({"down", "move", "up", "cancel", "leave"})
POINTER_TYPES: Final = frozenset({"touch", "pen", "mouse"})
CONTROL_ACTIONS: Final = frozenset({"pause", "undo", "swap", "save", "finish"})
MESSAGE_TYPES: Final = frozenset({"hello", "pointers", "control", "ping", "edit"})
EDIT_OPERATIONS: Final = frozenset({"delete"})
"""The footstep edits the page makes (docs/edits.md, "On the page"): the selected footprint deleted."""
POSITION_RANGE: Final = (-1.0, 2.0)
"""Plan fractions accepted (a finger may stray beyond the plan; it is clamped to the edge)."""
MAX_PAGE_TIME_MS: Final = 1e14
"""Page times are milliseconds since 1970 (timeOrigin-based): 1e14 is the year 5138."""
MAX_EVENT_AGE_MS: Final = 10_000.0
"""An event may be this much older than its message (a frame held back by a busy page)."""
MAX_EVENT_LEAD_MS: Final = 1_000.0
"""... or this much newer (event and message times come from the same page clock)."""

CLOSE_INVALID_DATA: Final = 1007  # RFC 6455 7.4.1: data inconsistent with the message type
CLOSE_POLICY: Final = 1008  # RFC 6455 7.4.1: a message that violates the endpoint's policy
CLOSE_TOO_BIG: Final = 1009  # RFC 6455 7.4.1: a message too big to process


class MessageError(ValueError):
    """A message the engine refuses; ``code`` is the WebSocket close code to use."""

    def __init__(self, reason: str, code: int = CLOSE_POLICY) -> None:
        super().__init__(reason)
        self.code = code


def _number(value: Any, what: str, lo: float, hi: float) -> float:
    # bool is an int in Python; JSON true/false is not a number here.
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MessageError(f"{what} must be a finite number, not {json.dumps(value)}")
    if not lo <= value <= hi:
        raise MessageError(f"{what} {value:g} outside [{lo:g}, {hi:g}]")
    return float(value)


def _integer(value: Any, what: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise MessageError(f"{what} must be an integer, not {json.dumps(value)}")
    if not lo <= value <= hi:
        raise MessageError(f"{what} {value} outside [{lo}, {hi}]")
    return value


def _event(entry: Any, i: int, t_msg: float) -> list[Any]:
    if not isinstance(entry, list) or len(entry) != 9:
        raise MessageError(f"event {i}: must be a list of 9 fields (type, id, pointerType, t, x, y, p, tiltX, tiltY)")
    kind, pid, ptype, t, x, y, p, tx, ty = entry
    if not isinstance(kind, str) or kind not in EVENT_TYPES:  # a list is not even hashable
        raise MessageError(f"event {i}: type must be one of {', '.join(sorted(EVENT_TYPES))}, not {json.dumps(kind)}")
    if not isinstance(ptype, str) or ptype not in POINTER_TYPES:
        raise MessageError(f"event {i}: pointerType must be one of {', '.join(sorted(POINTER_TYPES))}, "
                           f"not {json.dumps(ptype)}")
    lo, hi = POSITION_RANGE
    return [
        kind,
        _integer(pid, f"event {i}: pointerId", -(2**31), 2**31 - 1),
        ptype,
        _number(t, f"event {i}: t", t_msg - MAX_EVENT_AGE_MS, t_msg + MAX_EVENT_LEAD_MS),
        _number(x, f"event {i}: x", lo, hi),
        _number(y, f"event {i}: y", lo, hi),
        _number(p, f"event {i}: pressure", 0.0, 1.0),
        _number(tx, f"event {i}: tiltX", -90.0, 90.0),
        _number(ty, f"event {i}: tiltY", -90.0, 90.0),
    ]


def validate(msg: Any) -> dict[str, Any]:
    """Check one decoded message against the schema; returns it with numbers as floats.

    Raises:
        MessageError: naming the first field that breaks a rule.
    """
    if not isinstance(msg, dict):
        raise MessageError("a message must be a JSON object")
    kind = msg.get("type")
    if not isinstance(kind, str) or kind not in MESSAGE_TYPES:
        raise MessageError(f"type must be one of {', '.join(sorted(MESSAGE_TYPES))}, not {json.dumps(kind)}")
    t = _number(msg.get("t"), "t", 0.0, MAX_PAGE_TIME_MS)
    out: dict[str, Any] = {"type": kind, "t": t}
    if kind == "hello":
        version = msg.get("v")
        if version != PROTOCOL_VERSION:
            raise MessageError(f"protocol version {json.dumps(version)} is not {PROTOCOL_VERSION} (reload the page)")
        ua = msg.get("ua", "")
        if not isinstance(ua, str) or len(ua) > 512:
            raise MessageError("ua must be a string of at most 512 characters")
        out.update(v=version, ua=ua)
    elif kind == "pointers":
        events = msg.get("ev")
        if not isinstance(events, list):
            raise MessageError("ev must be a list of events")
        if len(events) > MAX_EVENTS:
            raise MessageError(f"{len(events)} events in one message (at most {MAX_EVENTS})")
        out["ev"] = [_event(e, i, t) for i, e in enumerate(events)]
    elif kind == "control":
        action = msg.get("action")
        if not isinstance(action, str) or action not in CONTROL_ACTIONS:
            raise MessageError(f"action must be one of {', '.join(sorted(CONTROL_ACTIONS))}, not {json.dumps(action)}")
        out["action"] = action
    elif kind == "edit":
        op, foot = msg.get("op"), msg.get("foot")
        if not isinstance(op, str) or op not in EDIT_OPERATIONS:
            raise MessageError(f"op must be one of {', '.join(sorted(EDIT_OPERATIONS))}, not {json.dumps(op)}")
        if not isinstance(foot, str) or foot not in FEET:
            raise MessageError(f"foot must be left or right, not {json.dumps(foot)}")
        out.update(op=op, foot=foot, start=_number(msg.get("start"), "start", 0.0, MAX_TAKE_S))
    else:  # ping
        out["id"] = _integer(msg.get("id"), "id", 0, 2**53)
    return out


def parse_message(text: str | bytes) -> dict[str, Any]:
    """Decode and validate one WebSocket text frame.

    Raises:
        MessageError: too big (1009), not JSON (1007), or against the schema (1008).
    """
    size = len(text.encode("utf-8") if isinstance(text, str) else text)
    if size > MAX_MESSAGE_BYTES:
        raise MessageError(f"message of {size} bytes (at most {MAX_MESSAGE_BYTES})", CLOSE_TOO_BIG)
    try:
        msg = json.loads(text, parse_constant=_no_constant)
    except (ValueError, RecursionError) as exc:
        raise MessageError(f"malformed JSON: {exc}", CLOSE_INVALID_DATA) from None
    return validate(msg)


def _no_constant(name: str) -> Any:
    """NaN and Infinity are not JSON (RFC 8259 section 6); Python's json accepts them by default."""
    raise ValueError(f"{name} is not a JSON value")


class RateLimit:
    """A token bucket: ``RATE_MESSAGES_PER_S`` sustained, ``RATE_BURST`` at once.

    >>> limit = RateLimit(rate_per_s=10, burst=2)
    >>> [limit.allow(0), limit.allow(0), limit.allow(0), limit.allow(100_000_000)]
    [True, True, False, True]
    """

    def __init__(self, rate_per_s: float = RATE_MESSAGES_PER_S, burst: int = RATE_BURST) -> None:
        self.rate_per_ns = rate_per_s / 1e9
        self.burst = float(burst)
        self.tokens = float(burst)
        self.last_ns: int | None = None

    def allow(self, now_ns: int) -> bool:
        """Take one token for a message arriving at ``now_ns``; False when the bucket is empty."""
        if self.last_ns is not None:
            self.tokens = min(self.burst, self.tokens + (now_ns - self.last_ns) * self.rate_per_ns)
        self.last_ns = now_ns
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True
