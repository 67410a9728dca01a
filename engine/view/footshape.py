"""Foot-shaped outlines for footprints (pure geometry, no pyglet).

>>> from penwalk.view.footshape import sole_outline, place_sole
>>> right = sole_outline("right")
>>> left = sole_outline("left")
>>> sorted(left) == sorted((-u, v) for u, v in right)     # mirror images
True
>>> pts = place_sole("left", 100.0, 200.0, heading_deg=0.0, length_px=30.0)
>>> max(y for _, y in pts) > 200.0 + 14      # toes point up the screen at heading 0
True

A sole is a polygon in foot coordinates: ``u`` across (toward the foot's outer,
lateral side for a right foot), ``v`` along the foot toward the toes, both in foot
lengths, centred on the footprint's position.  The right sole has its concave arch
and big toe on the inner (medial, -u) side; the left sole mirrors it.  Vertices run
counterclockwise for both (the mirror reverses the order back).
"""

from __future__ import annotations

from typing import Final

from .layout import heading_vector

FOOT_LENGTH_M: Final = 0.26
"""World length of a drawn footprint in metres (an adult shoe, EU size 41)."""

# Right sole, counterclockwise, heel at v = -0.5, big-toe tip at v = +0.5.  Drawn by
# hand from the usual footprint silhouette: straight lateral edge, concave medial arch.
_RIGHT_SOLE: Final[tuple[tuple[float, float], ...]] = (
    (0.00, -0.50),
    (0.10, -0.47),
    (0.15, -0.38),
    (0.15, -0.15),
    (0.18, 0.10),
    (0.18, 0.28),
    (0.12, 0.41),
    (0.02, 0.48),
    (-0.08, 0.50),
    (-0.16, 0.43),
    (-0.19, 0.24),
    (-0.11, 0.02),
    (-0.10, -0.16),
    (-0.13, -0.36),
    (-0.09, -0.47),
)


def sole_outline(foot: str) -> list[tuple[float, float]]:
    """The sole polygon of a foot in foot coordinates (u, v), counterclockwise.

    Args:
        foot: ``"left"`` or ``"right"``.

    Raises:
        ValueError: any other foot.
    """
    if foot == "right":
        return list(_RIGHT_SOLE)
    if foot == "left":
        return [(-u, v) for u, v in reversed(_RIGHT_SOLE)]
    raise ValueError(f"foot must be 'left' or 'right', not {foot!r}")


def place_sole(foot: str, x: float, y: float, heading_deg: float, length_px: float) -> list[tuple[float, float]]:
    """The sole polygon in window pixels, centred at (x, y), toes along the heading."""
    fx, fy = heading_vector(heading_deg)  # toward the toes
    rx, ry = fy, -fx  # the foot's own right, 90 deg clockwise from the toes
    return [(x + (u * rx + v * fx) * length_px, y + (u * ry + v * fy) * length_px) for u, v in sole_outline(foot)]


def lateral_point(foot: str, x: float, y: float, heading_deg: float, distance_px: float) -> tuple[float, float]:
    """A point beside the foot on its outer side (where its number goes)."""
    fx, fy = heading_vector(heading_deg)
    side = 1.0 if foot == "right" else -1.0  # right foot's outside is its right
    return (x + side * fy * distance_px, y - side * fx * distance_px)


def polygon_area(points: list[tuple[float, float]]) -> float:
    """Signed area (shoelace formula): positive when the points run counterclockwise."""
    n = len(points)
    return 0.5 * sum(points[i][0] * points[(i + 1) % n][1] - points[(i + 1) % n][0] * points[i][1] for i in range(n))


def contains(points: list[tuple[float, float]], px: float, py: float) -> bool:
    """Whether a point lies inside a polygon (even-odd ray casting)."""
    inside = False
    n = len(points)
    for i in range(n):
        (x1, y1), (x2, y2) = points[i], points[(i + 1) % n]
        if (y1 > py) != (y2 > py) and px < x1 + (py - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def sole_length_px(scale: float, px_per_mm: float, minimum_px: float = 10.0) -> float:
    """Drawn foot length in pixels: ``FOOT_LENGTH_M`` at the take's scale, never below ``minimum_px``.

    Args:
        scale: the take's floor-plan scale (1 tablet mm = scale world mm).
        px_per_mm: the layout's pixels per tablet millimetre.
        minimum_px: the smallest length that still reads as a foot.
    """
    return max(minimum_px, FOOT_LENGTH_M * 1000.0 / scale * px_per_mm)


__all__ = [
    "FOOT_LENGTH_M",
    "contains",
    "lateral_point",
    "place_sole",
    "polygon_area",
    "sole_length_px",
    "sole_outline",
]
