"""The humanoid skeleton, defined once: VRM 1.0 bone names, proportions from the figure, a pose per frame.

>>> import numpy as np
>>> from penwalk.motion.keyframes import KeyframeParams, synthesize
>>> from penwalk.export.skeleton import JOINTS, figure_for, pose_frames, frame_times
>>> anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.6, "x": -0.1, "y": 0.0, "heading_deg": 0.0},
...                    {"foot": "right", "start": 0.5, "end": 1.1, "x": 0.1, "y": 0.35, "heading_deg": 0.0}])
>>> figure = figure_for(anim.params)
>>> round(figure.height_m, 3), round(figure.segment("leftUpperArm"), 3)   # from the 0.9 m leg
(1.833, 0.341)
>>> pose = pose_frames(anim, frame_times(anim), figure)
>>> pose.position.shape                       # frames, joints, xyz
(34, 19, 3)
>>> ankle = pose.position[:, JOINTS.index("leftFoot")]
>>> bool(np.allclose(ankle, pose.legs.position[:, 4], atol=1e-12))   # the legs are rig.py's IK, exactly
True

The figure of every character export (BVH, the glTF's skin): docs/character.md, "The skeleton".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from ..motion.keyframes import Animation, KeyframeParams
from ..motion.legs import LegModel
from . import rig, timeline

JOINTS: Final = (
    "hips", "spine", "chest", "neck", "head",
    "leftUpperLeg", "leftLowerLeg", "leftFoot", "leftToes",
    "rightUpperLeg", "rightLowerLeg", "rightFoot", "rightToes",
    "leftUpperArm", "leftLowerArm", "leftHand",
    "rightUpperArm", "rightLowerArm", "rightHand",
)  # fmt: skip
"""The joints, VRM 1.0 humanoid bone names, parents before children."""
PARENT_NAMES: Final = {
    "spine": "hips", "chest": "spine", "neck": "chest", "head": "neck",
    "leftUpperLeg": "hips", "leftLowerLeg": "leftUpperLeg", "leftFoot": "leftLowerLeg", "leftToes": "leftFoot",
    "rightUpperLeg": "hips", "rightLowerLeg": "rightUpperLeg", "rightFoot": "rightLowerLeg",
    "rightToes": "rightFoot",
    "leftUpperArm": "chest", "leftLowerArm": "leftUpperArm", "leftHand": "leftLowerArm",
    "rightUpperArm": "chest", "rightLowerArm": "rightUpperArm", "rightHand": "rightLowerArm",
}  # fmt: skip
PARENTS: Final = tuple(JOINTS.index(PARENT_NAMES[j]) if j in PARENT_NAMES else -1 for j in JOINTS)
"""Index of each joint's parent in ``JOINTS`` (-1: the root)."""
LEG_JOINTS: Final = {"left": (5, 6, 7, 8), "right": (9, 10, 11, 12)}
"""(upper leg, lower leg, foot, toes) joint indices of each leg."""
ARM_JOINTS: Final = {"left": (13, 14, 15), "right": (16, 17, 18)}
"""(upper arm, lower arm, hand) joint indices of each arm."""
RIGID_JOINTS: Final = ("leftToes", "rightToes", "leftHand", "rightHand")
"""Joints that never turn in their parent (the toes follow the foot, the hand the forearm): no glTF channel."""
_RIGID: Final = tuple(JOINTS.index(name) for name in RIGID_JOINTS)
_SHARED: Final = {JOINTS.index("neck"): JOINTS.index("spine"), JOINTS.index("head"): JOINTS.index("hips")}
"""Joints turned as another joint is (the neck as the spine, the head as the hips): one world rotation copied."""
END_SITES: Final = {"head": "headTop", "leftToes": "leftToeTip", "rightToes": "rightToeTip",
                    "leftHand": "leftFingerTip", "rightHand": "rightFingerTip"}  # fmt: skip
"""The leaves and the end points they reach to (BVH's ``End Site``)."""

LEG_FRACTION: Final = 0.530 - 0.039
"""Hip joint to ankle as a fraction of body height (Winter, after Drillis and Contini)."""
PROPORTIONS: Final = {
    "spine_height": 0.600,  # lumbar joint, above the hip joint's 0.530 (between it and the chest)
    "chest_height": 0.720,  # nipple level
    "neck_height": 0.818,  # shoulder level: the neck's base
    "head_height": 0.870,  # chin level: the skull's base
    "shoulder_width": 0.259,
    "upper_arm": 0.186,
    "forearm": 0.146,
    "hand": 0.108,
    "foot_length": 0.152,
}
"""Body-height fractions of the upper body and the foot (module docstring)."""
BALL_FRACTION: Final = 0.55
"""Ankle to the ball of the foot (the toes joint), as a fraction of the foot length."""
TOE_FRACTION: Final = 0.75
"""Ankle to the toe tip, as a fraction of the foot length (the heel is behind the ankle)."""

SWING_SPAN: Final = 0.5
"""Feet this many leg lengths apart along the path give ``tanh(1)`` of the full swing."""
ARM_SWING_DEG: Final = 18.0
ARM_HANG_DEG: Final = 86.0
ELBOW_FLEX_DEG: Final = 15.0
CHEST_TWIST_DEG: Final = 7.0

_D = math.pi / 180.0


@dataclass(frozen=True)
class Figure:
    """The proportions the skeleton is built with.

    Attributes:
        legs: the motion model's leg model (leg length, hip width, thigh share).
        ankle_height_m: the ankle above the sole, metres (0: the foot target is on the sole).

    Raises:
        ValueError: a negative or non-finite ankle height.
    """

    legs: LegModel
    ankle_height_m: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.ankle_height_m) and self.ankle_height_m >= 0):
            raise ValueError(f"Figure.ankle_height_m must be >= 0, not {self.ankle_height_m!r}")

    @property
    def height_m(self) -> float:
        """Body height, metres: the leg over ``LEG_FRACTION``."""
        return self.legs.leg_length_m / LEG_FRACTION

    def segment(self, joint: str) -> float:
        """Length of the bone from ``joint`` to its child (or end site), metres."""
        return float(np.linalg.norm(_child_offset(self, joint)))

    def to_json(self) -> dict[str, float]:
        """The proportions an export records (docs/character.md)."""
        return {**self.legs.to_json(), "ankle_height_m": self.ankle_height_m, "height_m": self.height_m}


def figure_for(params: KeyframeParams) -> Figure:
    """The figure of a take's motion parameters (its legs, and its ankle height once the model has one)."""
    ankle = getattr(params, "ankle_height_m", 0.0)  # the motion model of issue 22 adds it
    return Figure(params.legs, float(ankle))


def rest_offsets(figure: Figure) -> np.ndarray:
    """Each joint's rest position in its parent's frame (the root's: world), shape (J, 3)."""
    world = rest_positions(figure)
    out = world.copy()
    for j, parent in enumerate(PARENTS):
        if parent >= 0:
            out[j] = world[j] - world[parent]
    return out


def rest_positions(figure: Figure) -> np.ndarray:
    """Each joint's world position in the rest pose (a T-pose standing at the origin), shape (J, 3)."""
    h, p, legs = figure.height_m, PROPORTIONS, figure.legs
    hip_z = figure.ankle_height_m + legs.leg_length_m
    half_hip, half_shoulder = legs.hip_width_m / 2, p["shoulder_width"] * h / 2
    foot = p["foot_length"] * h
    above = {name: hip_z + (p[f"{name}_height"] - 0.530) * h for name in ("spine", "chest", "neck", "head")}
    pos: dict[str, tuple[float, float, float]] = {"hips": (0.0, 0.0, hip_z)}
    pos |= {name: (0.0, 0.0, z) for name, z in above.items()}
    for side, sign in (("left", -1.0), ("right", 1.0)):
        x = sign * half_hip
        ankle = figure.ankle_height_m
        pos[f"{side}UpperLeg"] = (x, 0.0, hip_z)
        pos[f"{side}LowerLeg"] = (x, 0.0, hip_z - legs.thigh_m)
        pos[f"{side}Foot"] = (x, 0.0, ankle)
        pos[f"{side}Toes"] = (x, BALL_FRACTION * foot, 0.0)
        shoulder = sign * half_shoulder
        arm_z = above["neck"]
        pos[f"{side}UpperArm"] = (shoulder, 0.0, arm_z)
        pos[f"{side}LowerArm"] = (shoulder + sign * p["upper_arm"] * h, 0.0, arm_z)
        pos[f"{side}Hand"] = (shoulder + sign * (p["upper_arm"] + p["forearm"]) * h, 0.0, arm_z)
    return np.array([pos[j] for j in JOINTS])


def end_site_offsets(figure: Figure) -> dict[str, np.ndarray]:
    """Leaf joint -> the offset of its end point from it in the rest pose (BVH's ``End Site``)."""
    h, p = figure.height_m, PROPORTIONS
    toe = (TOE_FRACTION - BALL_FRACTION) * p["foot_length"] * h
    return {"head": np.array([0.0, 0.0, (1.0 - p["head_height"]) * h]),
            "leftToes": np.array([0.0, toe, 0.0]), "rightToes": np.array([0.0, toe, 0.0]),
            "leftHand": np.array([-p["hand"] * h, 0.0, 0.0]),
            "rightHand": np.array([p["hand"] * h, 0.0, 0.0])}  # fmt: skip


def _child_offset(figure: Figure, joint: str) -> np.ndarray:
    j = JOINTS.index(joint)
    children = [k for k, parent in enumerate(PARENTS) if parent == j]
    if not children:
        return end_site_offsets(figure)[joint]
    return rest_positions(figure)[children[0]] - rest_positions(figure)[j]


@dataclass(frozen=True)
class HumanoidPose:
    """The humanoid at N frames.

    Attributes:
        times: (N,) seconds.
        rotation: (N, J, 3, 3) world rotation of each joint away from its rest frame.
        position: (N, J, 3) world position of each joint.
        local_rotation: (N, J, 3, 3) each joint's rotation in its parent's frame.
        legs: the leg IK it was posed with (``rig.Pose``: reach and shortfall per foot).
    """

    times: np.ndarray
    rotation: np.ndarray
    position: np.ndarray
    local_rotation: np.ndarray
    legs: rig.Pose


def frame_times(anim: Animation, fps: float | None = None) -> np.ndarray:
    """One time per frame at ``fps`` (default the animation's) from the take's t = 0 to its last key.

    Frame ``k`` is ``t = k / fps``, the same frame numbering as the add-on's import
    (start frame + t x fps) and the glTF's time line; before the first key the figure
    holds the first pose.  Every frame, idle time included (a BVH shortens idle spans:
    ``bvh.frame_timeline``).

    Raises:
        ValueError: the animation has no keys.
        ParameterError: more than ``timeline.MAX_FRAMES`` frames.
    """
    if not any(t.keys for t in anim.tracks.values()):
        raise ValueError("the animation has no keys to pose the figure on")
    rate = float(anim.params.fps if fps is None else fps)
    start = min(0.0, anim.start_s)
    return start + timeline.frame_times(anim.end_s - start, rate, what="the figure's animation")


def rot_x(angle_rad: np.ndarray) -> np.ndarray:
    """Rotations by ``angle_rad`` about +X, shape (..., 3, 3)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    m = np.zeros((*np.shape(angle_rad), 3, 3))
    m[..., 0, 0], m[..., 1, 1], m[..., 1, 2], m[..., 2, 1], m[..., 2, 2] = 1.0, c, -s, s, c
    return m


def rot_y(angle_rad: np.ndarray) -> np.ndarray:
    """Rotations by ``angle_rad`` about +Y, shape (..., 3, 3)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    m = np.zeros((*np.shape(angle_rad), 3, 3))
    m[..., 0, 0], m[..., 0, 2], m[..., 1, 1], m[..., 2, 0], m[..., 2, 2] = c, s, 1.0, -s, c
    return m


def _x_then_y(angle_rad: np.ndarray, about_y: np.ndarray) -> np.ndarray:
    """``rot_x(angle_rad) @ about_y`` (N, 3, 3) for one turn about +Y ``about_y`` (``rot_y``'s matrix).

    Written out: each entry of the product is one product of theirs (the other terms are
    exact zeros), so the same floats as the matrix product, its zeros +0 as it gives them.
    """
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    cy, sy, minus_sy = about_y[0, 0], about_y[0, 2], about_y[2, 0]
    m = np.empty((len(c), 3, 3))
    m[:, 0, 0], m[:, 0, 1], m[:, 0, 2] = cy, 0.0, sy
    m[:, 1, 0], m[:, 1, 1], m[:, 1, 2] = -s * minus_sy, c, -s * cy
    m[:, 2, 0], m[:, 2, 1], m[:, 2, 2] = c * minus_sy, s, c * cy
    m += 0.0  # -0 -> +0
    return m


def swing_phase(targets: rig.Targets, legs: LegModel) -> np.ndarray:
    """``s`` of the module docstring: -1..1, positive while the left foot is ahead of the right."""
    forward = rig.toe_direction(targets.pelvis_heading_deg)
    ahead = np.sum((targets.feet["left"] - targets.feet["right"]) * forward, axis=-1)
    return np.tanh(ahead / (SWING_SPAN * legs.leg_length_m))


def pose_targets(targets: rig.Targets, figure: Figure) -> HumanoidPose:
    """Pose the humanoid on sampled targets: the legs by ``rig.pose_targets``, the upper body from them."""
    legs = rig.pose_targets(targets, figure.legs)
    n = len(targets.times)
    offsets = rest_offsets(figure)
    # Joint-major (J, N, ...) as ``rig.pose_targets``: contiguous operands; the pose holds (N, J, ...) views.
    rot = np.empty((len(JOINTS), n, 3, 3))
    pos = np.empty((len(JOINTS), n, 3))
    leg_rot, leg_pos = np.moveaxis(legs.rotation, 1, 0), np.moveaxis(legs.position, 1, 0)  # rig's own blocks
    hips = leg_rot[0]  # the pelvis's heading
    rot[0], pos[0] = hips, targets.pelvis
    s = swing_phase(targets, figure.legs)
    twist = rig.rot_z(CHEST_TWIST_DEG * s)
    half_twist = rig.rot_z(0.5 * CHEST_TWIST_DEG * s)
    spine, chest = JOINTS.index("spine"), JOINTS.index("chest")
    np.matmul(hips, half_twist, out=rot[spine])
    np.matmul(hips, twist, out=rot[chest])
    for j, like in _SHARED.items():
        rot[j] = rot[like]
    for side, (upper, lower, foot, toes) in LEG_JOINTS.items():
        thigh, shin, ankle = rig.LEG_JOINTS[side]
        rot[upper], rot[lower], rot[foot], rot[toes] = leg_rot[thigh], leg_rot[shin], leg_rot[ankle], leg_rot[ankle]
    for side, sign in (("left", -1.0), ("right", 1.0)):
        upper, lower, hand = ARM_JOINTS[side]
        swing, elbow, hang_rad = _arm_angles(s, sign)
        hang = rot_y(np.array(hang_rad))
        np.matmul(rot[chest], _x_then_y(swing, hang), out=rot[upper])
        np.matmul(rot[chest], _x_then_y(swing + elbow, hang), out=rot[lower])
        rot[hand] = rot[lower]
    # Positions down the tree from the rotations (each child at its parent's rotation of its rest offset).
    for j, parent in enumerate(PARENTS):
        if parent >= 0:
            np.add(pos[parent], rig.times_constant(rot[parent], offsets[j]), out=pos[j])
    for side, (upper, lower, foot, _toes) in LEG_JOINTS.items():  # the IK's very joints, not re-derived
        thigh, shin, ankle = rig.LEG_JOINTS[side]
        pos[upper], pos[lower], pos[foot] = leg_pos[thigh], leg_pos[shin], leg_pos[ankle]
    local = rig.local_rotations(rot, PARENTS, _RIGID, _SHARED)
    return HumanoidPose(targets.times, np.moveaxis(rot, 0, 1), np.moveaxis(pos, 0, 1), np.moveaxis(local, 0, 1),
                        legs)  # fmt: skip


def _arm_angles(s: np.ndarray, sign: float) -> tuple[np.ndarray, np.ndarray, float]:
    """An arm's swing about +X and its elbow's flex (radians, per frame), and its hang about +Y, at swing phase ``s``.

    ``sign``: -1 the left arm, +1 the right.  The upper arm's world rotation is the chest's
    times ``rot_x(swing) @ rot_y(hang)``, the forearm's the chest's times ``rot_x(swing + elbow) @ rot_y(hang)``.
    """
    swing = sign * ARM_SWING_DEG * s * _D  # the right arm forward while the left foot is ahead
    elbow = ELBOW_FLEX_DEG * _D + 0.5 * np.maximum(swing, 0.0)
    return swing, elbow, sign * ARM_HANG_DEG * _D  # the hang: the arm from the T-pose down beside the body


def _about(axis: int, angle_rad: Any) -> np.ndarray:
    """Unit quaternions as rows (4, N) (x, y, z, w) of turns by ``angle_rad`` (N,) about world axis ``axis``."""
    half = np.asarray(angle_rad, dtype=float) / 2
    q = np.zeros((4, *half.shape))
    q[axis], q[3] = np.sin(half), np.cos(half)
    return q


def quaternion_product(a: np.ndarray, b: np.ndarray, conjugate_a: bool = False) -> np.ndarray:
    """Hamilton products ``a b`` of quaternions as rows (4, ...) (x, y, z, w): the rotation ``R_a @ R_b``.

    ``conjugate_a``: ``a^* b`` (``R_a^T @ R_b`` of unit quaternions: a joint's rotation in its parent's).
    """
    ax, ay, az, aw = a
    if conjugate_a:
        ax, ay, az = -ax, -ay, -az
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])  # fmt: skip


def local_quaternions(targets: rig.Targets, figure: Figure, joints: Sequence[int]
                      ) -> tuple[np.ndarray, dict[str, tuple[np.ndarray, rig.LegSolution]]]:  # fmt: skip
    """``joints``' rotations in their parents' frames (``pose_targets``' ``local_rotation``) as quaternions.

    Returns (joints, 4, N) unit quaternions as rows (x, y, z, w), each ``q`` or ``-q`` of
    the matrix's (a sign per frame, not chosen), and the legs' IK (``rig.solve_legs``: foot ->
    hip joint and ``LegSolution``, its reach and shortfall).
    Made from the same angles as ``pose_targets`` (each turn about one axis a quaternion of
    its angle, the IK's thigh and shin from their matrices, ``rig.quaternions``), without
    its matrices and positions: the glTF bake's per-frame cost (tests/test_skeleton.py pins the two equal).
    """
    legs = rig.solve_legs(targets, figure.legs)
    hips = _about(2, np.radians(targets.pelvis_heading_deg))  # ``rig.rot_z``'s turn
    s = swing_phase(targets, figure.legs)
    half_twist = _about(2, np.radians(0.5 * CHEST_TWIST_DEG * s))  # the spine in the hips, the chest in the spine
    local: dict[int, np.ndarray] = {0: hips, JOINTS.index("spine"): half_twist, JOINTS.index("chest"): half_twist}
    back = half_twist * np.array([-1.0, -1.0, -1.0, 1.0])[:, None]  # the neck in the chest, the head in the neck
    local[JOINTS.index("neck")] = local[JOINTS.index("head")] = back
    for side, (upper, lower, foot, _toes) in LEG_JOINTS.items():
        if not {upper, lower, foot} & set(joints):
            continue
        leg = legs[side][1]
        q_thigh, q_shin = rig.quaternions(leg.thigh, rows_out=True), rig.quaternions(leg.shin, rows_out=True)
        q_ankle = quaternion_product(_about(2, np.radians(targets.foot_heading_deg[side])),
                                     _about(0, np.radians(targets.pitch(side))))  # ``rig.heading_then_pitch``
        local[upper] = quaternion_product(hips, q_thigh, conjugate_a=True)
        local[lower] = quaternion_product(q_thigh, q_shin, conjugate_a=True)
        local[foot] = quaternion_product(q_shin, q_ankle, conjugate_a=True)
    for side, sign in (("left", -1.0), ("right", 1.0)):
        upper, lower, _hand = ARM_JOINTS[side]
        swing, elbow, hang_rad = _arm_angles(s, sign)
        hang = _about(1, np.array([hang_rad]))  # one turn for every frame (broadcast)
        local[upper] = quaternion_product(_about(0, swing), hang)  # rot_x(swing) @ rot_y(hang)
        # The forearm in the upper arm, rot_y(hang)^T rot_x(elbow) rot_y(hang) (the swing cancels):
        # exactly still while the elbow holds (the arm swung back), so a still span keys its ends.
        local[lower] = quaternion_product(quaternion_product(hang, _about(0, elbow), conjugate_a=True), hang)
    out = np.empty((len(joints), 4, len(targets.times)))
    for k, j in enumerate(joints):
        out[k] = local[j] if j not in _RIGID else np.array([0.0, 0.0, 0.0, 1.0])[:, None]
    return out, legs


# Half the thickness of each bone's box, metres (a mannequin's limbs and trunk, not a body scan).
_BOX_HALF: Final = {"hips": (0.16, 0.10), "spine": (0.14, 0.09), "chest": (0.17, 0.11), "neck": (0.05, 0.05),
                    "head": (0.09, 0.10), "UpperLeg": (0.065, 0.065), "LowerLeg": (0.05, 0.05),
                    "UpperArm": (0.045, 0.045), "LowerArm": (0.038, 0.038), "Hand": (0.04, 0.015)}  # fmt: skip
HEEL_FRACTION: Final = 0.25
"""The heel behind the ankle, as a fraction of the foot length."""


def figure_boxes(figure: Figure) -> list[rig.Box]:
    """The humanoid's mesh as boxes, one per bone, in rest-pose world coordinates (``rig.box_mesh`` makes it).

    Each box runs from its joint to its child (or end site) and is bound rigidly to the
    joint; the feet are soles from the heel to the ball at the floor (the toes' boxes on
    to the toe tips), as tall as the ankle, so a foot flat on its footprint stands on the
    floor.  Parts: ``body``, and ``left``/``right`` for each side's limbs (``rig.PART_COLOURS``).
    """
    rest = rest_positions(figure)
    ends = end_site_offsets(figure)
    foot = PROPORTIONS["foot_length"] * figure.height_m
    sole = max(figure.ankle_height_m, 0.06)  # a shoe's height where the ankle is on the floor (today's model)
    boxes: list[rig.Box] = []
    for j, name in enumerate(JOINTS):
        side = "left" if name.startswith("left") else "right" if name.startswith("right") else "body"
        part = name[len(side):] if side != "body" else name
        start = rest[j]
        children = [k for k, parent in enumerate(PARENTS) if parent == j and not JOINTS[k].endswith("UpperLeg")
                    and not JOINTS[k].endswith("UpperArm")]  # fmt: skip
        end = rest[children[0]] if children else start + ends[name] if name in ends else start
        if part == "Foot":
            x = start[0]
            boxes.append(rig.Box(j, (x - 0.045, -HEEL_FRACTION * foot, 0.0), (x + 0.045, BALL_FRACTION * foot, sole),
                                 side))  # fmt: skip
            continue
        if part == "Toes":
            x = start[0]
            boxes.append(rig.Box(j, (x - 0.045, start[1], 0.0), (x + 0.045, end[1], 0.035), side))
            continue
        if name == "hips":
            end = rest[JOINTS.index("spine")]
            start = np.array([0.0, 0.0, rest[JOINTS.index("leftUpperLeg")][2] - 0.06])
        a, b = _BOX_HALF[part]
        lo, hi = np.minimum(start, end), np.maximum(start, end)
        along = int(np.argmax(hi - lo))  # the bone's axis in the T-pose
        across = [k for k in range(3) if k != along]
        half = np.zeros(3)
        half[across[0]], half[across[1]] = a, b  # legs and trunk: (x, y); arms: (y, z)
        boxes.append(rig.Box(j, tuple(lo - half), tuple(hi + half), side))  # type: ignore[arg-type]
    return boxes


def skinned_vertices(pose: HumanoidPose, mesh: rig.Mesh, figure: Figure, frame: int = 0) -> np.ndarray:
    """The mesh's vertices at one frame (rigid skinning: each vertex follows its joint from the rest pose)."""
    rest = rest_positions(figure)[mesh.joints]
    r = pose.rotation[frame][mesh.joints]
    return np.einsum("vij,vj->vi", r, mesh.positions - rest) + pose.position[frame][mesh.joints]


def pose_frames(anim: Animation, times: Any, figure: Figure) -> HumanoidPose:
    """Pose the humanoid at ``times`` on the animation's pelvis and foot targets."""
    return pose_targets(rig.sample_targets(anim, times), figure)
