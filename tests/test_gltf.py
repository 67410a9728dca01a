"""glTF 2.0 export: Khronos validator clean, and the curves a player evaluates equal `evaluate`."""

import base64
import json
import math
import shutil
import struct
import subprocess
from pathlib import Path

import pygltflib
import pytest
from tiers import missing_tool

from penwalk.export.gltf import (
    MAX_LINEAR_TURN_DEG,
    build_gltf,
    heading_quaternion,
    quaternion_heading,
    world_to_gltf,
    write_gltf,
)
from penwalk.motion.keyframes import Key, KeyframeParams, evaluate, synthesize

ROOT = Path(__file__).resolve().parents[1]
VALIDATOR_JS = ROOT / "tests" / "gltf_validate.mjs"
VALIDATOR_PKG = ROOT / "node_modules" / "gltf-validator"


def walk(n=8, turn=25.0):
    """A walk with double support, turning `turn` degrees per step, crossing the +-180 seam."""
    steps = []
    for i in range(n):
        foot = "left" if i % 2 == 0 else "right"
        steps.append(
            {
                "foot": foot,
                "start": 0.5 * i,
                "end": 0.5 * i + 0.75,
                "heading_deg": 120.0 + turn * i,
                "x": (-0.125 if foot == "left" else 0.125) + 0.0625 * i,
                "y": 0.25 * i,
            }
        )
    return steps


def validate(*files):
    """The Khronos glTF-Validator's reports, run through node."""
    if shutil.which("node") is None:
        missing_tool("node is not installed: cannot run the Khronos glTF-Validator (npm gltf-validator)")
    if not VALIDATOR_PKG.exists():
        missing_tool("npm package gltf-validator missing: run `npm install --no-audit --no-fund` in the repo root")
    out = subprocess.run(["node", str(VALIDATOR_JS), *map(str, files)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def assert_clean(report):
    issues = report["issues"]
    problems = [m for m in issues["messages"] if m["severity"] <= 1]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, problems
    # Infos allowed: only that the three target nodes carry no mesh (they are rig targets).
    assert {m["code"] for m in issues["messages"]} <= {"NODE_EMPTY"}


# --- an independent reader: pygltflib parses, the curve maths follows glTF 2.0 appendix C ---------


def read_gltf(path):
    gltf = pygltflib.GLTF2().load(str(path))
    uri = gltf.buffers[0].uri
    if uri is None:
        data = gltf.binary_blob()
    elif uri.startswith("data:"):
        data = base64.b64decode(uri.split(",", 1)[1])
    else:
        data = (Path(path).parent / uri).read_bytes()
    assert len(data) >= gltf.buffers[0].byteLength

    def accessor(i):
        acc = gltf.accessors[i]
        view = gltf.bufferViews[acc.bufferView]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc.type]
        assert acc.componentType == 5126 and view.byteStride is None
        start = view.byteOffset + (acc.byteOffset or 0)
        flat = struct.unpack_from(f"<{acc.count * width}f", data, start)
        return [flat[k * width : (k + 1) * width] for k in range(acc.count)] if width > 1 else list(flat)

    curves = {}
    for ch in gltf.animations[0].channels:
        s = gltf.animations[0].samplers[ch.sampler]
        curves[(gltf.nodes[ch.target.node].name, ch.target.path)] = (
            s.interpolation,
            accessor(s.input),
            accessor(s.output),
        )
    return gltf, curves


def sample(curve, t):
    """A glTF player's value at t (appendix C), quaternions left unnormalised."""
    interpolation, times, out = curve
    if interpolation == "STEP":
        return out[0]
    n = len(times)
    if interpolation == "LINEAR":  # component-wise (a quaternion normalised by the reader)
        if t <= times[0] or t >= times[-1]:
            return out[0 if t <= times[0] else -1]
        k = max(i for i in range(n - 1) if times[i] <= t)
        s = (t - times[k]) / (times[k + 1] - times[k])
        return tuple(a + (b - a) * s for a, b in zip(out[k], out[k + 1], strict=True))
    if t <= times[0]:
        return out[1]
    if t >= times[-1]:
        return out[3 * (n - 1) + 1]
    k = max(i for i in range(n - 1) if times[i] <= t)
    td = times[k + 1] - times[k]
    s = (t - times[k]) / td
    vk, bk, ak1, vk1 = out[3 * k + 1], out[3 * k + 2], out[3 * (k + 1)], out[3 * (k + 1) + 1]
    return tuple(
        (2 * s**3 - 3 * s**2 + 1) * vk[c]
        + td * (s**3 - 2 * s**2 + s) * bk[c]
        + (-2 * s**3 + 3 * s**2) * vk1[c]
        + td * (s**3 - s**2) * ak1[c]
        for c in range(len(vk))
    )


def normalise(q):
    n = math.sqrt(sum(c * c for c in q))
    return tuple(c / n for c in q)


@pytest.fixture(scope="module")
def anim():
    # The paper's flat feet: the rotation is the heading alone (a rolling foot's pitch: tests/test_motion.py).
    return synthesize(walk(), KeyframeParams(lift_m=0.08, pelvis_weight=0.6, foot_mode="flat"))


@pytest.mark.parametrize("kind", ["embedded", "separate", "glb"])
def test_validator_reports_no_errors_or_warnings(tmp_path, anim, kind):
    name = "take.glb" if kind == "glb" else "take.gltf"
    written = write_gltf(anim, tmp_path / name, separate_buffer=(kind == "separate"))
    assert [p.name for p in written] == (["take.bin", "take.gltf"] if kind == "separate" else [name])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in written)  # no temp files left
    (report,) = validate(tmp_path / name)
    assert_clean(report)
    info = report["info"]
    assert info["animationCount"] == 1 and info["hasDefaultScene"]
    storage = {"embedded": "data-uri", "separate": "external", "glb": "glb"}[kind]
    assert [r["storage"] for r in info["resources"]] == [storage]


def test_validator_actually_catches_errors(tmp_path, anim):
    """The harness is real: a broken file (quaternion not unit length) is reported."""
    doc, data = build_gltf(anim, buffer_uri=None)
    rot = next(s for s in doc["animations"][0]["samplers"] if doc["accessors"][s["output"]]["type"] == "VEC4")
    view = doc["bufferViews"][doc["accessors"][rot["output"]]["bufferView"]]
    data = bytearray(data)
    struct.pack_into("<4f", data, view["byteOffset"] + 16, 0.0, 0.9, 0.0, 0.9)  # the first value element
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(bytes(data)).decode()
    bad = tmp_path / "bad.gltf"
    bad.write_text(json.dumps(doc))
    (report,) = validate(bad)
    assert "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION" in {
        m["code"] for m in report["issues"]["messages"]
    }


@pytest.mark.parametrize("kind", ["embedded", "separate", "glb"])
def test_exported_curves_equal_evaluate(tmp_path, anim, kind):
    path = tmp_path / ("take.glb" if kind == "glb" else "take.gltf")
    write_gltf(anim, path, separate_buffer=(kind == "separate"))
    gltf, curves = read_gltf(path)
    assert [n.name for n in gltf.nodes] == ["left_foot", "right_foot", "pelvis"]
    assert gltf.scenes[gltf.scene].nodes == [0, 1, 2]
    # LINEAR keys, as every player (Blender's importer too) plays them; CUBICSPLINE tangents Blender ignores.
    assert all(c[0] == "LINEAR" for c in curves.values())
    t_end = anim.end_s + 0.5
    worst_pos = worst_q = worst_deg = 0.0
    for name, track in anim.tracks.items():
        for i in range(2401):
            t = -0.25 + (t_end + 0.25) * i / 2400
            x, y, z, heading = evaluate(track, t)
            pos = sample(curves[(name, "translation")], t)
            worst_pos = max(worst_pos, math.dist(pos, world_to_gltf((x, y, z))))
            q = normalise(sample(curves[(name, "rotation")], t))
            expected = heading_quaternion(heading)
            worst_q = max(worst_q, *(abs(a - b) for a, b in zip(q, expected, strict=True)))  # same sign: no flips
            worst_deg = max(worst_deg, abs((quaternion_heading(q) - heading + 180) % 360 - 180))
    # Issue 22: within 1 mm and 0.5 degrees (keyfit.POSE_TOLERANCE: 0.5 mm per axis, 0.25 degrees).
    assert worst_pos < 1e-3
    assert worst_deg < 0.5
    assert worst_q < math.radians(0.5) / 2


def test_axes_and_arcs_in_gltf_frame(tmp_path):
    """World Z-up becomes glTF Y-up: the foot rises along +Y, walking forward goes to -Z."""
    steps = [
        {"foot": "left", "start": 0.0, "end": 0.5, "x": 0.25, "y": 0.0, "heading_deg": 90.0},
        {"foot": "left", "start": 1.0, "end": 1.5, "x": 0.25, "y": 1.0, "heading_deg": 90.0},
    ]
    path = tmp_path / "arc.gltf"
    write_gltf(synthesize(steps, KeyframeParams(lift_m=0.08, foot_mode="flat")), path)  # the ankle on the floor
    gltf, curves = read_gltf(path)
    mid = sample(curves[("left_foot", "translation")], 0.75)
    assert mid == pytest.approx((0.25, 0.08, -0.5), abs=1e-3)  # LINEAR keys within 1 mm of the arc
    # Heading +90 (toes to world -X, turning left) is +90 about glTF +Y.
    q = sample(curves[("left_foot", "rotation")], 0.25)
    assert q == pytest.approx((0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5)), abs=1e-7)
    # Rotating the toes (world +Y = glTF -Z) by that quaternion points them to glTF -X (world -X).
    x, y, z, w = q
    toes = (0.0, 0.0, -1.0)
    rotated_x = (1 - 2 * (y * y + z * z)) * toes[0] + 2 * (x * y - z * w) * toes[1] + 2 * (x * z + y * w) * toes[2]
    assert rotated_x == pytest.approx(-1.0)
    node = gltf.nodes[0]
    assert node.translation == pytest.approx([0.25, 0.0, 0.0]) and node.rotation == pytest.approx(q)


def test_rotation_keys_turn_at_most_ten_degrees_and_stances_have_no_inner_keys(tmp_path):
    steps = [
        {"foot": "right", "start": 0.0, "end": 0.5, "x": 0, "y": 0, "heading_deg": 0.0},
        {"foot": "right", "start": 1.0, "end": 1.5, "x": 0, "y": 0.5, "heading_deg": 90.0},
    ]
    path = tmp_path / "turn.gltf"
    write_gltf(synthesize(steps, KeyframeParams(foot_mode="flat")), path)  # flat feet: a heading alone turns
    _, curves = read_gltf(path)
    _, times, out = curves[("right_foot", "rotation")]
    headings = [quaternion_heading(q) for q in out]
    steps_deg = [b - a for a, b in zip(headings, headings[1:], strict=False)]
    assert max(steps_deg) <= MAX_LINEAR_TURN_DEG + 1e-4
    assert min(steps_deg) >= -1e-6  # a monotone turn
    assert headings[0] == 0.0 and headings[-1] == pytest.approx(90.0, abs=1e-5)
    # The stances are held by their two keys; the swing between them by a few.
    assert times[:2] == [0.0, 0.5] and times[-2:] == [1.0, 1.5]
    assert 10 <= len(times) <= 40
    assert len(curves[("right_foot", "translation")][1]) > len(times)  # each channel its own keys: a turn needs few


def test_single_key_tracks_use_step(tmp_path):
    path = tmp_path / "one.glb"
    one = [{"foot": "left", "start": 0.25, "end": 0.75, "x": 1, "y": 2, "heading_deg": 10}]
    write_gltf(synthesize(one, KeyframeParams(foot_mode="flat")), path)  # the ankle on the floor
    (report,) = validate(path)
    assert_clean(report)
    _, curves = read_gltf(path)
    assert curves[("right_foot", "translation")][0] == "STEP"  # the foot that never stepped: one key
    assert curves[("pelvis", "translation")][0] == "STEP"
    assert sample(curves[("right_foot", "translation")], 0.0) == pytest.approx((1, 0, -2))
    assert curves[("left_foot", "translation")][0] == "LINEAR"


def test_refusals(tmp_path, anim):
    with pytest.raises(ValueError, match="no footprints"):
        write_gltf(synthesize([]), tmp_path / "empty.gltf")
    with pytest.raises(ValueError, match="must end in .gltf or .glb"):
        write_gltf(anim, tmp_path / "take.fbx")
    with pytest.raises(ValueError, match="cannot be negative"):
        write_gltf(
            synthesize([{"foot": "left", "start": -1.0, "end": 0.5, "x": 0, "y": 0, "heading_deg": 0}]),
            tmp_path / "neg.gltf",
        )
    # Keys 0.2 ms apart at t = 5000 s are one float32 value (spacing 0.49 ms there): the synthesis makes them
    # one key (tests/test_take_vectorised.py); keyed so by hand, they are refused, naming the track.
    close = [{"foot": "left", "start": 5000.0, "end": 5000.0002, "x": 0, "y": 0, "heading_deg": 0}]
    assert len(synthesize(close).tracks["left_foot"].keys) == 1
    anim = synthesize(close)
    anim.tracks["left_foot"].keys.append(Key(5000.0002, (0.0, 0.0, 0.0), 0.0))
    with pytest.raises(ValueError, match="track 'left_foot' translation keys at .* same time in float32"):
        write_gltf(anim, tmp_path / "close.gltf")
    assert not list(tmp_path.iterdir())  # nothing half-written


@pytest.mark.parametrize("sampled", [False, True])
def test_non_finite_keys_are_refused_naming_the_track(tmp_path, sampled):
    from dataclasses import replace

    anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.5, "x": 0, "y": 0, "heading_deg": 0},
                       {"foot": "left", "start": 1.0, "end": 1.5, "x": 0, "y": 0.6, "heading_deg": 0}])  # fmt: skip
    keys = anim.tracks["pelvis"].keys
    good_time = keys[1].time_s
    keys[1] = replace(keys[1], position=(0.0, math.nan, 0.9))
    with pytest.raises(ValueError, match=r"track 'pelvis' translation: element \d+ is not a finite float32 \(.*nan"):
        write_gltf(anim, tmp_path / "nan.gltf", sampled=sampled)
    keys[1] = replace(keys[1], position=(0.0, 0.3, 0.9), time_s=math.inf)
    with pytest.raises(ValueError, match="track 'pelvis' has a key time that is not a finite float32 \\(inf\\)"):
        write_gltf(anim, tmp_path / "inf.gltf", sampled=sampled)
    # finite in float64 but beyond float32: refused too (struct.pack would raise OverflowError)
    keys[1] = replace(keys[1], position=(0.0, 1e39, 0.9), time_s=good_time)
    with pytest.raises(ValueError, match=r"translation: element \d+ is not a finite float32"):
        write_gltf(anim, tmp_path / "big.glb", sampled=sampled)
    assert not list(tmp_path.iterdir())


def test_long_turning_take_stays_valid_and_continuous(tmp_path):
    """Three full turns (headings unwrap past 1000 degrees) over 100 s: valid, no quaternion flips."""
    steps = []
    for i in range(200):
        a = i / 10
        side = 0.1 if i % 2 else -0.1
        steps.append(
            {
                "foot": "right" if i % 2 else "left",
                "start": 0.5 * i,
                "end": 0.5 * i + 0.7,
                "x": (3 + side) * math.cos(a),
                "y": (3 + side) * math.sin(a),
                "heading_deg": (math.degrees(a) + 90 + 180) % 360 - 180,
            }
        )
    anim = synthesize(steps)
    assert anim.tracks["pelvis"].keys[-1].heading_deg > 1000  # unwrapped, not folded
    path = tmp_path / "spiral.glb"
    write_gltf(anim, path)
    (report,) = validate(path)
    assert_clean(report)
    _, curves = read_gltf(path)
    for name in ("left_foot", "right_foot", "pelvis"):
        interpolation, _times, out = curves[(name, "rotation")]
        values = out[1::3] if interpolation == "CUBICSPLINE" else out  # a LINEAR sampler: one value per key
        assert all(
            sum(a * b for a, b in zip(p, q, strict=True)) > 0.99 for p, q in zip(values, values[1:], strict=False)
        )
