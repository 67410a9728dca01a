"""The window's colours, as RGBA byte tuples (pure constants).

>>> from penwalk.view.palette import LEFT, RIGHT, foot_color
>>> foot_color("left") == LEFT, foot_color("right") == RIGHT
(True, True)
>>> foot_color(None)                 # a pen not yet bound to a foot
(150, 150, 150, 255)

The feet's colours come from ``penwalk.export.colours`` (shared with the plot and the browser page).
"""

from __future__ import annotations

from typing import Final

from ..export.colours import FOOT_RGBA, Color

LEFT: Final[Color] = FOOT_RGBA["left"]
"""Left foot: footprints, live pen marker, timeline bars."""
RIGHT: Final[Color] = FOOT_RGBA["right"]
"""Right foot."""
UNBOUND: Final[Color] = (150, 150, 150, 255)
"""A pen not yet bound to a foot (docs/segmentation.md section 8, "Left and right")."""
WARNING: Final[Color] = (220, 20, 30, 255)
"""A footprint whose stride is out of range, and the banner (README "The window")."""
SELECTED: Final[Color] = (255, 170, 0, 255)
"""The footprint selected for editing: its ring, turning handle and timeline bar outline (docs/edits.md)."""
WARNING_TEXT: Final[Color] = (255, 255, 255, 255)
"""Text on the warning banner."""
BACKGROUND: Final[Color] = (48, 50, 56, 255)
"""Window background around the active area."""
PAPER: Final[Color] = (250, 250, 246, 255)
"""The active area when no floor plan is given."""
GRID: Final[Color] = (205, 208, 214, 255)
"""Minor grid lines (one per grid step)."""
GRID_MAJOR: Final[Color] = (150, 156, 168, 255)
"""Major grid lines (every fifth) and the world axes."""
SCALE_BAR: Final[Color] = (20, 20, 24, 255)
"""The scale bar and its label."""
NUMBER: Final[Color] = (15, 15, 20, 255)
"""Footprint numbers."""
TIMELINE_BG: Final[Color] = (30, 31, 36, 255)
"""The gait timeline strip."""
DOUBLE_SUPPORT: Final[Color] = (170, 90, 220, 255)
"""Timeline band where both feet are down."""
TIMELINE_NOW: Final[Color] = (235, 235, 235, 255)
"""The timeline's "now" cursor."""
TEXT: Final[Color] = (230, 230, 230, 255)
"""Status line text."""
RECORDING: Final[Color] = (230, 50, 50, 255)
"""The recording dot in the status line."""


def foot_color(foot: str | None) -> Color:
    """The colour of a foot (``"left"``, ``"right"``, or None for an unbound pen)."""
    if foot == "left":
        return LEFT
    if foot == "right":
        return RIGHT
    return UNBOUND


def with_alpha(color: Color, alpha: int) -> Color:
    """The same colour with another alpha (0..255)."""
    return (color[0], color[1], color[2], max(0, min(255, int(alpha))))
