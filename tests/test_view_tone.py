"""The stride tone: real pyglet.media synthesis on the silent driver, never blocking, never raising."""

import json
import os
import subprocess
import sys

from penwalk.view.tone import CountingTone, SineTone

PROBE = """
import json
from penwalk.view.tone import SineTone
tone = SineTone(frequency_hz=660.0, duration_s=0.05)
tone.play(); tone.play()
print(json.dumps({"plays": tone.plays, "error": tone.error, "driver": tone.driver_name()}))
"""


def test_sine_tone_plays_on_the_silent_driver():
    env = dict(os.environ, PENWALK_AUDIO="silent", PENWALK_HEADLESS="1")
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True,
                         timeout=120, check=True)  # timeout: a hang guard, not a measurement
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result == {"plays": 2, "error": None, "driver": "SilentDriver"}


def test_sine_tone_in_this_process_uses_the_configured_drivers():
    tone = SineTone(duration_s=0.02)
    tone.play()
    assert tone.error is None and tone.plays == 1


def test_audio_failure_is_remembered_not_raised(monkeypatch):
    tone = SineTone()

    def broken():
        raise OSError("no audio device")

    monkeypatch.setattr(tone, "_make_source", broken)
    tone.play()
    tone.play()
    assert tone.plays == 0 and tone.error == "OSError: no audio device"


def test_counting_tone():
    tone = CountingTone()
    for _ in range(3):
        tone.play()
    assert tone.plays == 3
