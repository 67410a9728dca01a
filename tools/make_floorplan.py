#!/usr/bin/env python3
"""Draw the bundled demo floor plan, ``engine/data/floorplan.png``, from penwalk.view.plan.

Usage: ``python tools/make_floorplan.py [-o engine/data/floorplan.png] [--px-per-mm 4]``

The image has the active area's aspect (304.8 x 240.6 mm at 4 px/mm: 1219 x 962
pixels) and is a plain architectural plan: tinted room floors, thick walls with
doorways and door-swing arcs, furniture outlines with names, a 1 m scale bar at
1:25 and a north arrow.  Drawing is deterministic, so re-running reproduces the file.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from PIL import Image, ImageDraw, ImageFont

from penwalk.view.plan import DEMO_PLAN, Plan

WALL = (40, 40, 44)
INK = (70, 70, 76)
PAPER = (252, 252, 250)


def draw_plan(plan: Plan, px_per_mm: float) -> Image.Image:
    """The plan drawn as an RGB image."""
    w, h = round(plan.width_mm * px_per_mm), round(plan.height_mm * px_per_mm)
    kx, ky = w / plan.width_mm, h / plan.height_mm  # exact stretch: the image maps onto the whole area

    def pt(x: float, y: float) -> tuple[float, float]:
        return (x * kx, y * ky)

    img = Image.new("RGB", (w, h), PAPER)
    d = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=max(10, round(3.2 * px_per_mm)))
    small = ImageFont.load_default(size=max(8, round(2.4 * px_per_mm)))
    for room in plan.rooms:
        x0, y0, x1, y1 = room.rect
        d.rectangle([pt(x0, y0), pt(x1, y1)], fill=room.fill)
    for item in plan.furniture:
        x0, y0, x1, y1 = item.rect
        d.rectangle([pt(x0, y0), pt(x1, y1)], fill=item.fill, outline=INK, width=max(1, round(0.5 * px_per_mm)))
        d.text(pt((x0 + x1) / 2, (y0 + y1) / 2), item.name, fill=(250, 250, 250), font=small, anchor="mm")
    t = plan.wall_mm
    x0, y0, x1, y1 = plan.outer
    walls = [("h", y0, x0, x1), ("h", y1, x0, x1), ("v", x0, y0, y1), ("v", x1, y0, y1), *plan.walls]
    for kind, at, a, b in walls:
        cuts = sorted((door.a, door.b) for door in plan.doors if door.wall == kind and abs(door.at - at) < 1e-6)
        pos = a - t / 2
        for ca, cb in [*cuts, (b + t / 2, b + t / 2)]:
            if ca > pos:
                if kind == "h":
                    d.rectangle([pt(pos, at - t / 2), pt(ca, at + t / 2)], fill=WALL)
                else:
                    d.rectangle([pt(at - t / 2, pos), pt(at + t / 2, ca)], fill=WALL)
            pos = max(pos, cb)
    for door in plan.doors:  # a quarter-circle door swing from the hinge at door.a
        r = door.b - door.a
        if door.wall == "h":
            cx, cy, start = door.a, door.at, 270
            d.line([pt(cx, cy), pt(cx, cy - r)], fill=INK, width=max(1, round(0.4 * px_per_mm)))
        else:
            cx, cy, start = door.at, door.a, 0
            d.line([pt(cx, cy), pt(cx + r, cy)], fill=INK, width=max(1, round(0.4 * px_per_mm)))
        box = [pt(cx - r, cy - r), pt(cx + r, cy + r)]
        d.arc(box, start, start + 90, fill=INK, width=max(1, round(0.3 * px_per_mm)))
    for room in plan.rooms:
        rx0, ry0, rx1, _ = room.rect
        d.text(pt((rx0 + rx1) / 2, ry0 + 8), room.name.upper(), fill=INK, font=font, anchor="mt")
    # 1 m scale bar at 1:25 (40 mm) in the bottom margin, and a north arrow (toward the top edge).
    bx, by = 200.0, 236.0
    d.rectangle([pt(bx, by - 1.0), pt(bx + 40.0, by + 1.0)], fill=WALL)
    d.text(pt(bx + 44.0, by), "1 m (1:25)", fill=INK, font=small, anchor="lm")
    ax, ay = 280.0, 236.5
    d.polygon([pt(ax, ay - 4.5), pt(ax - 1.8, ay + 0.5), pt(ax + 1.8, ay + 0.5)], fill=WALL)
    return img


def main() -> int:
    """Write the PNG."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = Path(__file__).resolve().parent.parent / "engine" / "data" / "floorplan.png"
    parser.add_argument("-o", "--output", type=Path, default=default)
    parser.add_argument("--px-per-mm", type=float, default=4.0)
    args = parser.parse_args()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    draw_plan(DEMO_PLAN, args.px_per_mm).save(args.output, optimize=True)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
