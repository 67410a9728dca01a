"""The humanoid skeleton (penwalk.export.skeleton): names, proportions, legs on the IK, secondary motion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from penwalk.export import rig
from penwalk.export import skeleton as sk
from penwalk.motion import gait
from penwalk.motion.keyframes import KeyframeParams, synthesize
from penwalk.motion.legs import LegModel

# VRM 1.0 humanoid.md, "List of Humanoid Bones": the required ones (written out by hand from the spec).
VRM_REQUIRED = {"hips", "spine", "head", "leftUpperLeg", "leftLowerLeg", "leftFoot", "rightUpperLeg",
                "rightLowerLeg", "rightFoot", "leftUpperArm", "leftLowerArm", "leftHand", "rightUpperArm",
                "rightLowerArm", "rightHand"}  # fmt: skip


def walk(n: int = 10, step: float = 0.35, heading: float = 0.0) -> list[dict]:
    out = []
    for i in range(n):
        foot = "left" if i % 2 == 0 else "right"
        side = -0.1 if foot == "left" else 0.1
        h = math.radians(heading)
        along = step * i
        out.append({"foot": foot, "start": 0.2 + 0.5 * i, "end": 0.82 + 0.5 * i,
                    "x": side * math.cos(h) - along * math.sin(h), "y": side * math.sin(h) + along * math.cos(h),
                    "heading_deg": heading})  # fmt: skip
    return out


def test_joint_names_are_vrm_humanoid_bones_parents_first():
    assert VRM_REQUIRED <= set(sk.JOINTS)
    assert set(sk.JOINTS) - VRM_REQUIRED == {"chest", "neck", "leftToes", "rightToes"}  # VRM's optional ones
    assert sk.PARENTS[0] == -1 and all(0 <= p < j for j, p in enumerate(sk.PARENTS) if j)
    assert sk.PARENT_NAMES["leftUpperArm"] == "chest" and sk.PARENT_NAMES["leftToes"] == "leftFoot"


def test_rest_pose_has_the_figures_legs_and_winters_proportions():
    # By hand: a 0.9 m leg is 0.491 of a 1.833 m body (Winter: hip joint 0.530 H, ankle 0.039 H).
    figure = sk.Figure(LegModel(leg_length_m=0.9, hip_width_m=0.2))
    assert figure.height_m == pytest.approx(0.9 / 0.491, rel=1e-12)
    rest = sk.rest_positions(figure)
    at = {name: rest[i] for i, name in enumerate(sk.JOINTS)}
    assert at["hips"] == pytest.approx([0, 0, 0.9])
    assert at["leftUpperLeg"] == pytest.approx([-0.1, 0, 0.9]) and at["rightUpperLeg"] == pytest.approx([0.1, 0, 0.9])
    assert at["leftLowerLeg"] == pytest.approx([-0.1, 0, 0.45]) and at["leftFoot"] == pytest.approx([-0.1, 0, 0])
    assert at["leftUpperArm"][2] == pytest.approx(0.9 + (0.818 - 0.530) * 1.833, abs=1e-3)  # shoulder height
    assert at["rightUpperArm"][0] - at["leftUpperArm"][0] == pytest.approx(0.259 * 1.833, abs=1e-3)
    assert figure.segment("leftUpperArm") == pytest.approx(0.186 * 1.833, abs=1e-3)
    assert figure.segment("leftLowerArm") == pytest.approx(0.146 * 1.833, abs=1e-3)
    assert at["leftHand"][0] < at["leftLowerArm"][0] < at["leftUpperArm"][0] < 0  # T-pose, left arm along -X
    tall = sk.Figure(LegModel(leg_length_m=1.0, hip_width_m=0.3), ankle_height_m=0.08)
    rest = sk.rest_positions(tall)
    assert rest[0] == pytest.approx([0, 0, 1.08])
    assert rest[sk.JOINTS.index("rightFoot")] == pytest.approx([0.15, 0, 0.08])
    assert rest[sk.JOINTS.index("rightToes")][2] == 0.0  # the ball of the foot on the floor
    with pytest.raises(ValueError, match="ankle_height_m"):
        sk.Figure(LegModel(), ankle_height_m=-0.01)


def test_figure_for_takes_the_motion_parameters_legs():
    figure = sk.figure_for(KeyframeParams(leg_length_m=0.8, hip_width_m=0.25))
    assert figure.legs == LegModel(leg_length_m=0.8, hip_width_m=0.25)
    assert figure.ankle_height_m == pytest.approx(0.8 * 0.039 / 0.491)  # the motion's rolling feet (Winter)
    assert sk.figure_for(KeyframeParams(foot_mode="flat")).ankle_height_m == 0.0  # the paper's: on the floor
    assert figure.to_json()["leg_length_m"] == 0.8


def test_an_arms_swing_then_hang_is_the_product_of_the_two_turns():
    angles = np.array([0.0, -0.0, 0.3, -1.2, math.pi / 2])
    for sign in (-1.0, 1.0):
        hang = sk.rot_y(np.array(sign * sk.ARM_HANG_DEG * math.pi / 180))
        m = sk._x_then_y(angles, hang)
        assert np.allclose(m, sk.rot_x(angles) @ hang, rtol=0, atol=1e-15)
        assert not np.signbit(m[m == 0]).any()  # zeros +0, as a matrix product gives them


def test_legs_are_the_rigs_ik_and_the_feet_stand_on_their_targets():
    anim = synthesize(walk(), KeyframeParams(fps=30))
    figure = sk.figure_for(anim.params)
    times = sk.frame_times(anim)
    pose = sk.pose_frames(anim, times, figure)
    legs = rig.pose_animation(anim, times, figure.legs)
    for side, (upper, lower, foot, _toes) in sk.LEG_JOINTS.items():
        thigh, shin, ankle = rig.LEG_JOINTS[side]
        np.testing.assert_allclose(pose.position[:, upper], legs.position[:, thigh], atol=1e-12)
        np.testing.assert_allclose(pose.position[:, lower], legs.position[:, shin], atol=1e-12)
        np.testing.assert_allclose(pose.rotation[:, lower], legs.rotation[:, shin], atol=1e-12)
        ok = legs.reached[side]
        assert ok.all()
        np.testing.assert_allclose(pose.position[ok, foot], legs.targets.feet[side][ok], atol=1e-9)


def test_bones_keep_their_lengths_and_rotations_stay_rotations():
    anim = synthesize(walk(heading=30.0), KeyframeParams(fps=30))
    figure = sk.figure_for(anim.params)
    pose = sk.pose_frames(anim, sk.frame_times(anim), figure)
    rest = sk.rest_positions(figure)
    for j, parent in enumerate(sk.PARENTS):
        if parent >= 0:
            lengths = np.linalg.norm(pose.position[:, j] - pose.position[:, parent], axis=-1)
            np.testing.assert_allclose(lengths, np.linalg.norm(rest[j] - rest[parent]), atol=1e-9)
    r = pose.local_rotation
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-9)


def test_arms_counter_swing_the_chest_counter_rotates_and_the_head_is_steady():
    anim = synthesize(walk(heading=30.0), KeyframeParams(fps=30))
    figure = sk.figure_for(anim.params)
    pose = sk.pose_frames(anim, sk.frame_times(anim), figure)
    t = pose.legs.targets
    forward = rig.toe_direction(t.pelvis_heading_deg)
    lateral = np.cross(forward, [0.0, 0.0, 1.0])  # the pelvis's right
    J = sk.JOINTS.index

    def ahead(j: int) -> np.ndarray:
        return np.sum((pose.position[:, j] - pose.position[:, 0]) * forward, axis=-1)

    feet = ahead(J("leftFoot")) - ahead(J("rightFoot"))
    hands = ahead(J("leftHand")) - ahead(J("rightHand"))
    moving = np.abs(feet) > 0.1
    assert moving.sum() > 30
    assert np.corrcoef(feet, hands)[0, 1] < -0.9  # each arm swings with the opposite leg
    assert np.ptp(hands) > 0.3
    # The chest turns against the pelvis: the right shoulder forward while the left foot is ahead.
    shoulders = pose.position[:, J("rightUpperArm")] - pose.position[:, J("leftUpperArm")]
    turned = np.degrees(np.arcsin(np.sum(shoulders * forward, axis=-1) / np.linalg.norm(shoulders, axis=-1)))
    assert np.all(np.sign(turned[moving]) == np.sign(feet[moving]))
    # (3 degrees: the ankles split less than the footprints, the trailing one pushing off on its toe tip.)
    assert 3.0 < np.max(np.abs(turned)) <= sk.CHEST_TWIST_DEG + 1e-9
    # The head keeps the pelvis's heading: level, facing forward.
    head = pose.rotation[:, J("head")]
    np.testing.assert_allclose(head @ [0.0, 1.0, 0.0], forward, atol=1e-12)
    np.testing.assert_allclose(head @ [0.0, 0.0, 1.0], np.broadcast_to([0.0, 0.0, 1.0], forward.shape), atol=1e-12)
    # The hands hang beside the body, not in front of the hips' line.
    side = np.sum((pose.position[:, J("rightHand")] - pose.position[:, 0]) * lateral, axis=-1)
    assert np.all((0.2 < side) & (side < 0.35))


def test_standing_still_the_arms_hang_and_nothing_twists():
    anim = synthesize([{"foot": "left", "start": 0.0, "end": 2.0, "x": -0.1, "y": 0.0, "heading_deg": 0.0},
                       {"foot": "right", "start": 0.0, "end": 2.0, "x": 0.1, "y": 0.0, "heading_deg": 0.0}])
    pose = sk.pose_frames(anim, sk.frame_times(anim), sk.figure_for(anim.params))
    for name in ("spine", "chest", "neck", "head"):
        np.testing.assert_allclose(pose.local_rotation[:, sk.JOINTS.index(name)],
                                   np.broadcast_to(np.eye(3), (len(pose.times), 3, 3)), atol=1e-12)  # fmt: skip
    hand = pose.position[:, sk.JOINTS.index("leftHand")] - pose.position[:, sk.JOINTS.index("leftUpperArm")]
    assert np.all(hand[:, 2] < -0.55)  # hanging down


def test_posed_in_pieces_or_at_once_the_same():
    anim = synthesize(walk(), KeyframeParams(fps=30))
    figure = sk.figure_for(anim.params)
    times = sk.frame_times(anim)
    whole = sk.pose_frames(anim, times, figure)
    for part in (slice(0, 7), slice(7, 50), slice(50, None)):
        piece = sk.pose_frames(anim, times[part], figure)
        np.testing.assert_allclose(piece.position, whole.position[part], atol=1e-12)
        np.testing.assert_allclose(piece.local_rotation, whole.local_rotation[part], atol=1e-12)


def test_frame_times_one_per_frame_from_zero():
    anim = synthesize(walk(4), KeyframeParams(fps=24))
    times = sk.frame_times(anim)
    assert times[0] == 0.0 and len(times) == math.floor(anim.end_s * 24 + 1e-9) + 1
    np.testing.assert_allclose(np.diff(times), 1 / 24, atol=1e-12)
    assert len(sk.frame_times(anim, fps=60)) == math.floor(anim.end_s * 60 + 1e-9) + 1


def test_the_figures_boxes_follow_their_bones_and_the_soles_stand_on_the_floor():
    anim = synthesize(walk(heading=20.0), KeyframeParams(fps=30))
    figure = sk.figure_for(anim.params)
    boxes = sk.figure_boxes(figure)
    assert [sk.JOINTS[b.joint] for b in boxes] == list(sk.JOINTS)  # one box per bone
    assert {b.part for b in boxes} == {"body", "left", "right"}
    mesh = rig.box_mesh(boxes)
    times = sk.frame_times(anim)
    pose = sk.pose_frames(anim, times, figure)
    for step in walk(heading=20.0):  # the middle of foot flat (the heel rises from 0.4 of the contact)
        frame = int(round(0.5 * sum(gait.foot_flat(step["start"], step["end"], step["end"] - step["start"])) * 30))
        v = sk.skinned_vertices(pose, mesh, figure, frame)
        foot = mesh.joints == sk.JOINTS.index(f"{step['foot']}Foot")
        assert float(v[foot, 2].min()) == pytest.approx(0.0, abs=1e-9)  # the sole on the floor, flat
        centre = v[foot, :2].mean(axis=0)
        h = math.radians(step["heading_deg"])
        foot_m = sk.PROPORTIONS["foot_length"] * figure.height_m
        ankle_to_centre = 0.5 * (sk.BALL_FRACTION - sk.HEEL_FRACTION) * foot_m
        want = (step["x"] - ankle_to_centre * math.sin(h), step["y"] + ankle_to_centre * math.cos(h))
        assert math.dist(centre, want) < 1e-6
    # Rigid: every box keeps its size at every frame.
    for frame in (0, len(times) // 2, len(times) - 1):
        v = sk.skinned_vertices(pose, mesh, figure, frame)
        for j in range(len(sk.JOINTS)):
            k = mesh.joints == j
            np.testing.assert_allclose(np.linalg.norm(v[k] - v[k][0], axis=1),
                                       np.linalg.norm(mesh.positions[k] - mesh.positions[k][0], axis=1), atol=1e-9)


@pytest.mark.parametrize("heading", [0.0, 170.0])
def test_local_quaternions_are_the_poses_local_rotations(heading):
    # The glTF bake's quaternions, made from the pose's angles, against the matrices' (each q or -q).
    anim = synthesize(walk(heading=heading), KeyframeParams(fps=30))
    figure = sk.Figure(anim.params.legs, 0.08)
    targets = rig.sample_targets(anim, sk.frame_times(anim))
    assert any(p.any() for p in targets.foot_pitch_deg.values())  # rolling feet: the ankles' pitch counts
    joints = list(range(len(sk.JOINTS)))
    q, legs = sk.local_quaternions(targets, figure, joints)
    pose = sk.pose_targets(targets, figure)
    expected = rig.quaternions(np.moveaxis(pose.local_rotation, 1, 0))  # (joints, frames, 4)
    got = np.swapaxes(q, 1, 2)
    got = got * np.where(np.sum(got * expected, axis=-1) < 0, -1.0, 1.0)[..., None]
    np.testing.assert_allclose(got, expected, atol=1e-12)
    for side, (_hip, leg) in legs.items():
        np.testing.assert_allclose(leg.shortfall, pose.legs.shortfall[side], atol=1e-12)
