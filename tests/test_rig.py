"""The skinned figure: analytic two-bone IK by hand, and the baked glTF humanoid read back independently.

The glTF checks recompute the skeleton's forward kinematics from what pygltflib reads
(node hierarchy, rest translations, the baked LINEAR rotation samplers) with this file's
own quaternion maths, and compare each leg's end with the foot target node's curve
(sampled as glTF 2.0 appendix C says, by test_gltf.sample).  The glTF's figure is the
humanoid of penwalk.export.skeleton (VRM 1.0 bone names), its legs rig.py's IK.
"""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from penwalk.cli.main import main
from penwalk.export import rig
from penwalk.export import skeleton as sk
from penwalk.export.gltf import build_gltf, heading_quaternion, world_to_gltf, write_gltf
from penwalk.export.rig import LegModel, bake_times, continuous_flips, pose_animation, quaternions
from penwalk.motion.ik import rot_z, solve_leg
from penwalk.motion.keyframes import KeyframeParams, evaluate, synthesize
from penwalk.take.footprints import Footprint, Take, save_take

sys.path.insert(0, str(Path(__file__).parent))
from test_gltf import read_gltf, sample, validate  # noqa: E402


def quat_matrix(q):
    """The rotation matrix of a unit quaternion (x, y, z, w) (the textbook formula)."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rot_x(deg):
    a = math.radians(deg)
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


# -- IK by hand ---------------------------------------------------------------------------


def test_straight_leg_hangs_with_identity_rotations():
    s = solve_leg([[0.1, 0.2, 0.9]], [[0.1, 0.2, 0.0]], [[0.0, 1.0, 0.0]], 0.45, 0.45)
    assert s.knee[0] == pytest.approx([0.1, 0.2, 0.45])
    assert s.ankle[0] == pytest.approx([0.1, 0.2, 0.0])
    assert s.thigh[0] == pytest.approx(np.eye(3)) and s.shin[0] == pytest.approx(np.eye(3))
    assert bool(s.reached[0]) and s.shortfall[0] == pytest.approx(0.0)


def test_right_angled_knee_by_the_law_of_cosines():
    """Thigh 0.4, shin 0.3, target 0.5 away: a 3-4-5 triangle, the knee at 90 degrees."""
    hip, target = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.5])
    s = solve_leg([hip], [target], [[0.0, 1.0, 0.0]], 0.4, 0.3)
    # At the hip: cos = 0.4 / 0.5, sin = 0.3 / 0.5; the knee forward (+Y, toward the toes).
    assert s.knee[0] == pytest.approx([0.0, 0.4 * 0.6, 1.0 - 0.4 * 0.8])
    assert s.ankle[0] == pytest.approx(target)
    thigh_angle = math.degrees(math.atan2(0.6, 0.8))  # thigh lifted forward about +X
    assert s.thigh[0] == pytest.approx(rot_x(thigh_angle))
    knee_local = s.thigh[0].T @ s.shin[0]
    assert knee_local == pytest.approx(rot_x(-90.0))  # a pure hinge about X by -(180 - 90)


@pytest.mark.parametrize(("heading", "toes"), [(0.0, (0, 1)), (90.0, (-1, 0)), (-90.0, (1, 0)), (180.0, (0, -1))])
def test_the_knee_bends_toward_the_toes(heading, toes):
    legs = LegModel()
    hip = np.array([[0.3, -0.2, 0.85]])
    target = np.array([[0.3, -0.2, 0.0]])
    pole = np.array([[-math.sin(math.radians(heading)), math.cos(math.radians(heading)), 0.0]])
    s = solve_leg(hip, target, pole, legs.thigh_m, legs.shin_m)
    forward = (s.knee[0] - hip[0])[:2]
    assert forward / np.linalg.norm(forward) == pytest.approx(np.array(toes, dtype=float), abs=1e-12)
    assert np.linalg.norm(s.knee[0] - hip[0]) == pytest.approx(legs.thigh_m)
    assert np.linalg.norm(s.ankle[0] - s.knee[0]) == pytest.approx(legs.shin_m)


def test_a_target_out_of_reach_gets_a_straight_leg_pointing_at_it():
    s = solve_leg([[0.0, 0.0, 1.0]], [[0.6, 0.0, 0.2]], [[0.0, 1.0, 0.0]], 0.45, 0.45)
    direction = np.array([0.6, 0.0, -0.8])
    assert not s.reached[0]
    assert s.ankle[0] == pytest.approx([0.0, 0.0, 1.0] + 0.9 * direction)
    assert s.knee[0] == pytest.approx([0.0, 0.0, 1.0] + 0.45 * direction)
    assert s.shortfall[0] == pytest.approx(0.1)


def test_random_legs_keep_bone_lengths_and_reach_their_targets():
    rng = np.random.default_rng(7)
    n = 500
    hip = rng.uniform(-1, 1, (n, 3))
    target = hip + rng.normal(size=(n, 3)) * 0.4
    pole = rng.normal(size=(n, 3))
    s = solve_leg(hip, target, pole, 0.5, 0.4)
    dist = np.linalg.norm(target - hip, axis=1)
    ok = (dist <= 0.9) & (dist >= 0.1)
    assert ok.sum() > 300
    assert np.linalg.norm(s.knee - hip, axis=1) == pytest.approx(np.full(n, 0.5))
    assert np.linalg.norm(s.ankle - s.knee, axis=1) == pytest.approx(np.full(n, 0.4))
    assert np.abs(s.ankle[ok] - target[ok]).max() < 1e-12
    # The knee lies on the pole's side of the hip-target line.
    d = (target - hip) / dist[:, None]
    across = lambda v: v - np.sum(v * d, axis=1)[:, None] * d  # noqa: E731
    assert np.all(np.sum(across(s.knee - hip) * across(pole), axis=1)[ok] > 0)
    # Frames are proper rotations whose -Z runs along the bone.
    for m, bone, size in ((s.thigh, s.knee - hip, 0.5), (s.shin, s.ankle - s.knee, 0.4)):
        assert np.linalg.det(m) == pytest.approx(np.ones(n))
        assert np.einsum("nij,nkj->nik", m, m) == pytest.approx(np.tile(np.eye(3), (n, 1, 1)))
        assert -m[:, :, 2] * size == pytest.approx(bone)


def test_quaternions_round_trip_and_stay_continuous():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    back = quaternions(np.array([quat_matrix(v) for v in q]))
    assert np.abs(np.abs(np.sum(back * q, axis=1)) - 1).max() < 1e-12  # the same rotation (q or -q)
    assert quaternions(rot_z(np.array([90.0])))[0] == pytest.approx([0, 0, math.sqrt(0.5), math.sqrt(0.5)])
    turning = quaternions(rot_z(np.arange(0.0, 1080.0, 10.0)))  # three turns: w changes sign on the way
    rows = turning.T[None]  # one joint's rows (1, 4, frames)
    smooth = (rows * continuous_flips(rows, None)[:, None, :])[0].T
    assert np.all(np.sum(smooth[1:] * smooth[:-1], axis=1) > 0.99)
    assert np.array_equal(smooth[0], turning[0])  # bytes-ok: the first frame kept as it is (signs of +-1)
    # Baked a piece at a time: the second piece carries on from the first's last frame.
    tail = rows[:, :, 60:]
    carried = (tail * continuous_flips(tail, smooth[59][None])[:, None, :])[0].T
    assert np.allclose(carried, smooth[60:], rtol=0, atol=1e-15)


def test_heading_then_pitch_is_the_product_of_the_two_turns():
    headings = np.array([0.0, -0.0, 90.0, -90.0, 180.0, 33.0, -725.0])
    pitches = np.array([0.0, -0.0, 0.0, 45.0, -60.0, 12.5, 90.0])
    m = rig.heading_then_pitch(headings, pitches)
    expected = np.array([rot_z(h) @ rot_x(p) for h, p in zip(headings, pitches, strict=True)])
    assert np.allclose(m, expected, rtol=0, atol=1e-15)
    assert not np.signbit(m[m == 0]).any()  # zeros +0, as a matrix product gives them


def test_local_rotations_of_a_shared_rotation_are_the_transposes():
    rng = np.random.default_rng(5)
    q = rng.normal(size=(2, 50, 4))
    q /= np.linalg.norm(q, axis=-1)[..., None]
    a, b = (np.array([quat_matrix(v) for v in part]) for part in q)
    world = np.stack([a, b, a])  # joint 2 (child of 1) turned as the root is
    local = rig.local_rotations(world, (-1, 0, 1), same={2: 0})
    assert np.allclose(local[1], np.swapaxes(a, 1, 2) @ b, rtol=0, atol=1e-15)
    assert np.allclose(local[2], np.swapaxes(b, 1, 2) @ a, rtol=0, atol=1e-15)


def test_leg_model_refuses_bad_values():
    for metres in (0.0, 1e-320, 100.5, math.nan):  # outside legs.MIN_LEG_LENGTH_M..MAX_LEG_LENGTH_M
        with pytest.raises(ValueError, match=r"LegModel.leg_length_m must be >= 0.001 and <= 100"):
            LegModel(leg_length_m=metres)
    assert LegModel(leg_length_m=0.001).leg_length_m == 0.001
    with pytest.raises(ValueError, match="LegModel.thigh_fraction"):
        LegModel(thigh_fraction=1.0)
    with pytest.raises(ValueError, match="LegModel.hip_width_m"):
        LegModel(hip_width_m=math.nan)


# -- the baked glTF, read back --------------------------------------------------------------


def reaching_walk():
    """A walk at an 0.8 m pelvis: mostly within reach, with one 1.3 m lunge that is not; turning."""
    steps, y = [], 0.0
    for i in range(8):
        foot = "left" if i % 2 == 0 else "right"
        y += 1.3 if i == 5 else 0.3
        steps.append({"foot": foot, "start": 0.5 * i, "end": 0.5 * i + 0.7, "heading_deg": 12.0 * i,
                      "x": (-0.1 if foot == "left" else 0.1) + 0.03 * i, "y": y})  # fmt: skip
    # The paper's flat feet (the ankle on the floor): the lunge's legs cannot reach (the rolling feet reach further).
    return synthesize(steps, KeyframeParams(pelvis_height_m=0.8, fps=24.0, foot_mode="flat", pelvis_mode="reach"))


def gltf_fk(gltf, curves, frame):
    """World (glTF axes) position of every skin joint at one baked frame, by forward kinematics."""
    skin = gltf.skins[0]
    parent = {c: i for i, n in enumerate(gltf.nodes) for c in (n.children or [])}
    glob = {}

    def matrix(i):
        if i in glob:
            return glob[i]
        node = gltf.nodes[i]
        t = curves.get((node.name, "translation"))
        r = curves.get((node.name, "rotation"))
        translation = t[2][frame] if t else node.translation
        rotation = r[2][frame] if r else node.rotation
        local = np.eye(4)
        local[:3, :3] = quat_matrix(np.array(rotation) / np.linalg.norm(rotation))
        local[:3, 3] = translation
        glob[i] = (matrix(parent[i]) @ local) if i in parent else local
        return glob[i]

    return {gltf.nodes[j].name: matrix(j) for j in skin.joints}


def test_baked_ankles_lie_on_the_foot_targets(tmp_path):
    anim = reaching_walk()
    path, baked = tmp_path / "figure.glb", tmp_path / "baked.glb"
    write_gltf(anim, path, rig=LegModel())
    # The figure's pose at every frame, as ``--bake`` writes it (the fewest keys that reproduce it
    # within 1 mm and 0.5 degree: tests/test_gltf_figure_keys.py); the targets' fewest keys from ``path``.
    write_gltf(anim, baked, rig=LegModel(), sampled=True)
    for written in (path, baked):
        (report,) = validate(written)
        assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0, report["issues"]
        assert {m["code"] for m in report["issues"]["messages"]} <= {"NODE_EMPTY"}  # only the three targets
    _, curves = read_gltf(path)
    gltf, per_frame = read_gltf(baked)
    times = per_frame[("hips", "rotation")][1]
    assert per_frame[("hips", "rotation")][0] == "LINEAR"
    assert {name for name, _path in curves} >= set(sk.JOINTS) - set(sk.RIGID_JOINTS)
    assert np.allclose(times, bake_times(anim), atol=1e-6)
    assert np.diff(times)[:-1] == pytest.approx(1 / 24, abs=1e-5)  # the take's fps ...
    assert times[-1] == pytest.approx(anim.end_s) and 0 < times[-1] - times[-2] < 1 / 24  # ... and the last key
    legs = LegModel()
    missed = {"left": [], "right": []}
    worst = 0.0
    for k, t in enumerate(times):
        joints = gltf_fk(gltf, per_frame, k)
        for foot in ("left", "right"):
            # The figure is posed on the model's targets (the glTF's LINEAR target keys within 1 mm of them).
            target = np.array(world_to_gltf(evaluate(anim.tracks[f"{foot}_foot"], t)[:3]))
            assert np.linalg.norm(target - sample(curves[(f"{foot}_foot", "translation")], t)) < 1e-3
            hip = joints[f"{foot}UpperLeg"][:3, 3]
            knee = joints[f"{foot}LowerLeg"][:3, 3]
            ankle = joints[f"{foot}Foot"][:3, 3]
            assert np.linalg.norm(knee - hip) == pytest.approx(legs.thigh_m, abs=1e-5)
            assert np.linalg.norm(ankle - knee) == pytest.approx(legs.shin_m, abs=1e-5)
            # The hips sit at the pelvis -/+ hip width / 2 along the pelvis's own right axis.
            pelvis = np.array(world_to_gltf(evaluate(anim.tracks["pelvis"], t)[:3]))
            right = joints["hips"][:3, 0]
            side = -1 if foot == "left" else 1
            assert hip == pytest.approx(pelvis + side * legs.hip_width_m / 2 * right, abs=1e-5)
            reach = np.linalg.norm(target - hip)
            if reach <= legs.leg_length_m - 1e-5:
                worst = max(worst, float(np.linalg.norm(ankle - target)))
                # The knee bends toward the toes: glTF -Z rotated by the foot target's rotation.
                heading = evaluate(anim.tracks[f"{foot}_foot"], t)[3]
                toes = quat_matrix(np.array(heading_quaternion(heading))) @ [0, 0, -1]
                d = (target - hip) / reach
                bend = (knee - hip) - np.dot(knee - hip, d) * d
                assert np.dot(bend, toes - np.dot(toes, d) * d) > 0
            elif reach > legs.leg_length_m + 1e-5:
                missed[foot].append(k)
                # Out of reach: the leg is straight and points at the target.
                assert (ankle - hip) == pytest.approx((target - hip) / reach * legs.leg_length_m, abs=1e-5)
    assert worst < 1e-3, f"an ankle is {worst * 1000:.3f} mm from its target"
    assert worst < 1e-5  # in fact float32 rounding only
    print(f"frames out of reach: left {missed['left']}, right {missed['right']} of {len(times)}")
    assert missed["left"] or missed["right"]  # the lunge: reported, not hidden
    extras = json.loads(json.dumps(gltf.asset.extras))["penwalk"]["rig"]
    assert extras["out_of_reach_frames"] == {"left_foot": len(missed["left"]), "right_foot": len(missed["right"])}
    pose = pose_animation(anim, bake_times(anim), legs)
    assert pose.unreachable() == missed


def test_skin_binds_the_rest_pose_and_the_mesh_follows_the_feet(tmp_path):
    anim = reaching_walk()
    path = tmp_path / "figure.gltf"
    write_gltf(anim, path, rig=LegModel())
    (report,) = validate(path)
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0
    gltf, curves = read_gltf(path)
    import base64
    import struct

    data = base64.b64decode(gltf.buffers[0].uri.split(",", 1)[1])

    def floats(acc_index, width):
        acc = gltf.accessors[acc_index]
        view = gltf.bufferViews[acc.bufferView]
        flat = struct.unpack_from(f"<{acc.count * width}f", data, view.byteOffset + (acc.byteOffset or 0))
        return np.array(flat).reshape(acc.count, width)

    skin = gltf.skins[0]
    ibm = floats(skin.inverseBindMatrices, 16).reshape(-1, 4, 4).transpose(0, 2, 1)  # stored column-major
    # Rest pose: node rest translations with no rotation.
    parent = {c: i for i, n in enumerate(gltf.nodes) for c in (n.children or [])}
    rest = {skin.skeleton: np.array([0.0, LegModel().leg_length_m, 0.0])}  # bind: the pelvis at leg length
    for k, j in enumerate(skin.joints):
        if j != skin.skeleton:
            rest[j] = rest[parent[j]] + gltf.nodes[j].translation
        bind = np.eye(4)
        bind[:3, 3] = rest[j]
        assert ibm[k] @ bind == pytest.approx(np.eye(4), abs=1e-6)
    assert rest[skin.joints[sk.JOINTS.index("leftFoot")]][1] == pytest.approx(0.0)  # the ankles on the floor at rest
    head = rest[skin.joints[sk.JOINTS.index("head")]][1]
    assert head == pytest.approx(sk.rest_positions(sk.figure_for(anim.params))[sk.JOINTS.index("head")][2], abs=1e-6)
    # Skin the left leg's primitive at a stance frame: its foot box sits on the floor under the target.
    mesh = gltf.meshes[gltf.nodes[next(i for i, n in enumerate(gltf.nodes) if n.skin is not None)].mesh]
    names = [gltf.materials[p.material].name for p in mesh.primitives]
    assert names == ["figure body", "figure left side", "figure right side"]
    left = mesh.primitives[1]
    positions = floats(left.attributes.POSITION, 3)
    acc = gltf.accessors[left.attributes.JOINTS_0]
    view = gltf.bufferViews[acc.bufferView]
    joint_of = np.frombuffer(data, np.uint8, acc.count * 4, view.byteOffset).reshape(-1, 4)[:, 0]
    times = curves[("hips", "rotation")][1]
    k = int(np.argmin(np.abs(np.array(times) - 0.3)))  # the first left footprint is on the floor 0 .. 0.7 s
    fk = gltf_fk(gltf, curves, k)
    world = np.array([(fk[gltf.nodes[skin.joints[j]].name] @ ibm[j] @ [*v, 1.0])[:3]
                      for v, j in zip(positions, joint_of, strict=True)])  # fmt: skip
    foot = world[joint_of == sk.JOINTS.index("leftFoot")]
    assert foot[:, 1].min() == pytest.approx(0.0, abs=1e-5)  # glTF +Y is up: the sole on the floor
    target = np.array(sample(curves[("left_foot", "translation")], times[k]))
    assert np.abs(foot[:, [0, 2]].mean(axis=0) - target[[0, 2]]).max() < 0.2


def test_the_target_nodes_stay_as_they_were():
    anim = reaching_walk()
    plain, plain_data = build_gltf(anim)
    rigged, rigged_data = build_gltf(anim, rig=LegModel())
    assert rigged["nodes"][:3] == plain["nodes"]
    n = len(plain["animations"][0]["channels"])
    assert rigged["animations"][0]["channels"][:n] == plain["animations"][0]["channels"]
    assert rigged["animations"][0]["samplers"][:n] == plain["animations"][0]["samplers"]
    assert rigged_data[: len(plain_data)] == plain_data
    assert rigged["scenes"][0]["nodes"] == [0, 1, 2, 3, 4]  # + the figure's mesh node and its root joint
    assert "rig" not in plain["asset"]["extras"]["penwalk"] and "skins" not in plain


# -- the CLI ----------------------------------------------------------------------------------


@pytest.fixture
def take_file(tmp_path):
    take = Take.new(model="XD-0912-U", scale=25, fps=30)
    for i in range(6):
        foot = "left" if i % 2 == 0 else "right"
        take.add(Footprint(i, foot, 0.5 * i, 0.5 * i + 0.7, 148.0 if foot == "left" else 157.0, 160.0 - 12.0 * i,
                           4.0 * i, serial=1 if foot == "left" else 2))  # fmt: skip
    path = tmp_path / "walk.footprints.json"
    save_take(take, path)
    return path


@pytest.mark.parametrize(("name", "flag", "skinned"), [("a.glb", None, True), ("b.gltf", None, True),
                                                     ("c.glb", "--no-rig", False), ("d.gltf", "--rig", True)])
def test_cli_rig_option(tmp_path, take_file, name, flag, skinned):
    argv = ["export", str(take_file), "--gltf", str(tmp_path / name), *([flag] if flag else [])]
    assert main(argv) == 0
    (report,) = validate(tmp_path / name)
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0
    gltf, _ = read_gltf(tmp_path / name)
    assert bool(gltf.skins) is skinned
    assert [n.name for n in gltf.nodes][:3] == ["left_foot", "right_foot", "pelvis"]
    if skinned:
        assert [gltf.nodes[j].name for j in gltf.skins[0].joints] == list(sk.JOINTS)


# -- Blender's own glTF importer, no add-on ------------------------------------------------------


def test_blender_importer_plays_the_figure_on_the_targets(tmp_path):
    import os
    import subprocess

    from test_blender_addon import BLENDER_PYTHON, require_blender

    require_blender()
    anim = reaching_walk()
    write_gltf(anim, tmp_path / "figure.glb", rig=LegModel())
    proc = subprocess.run(
        [str(BLENDER_PYTHON), str(Path(__file__).parent / "blender" / "check_rig.py"), "--gltf",
         str(tmp_path / "figure.glb"), "--fps", "24", "--out", str(tmp_path / "results.json")],
        capture_output=True, text=True, env={**os.environ, "HOME": str(tmp_path / "home")}, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads((tmp_path / "results.json").read_text())
    assert "error" not in results, results["error"]
    assert results["result"] == ["FINISHED"] and results["bones"] == sorted(sk.JOINTS)
    assert len(results["skinned_meshes"]) == 1  # the box mesh, deformed by the armature
    frames = len(results["heads"]["leftFoot"])
    assert results["first_frame"] == 0  # the importer keys glTF time t at frame t * fps
    times = np.arange(frames) / 24.0
    pose = pose_animation(anim, times, LegModel())
    humanoid = sk.pose_frames(anim, times, sk.figure_for(anim.params))
    checked = 0
    for foot in ("left", "right"):
        heads = np.array(results["heads"][f"{foot}Foot"])  # Blender world: Z-up like penwalk's
        ok = pose.reached[foot]
        assert np.abs(heads[ok] - pose.targets.feet[foot][ok]).max() < 1e-3
        hips = np.array(results["heads"][f"{foot}UpperLeg"])
        assert np.abs(hips - pose.position[:, rig.LEG_JOINTS[foot][0]]).max() < 1e-3
        checked += int(ok.sum())
    # The legs' bones within 1 mm of the skeleton's pose; the upper body's joints within 0.5 degree
    # each, so a bone's head within 1 mm plus 0.5 degree times its distance from each joint above it.
    offsets = np.linalg.norm(sk.rest_offsets(sk.figure_for(anim.params)), axis=1)
    for j, name in enumerate(sk.JOINTS):
        above, k, lever = [], j, 0.0
        while sk.PARENTS[k] >= 0:
            lever += offsets[k]
            above.append(lever)
            k = sk.PARENTS[k]
        leg = any(j in joints for joints in sk.LEG_JOINTS.values())
        bound = 1e-3 if leg or j == 0 else 1e-3 + math.radians(0.5) * sum(above)
        assert np.abs(np.array(results["heads"][name]) - humanoid.position[:, j]).max() < bound, name
    assert checked > 150
