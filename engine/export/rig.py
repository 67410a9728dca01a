"""A two-leg skeleton posed by analytic two-bone IK from the synthesised targets (pure NumPy).

>>> import numpy as np
>>> from penwalk.motion.keyframes import synthesize
>>> from penwalk.export.rig import JOINTS, LegModel, bake_times, pose_animation
>>> anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.6, "x": -0.1, "y": 0.0, "heading_deg": 0.0},
...                    {"foot": "right", "start": 0.5, "end": 1.1, "x": 0.1, "y": 0.35, "heading_deg": 0.0}])
>>> legs = LegModel()
>>> times = bake_times(anim)
>>> len(times), float(times[1])                # one pose per frame at the take's fps (30)
(34, 0.03333333333333333)
>>> pose = pose_animation(anim, times, legs)
>>> ankle = pose.position[:, JOINTS.index("foot.L")]
>>> bool(np.allclose(ankle[pose.reached["left"]], pose.targets.feet["left"][pose.reached["left"]], atol=1e-9))
True

The figure the glTF export skins and the window's 3D preview draws, posed per frame by
``penwalk.motion.ik`` (conventions and IK: docs/motion.md; in the .glb: docs/keyframes.md).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from ..motion.ik import LegSolution, Targets, rot_z, sample_targets, solve_leg, toe_direction
from ..motion.keyframes import Animation, idle_grid
from ..motion.legs import LegModel  # one leg model for the pelvis synthesis, the figure and the add-on
from .colours import FOOT_RGBA, Color

JOINTS: Final = ("hips", "spine", "thigh.L", "shin.L", "foot.L", "thigh.R", "shin.R", "foot.R")
"""Joint names (Blender's .L/.R suffixes let its tools mirror the legs)."""
PARENTS: Final = (-1, 0, 0, 2, 3, 0, 5, 6)
"""Index of each joint's parent in ``JOINTS`` (-1: the root)."""
LEG_JOINTS: Final = {"left": (2, 3, 4), "right": (5, 6, 7)}
"""(thigh, shin, foot) joint indices of each leg."""
SPINE_OFFSET_M: Final = 0.08
"""The spine stub's joint, above the pelvis."""
PART_COLOURS: Final[dict[str, Color]] = {"body": (160, 164, 172, 255), **FOOT_RGBA}
"""sRGB bytes of the figure's parts: grey body, each leg in its foot's colour (as the window draws the feet)."""




# ---------------------------------------------------------------------------
# small vectorised maths


def quaternions(m: np.ndarray, rows_out: bool = False) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices (..., 3, 3); ``rows_out``: as rows (4, n) of the n matrices.

    The largest of the four ``|q_i|`` is taken from the diagonal first, so no
    division is by a small number (Shepperd, "Quaternion from rotation matrix",
    J. Guidance and Control 1(3), 1978); w >= 0 is not enforced (see ``continuous_flips``).

    >>> [round(float(c), 6) for c in quaternions(rot_z(np.array(90.0)))]
    [0.0, 0.0, 0.707107, 0.707107]
    """
    shape = m.shape[:-2]
    # Element by element, each a contiguous row of all the matrices (strided element access is several times slower).
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = np.ascontiguousarray(np.reshape(m, (-1, 9)).T)
    # 4 q_i^2 for i = w, x, y, z, from the diagonal; the largest of them (the first of equal ones).
    four = (1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22)
    pick, best = np.zeros(len(m00), dtype=np.int8), four[0]
    for i in (1, 2, 3):
        larger = four[i] > best
        pick, best = np.where(larger, np.int8(i), pick), np.where(larger, four[i], best)
    a = m21 - m12  # 4 w x
    b = m02 - m20  # 4 w y
    c = m10 - m01  # 4 w z
    xy = m01 + m10  # 4 x y
    xz = m02 + m20
    yz = m12 + m21
    fw, fx, fy, fz = four
    # Each row: 4 q_i times the quaternion, from the largest |q_i| (i = w, x, y, z; ``pick`` says which),
    # made a unit quaternion below: no root and no division by a small number.
    rows = ((a, b, c, fw), (fx, xy, xz, a), (xy, fy, yz, b), (xz, yz, fz, c))
    # Each component the picked row's: the very float, no arithmetic on it.  Component-major (each
    # component one contiguous row); the w row's everywhere, then the others' frames (rotations of a
    # few degrees, most of a figure's, pick w) put over it.
    q = np.empty((4, len(m00)))
    for k in range(4):
        q[k] = rows[0][k]
    for i in (1, 2, 3):
        frames = np.flatnonzero(pick == i)
        for k in range(4) if len(frames) else ():
            q[k, frames] = rows[i][k][frames]
    sq = q * q
    q /= np.sqrt(sq[0] + sq[1] + sq[2] + sq[3])  # unit (the picked 4 q_i^2 >= 1: no zero)
    return q if rows_out else q.T.reshape(*shape, 4)


def times_constant(rotations: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``rotations @ m`` for a stack of 3x3 matrices (..., 3, 3) and one vector (3,) or matrix (3, 3) ``m``.

    As one matrix product of all their rows (BLAS), several times faster than NumPy's
    stacked 3x3 products; the same sums of three products each.
    """
    rows = np.ascontiguousarray(rotations).reshape(-1, 3) @ m
    return rows.reshape(rotations.shape[:-1] if m.ndim == 1 else rotations.shape)


def heading_then_pitch(heading_deg: np.ndarray, pitch_deg: np.ndarray) -> np.ndarray:
    """A foot's frame, shape (N, 3, 3): pitched about +X (the toes, +Y, up toward +Z), then turned about +Z.

    ``rot_z(heading_deg) @ R_x(pitch_deg)`` written out: each entry of the product is one
    product of theirs (the other terms are exact zeros), so the same floats as the stacked
    product, its zeros +0 as it gives them.

    >>> np.round(heading_then_pitch(np.array([0.0]), np.array([90.0])) @ [0.0, 1.0, 0.0], 12)
    array([[0., 0., 1.]])
    """
    h, p = np.radians(np.asarray(heading_deg, dtype=float)), np.radians(np.asarray(pitch_deg, dtype=float))
    c, s, cp, sp = np.cos(h), np.sin(h), np.cos(p), np.sin(p)
    m = np.empty((len(h), 3, 3))
    m[:, 0, 0], m[:, 0, 1], m[:, 0, 2] = c, -s * cp, -s * -sp
    m[:, 1, 0], m[:, 1, 1], m[:, 1, 2] = s, c * cp, c * -sp
    m[:, 2, 0], m[:, 2, 1], m[:, 2, 2] = 0.0, sp, cp
    m += 0.0  # -0 -> +0
    return m


def continuous_flips(q: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """The signs (+-1, (joints, frames)) that make quaternion rows (joints, 4, frames) continuous.

    q and -q are one rotation; players interpolate component-wise or along the arc
    between neighbours, so a sign change between frames would spin the joint round: each
    frame is kept within 90 degrees of the one before (``previous``, (joints, 4): the frame
    before the first, so a take baked a piece at a time carries on; None: the first frame kept).
    """
    products = q[:, :, 1:] * q[:, :, :-1]
    dots = np.empty(q.shape[::2])
    dots[:, 1:] = products[:, 0] + products[:, 1] + products[:, 2] + products[:, 3]
    if previous is None:
        dots[:, 0] = 1.0
    else:
        p = q[:, :, 0] * previous
        dots[:, 0] = p[:, 0] + p[:, 1] + p[:, 2] + p[:, 3]
    return np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=1)


# ---------------------------------------------------------------------------
# the skeleton


def rest_offsets(legs: LegModel) -> np.ndarray:
    """Each joint's position in its parent's frame in the rest pose (the root's: world), shape (J, 3)."""
    half = legs.hip_width_m / 2
    return np.array(
        [
            (0.0, 0.0, legs.leg_length_m),
            (0.0, 0.0, SPINE_OFFSET_M),
            (-half, 0.0, 0.0),
            (0.0, 0.0, -legs.thigh_m),
            (0.0, 0.0, -legs.shin_m),
            (half, 0.0, 0.0),
            (0.0, 0.0, -legs.thigh_m),
            (0.0, 0.0, -legs.shin_m),
        ]
    )


def rest_positions(legs: LegModel) -> np.ndarray:
    """Each joint's world position in the rest pose (the bind pose), shape (J, 3)."""
    offsets = rest_offsets(legs)
    out = np.zeros_like(offsets)
    for j, parent in enumerate(PARENTS):
        out[j] = offsets[j] + (out[parent] if parent >= 0 else 0.0)
    return out


@dataclass(frozen=True)
class Box:
    """One box of the figure's mesh, rigidly bound to a joint, in rest-pose world coordinates."""

    joint: int
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    part: str  # "body", "left" or "right": the colour it is drawn in


def figure_boxes(legs: LegModel) -> list[Box]:
    """The figure's boxes: pelvis, spine stub and per leg thigh, shin and foot."""
    rest = rest_positions(legs)
    z_hip = legs.leg_length_m
    boxes = [
        Box(0, (-legs.hip_width_m / 2 - 0.06, -0.07, z_hip - 0.06), (legs.hip_width_m / 2 + 0.06, 0.07, z_hip + 0.08),
            "body"),
        Box(1, (-0.09, -0.06, z_hip + SPINE_OFFSET_M), (0.09, 0.06, z_hip + SPINE_OFFSET_M + 0.22), "body"),
    ]
    for side, (thigh, shin, foot) in LEG_JOINTS.items():
        x = rest[thigh][0]
        knee_z = rest[shin][2]
        boxes += [
            Box(thigh, (x - 0.055, -0.055, knee_z), (x + 0.055, 0.055, z_hip), side),
            Box(shin, (x - 0.04, -0.04, 0.0), (x + 0.04, 0.04, knee_z), side),
            # The ankle (the foot target) is on the floor in the rest pose; the foot
            # (0.26 m, a shoe; penwalk.view.footshape) reaches back past it to the heel.
            Box(foot, (x - 0.045, -0.08, 0.0), (x + 0.045, 0.18, 0.06), side),
        ]
    return boxes


# The six faces of a unit box: (axis, sign) and the four corners counterclockwise seen from outside.
_FACES: Final = (
    ((1.0, 0.0, 0.0), ((1, 0, 0), (1, 1, 0), (1, 1, 1), (1, 0, 1))),
    ((-1.0, 0.0, 0.0), ((0, 0, 0), (0, 0, 1), (0, 1, 1), (0, 1, 0))),
    ((0.0, 1.0, 0.0), ((0, 1, 0), (0, 1, 1), (1, 1, 1), (1, 1, 0))),
    ((0.0, -1.0, 0.0), ((0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1))),
    ((0.0, 0.0, 1.0), ((0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1))),
    ((0.0, 0.0, -1.0), ((0, 0, 0), (0, 1, 0), (1, 1, 0), (1, 0, 0))),
)


@dataclass(frozen=True)
class Mesh:
    """Flat-shaded triangles of some boxes: 4 vertices per face, counterclockwise from outside.

    Attributes:
        positions: (V, 3) rest-pose world coordinates.
        normals: (V, 3) unit face normals.
        joints: (V,) the joint each vertex is bound to (weight 1).
        indices: (T * 3,) triangle corners.
    """

    positions: np.ndarray
    normals: np.ndarray
    joints: np.ndarray
    indices: np.ndarray


def box_mesh(boxes: list[Box]) -> Mesh:
    """The triangles of ``boxes``."""
    pos: list[np.ndarray] = []
    nrm: list[tuple[float, float, float]] = []
    jnt: list[int] = []
    idx: list[int] = []
    for box in boxes:
        lo, hi = np.array(box.lo), np.array(box.hi)
        for normal, corners in _FACES:
            base = len(pos)
            pos += [lo + (hi - lo) * np.array(c) for c in corners]
            nrm += [normal] * 4
            jnt += [box.joint] * 4
            idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    return Mesh(np.array(pos), np.array(nrm), np.array(jnt, dtype=np.int64), np.array(idx, dtype=np.int64))


# ---------------------------------------------------------------------------
# targets and IK


@dataclass(frozen=True)
class Pose:
    """The skeleton at N frames.

    Attributes:
        targets: what it was posed from.
        rotation: (N, J, 3, 3) world rotation of each joint's frame.
        position: (N, J, 3) world position of each joint.
        reached: foot -> (N,) the ankle is on its target.
        shortfall: foot -> (N,) metres from the ankle to its target.
    """

    targets: Targets
    rotation: np.ndarray
    position: np.ndarray
    reached: dict[str, np.ndarray]
    shortfall: dict[str, np.ndarray]

    @functools.cached_property
    def local_rotation(self) -> np.ndarray:
        """(N, J, 3, 3) each joint's rotation in its parent's frame (made when first read: the humanoid does not)."""
        return np.moveaxis(local_rotations(np.moveaxis(self.rotation, 1, 0), PARENTS), 0, 1)

    def unreachable(self) -> dict[str, list[int]]:
        """Foot -> the frame numbers (indices into ``targets.times``) where the target is out of reach."""
        return {foot: np.flatnonzero(~ok).tolist() for foot, ok in self.reached.items()}


def pose_targets(targets: Targets, legs: LegModel) -> Pose:
    """Pose the skeleton on sampled targets by two-bone IK."""
    n = len(targets.times)
    offsets = rest_offsets(legs)
    # Joint-major (J, N, ...): each joint's frames one contiguous block, so the stacked 3x3
    # products below run on contiguous operands; the Pose holds (N, J, ...) views of them.
    rot = np.empty((len(JOINTS), n, 3, 3))
    pos = np.empty((len(JOINTS), n, 3))
    hips_rot = rot_z(targets.pelvis_heading_deg)
    rot[0], pos[0] = hips_rot, targets.pelvis
    rot[1], pos[1] = hips_rot, targets.pelvis + times_constant(hips_rot, offsets[1])
    reached, shortfall = {}, {}
    for foot, (hip, leg) in solve_legs(targets, legs, hips_rot).items():
        thigh, shin, ankle = LEG_JOINTS[foot]
        rot[thigh], pos[thigh] = leg.thigh, hip
        rot[shin], pos[shin] = leg.shin, leg.knee
        rot[ankle], pos[ankle] = heading_then_pitch(targets.foot_heading_deg[foot], targets.pitch(foot)), leg.ankle
        reached[foot], shortfall[foot] = leg.reached, leg.shortfall
    return Pose(targets, np.moveaxis(rot, 0, 1), np.moveaxis(pos, 0, 1), reached, shortfall)


def solve_legs(targets: Targets, legs: LegModel, hips_rot: np.ndarray | None = None
               ) -> dict[str, tuple[np.ndarray, LegSolution]]:  # fmt: skip
    """Each foot's hip joint (N, 3) and its two-bone IK (``pose_targets``' legs, without the other joints).

    ``hips_rot``: ``rot_z`` of the pelvis headings when already made.
    """
    offsets = rest_offsets(legs)
    hips_rot = rot_z(targets.pelvis_heading_deg) if hips_rot is None else hips_rot
    forward = toe_direction(targets.pelvis_heading_deg)
    out = {}
    for foot, (thigh, _shin, _ankle) in LEG_JOINTS.items():
        hip = targets.pelvis + times_constant(hips_rot, offsets[thigh])
        heading = targets.foot_heading_deg[foot]
        out[foot] = hip, solve_leg(hip, targets.feet[foot], toe_direction(heading), legs.thigh_m, legs.shin_m,
                                   forward)  # fmt: skip
    return out


def local_rotations(world: np.ndarray, parents: tuple[int, ...], rigid: tuple[int, ...] = (),
                    same: dict[int, int] | None = None) -> np.ndarray:
    """Each joint's rotation in its parent's frame, ``R_parent^T R_joint``, of joint-major world rotations (J, N, 3, 3).

    The root's is its world rotation; the ``rigid`` joints' (turned as their parents are) the identity.
    ``same``: joint -> an earlier joint whose world rotation it copies; a product ``R_b^T R_a`` whose
    ``R_a^T R_b`` is already made is taken transposed (each entry the same products summed in the same order).
    """
    same = same or {}
    local = np.empty_like(world)
    made: dict[tuple[int, int], int] = {}  # (parent's rotation, joint's rotation) -> the joint it was made for
    for j, parent in enumerate(parents):
        if j in rigid:
            local[j] = np.eye(3)
        elif parent >= 0:
            key = (same.get(parent, parent), same.get(j, j))
            if key[::-1] in made:
                local[j] = np.swapaxes(local[made[key[::-1]]], -1, -2)
            else:
                np.matmul(np.swapaxes(world[parent], -1, -2), world[j], out=local[j])
                made[key] = j
        else:
            local[j] = world[j]
    return local


def pose_animation(anim: Animation, times: Any, legs: LegModel) -> Pose:
    """Pose the skeleton at ``times`` on the animation's targets."""
    return pose_targets(sample_targets(anim, times), legs)


def bake_times(anim: Animation) -> np.ndarray:
    """The take's frame times ``k / fps`` from the first key to the last (both keys included), idle spans thinned.

    Inside an idle span (``keyframes.idle_spans``: a key interval longer than
    ``keyframes.IDLE_SPAN_S``) only the frames near its ends are kept, and a bounded
    count across a moving one's middle (``keyframes.idle_grid``), so the figure's cost
    follows the take's keys, not its idle time; elsewhere every frame.

    Raises:
        ValueError: the animation has no keys.
    """
    if not any(t.keys for t in anim.tracks.values()):
        raise ValueError("the animation has no keys to pose the figure on")
    start, end, fps = anim.start_s, anim.end_s, anim.params.fps
    # On the take's own frames k / fps (where a player such as Blender shows it: glTF time t at
    # frame t * fps), so every frame shown is a pose, not a blend of two.
    first = math.ceil(start * fps - 1e-6)
    n = max(0, int(math.floor(end * fps + 1e-6)) - first)
    # Idle spans thinned (``keyframes.idle_grid``): a still one holds between its end frames
    # (LINEAR between equal poses), a moving one gets a bounded count of poses.
    frames = idle_grid(anim.tracks.values(), n, lambda t: t * fps - first, fps)
    times = (first + frames) / fps
    if times[0] - start > 1e-3:  # the first key between frames; closer would merge in float32 times
        times = np.insert(times, 0, start)
    if end - times[-1] > 1e-3:  # the last key between frames
        times = np.append(times, end)
    return times


def skinned_vertices(pose: Pose, mesh: Mesh, legs: LegModel, frame: int = 0) -> np.ndarray:
    """The mesh's vertices at one frame of a pose (rigid skinning: joint transform x inverse bind).

    Each vertex follows its joint: ``R_j (v - rest_j) + p_j``, i.e. the joint's global
    transform times its inverse bind matrix (a translation by ``-rest_j`` here) applied
    with weight 1 -- glTF 2.0 specification section 3.7.3 "Skins", and Khronos'
    glTF-Tutorials, "Skins" (gltfTutorial_020_Skins.md), which spell out the same
    joint matrix.
    """
    rest = rest_positions(legs)[mesh.joints]
    r = pose.rotation[frame][mesh.joints]
    return np.einsum("vij,vj->vi", r, mesh.positions - rest) + pose.position[frame][mesh.joints]
