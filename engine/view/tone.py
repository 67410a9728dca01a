"""The stride warning's short tone, and a tone player that only counts (for tests and --mute).

>>> from penwalk.view.tone import CountingTone, SineTone
>>> beeper = CountingTone()
>>> beeper.play(); beeper.play()
>>> beeper.plays
2
>>> SineTone(frequency_hz=880.0, duration_s=0.12).duration_s
0.12

``SineTone`` synthesises a sine with pyglet's media synthesis
(``pyglet.media.synthesis.Sine`` with a linear decay envelope, so it ends without a
click) and plays it on whichever audio driver pyglet found
(``penwalk.view.glsetup.AUDIO_DRIVERS``; the silent driver when there is no
device).  Playing never raises and never waits: if audio fails, the failure is kept
in ``error`` and later plays are skipped.  The window takes any object with
``play()`` (``TonePlayer``), so tests inject a ``CountingTone``.
"""

from __future__ import annotations

import logging
from typing import Any, Protocol

from . import glsetup

log = logging.getLogger(__name__)


class TonePlayer(Protocol):
    """Anything that can sound the warning tone."""

    def play(self) -> None:
        """Start the tone and return at once."""


class CountingTone:
    """A silent tone player that counts how often it was asked to play."""

    def __init__(self) -> None:
        self.plays = 0

    def play(self) -> None:
        """Count one play."""
        self.plays += 1


class SineTone:
    """A short sine beep through pyglet.media.

    Args:
        frequency_hz: pitch (default 880 Hz, A5: audible, not shrill).
        duration_s: length of the beep.
        volume: peak amplitude 0..1.
    """

    def __init__(self, frequency_hz: float = 880.0, duration_s: float = 0.15, volume: float = 0.5) -> None:
        self.frequency_hz = frequency_hz
        self.duration_s = duration_s
        self.volume = volume
        self.plays = 0
        self.error: str | None = None
        self._source: Any = None
        self._players: list[Any] = []

    def _make_source(self) -> Any:
        glsetup.configure()
        from pyglet.media import StaticSource, synthesis

        sine = synthesis.Sine(
            # pyglet annotates an int frequency; its synthesis computes with any number (880.0, 587.3 ...).
            self.duration_s, frequency=self.frequency_hz,  # type: ignore[arg-type]
            envelope=synthesis.LinearDecayEnvelope(self.volume),
        )
        return StaticSource(sine)  # decoded once; each play() reuses the samples

    def play(self) -> None:
        """Start the beep (asynchronously); failures are logged once and remembered."""
        if self.error is not None:
            return
        try:
            if self._source is None:
                self._source = self._make_source()
            # Keep a reference until the next beep, so the player is not collected mid-tone.
            self._players = [p for p in self._players if getattr(p, "playing", False)]
            self._players.append(self._source.play())
            self.plays += 1
        except Exception as exc:  # noqa: BLE001 - audio is a courtesy; never break the window over it
            self.error = f"{type(exc).__name__}: {exc}"
            log.warning("stride tone disabled: %s", self.error)

    def driver_name(self) -> str:
        """Name of the pyglet audio driver in use (after the first play), e.g. ``SilentDriver``."""
        import pyglet.media

        driver = pyglet.media.drivers.get_audio_driver()
        return type(driver).__name__ if driver is not None else "none"
