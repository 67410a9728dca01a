"""The vectorised glTF accessors hold the values of the per-key reference below.

The reference is the exporter as it was written per key with ``struct`` and ``math``
(kept here, not in the engine, only to pin the NumPy route to it): every accessor,
its min/max and the whole glTF document must agree, on small walks, a take that turns
fast and crosses the +-180 seam, and a long take of 3 000 footprints (much longer ones:
their pelvis keys collapse into one float32 time).  By value within tests/float_values.py's
tolerances, not by bytes: NumPy's SIMD kernels (chosen by CPU) and ``math`` may differ in
the last bit, and a float32 may round the other way.
"""

import math
import struct

import numpy as np
import pytest
from float_values import assert_close, gltf_values

from penwalk.export import gltf
from penwalk.motion.keyframes import KeyframeParams, synthesize


def _ref_sampled_rows(track, path):
    """The LINEAR rows of a track's keys, one ``Key`` at a time through ``world_to_gltf`` / ``heading_quaternion``."""
    times = [k.time_s for k in track.keys]
    if path == "translation":
        return times, [gltf.world_to_gltf(k.position) for k in track.keys]
    return times, [gltf.heading_quaternion(k.heading_deg) for k in track.keys]


def _ref_linear_rows(track, fps, path):
    """The fewest LINEAR keys (``linear_keys``, a track of ``Key`` s), their rows one ``Key`` at a time."""
    return _ref_sampled_rows(gltf.linear_keys(track, fps, path), path)


def _f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _ref_add(self, rows, kind, what, bounds=False):
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[kind]
    flat = [float(v) for row in rows for v in row] if kind != "SCALAR" else [float(v) for v in rows]
    assert all(abs(v) <= gltf.FLOAT32_MAX for v in flat)
    self.views.append({"buffer": 0, "byteOffset": len(self.data), "byteLength": 4 * len(flat)})
    self.data += struct.pack(f"<{len(flat)}f", *flat)
    accessor = {"bufferView": len(self.views) - 1, "componentType": 5126, "count": len(flat) // width, "type": kind}
    if bounds:
        stored = [_f32(v) for v in flat]
        accessor["min"] = [min(stored[i::width]) for i in range(width)]
        accessor["max"] = [max(stored[i::width]) for i in range(width)]
    self.accessors.append(accessor)
    return len(self.accessors) - 1


def _steps(n, turn, seed=0):
    rng = np.random.default_rng(seed)
    out, heading = [], 170.0
    for i in range(n):
        heading += turn * rng.uniform(-1, 1.5)
        foot = "left" if i % 2 == 0 else "right"
        out.append({"foot": foot, "start": 0.55 * i, "end": 0.55 * i + rng.uniform(0.6, 0.7),
                    "x": 0.1 * math.sin(i / 40) + (0.09 if foot == "right" else -0.09), "y": 0.3 * i,
                    "heading_deg": heading})  # fmt: skip
    return out


TAKES = {
    "single": lambda: [{"foot": "left", "start": 0.0, "end": 0.5, "x": 0.0, "y": 0.0, "heading_deg": 33.0}],
    "walk": lambda: _steps(9, 25.0),
    "fast turns across the seam": lambda: _steps(40, 170.0, seed=3),
    "long take, 3 000 footprints": lambda: _steps(3_000, 30.0, seed=7),
}


@pytest.mark.float_dispatch
@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if "long" in n else n for n in TAKES])
def test_glb_values_equal_the_per_key_reference(name, monkeypatch):
    # Flat feet: the reference writes headings alone (a rolling foot's pitch: tests/test_motion.py).
    anim = synthesize(TAKES[name](), KeyframeParams(fps=30.0, foot_mode="flat"))
    new = gltf.glb_bytes(*gltf.build_gltf(anim, rig=None))
    with monkeypatch.context() as m:
        m.setattr(gltf, "_sampled_rows", _ref_sampled_rows)
        m.setattr(gltf, "_linear_rows", _ref_linear_rows)
        m.setattr(gltf._Buffer, "add", _ref_add)
        reference = gltf.glb_bytes(*gltf.build_gltf(anim, rig=None))
    assert_close(gltf_values(new), gltf_values(reference))
    if name.startswith("fast"):  # fast turns: LINEAR rotation keys at most MAX_LINEAR_TURN_DEG apart, many
        keys = gltf.linear_keys(anim.tracks["left_foot"], 30.0).keys
        assert len(keys) > 3 * len(anim.tracks["left_foot"].keys)


@pytest.mark.float_dispatch
def test_sampled_glb_is_unchanged_by_the_vectorised_buffer(monkeypatch):
    anim = synthesize(_steps(200, 40.0, seed=5), KeyframeParams(fps=30.0))
    new = gltf.glb_bytes(*gltf.build_gltf(anim, sampled=True, rig=None))
    monkeypatch.setattr(gltf._Buffer, "add", _ref_add)
    assert_close(gltf_values(new), gltf_values(gltf.glb_bytes(*gltf.build_gltf(anim, sampled=True, rig=None))))


def test_a_track_of_one_key_keeps_its_pitch():
    """A one-key foot track gets its key's own row, its pitch too (as ``linear_keys`` gives the track itself)."""
    import dataclasses

    from penwalk.motion.keyframes import Track

    anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.5, "x": 0.0, "y": 0.0, "heading_deg": 30.0}])
    key = dataclasses.replace(anim.tracks["right_foot"].keys[0], pitch_deg=12.0)
    times, rows = gltf._linear_rows(Track("right_foot", [key]), 30.0, "rotation")
    np.testing.assert_allclose(np.vstack(list(rows)), [gltf.pitched_quaternion(key.heading_deg, 12.0)], atol=1e-15)
    assert times.tolist() == [key.time_s]
