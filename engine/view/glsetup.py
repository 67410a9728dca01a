"""pyglet set-up that must happen before pyglet's GL, window or media modules are imported.

>>> from penwalk.view.glsetup import want_headless
>>> want_headless({}, "linux")                         # no X11 or Wayland display: render offscreen (EGL)
True
>>> want_headless({"DISPLAY": ":0"}, "linux")
False
>>> want_headless({"DISPLAY": ":0", "PENWALK_HEADLESS": "1"}, "linux")
True

When the window renders headless (EGL) and which audio drivers it tries (``PENWALK_HEADLESS``,
``PENWALK_AUDIO``): docs/window.md, "Headless or on a display, and sound".
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from typing import Any, Final

AUDIO_DRIVERS: Final = ("openal", "pulse", "xaudio2", "directsound", "silent")
"""pyglet audio drivers in the order tried; pyglet skips those this OS lacks."""

_configured: bool | None = None


def want_headless(environ: Mapping[str, str] | None = None, platform: str | None = None) -> bool:
    """Whether to render headless, from the environment and the platform (pure)."""
    env = os.environ if environ is None else environ
    forced = env.get("PENWALK_HEADLESS", "")
    if forced in ("0", "1"):
        return forced == "1"
    plat = sys.platform if platform is None else platform
    if plat.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))
    return False  # Windows and macOS always have a window system


def audio_drivers(environ: Mapping[str, str] | None = None) -> tuple[str, ...]:
    """The audio driver order: ``PENWALK_AUDIO`` (comma list) or ``AUDIO_DRIVERS``."""
    env = os.environ if environ is None else environ
    names = tuple(n.strip() for n in env.get("PENWALK_AUDIO", "").split(",") if n.strip())
    return names or AUDIO_DRIVERS


def configure(headless: bool | None = None) -> bool:
    """Set pyglet's options once per process; returns whether rendering is headless.

    Args:
        headless: force headless (True) or a display (False); None decides from the
            environment (``want_headless``).

    Raises:
        RuntimeError: pyglet's GL side was already loaded with the other choice (pyglet
            cannot switch in a running process); set ``PENWALK_HEADLESS`` instead.
    """
    global _configured
    import pyglet

    loaded = "pyglet.gl" in sys.modules or "pyglet.window" in sys.modules
    if loaded or _configured is not None:
        current = bool(pyglet.options["headless"])
        if headless is not None and headless != current:
            raise RuntimeError(
                f"pyglet is already set up {'headless' if current else 'for a display'} in this process; "
                f"set PENWALK_HEADLESS={'1' if headless else '0'} before penwalk opens a window"
            )
        _configured = current
        return current
    choice = want_headless() if headless is None else headless
    pyglet.options["headless"] = choice
    if "pyglet.media" not in sys.modules:
        pyglet.options["audio"] = audio_drivers()
    _configured = choice
    return choice


def gl_config() -> Any:
    """The window's GL config: 8-bit RGBA, double-buffered."""
    configure()
    from pyglet import gl

    # pyglet.gl.Config is the platform's concrete class at run time; its stub is the abstract base.
    return gl.Config(red_size=8, green_size=8, blue_size=8, alpha_size=8, double_buffer=True)  # type: ignore[abstract]
