"""The live link's wire format: penwalk streams a take to the Blender add-on (standard library only).

>>> from penwalk.formats.livelink import encode, Reader, parse_address
>>> frame = encode({"type": "pause", "paused": True, "t": 1.5})
>>> Reader().feed(frame)
[{'type': 'pause', 'paused': True, 't': 1.5, 'v': 1}]
>>> parse_address("127.0.0.1:9123:Zm9vYmFyYmF6cXV1eA")
Address(host='127.0.0.1', port=9123, token='Zm9vYmFyYmF6cXV1eA')

Frames are a 4-byte big-endian length and a UTF-8 JSON object carrying ``"v": VERSION``; the
message types, limits and their reasons are in docs/blender-live.md.  Both ends import this
module (the add-on zip vendors it), so the limits are defined once.
"""

from __future__ import annotations

import hmac
import json
import re
import struct
import time
from dataclasses import dataclass
from typing import Any, Final

VERSION: Final = 1
DEFAULT_HOST: Final = "127.0.0.1"  # loopback: the add-on listens there, and an address without a host means it
MAX_MESSAGE_BYTES: Final = 1 << 20  # a frame's JSON; a keys message holds at most KEYS_PER_MESSAGE keys
KEYS_PER_MESSAGE: Final = 500  # about 150 kB of keys: far below the frame bound
SEND_RATE_PER_S: Final = 100.0  # the sender's pace (a walk needs a few messages per footprint)
RECEIVE_RATE_PER_S: Final = 2 * SEND_RATE_PER_S  # the add-on's bound: a link faster than this is a flood
RATE_BURST: Final = 200  # messages either end lets through at once before the rate applies
HELLO_TIMEOUT_S: Final = 5.0  # a connection without a valid hello by then is closed
# What penwalk sends (FROM_PENWALK) and what the add-on answers a hello with (FROM_BLENDER).
FROM_PENWALK: Final = ("hello", "footprint", "removed", "keys", "pause", "end")
FROM_BLENDER: Final = ("welcome", "refused")
TOKEN_RE: Final = re.compile(r"[A-Za-z0-9_-]{16,128}")
_LENGTH: Final = struct.Struct(">I")


class LinkError(ValueError):
    """A frame or message that breaks the format; the message says what (one line)."""


@dataclass(frozen=True)
class Address:
    """Where penwalk finds the add-on's listener: what the Connect panel shows as ``HOST:PORT:TOKEN``."""

    host: str
    port: int
    token: str

    def __str__(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{host}:{self.port}:{self.token}"


def parse_address(text: str) -> Address:
    """``HOST:PORT:TOKEN`` (an IPv6 host in brackets, ``[::1]:9123:TOKEN``); ``PORT:TOKEN`` is on ``DEFAULT_HOST``.

    Raises:
        LinkError: not of that form, a port outside 1..65535 or a token that is not one the panel makes.
    """
    host, sep, token = text.rpartition(":")
    if sep and host.isdigit():
        host, sep2, port_text = DEFAULT_HOST, ":", host
    else:
        host, sep2, port_text = host.rpartition(":") if sep else ("", "", "")
    if not (sep and sep2 and host):
        raise LinkError(f"{text!r} is not HOST:PORT:TOKEN")
    if host.startswith("["):
        if not host.endswith("]") or len(host) < 3:
            raise LinkError(f"{text!r}: an IPv6 host goes in brackets, [::1]")
        host = host[1:-1]
    elif ":" in host:
        raise LinkError(f"{text!r}: an IPv6 host goes in brackets, [::1]:PORT:TOKEN")
    if not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
        raise LinkError(f"{text!r}: the port must be 1..65535, not {port_text!r}")
    if not TOKEN_RE.fullmatch(token):
        raise LinkError(f"{text!r}: the token must be the 16-128 letters, digits, '-' or '_' the panel shows")
    return Address(host, int(port_text), token)


def token_matches(given: Any, expected: str) -> bool:
    """Whether a hello's token is the link's (compared in constant time)."""
    return isinstance(given, str) and hmac.compare_digest(given.encode(), expected.encode())


def encode(message: dict[str, Any]) -> bytes:
    """One frame: the length, then the message as compact JSON with ``"v"`` added.

    Raises:
        LinkError: the message is larger than ``MAX_MESSAGE_BYTES`` or holds NaN or infinity.
    """
    try:
        body = json.dumps({**message, "v": VERSION}, separators=(",", ":"), allow_nan=False).encode()
    except ValueError as exc:
        raise LinkError(f"a {message.get('type')} message holds a value JSON has not ({exc})") from None
    if len(body) > MAX_MESSAGE_BYTES:
        raise LinkError(f"a {message.get('type')} message of {len(body)} bytes is over {MAX_MESSAGE_BYTES}")
    return _LENGTH.pack(len(body)) + body


def decode(body: bytes, expected: tuple[str, ...]) -> dict[str, Any]:
    """One frame's body as a checked message: a JSON object of this ``VERSION`` whose type is ``expected``.

    Raises:
        LinkError: not UTF-8 JSON, not an object, another version (refused, not guessed at) or another type.
    """
    try:
        message = json.loads(body.decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise LinkError(f"not a UTF-8 JSON message ({type(exc).__name__})") from None
    if not isinstance(message, dict):
        raise LinkError("a message must be a JSON object")
    if message.get("v") != VERSION:
        shown = str(message.get("v"))[:20]
        raise LinkError(f"message version {shown!r} is not {VERSION} (update penwalk or the add-on)")
    if message.get("type") not in expected:
        raise LinkError(f"unknown message type {str(message.get('type'))[:40]!r}")
    return message


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON")


class Reader:
    """Splits a byte stream into checked messages; a frame over the bound fails before it is buffered."""

    def __init__(self, expected: tuple[str, ...] = FROM_PENWALK) -> None:
        self.expected = expected
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[dict[str, Any]]:
        """The whole messages ``data`` completes.

        Raises:
            LinkError: a frame longer than ``MAX_MESSAGE_BYTES`` or a bad message.
        """
        self._buf += data
        out = []
        while len(self._buf) >= _LENGTH.size:
            (n,) = _LENGTH.unpack_from(self._buf)
            if n > MAX_MESSAGE_BYTES:
                raise LinkError(f"a frame of {n} bytes is over {MAX_MESSAGE_BYTES}")
            if len(self._buf) < _LENGTH.size + n:
                break
            body = bytes(self._buf[_LENGTH.size : _LENGTH.size + n])
            del self._buf[: _LENGTH.size + n]
            out.append(decode(body, self.expected))
        return out


class Rate:
    """A token bucket: ``rate`` messages a second, ``burst`` at once (the sender paces by it, the add-on bounds)."""

    def __init__(self, rate: float, burst: float = RATE_BURST, clock: Any = time.monotonic) -> None:
        self.rate, self.burst, self.clock = rate, float(burst), clock
        self.tokens, self.at = float(burst), clock()

    def _refill(self) -> None:
        now = self.clock()
        self.tokens = min(self.burst, self.tokens + (now - self.at) * self.rate)
        self.at = now

    def take(self) -> bool:
        """Spend one message; False when the bucket is empty (over the rate)."""
        self._refill()
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False

    def wait_s(self) -> float:
        """Seconds until one message may go (0: now)."""
        self._refill()
        return 0.0 if self.tokens >= 1.0 else (1.0 - self.tokens) / self.rate


def keys_diff(sent: list[dict[str, Any]], now: list[dict[str, Any]]) -> tuple[int, list[dict[str, Any]]]:
    """``(keep, new)``: ``now`` is ``sent[:keep] + new`` with ``keep`` as large as can be.

    >>> keys_diff([{"t": 0}, {"t": 1}], [{"t": 0}, {"t": 1.5}, {"t": 2}])
    (1, [{'t': 1.5}, {'t': 2}])
    """
    keep = 0
    for a, b in zip(sent, now, strict=False):
        if a != b:
            break
        keep += 1
    return keep, now[keep:]


def apply_keys(keys: list[dict[str, Any]], keep: Any, new: Any) -> list[dict[str, Any]]:
    """The receiving side of ``keys_diff``; checks ``keep`` and ``new`` are what a keys message may hold.

    Raises:
        LinkError: ``keep`` not an index into ``keys`` or ``new`` not a list of at most ``KEYS_PER_MESSAGE`` objects.
    """
    if not isinstance(keep, int) or isinstance(keep, bool) or not 0 <= keep <= len(keys):
        raise LinkError(f"a keys message's keep must be 0..{len(keys)}, not {str(keep)[:20]}")
    if not isinstance(new, list) or len(new) > KEYS_PER_MESSAGE or not all(isinstance(k, dict) for k in new):
        raise LinkError(f"a keys message's keys must be a list of at most {KEYS_PER_MESSAGE} objects")
    return keys[:keep] + new
