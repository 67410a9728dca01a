"""Make docs/gait-side.png: penwalk's figure walking and running on real footprints, seen from the side in Blender.

Usage: .venv/bin/python tools/render_gait.py [OUT.png]   (needs the Blender venv: tools/blender_venv.sh)

The footprints of two CMU motion-capture clips (a walk, 35_05, and a run, 35_26; penwalk/data/mocap)
are extracted as the gait bench does (``penwalk.benchmarks.gait``), exported with penwalk's motion
and the performer's proportions as a .glb with the humanoid, imported by Blender's own glTF
importer and rendered headless by its Workbench engine from the figure's right
(tests/blender/render_figure.py ``--view side``: orthographic, 2.4 m across, centred on the hips),
at six instants of one stride each. The tiles are set side by side, one row per clip, with the
floor and the performer's standing pelvis height drawn across, and the PNG reduced to 256 colours.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from penwalk.benchmarks import gait as bench
from penwalk.benchmarks.mocap import load_clip
from penwalk.export.gltf import write_gltf
from penwalk.motion.keyframes import synthesize

ROOT = Path(__file__).resolve().parent.parent
BLENDER_PYTHON = Path(os.environ.get("PENWALK_BLENDER_PYTHON", ROOT / ".venv-blender" / "bin" / "python"))
RENDER = ROOT / "tests" / "blender" / "render_figure.py"
CLIPS = (("35_05", "walk"), ("35_26", "run"))
TILES = 6  # instants per stride
SIZE = 300  # pixels per tile
ORTHO_SCALE, CENTRE_Z = 2.4, 1.0  # render_figure.py's side view: metres across, centre height
FPS = int(bench.FPS)


def _figure(name: str, workdir: Path) -> tuple[Path, list[int], float, str]:
    """The clip's .glb, the frames of one stride to render, the standing pelvis height and a caption."""
    clip = load_clip(name)
    take = bench.take_of(clip, bench.turned_footprints(clip))
    anim = synthesize(take, bench.motion_params(clip))
    glb = workdir / f"{name}.glb"
    write_gltf(anim, glb, rig=anim.params.legs)
    strikes = [f.start for f in clip.footprints if f.start > 0]
    first = strikes[0]
    stride = (strikes[2] - strikes[0]) if len(strikes) > 2 else 2 * (strikes[1] - strikes[0])
    frames = [int(round((first + k * stride / TILES) * FPS)) for k in range(TILES)]
    caption = f"{name}: {clip.speed_m_s:.1f} m/s, legs {clip.leg_length_m:.2f} m, one stride"
    return glb, frames, anim.params.pelvis_height_m, caption


def _render(glb: Path, frame: int, png: Path, workdir: Path) -> None:
    results = png.with_suffix(".json")
    command = [str(BLENDER_PYTHON), str(RENDER), "--gltf", str(glb), "--fps", str(FPS), "--frame", str(frame),
               "--png", str(png), "--view", "side", "--size", str(SIZE), "--out", str(results)]  # fmt: skip
    proc = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "HOME": str(workdir)},
                          timeout=600)  # fmt: skip
    report = json.loads(results.read_text()) if results.exists() else {"error": proc.stderr[-2000:]}
    if proc.returncode != 0 or "error" in report:
        why = report.get("error", proc.stderr[-2000:])
        raise RuntimeError(f"Blender failed at frame {frame} of {glb.name}:\n{why}")


def _row_y(z: float) -> int:
    """The pixel row of height ``z`` (metres) in a side-view tile."""
    return int(round(SIZE / 2 - (z - CENTRE_Z) / ORTHO_SCALE * SIZE))


def main(out: Path) -> int:
    """Render the picture to ``out``; 0 on success, 1 if Blender failed, 2 without the Blender venv."""
    if not BLENDER_PYTHON.exists():
        print(f"render_gait: no Blender venv at {BLENDER_PYTHON} (tools/blender_venv.sh makes it)", file=sys.stderr)
        return 2
    from PIL import Image, ImageDraw

    label_h = 22
    sheet = Image.new("RGB", (SIZE * TILES, (SIZE + label_h) * len(CLIPS)), (246, 246, 244))
    draw = ImageDraw.Draw(sheet)
    with tempfile.TemporaryDirectory() as d:
        workdir = Path(d)
        for row, (name, gait) in enumerate(CLIPS):
            glb, frames, pelvis_m, caption = _figure(name, workdir)
            top = row * (SIZE + label_h) + label_h
            draw.text((6, top - label_h + 5), f"{gait} - {caption} (frames {frames[0]}-{frames[-1]} at {FPS} fps); "
                      "red: the performer's standing pelvis height, grey: the floor", fill=(30, 30, 30))  # fmt: skip
            for y, colour in ((_row_y(0.0), (120, 120, 120)), (_row_y(pelvis_m), (200, 80, 80))):
                draw.line([(0, top + y), (SIZE * TILES, top + y)], fill=colour, width=1)
            for k, frame in enumerate(frames):
                png = workdir / f"{name}-{frame}.png"
                try:
                    _render(glb, frame, png, workdir)
                except RuntimeError as exc:
                    print(f"render_gait: {exc}", file=sys.stderr)
                    return 1
                with Image.open(png) as tile:
                    sheet.paste(tile.convert("RGBA"), (k * SIZE, top), tile.convert("RGBA"))
                draw.text((k * SIZE + 6, top + SIZE - 16), f"{frame / FPS:.2f} s", fill=(60, 60, 60))
    quantized = sheet.quantize(256, dither=Image.Dither.NONE)
    quantized.save(out, optimize=True)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "gait-side.png"))
