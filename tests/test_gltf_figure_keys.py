"""The .glb figure's keys (issue 22, outcome 6): the fewest LINEAR keys that reproduce the per-frame pose.

The same take is written twice: with ``sampled=True`` (``--bake``: a key per frame, the
per-frame pose itself) and by default (``figure_keys``' fewest frames).  Both are read back
independently (pygltflib, tests/test_gltf.py's reader), the default one interpolated at every
frame the way glTF 2.0 says (slerp, appendix C) and the way Blender plays it (each quaternion
component blended, then normalised), and posed by this suite's forward kinematics
(tests/test_rig.py's ``gltf_fk``): every joint within 0.5 degree of the per-frame pose and
the feet (ankle, ball, toe tip, heel) within 1 mm.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_gltf import assert_clean, read_gltf, validate
from test_rig import gltf_fk

from penwalk.export import figure_keys, rig
from penwalk.export import skeleton as sk
from penwalk.export.gltf import write_gltf
from penwalk.motion.keyframes import KeyframeParams, find_pauses, synthesize

FPS = 30.0
TO_GLTF = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # world (X, Y, Z) -> glTF (X, Z, -Y)


def mixed_steps() -> list[dict]:
    """A straight walk, a held pause (both pens up 2 s), a walk turning 90 degrees, then a run (flight)."""
    steps, t, x, y, heading = [], 0.3, 0.0, 0.0, 0.0

    def step(contact: float, period: float, length: float, turn: float) -> None:
        nonlocal t, x, y, heading
        foot = "left" if len(steps) % 2 == 0 else "right"
        heading += turn
        h = np.radians(heading)
        forward, right = np.array([-np.sin(h), np.cos(h)]), np.array([np.cos(h), np.sin(h)])
        side = (-0.1 if foot == "left" else 0.1) * right
        steps.append({"foot": foot, "start": t, "end": t + contact, "x": float(x + side[0]), "y": float(y + side[1]),
                      "heading_deg": heading})  # fmt: skip
        x, y = x + length * forward[0], y + length * forward[1]
        t += period

    for _ in range(8):
        step(0.66, 0.55, 0.715, 0.0)  # 1.3 m/s walk, double support
    t += 2.0  # the pause: both pens up, held (the feet stay planted)
    for _ in range(9):
        step(0.66, 0.55, 0.6, 10.0)  # turning walk: 90 degrees in nine steps
    for _ in range(10):
        step(0.24, 0.36, 1.1, 0.0)  # a run: contact shorter than the step, both feet up between
    return steps


@pytest.fixture(scope="module", params=[figure_keys.BLOCK_FRAMES, 50], ids=["one block", "50-frame blocks"])
def both(tmp_path_factory, request):
    anim = synthesize(mixed_steps(), KeyframeParams(fps=FPS))
    assert [p.held for p in find_pauses(mixed_steps(), anim.params)] == [True]
    folder = tmp_path_factory.mktemp("figurekeys")
    fewest, baked = folder / "fewest.glb", folder / "baked.glb"
    with pytest.MonkeyPatch.context() as patch:  # a long take's blocks: each fitted on its own, a key between
        patch.setattr(figure_keys, "BLOCK_FRAMES", request.param)
        write_gltf(anim, fewest, rig=anim.params.legs)
    write_gltf(anim, baked, rig=anim.params.legs, sampled=True)
    return anim, fewest, baked


def slerp(q0, q1, s):
    """glTF 2.0 appendix C's spherical linear interpolation (the shorter way round)."""
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    angle = np.arccos(np.clip(np.abs(dot), 0.0, 1.0))
    small = angle < 1e-9
    sine = np.where(small, 1.0, np.sin(angle))
    a = np.where(small, 1.0 - s, np.sin((1.0 - s) * angle) / sine)
    b = np.where(small, s, np.sin(s * angle) / sine)
    return a * q0 + b * q1


def blend(q0, q1, s):
    """Blender's play of LINEAR quaternion keys: its four f-curves straight, the pose normalised."""
    q = (1.0 - s) * q0 + s * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def at_frames(curves, times, rotation):
    """Every channel sampled at ``times`` (LINEAR: translations straight, rotations by ``rotation``)."""
    out = {}
    for key, (interpolation, t, values) in curves.items():
        t, v = np.asarray(t, dtype=np.float64), np.asarray(values, dtype=np.float64)
        if len(t) == 1:
            out[key] = (interpolation, list(times), [v[0]] * len(times))
            continue
        assert interpolation == "LINEAR"
        i = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
        s = np.clip((times - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0)[:, None]
        got = v[i] + s * (v[i + 1] - v[i]) if key[1] == "translation" else rotation(v[i], v[i + 1], s)
        out[key] = (interpolation, list(times), list(got))
    return out


def foot_points(gltf, curves, frame, figure):
    """Ankle, ball, toe tip and heel of each foot (glTF axes), by forward kinematics of the file."""
    fk = gltf_fk(gltf, curves, frame)
    foot_length = sk.PROPORTIONS["foot_length"] * figure.height_m
    tip = sk.end_site_offsets(figure)["leftToes"] @ TO_GLTF.T
    heel = np.array([0.0, -sk.HEEL_FRACTION * foot_length, -figure.ankle_height_m]) @ TO_GLTF.T
    points = []
    for side in ("left", "right"):
        ankle, toes = fk[f"{side}Foot"], fk[f"{side}Toes"]
        points += [ankle[:3, 3], toes[:3, 3], toes[:3, :3] @ tip + toes[:3, 3], ankle[:3, :3] @ heel + ankle[:3, 3]]
    return np.array(points), fk


def local_angles_deg(gltf, a, b, frame):
    """Each joint's rotation in its parent, file ``a`` against file ``b`` at one frame, degrees."""
    out = {}
    for j in gltf.skins[0].joints:
        name = gltf.nodes[j].name
        if (name, "rotation") not in a:
            continue
        qa, qb = np.asarray(a[(name, "rotation")][2][frame]), np.asarray(b[(name, "rotation")][2][frame])
        qa, qb = qa / np.linalg.norm(qa), qb / np.linalg.norm(qb)
        out[name] = float(np.degrees(2 * np.arccos(min(1.0, abs(float(np.dot(qa, qb)))))))
    return out


@pytest.mark.parametrize("rotation", [slerp, blend], ids=["glTF slerp", "Blender blend"])
def test_every_frame_of_the_fewest_keys_is_the_per_frame_pose_within_1mm_at_the_feet_and_half_a_degree(
        both, rotation):  # fmt: skip
    anim, fewest, baked = both
    figure = sk.figure_for(anim.params)
    gltf, curves = read_gltf(fewest)
    gltf_b, per_frame = read_gltf(baked)
    times = np.asarray(per_frame[("hips", "rotation")][1], dtype=np.float64)
    np.testing.assert_allclose(times, rig.bake_times(anim), atol=1e-5)
    played = at_frames(curves, times, rotation)
    worst_foot, worst_angle = 0.0, 0.0
    for k in range(len(times)):
        got, _ = foot_points(gltf, played, k, figure)
        want, _ = foot_points(gltf_b, per_frame, k, figure)
        worst_foot = max(worst_foot, float(np.linalg.norm(got - want, axis=1).max()))
        worst_angle = max(worst_angle, max(local_angles_deg(gltf, played, per_frame, k).values()))
    assert worst_foot < 1e-3, f"a foot is {worst_foot * 1000:.3f} mm from the per-frame pose"
    assert worst_angle < 0.5, f"a joint is {worst_angle:.3f} degrees from the per-frame pose"


def test_the_per_frame_pose_is_the_skeletons_and_the_feet_stand_during_the_pause(both):
    anim, _fewest, baked = both
    gltf, per_frame = read_gltf(baked)
    times = np.asarray(per_frame[("hips", "rotation")][1], dtype=np.float64)
    pose = sk.pose_frames(anim, times, sk.figure_for(anim.params))
    (pause,) = find_pauses(mixed_steps(), anim.params)
    for k in range(len(times)):
        fk = gltf_fk(gltf, per_frame, k)
        got = np.array([fk[name][:3, 3] for name in sk.JOINTS])
        assert np.abs(got - pose.position[k] @ TO_GLTF.T).max() < 2e-5  # float32 only
    held = (times > pause.start_s + 0.1) & (times < 0.5 * (pause.start_s + pause.end_s))  # before the next swing
    assert held.sum() >= 2
    for ankle in (sk.JOINTS.index("leftFoot"), sk.JOINTS.index("rightFoot")):
        assert np.ptp(pose.position[held, ankle], axis=0).max() < 1e-9  # planted: not a key needed inside


def test_keys_are_a_fraction_of_the_frames_and_the_validator_is_clean(both):
    anim, fewest, baked = both
    (report,) = validate(fewest)
    assert_clean(report)
    gltf, curves = read_gltf(fewest)
    _, per_frame = read_gltf(baked)
    frames = len(per_frame[("hips", "rotation")][1])
    rig_extras = json.loads(json.dumps(gltf.asset.extras))["penwalk"]["rig"]
    keys = rig_extras["keys"]
    assert rig_extras["frames"] == frames
    groups = {g.name: g for g in figure_keys.figure_groups(sk.figure_for(anim.params), TO_GLTF)}
    assert set(keys) == set(groups)
    for name, group in groups.items():  # each group's channels share its key times, as recorded
        for j in group.joints:
            assert len(curves[(sk.JOINTS[j], "rotation")][1]) == keys[name]
    assert len(curves[("hips", "translation")][1]) == keys["root"]
    # The upper body turns smoothly: a few keys per step.  The legs key nearly every frame (a
    # key per frame in swing, and through stance the riding pelvis turns every leg joint:
    # docs/keyframes.md, "The figure's keys"); fewer keys than frames all the same.
    steps = len(mixed_steps())
    assert keys["trunk"] < 0.25 * frames and keys["trunk"] < 5 * steps
    for side in ("left", "right"):
        assert keys[f"{side}LowerArm"] < frames / 3
        assert keys[f"{side} leg"] < frames
    # Bytes of the figure's animation: the per-frame file's against the fewest keys'.
    def animation_floats(c):
        return sum(len(t) + len(v) * len(v[0]) for (name, _path), (_i, t, v) in c.items()
                   if name in sk.JOINTS)  # fmt: skip
    # The legs and the root are halved, not subdivided (figure_keys.MOST_KEYED): a short take's stance costs keys.
    assert animation_floats(curves) < 0.65 * animation_floats(per_frame)
    assert rig_extras == {**json.loads(json.dumps(read_gltf(baked)[0].asset.extras))["penwalk"]["rig"],
                          "keys": keys}  # fmt: skip  # the same figure, its keys recorded


def test_the_baked_figure_keeps_one_key_per_frame_on_one_time_line(both):
    anim, _fewest, baked = both
    gltf, per_frame = read_gltf(baked)
    frames = len(rig.bake_times(anim))
    assert "keys" not in json.loads(json.dumps(gltf.asset.extras))["penwalk"]["rig"]  # every frame: nothing to say
    assert all(len(t) == frames for (name, _p), (_i, t, _v) in per_frame.items() if name in sk.JOINTS)
    inputs = {gltf.animations[0].samplers[c.sampler].input for c in gltf.animations[0].channels
              if gltf.nodes[c.target.node].name in sk.JOINTS}  # fmt: skip
    assert len(inputs) == 1  # one time line for every channel of the per-frame figure, as before


def test_the_figures_channels_written_a_few_keys_at_a_time_are_the_same_file(tmp_path, monkeypatch):
    # A long take's channels are appended ``_ADD_ROWS`` keys at a time, each block read back from
    # the bake's scratch over its keys' span only: blocks of 7 keys (spans starting mid-take) give
    # the file that blocks larger than the take give.
    from penwalk.export import gltf

    anim = synthesize(mixed_steps(), KeyframeParams(fps=FPS))
    whole, blocks = tmp_path / "whole.glb", tmp_path / "blocks.glb"
    write_gltf(anim, whole, rig=anim.params.legs)
    monkeypatch.setattr(gltf, "_ADD_ROWS", 7)
    write_gltf(anim, blocks, rig=anim.params.legs)
    assert blocks.read_bytes() == whole.read_bytes()  # bytes-ok: one path, one machine; blocking only
