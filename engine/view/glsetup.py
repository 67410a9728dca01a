"""pyglet set-up that must happen before pyglet's GL, window or media modules are imported.

>>> from penwalk.view.glsetup import want_headless
>>> want_headless({}, "linux")                         # no X11 or Wayland display: render offscreen (EGL)
True
>>> want_headless({"DISPLAY": ":0"}, "linux")
False
>>> want_headless({"DISPLAY": ":0", "PENWALK_HEADLESS": "1"}, "linux")
True

pyglet decides at import time whether it talks to a display server or renders
headless through EGL (``pyglet.options['headless']``, pyglet 2.x
``pyglet/__init__.py``), and which audio drivers it tries
(``pyglet.options['audio']``).  Every penwalk module that imports pyglet's GL side
calls ``configure()`` first, so the choice is made once, here:

* headless when ``PENWALK_HEADLESS=1``, or on Linux/BSD when neither ``DISPLAY``
  nor ``WAYLAND_DISPLAY`` is set; ``PENWALK_HEADLESS=0`` forces a display;
* audio drivers in the order of ``AUDIO_DRIVERS`` -- real devices first, pyglet's
  silent driver last, so a machine without sound still "plays" the stride tone
  without blocking -- or the comma list in ``PENWALK_AUDIO`` (e.g. ``silent``).

Windows use an 8-bit RGBA double-buffered config (``gl_config()``), which pyglet's
EGL path supports on Mesa's llvmpipe.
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
