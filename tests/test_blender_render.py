"""tools/render_blender.py: README's Blender picture is a real render of the add-on's import.

Runs the tool in real Blender (PyPI bpy, .venv-blender) on the demo take and checks the
PNG by pixels: the floor plan, soles of both feet's colours, and the figure's limbs.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from tiers import missing_tool

from penwalk.blender_addon.bundle import build_zip
from penwalk.cli.main import main

ROOT = Path(__file__).resolve().parent.parent
BLENDER_PYTHON = Path(os.environ.get("PENWALK_BLENDER_PYTHON", ROOT / ".venv-blender" / "bin" / "python"))


def near(pixels: np.ndarray, rgb: tuple[int, int, int], tolerance: int = 40) -> int:
    """How many pixels lie within ``tolerance`` of ``rgb`` in every channel."""
    return int((np.abs(pixels[..., :3].astype(int) - np.array(rgb)).max(axis=-1) <= tolerance).sum())


@pytest.mark.slow
def test_the_demo_take_renders_in_blender_with_its_soles_and_figure(tmp_path, monkeypatch):
    if not BLENDER_PYTHON.exists():
        missing_tool(f"Blender venv missing ({BLENDER_PYTHON}): create it with tools/blender_venv.sh")
    monkeypatch.chdir(tmp_path)
    assert main(["demo", "--no-window"]) == 0
    build_zip(tmp_path / "penwalk_blender.zip")
    proc = subprocess.run(
        [str(BLENDER_PYTHON), str(ROOT / "tools" / "render_blender.py"), "--zip", "penwalk_blender.zip",
         "--footprints", "penwalk-demo/demo.footprints.json", "--out", "render.png", "--size", "480x270"],
        cwd=tmp_path, env={**os.environ, "HOME": str(tmp_path / "home")}, capture_output=True, text=True,
        timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    # The take's last frame, from frame 1: its last key (the importer's frame_end, blender_addon/scene.py).
    keyframes = json.loads((tmp_path / "penwalk-demo" / "demo.keyframes.json").read_text(encoding="utf-8"))
    fps = keyframes["params"]["fps"]
    last = max(track["keys"][-1]["t"] for track in keyframes["tracks"].values() if track["keys"])
    assert f"wrote render.png (frame {math.ceil(1 + last * fps - 1e-6)}," in proc.stdout
    image = np.asarray(Image.open(tmp_path / "render.png").convert("RGB"))
    assert image.shape == (270, 480, 3)
    total = image.shape[0] * image.shape[1]
    # Shaded by the studio light, so colours are compared by their hue family, not exactly.
    r, g, b = (image[..., i].astype(int) for i in range(3))
    blue = int(((b - r > 60) & (b > 120)).sum())
    orange = int(((r - b > 75) & (r > g) & (g > b + 25)).sum())
    grey = int(((abs(r - g) < 8) & (abs(g - b) < 8) & (r > 90) & (r < 200)).sum())
    assert blue > 100 and orange > 100, (blue, orange)  # soles of both feet
    assert grey > 300, grey  # the figure's limbs (and the plan's grey walls)
    assert near(image, (255, 255, 255), 10) < total * 0.6  # the plan fills much of the frame
