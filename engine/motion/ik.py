"""Two-bone leg IK and the targets it poses on (pure NumPy; docs/motion.md "Knees: two-bone IK").

>>> from penwalk.motion.ik import solve_leg
>>> s = solve_leg([[0, 0, 1.0]], [[0, 0, 0.1]], [[0, 1, 0]], 0.5, 0.5)   # hip 1 m up, ankle 0.1 m up
>>> [round(float(c), 6) for c in s.knee[0]], bool(s.reached[0])          # the knee bends toward +Y
([0.0, 0.217945, 0.55], True)

What this module owns: the motion's targets sampled at some instants (``sample_targets``:
the pelvis and the two ankles of an ``Animation``) and the analytic two-bone IK that places
a knee for a hip and an ankle target (``solve_leg``; the law of cosines, the knee toward
the toes).  The figures skinned on it take joints and meshes from their own modules.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from .keyframes import Animation, evaluate_many, evaluate_pitch_many

# Closer than this (metres) counts as "no direction" in the IK's normalisations.
TINY: Final = 1e-9


def rot_z(heading_deg: np.ndarray) -> np.ndarray:
    """Rotations by ``heading_deg`` about +Z, shape (..., 3, 3).

    >>> np.round(rot_z(np.array([90.0])) @ [0.0, 1.0, 0.0], 12)   # toes along +Y turn to -X
    array([[-1.,  0.,  0.]])
    """
    h = np.radians(np.asarray(heading_deg, dtype=float))
    c, s = np.cos(h), np.sin(h)
    m = np.zeros((*h.shape, 3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1], m[..., 2, 2] = c, -s, s, c, 1.0
    return m


def toe_direction(heading_deg: np.ndarray) -> np.ndarray:
    """The horizontal unit vector the toes point along at a heading, shape (..., 3)."""
    h = np.radians(np.asarray(heading_deg, dtype=float))
    return np.stack([-np.sin(h), np.cos(h), np.zeros_like(h)], axis=-1)


@dataclass(frozen=True)
class Targets:
    """The three targets of an animation sampled at some times (world, metres and degrees).

    Attributes:
        times: (N,) seconds.
        pelvis: (N, 3) pelvis positions.
        pelvis_heading_deg: (N,) pelvis headings.
        feet: foot ("left"/"right") -> (N, 3) ankle targets.
        foot_heading_deg: foot -> (N,) headings.
        foot_pitch_deg: foot -> (N,) pitches about the foot's own lateral axis, toes up positive (0: flat).
    """

    times: np.ndarray
    pelvis: np.ndarray
    pelvis_heading_deg: np.ndarray
    feet: dict[str, np.ndarray]
    foot_heading_deg: dict[str, np.ndarray]
    foot_pitch_deg: dict[str, np.ndarray] = field(default_factory=dict)

    def pitch(self, foot: str) -> np.ndarray:
        """The foot's pitch at each time, degrees (zeros where none was sampled)."""
        return self.foot_pitch_deg.get(foot, np.zeros(len(self.times)))


def sample_targets(anim: Animation, times: Any, pitch: dict[str, np.ndarray] | None = None) -> Targets:
    """The animation's pelvis and foot targets at ``times`` (``keyframes.evaluate_many``: ``evaluate``'s floats).

    ``pitch``: each foot's pitch at ``times`` when already sampled (``sample_pitch``; a bake
    samples it once for all its frames, as reading a track's pitch keys costs as much as
    sampling them); None: sampled here.

    Raises:
        ValueError: a track has no keys.
    """
    t = np.atleast_1d(np.asarray(times, dtype=float))

    def track(name: str) -> np.ndarray:
        return evaluate_many(anim.tracks[name], t)

    pelvis, left, right = track("pelvis"), track("left_foot"), track("right_foot")
    pitch = sample_pitch(anim, t) if pitch is None else pitch
    return Targets(t, pelvis[:, :3], pelvis[:, 3], {"left": left[:, :3], "right": right[:, :3]},
                   {"left": left[:, 3], "right": right[:, 3]}, pitch)  # fmt: skip


def sample_pitch(anim: Animation, times: Any) -> dict[str, np.ndarray]:
    """Each foot's pitch (degrees) at ``times`` (``keyframes.evaluate_pitch_many``), as ``sample_targets`` reads it."""
    t = np.atleast_1d(np.asarray(times, dtype=float))
    return {foot: evaluate_pitch_many(anim.tracks[f"{foot}_foot"], t) for foot in ("left", "right")}


@dataclass(frozen=True)
class LegSolution:
    """Two-bone IK of one leg at N frames.

    Attributes:
        knee: (N, 3) knee positions.
        ankle: (N, 3) ankle positions (the target where it is reached).
        thigh: (N, 3, 3) world rotations of the thigh (columns: hinge, forward, -bone).
        shin: (N, 3, 3) world rotations of the shin.
        reached: (N,) the target is within the leg's reach.
        shortfall: (N,) metres the ankle is from the target (0 where reached).
    """

    knee: np.ndarray
    ankle: np.ndarray
    thigh: np.ndarray
    shin: np.ndarray
    reached: np.ndarray
    shortfall: np.ndarray


def solve_leg(hip: Any, target: Any, pole: Any, thigh_m: float, shin_m: float,
              fallback_pole: Any = (0.0, 1.0, 0.0)) -> LegSolution:  # fmt: skip
    """Analytic two-bone IK (see the module docstring), vectorised over the leading axis.

    Args:
        hip: (N, 3) hip joint positions.
        target: (N, 3) ankle targets.
        pole: (N, 3) directions the knee bends toward (the toes'); need not be unit
            or perpendicular to the leg.
        thigh_m: hip-to-knee length.
        shin_m: knee-to-ankle length.
        fallback_pole: (N, 3) or (3,) used where ``pole`` is along the leg.

    >>> s = solve_leg([[0, 0, 1.0]], [[0, 0, 0.1]], [[0, 1, 0]], 0.5, 0.5)
    >>> [round(float(c), 6) for c in s.knee[0]], bool(s.reached[0])
    ([0.0, 0.217945, 0.55], True)
    """
    hip = np.atleast_2d(np.asarray(hip, dtype=float))
    target = np.atleast_2d(np.asarray(target, dtype=float))
    # Component by component, (3, N) rows: the sums and products of a row norm and ``np.cross``,
    # without their per-call reshapes and temporaries (the bake solves every frame).
    d, dist = _unit_rows((target - hip).T)
    far = dist > TINY
    for k, down in enumerate((0.0, 0.0, -1.0)):  # target at the hip: straight down
        d[k] = np.where(far, d[k], down)
    reach, least = thigh_m + shin_m, abs(thigh_m - shin_m)
    length = np.clip(dist, least, reach)
    # Law of cosines: the angle at the hip between the hip-to-target line and the thigh.
    cos_hip = np.clip((thigh_m**2 + length**2 - shin_m**2) / (2 * thigh_m * np.maximum(length, TINY)), -1.0, 1.0)
    sin_hip = np.sqrt(1.0 - cos_hip**2)

    def across(p: Any) -> tuple[np.ndarray, np.ndarray]:
        p = np.broadcast_to(np.asarray(p, dtype=float), d.T.shape).T
        along = p[0] * d[0] + p[1] * d[1] + p[2] * d[2]
        return _unit_rows(p - along * d)

    bend, size = across(pole)
    for candidate in (fallback_pole, (0.0, 0.0, 1.0)):  # the pole along the leg: the pelvis's forward, then up
        along = size <= 1e-6
        if not along.any():  # the usual case: no frame needs another pole
            break
        alt, alt_size = across(candidate)
        bend = np.where(along, alt, bend)
        size = np.where(along, alt_size, size)
    knee = hip.T + thigh_m * (cos_hip * d + sin_hip * bend)
    ankle = hip.T + length * d
    hinge = _cross_rows(d, bend)

    def frame(bone: np.ndarray, size_m: float) -> np.ndarray:
        z = -(bone / size_m)
        out = np.empty((bone.shape[1], 3, 3))
        out[:, :, 0], out[:, :, 1], out[:, :, 2] = hinge.T, _cross_rows(z, hinge).T, z.T  # columns X, Y, Z
        return out

    reached = dist <= reach * (1 + 1e-12)
    off = target.T - ankle
    shortfall = np.sqrt(off[0] * off[0] + off[1] * off[1] + off[2] * off[2])
    return LegSolution(knee.T, ankle.T, frame(knee - hip.T, thigh_m), frame(ankle - knee, shin_m), reached, shortfall)


def _unit_rows(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3, N) component rows scaled to length 1 (zero ones stay zero), and their lengths."""
    n = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return v / np.where(n > TINY, n, 1.0), n


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of (3, N) component rows."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


