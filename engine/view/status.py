"""The status line's text (pure).

>>> from penwalk.view.status import format_status
>>> format_status({"device": "XD-0912-U /dev/hidraw3", "reports_per_s": {"left": 99.6, "right": 100.2},
...                "dropped": 0, "latency_p99_ms": 1.24, "recording": True, "full_frame": False})
'XD-0912-U /dev/hidraw3 | L 100/s  R 100/s | dropped 0 | latency p99 1.2 ms | REC | full-frame off'

Unknown or missing values read as ``?`` so a half-filled status still shows.
Rate keys are foot names (``left``/``right``, shown ``L``/``R``) or tool serials
(shown in hex, as docs/protocol.md prints them).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def _rate_key(key: Any) -> str:
    if key == "left":
        return "L"
    if key == "right":
        return "R"
    if isinstance(key, int):
        return f"0x{key:08X}"
    return str(key)


def format_rates(rates: Mapping[Any, Any] | None) -> str:
    """``L 100/s  R 99/s``, sorted left, right, then the rest by name."""
    if not rates:
        return "no pens"
    order = {"left": 0, "right": 1}
    keys = sorted(rates, key=lambda k: (order.get(k, 2), str(k)))
    return "  ".join(f"{_rate_key(k)} {float(rates[k]):.0f}/s" for k in keys)


def format_status(status: Mapping[str, Any]) -> str:
    """The one-line status: device, reports/s per pen, drops, latency, recording, full-frame."""
    latency = status.get("latency_p99_ms")
    dropped = status.get("dropped")
    parts = [
        str(status.get("device") or "no device"),
        format_rates(status.get("reports_per_s")),
        f"dropped {dropped if dropped is not None else '?'}",
        f"latency p99 {latency:.1f} ms" if isinstance(latency, (int, float)) else "latency p99 ?",
        "REC" if status.get("recording") else "not recording",
        f"full-frame {'on' if status.get('full_frame') else 'off'}",
    ]
    return " | ".join(parts)
