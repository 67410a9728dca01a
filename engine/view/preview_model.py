"""What the window's 3D preview shows, as plain geometry (pure: NumPy, no pyglet).

>>> from penwalk.take.footprints import Footprint, Take
>>> from penwalk.view.preview_model import PreviewModel
>>> take = Take.new()
>>> for i in range(4):
...     _ = take.add(Footprint(0, ("left", "right")[i % 2], 0.5 * i, 0.5 * i + 0.7,
...                            148.0 + 8.0 * (i % 2), 150.0 - 12.0 * i, 0.0, serial=1 + i % 2))
>>> model = PreviewModel()
>>> model.refresh(take), model.refresh(take)  # synthesised from the committed footprints, once
(True, False)
>>> model.time(now=2.2)                       # one step (0.5 s) behind the performance
1.7000000000000002
>>> frame = model.frame(2.2)
>>> frame.vertices.shape == (len(model.mesh.positions), 3), frame.camera.up
(True, (0.0, 0.0, 1.0))

Motion, clock (one step behind the performance), camera, geometry: docs/window.md, "The 3D preview".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from ..export.rig import PART_COLOURS, LegModel, box_mesh, figure_boxes, pose_animation, skinned_vertices
from ..motion.keyframes import Animation, KeyframeParams, synthesize
from ..take.footprints import Footprint, Take
from .footshape import FOOT_LENGTH_M, place_sole

PREVIEW_FOOTPRINTS: Final = 24
"""Footprints synthesised for the preview: the latest ones."""
DEFAULT_STEP_S: Final = 0.5
"""The preview's lag before two footprints give a step time."""
CAMERA_TARGET_Z: Final = 0.55
"""Height the camera looks at, above the floor under the pelvis (metres)."""
CAMERA_OFFSET: Final = (1.7, -2.6, 1.2)
"""Eye position relative to the point looked at, world metres (right, behind, above)."""
FOV_DEG: Final = 40.0
"""Vertical field of view."""
GRID_STEP_M: Final = 0.5
"""Floor grid spacing."""
LIGHT: Final = (0.35, -0.55, 0.76)
"""Direction toward the light, world axes (about unit length)."""


@dataclass(frozen=True)
class Camera:
    """A perspective camera (the parameters of gluLookAt and gluPerspective).

    Attributes:
        eye: where it is, world metres.
        target: the point it looks at.
        up: the world direction shown up (+Z).
        fov_deg: vertical field of view, degrees.
        near: near clipping distance, metres.
        far: far clipping distance, metres.
    """

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov_deg: float = FOV_DEG
    near: float = 0.05
    far: float = 100.0


def chase_camera(pelvis: Any) -> Camera:
    """The camera for a pelvis position (see the module docstring)."""
    target = (float(pelvis[0]), float(pelvis[1]), CAMERA_TARGET_Z)
    eye = (target[0] + CAMERA_OFFSET[0], target[1] + CAMERA_OFFSET[1], target[2] + CAMERA_OFFSET[2])
    return Camera(eye, target)


def shade(normals: np.ndarray) -> np.ndarray:
    """Brightness 0.55..1 of faces with these (N, 3) unit normals under ``LIGHT`` (Lambert plus ambient)."""
    light = np.asarray(LIGHT) / np.linalg.norm(LIGHT)
    return 0.55 + 0.45 * np.clip(normals @ light, 0.0, None)


@dataclass(frozen=True)
class Sole:
    """A synthesised footprint on the floor: its foot and outline (world metres, z = 0)."""

    foot: str
    outline: list[tuple[float, float]]


@dataclass(frozen=True)
class Frame:
    """One picture of the preview.

    Attributes:
        time: the take time shown, seconds.
        vertices: (V, 3) the figure's mesh vertices, world metres.
        colours: (V, 4) their RGBA bytes (part colour times face shade).
        camera: where it is seen from.
        pelvis: (3,) the pelvis target; ``hips``/``ankles``: foot -> (3,) joint positions.
    """

    time: float
    vertices: np.ndarray
    colours: np.ndarray
    camera: Camera
    pelvis: np.ndarray
    hips: dict[str, np.ndarray]
    knees: dict[str, np.ndarray]
    ankles: dict[str, np.ndarray]


def _signature(footprints: list[Footprint]) -> tuple[Any, ...]:
    """What identifies the synthesised footprints: how many, and each one's foot, time and pose."""
    tail = footprints[-PREVIEW_FOOTPRINTS:]
    return (len(footprints), *((f.foot, f.start, f.end, f.world) for f in tail))


class PreviewModel:
    """The committed footprints' motion, re-synthesised when they change.

    Args:
        legs: the figure's legs.
        params: synthesis parameters; by default those of docs/keyframes.md, at the take's fps.
    """

    def __init__(self, legs: LegModel | None = None, params: KeyframeParams | None = None) -> None:
        self.legs = legs or LegModel()
        self.params = params
        boxes = figure_boxes(self.legs)
        self.mesh = box_mesh(boxes)
        part_of_joint = {b.joint: b.part for b in boxes}
        self._base = np.array([PART_COLOURS[part_of_joint[j]][:3] for j in self.mesh.joints], dtype=float)
        self.animation: Animation | None = None
        self.soles: list[Sole] = []
        self.step_s = DEFAULT_STEP_S
        self.syntheses = 0
        self._signature: tuple[Any, ...] | None = None

    def refresh(self, take: Take) -> bool:
        """Re-synthesise if the committed footprints changed; returns whether it did."""
        footprints = take.footprints
        signature = _signature(footprints)
        if signature == self._signature:
            return False
        self._signature = signature
        tail = footprints[-PREVIEW_FOOTPRINTS:]
        params = self.params or KeyframeParams(fps=float(take.fps or 30.0))
        self.animation = synthesize(tail, params) if tail else None
        self.soles = [Sole(f.foot, place_sole(f.foot, f.world.x, f.world.y, f.world.heading_deg, FOOT_LENGTH_M))
                      for f in tail]  # fmt: skip
        recent = sorted(f.start for f in tail)[-5:]
        gaps = [b - a for a, b in zip(recent, recent[1:], strict=False) if b > a]
        self.step_s = float(np.median(gaps)) if gaps else DEFAULT_STEP_S
        self.syntheses += 1
        return True

    def time(self, now: float) -> float:
        """The take time shown at ``now``: one step behind, within the keyed range."""
        anim = self.animation
        t = now - self.step_s
        if anim is None:
            return t
        return min(max(t, anim.start_s), anim.end_s)

    def frame(self, now: float) -> Frame | None:
        """The figure at ``now`` (None before the first footprint)."""
        if self.animation is None:
            return None
        t = self.time(now)
        pose = pose_animation(self.animation, [t], self.legs)
        vertices = skinned_vertices(pose, self.mesh, self.legs)
        normals = np.einsum("vij,vj->vi", pose.rotation[0][self.mesh.joints], self.mesh.normals)
        colours = np.empty((len(vertices), 4), dtype=np.uint8)
        colours[:, :3] = np.round(self._base * shade(normals)[:, None])
        colours[:, 3] = 255
        pos = pose.position[0]
        legs = {"left": (2, 3, 4), "right": (5, 6, 7)}
        return Frame(t, vertices, colours, chase_camera(pose.targets.pelvis[0]), pose.targets.pelvis[0],
                     {f: pos[j[0]] for f, j in legs.items()}, {f: pos[j[1]] for f, j in legs.items()},
                     {f: pos[j[2]] for f, j in legs.items()})  # fmt: skip


def floor_area(take: Take) -> tuple[float, float, float, float]:
    """The tablet's active area in world metres: (x0, y0, x1, y1)."""
    m = take.mapping
    x0, y1 = m.to_world(0.0, 0.0)
    x1, y0 = m.to_world(m.width_mm, m.height_mm)
    return (x0, y0, x1, y1)


def grid_lines(area: tuple[float, float, float, float], step: float = GRID_STEP_M) -> list[tuple[float, ...]]:
    """Floor grid segments (x0, y0, x1, y1), world metres, on multiples of ``step`` (the axes included)."""
    x0, y0, x1, y1 = area
    lines: list[tuple[float, ...]] = []
    for k in range(math.ceil(x0 / step), math.floor(x1 / step) + 1):
        lines.append((k * step, y0, k * step, y1))
    for k in range(math.ceil(y0 / step), math.floor(y1 / step) + 1):
        lines.append((x0, k * step, x1, k * step))
    return lines
