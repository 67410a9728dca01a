"""The bundled demo floor plan: geometry sanity, a walkable route, and the PNG reproducible from its generator."""

import importlib.util
from pathlib import Path

import pytest
from PIL import Image, ImageChops

from penwalk.tablets import tablet_by_model
from penwalk.view.plan import DEMO_PLAN, DEMO_ROUTE, demo_floorplan_path, furniture_at, room_at

ROOT = Path(__file__).resolve().parent.parent


def load_generator():
    spec = importlib.util.spec_from_file_location("make_floorplan", ROOT / "tools" / "make_floorplan.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_plan_fits_the_9x12_active_area():
    spec = tablet_by_model("XD-0912-U")
    assert (DEMO_PLAN.width_mm, DEMO_PLAN.height_mm) == (spec.width_mm, spec.height_mm)
    img = Image.open(demo_floorplan_path())
    assert img.width / img.height == pytest.approx(spec.width_mm / spec.height_mm, rel=2e-3)


def test_furniture_stands_inside_one_room():
    for item in DEMO_PLAN.furniture:
        x0, y0, x1, y1 = item.rect
        rooms = {room_at(x, y).name for x in (x0, x1) for y in (y0, y1)}
        assert len(rooms) == 1, item.name


def test_demo_route_stays_on_free_floor_and_uses_doorways():
    t = DEMO_PLAN.wall_mm
    for (ax, ay), (bx, by) in zip(DEMO_ROUTE, DEMO_ROUTE[1:], strict=False):
        for k in range(101):
            x, y = ax + (bx - ax) * k / 100, ay + (by - ay) * k / 100
            assert room_at(x, y) is not None and furniture_at(x, y) is None, (x, y)
            for kind, at, lo, hi in DEMO_PLAN.walls:  # on a wall only inside a doorway
                pos, along = (x, y) if kind == "v" else (y, x)
                if abs(pos - at) <= t / 2 and lo <= along <= hi:
                    doors = [d for d in DEMO_PLAN.doors if d.wall == kind and d.at == at]
                    assert any(d.a <= along <= d.b for d in doors), (x, y)


def test_bundled_png_is_what_the_generator_draws(tmp_path):
    drawn = load_generator().draw_plan(DEMO_PLAN, 4.0)
    bundled = Image.open(demo_floorplan_path()).convert("RGB")
    assert drawn.size == bundled.size
    assert ImageChops.difference(drawn, bundled).getbbox() is None  # pixel-identical


def test_plan_image_shows_rooms_walls_and_furniture():
    img = Image.open(demo_floorplan_path()).convert("RGB")
    k = img.width / DEMO_PLAN.width_mm
    for area in DEMO_PLAN.rooms + DEMO_PLAN.furniture:
        x0, y0, x1, y1 = area.rect
        probe = (int((x0 + 0.25 * (x1 - x0)) * k), int((y0 + 0.75 * (y1 - y0)) * k))
        if area in DEMO_PLAN.rooms and furniture_at(probe[0] / k, probe[1] / k):
            continue
        assert img.getpixel(probe) == area.fill, area.name
    x0, y0, _, _ = DEMO_PLAN.outer
    assert img.getpixel((int(x0 * k), int(120 * k))) == load_generator().WALL
