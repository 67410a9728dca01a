"""The leg model: where the hips are and how far a leg reaches (issue 12, docs/keyframes.md).

>>> from penwalk.export.legs import LegModel, hip_positions, max_hip_height
>>> model = LegModel(leg_length_m=0.9, hip_width_m=0.2)
>>> left, right = hip_positions((0.0, 0.0, 0.85), 0.0, model)    # facing +Y
>>> left, right
((-0.1, 0.0, 0.85), (0.1, 0.0, 0.85))
>>> [tuple(round(c, 6) + 0.0 for c in hip) for hip in hip_positions((0.0, 0.0, 0.85), 90.0, model)]
[(0.0, -0.1, 0.85), (0.0, 0.1, 0.85)]
>>> round(model.reach_m, 3)                                       # 0.99 x the leg length
0.891
>>> round(max_hip_height((0.1, 0.0), (0.1, 0.4, 0.0), model), 4) # a foot 0.4 m ahead
0.7962

A leg is a straight segment from its hip joint to its foot target.  The hip joints sit
at the pelvis's height, ``hip_width_m / 2`` either side of the pelvis along the
pelvis's own lateral axis (its right, from its heading); the foot target is the foot
node's origin, the ankle.  A leg *reaches* when the hip-to-target distance is at most
``reach_m`` = ``REACH_FRACTION`` x ``leg_length_m``: a two-bone chain of that length
then never straightens fully, so an IK solver (Blender's, or the baked glTF rig) has
a defined knee direction and the foot lands exactly on its target.

Conventions (docs/segmentation.md section 10, the same as ``penwalk.export.keyframes``): world
metres, X right, Y forward, Z up; heading in degrees about +Z, counterclockwise seen
from above, 0 = toes along +Y.  Facing heading ``h`` the forward vector is
``(-sin h, cos h)`` and the right (lateral) vector ``(cos h, sin h)``: at 0 the
right is +X, at 90 (facing -X) it is +Y.

Standard library only: the Blender add-on vendors this file beside the keyframe
synthesis, which uses it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vec3 = tuple[float, float, float]

REACH_FRACTION = 0.99
"""A leg reaches a target no farther than this fraction of its length from the hip."""

LEG_NAMES = ("left", "right")


@dataclass(frozen=True)
class LegModel:
    """The character's legs.

    Attributes:
        leg_length_m: hip joint to ankle with the leg straight, world metres (``--leg-length``).
        hip_width_m: distance between the two hip joints, world metres (``--hip-width``).
        thigh_fraction: the thigh's share of the leg (the figure's knee); the default 0.5
            follows anthropometric tables that give thigh and shank nearly equal (0.245 and
            0.246 of body height: Winter, "Biomechanics and Motor Control of Human
            Movement", segment lengths after Drillis and Contini).

    Raises:
        ValueError: a length that is not a positive finite number (hip width may be 0).
    """

    leg_length_m: float = 0.9
    hip_width_m: float = 0.2
    thigh_fraction: float = 0.5

    def __post_init__(self) -> None:
        if not (isinstance(self.leg_length_m, int | float) and math.isfinite(self.leg_length_m)
                and self.leg_length_m > 0):  # fmt: skip
            raise ValueError(f"LegModel.leg_length_m must be > 0, not {self.leg_length_m!r}")
        if not (isinstance(self.hip_width_m, int | float) and math.isfinite(self.hip_width_m)
                and self.hip_width_m >= 0):  # fmt: skip
            raise ValueError(f"LegModel.hip_width_m must be >= 0, not {self.hip_width_m!r}")
        if not 0 < self.thigh_fraction < 1:  # also false for NaN
            raise ValueError(f"LegModel.thigh_fraction must be in (0, 1), not {self.thigh_fraction!r}")

    @property
    def thigh_m(self) -> float:
        """Hip to knee, metres (the figure of ``penwalk.export.rig``)."""
        return self.leg_length_m * self.thigh_fraction

    @property
    def shin_m(self) -> float:
        """Knee to ankle, metres."""
        return self.leg_length_m - self.thigh_m

    def to_json(self) -> dict[str, float]:
        """The model as a plain dict."""
        return {"leg_length_m": self.leg_length_m, "hip_width_m": self.hip_width_m,
                "thigh_m": self.thigh_m, "shin_m": self.shin_m}  # fmt: skip

    @property
    def reach_m(self) -> float:
        """The farthest a hip may be from its foot target: ``REACH_FRACTION x leg_length_m``."""
        return REACH_FRACTION * self.leg_length_m


def lateral_axis(heading_deg: float) -> tuple[float, float]:
    """The unit vector (x, y) pointing to the right of something facing ``heading_deg``.

    >>> lateral_axis(0.0)
    (1.0, 0.0)
    """
    h = math.radians(heading_deg)
    return (math.cos(h), math.sin(h))


def hip_positions(pelvis_xyz: Vec3, heading_deg: float, model: LegModel) -> tuple[Vec3, Vec3]:
    """The (left, right) hip joints of a pelvis at ``pelvis_xyz`` facing ``heading_deg``.

    Args:
        pelvis_xyz: the pelvis node's position, world metres.
        heading_deg: the pelvis's heading, degrees (docs/segmentation.md section 10).
        model: the legs.

    Returns:
        Two points at the pelvis's height, ``hip_width_m / 2`` to its left and right.
    """
    rx, ry = lateral_axis(heading_deg)
    half = 0.5 * model.hip_width_m
    px, py, pz = pelvis_xyz
    return (px - half * rx, py - half * ry, pz), (px + half * rx, py + half * ry, pz)


def hip_to_foot(hip: Vec3, foot: Vec3) -> float:
    """Distance from a hip joint to its foot target, metres."""
    return math.dist(hip, foot)


def max_hip_height(hip_xy: tuple[float, float], foot_xyz: Vec3, model: LegModel) -> float | None:
    """The highest a hip at ``hip_xy`` may be and still reach ``foot_xyz``.

    Returns:
        ``foot z + sqrt(reach^2 - horizontal distance^2)``; None when the foot is farther
        than the reach horizontally, so no hip height reaches it.
    """
    horizontal = math.hypot(foot_xyz[0] - hip_xy[0], foot_xyz[1] - hip_xy[1])
    reach = model.reach_m
    if horizontal >= reach:
        return None
    return foot_xyz[2] + math.sqrt(reach * reach - horizontal * horizontal)


def reach_excess(
    pelvis_xyz: Vec3, heading_deg: float, left_foot: Vec3, right_foot: Vec3, model: LegModel
) -> tuple[float, float]:
    """How far each hip is beyond its reach, metres (<= 0: the leg reaches).

    >>> [round(e, 6) for e in reach_excess((0.0, 0.0, 0.9), 0.0, (-0.1, 0.0, 0.0), (0.1, 0.0, 0.0), LegModel())]
    [0.009, 0.009]
    """
    left_hip, right_hip = hip_positions(pelvis_xyz, heading_deg, model)
    reach = model.reach_m
    return hip_to_foot(left_hip, left_foot) - reach, hip_to_foot(right_hip, right_foot) - reach
