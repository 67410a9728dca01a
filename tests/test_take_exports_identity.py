"""The fast routes of a whole take's exports give what the routes they replace give (issue 13).

Each fast route (whole key columns formatted at once, limits checked without paths,
evaluation a chunk at a time, float32 accessors a block at a time, the glTF axes as
a reordering) is compared here with the straightforward route on hand-made values,
including the awkward ones: -0.0, subnormals, huge and tiny magnitudes, NaN.  Text of the
same doubles and exact operations are compared byte for byte; arithmetic NumPy does apart
from the straightforward route within a stated tolerance (NumPy's kernels differ by CPU).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from penwalk.errors import ParameterError, TakeFormatError
from penwalk.export import gltf, keyframes_json, rig, skeleton
from penwalk.formats import jsonfile
from penwalk.motion import ik, keyframes
from penwalk.motion.keyframes import Key, KeyColumns, Track, _Columns, evaluate, evaluate_velocity, synthesize

AWKWARD = [0.0, -0.0, 5e-324, -2.2250738585072014e-308, 1e-17, -1e-5, 0.1, 1 / 3, 2.0**53, 1e16, -1.5e300, 123456.789]


def _columns(n: int, seed: int, *, shared: bool) -> KeyColumns:
    rng = np.random.default_rng(seed)
    values = rng.choice(AWKWARD, size=(n, 4)) * rng.choice([1.0, rng.random()], size=(n, 4))
    into = rng.standard_normal((n, 4)) * 10.0 ** rng.integers(-20, 20, size=(n, 4))
    into[rng.random((n, 4)) < 0.2] = -0.0
    out = into if shared else rng.standard_normal((n, 4))
    footprints = rng.integers(-1, 40, size=n)
    return KeyColumns(_Columns(np.cumsum(rng.random(n)) - 3.0, values, into, out), footprints)


@pytest.mark.parametrize("shared", [True, False])
def test_columns_of_keys_are_written_as_the_json_module_writes_each_key(shared: bool) -> None:
    keys = _columns(1000, 3, shared=shared)
    written: list[str] = []
    keyframes_json._write_compact_keys(written.append, keys, "t.keyframes.json", "pelvis", chunk=97)
    expected = json.dumps([k.to_json() for k in keys], allow_nan=False, separators=(",", ":"))
    assert "".join(written) == expected
    assert keyframes_json._column_text(keys, 0, 1000) == expected[1:-1]


def test_a_nan_among_key_columns_is_named_by_its_key() -> None:
    keys = _columns(300, 4, shared=True)
    keys.columns.in_tangents[201, 2] = float("nan")
    assert keyframes_json._column_text(keys, 200, 300) is None
    with pytest.raises(ParameterError, match=r"tracks\.pelvis\.keys\[201\]\.in_tangent\[2\] is nan"):
        keyframes_json._write_compact_keys(lambda _text: None, keys, "t.keyframes.json", "pelvis", chunk=100)


def _first_problem(data: object) -> str | None:
    """What the path-keeping walk finds first (the route ``_within_limits`` stands in for)."""
    for path, v in jsonfile._walk(data):
        reason = jsonfile._problem(path, v)
        if reason:
            return f"{jsonfile.field_name(path)}: {reason}"
    return None


def _nested(depth: int) -> object:
    doc: object = 1.0
    for _ in range(depth):
        doc = [doc]
    return doc


@pytest.mark.parametrize("doc", [
    {"a": [1.0, 2, "x", None, True, {"b": []}]},
    {"a": [1.0, float("inf")]},
    {"a": {"b": float("nan")}},
    ["x" * jsonfile.MAX_STRING],
    ["x" * (jsonfile.MAX_STRING + 1)],
    {"r": [jsonfile._Rejected("1e999 is out of range")]},
    _nested(jsonfile.MAX_DEPTH),
    _nested(jsonfile.MAX_DEPTH + 1),
    {"k": _nested(jsonfile.MAX_DEPTH - 1)},
    {"k": _nested(jsonfile.MAX_DEPTH)},
    (1.0, [np.float64("inf")]),
])  # fmt: skip
def test_limits_checked_without_paths_agree_with_the_walk(doc: object) -> None:
    problem = _first_problem(doc)
    assert jsonfile._within_limits(doc) == (problem is None)
    if problem is None:
        assert jsonfile.check_document(doc, "d.json") is doc
    else:
        with pytest.raises(TakeFormatError) as caught:
            jsonfile.check_document(doc, "d.json")
        assert str(caught.value) == f"d.json: {problem}"


@pytest.mark.float_dispatch
def test_evaluating_many_instants_a_chunk_at_a_time_gives_each_instants_floats(
        monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    anim = synthesize([{"foot": "left", "start": 0.0, "end": 0.5, "x": 0.0, "y": 0.0, "heading_deg": 0.0},
                       {"foot": "right", "start": 0.4, "end": 1.1, "x": 0.2, "y": 0.4, "heading_deg": 10.0},
                       {"foot": "left", "start": 1.0, "end": 1.6, "x": 0.0, "y": 0.9, "heading_deg": 35.0}])
    monkeypatch.setattr(keyframes, "_CHUNK", 7)  # many chunks, the last one short
    times = np.linspace(-0.5, 2.5, 60)
    for track in anim.tracks.values():
        columns = keyframes.track_columns(track)
        at_once = keyframes._evaluate_columns(columns, times)
        rates = keyframes._evaluate_columns(columns, times, velocity=True)
        # NumPy's kernels against the per-instant arithmetic: within 1e-12 (m, m/s, degrees), not bit for bit.
        np.testing.assert_allclose(at_once, [list(evaluate(track, t)) for t in times.tolist()], rtol=0, atol=1e-12)
        np.testing.assert_allclose(rates, [list(evaluate_velocity(track, t)) for t in times.tolist()], rtol=0,
                                   atol=1e-12)  # fmt: skip
    lone = Track("lone", [Key(1.0, (1.0, 2.0, 3.0), 4.0)])
    assert keyframes._evaluate_columns(keyframes.track_columns(lone), times).tolist() == [[1.0, 2.0, 3.0, 4.0]] * 60


def test_float32_accessors_made_a_block_at_a_time_are_the_same_bytes(monkeypatch: pytest.MonkeyPatch) -> None:
    rows = np.random.default_rng(5).standard_normal((50, 4)) * 1e30
    rows[7, 1] = -0.0
    whole = gltf._Buffer()
    whole.add(rows, "VEC4", "rows")
    monkeypatch.setattr(gltf, "_ADD_ROWS", 6)
    blocks = gltf._Buffer()
    blocks.add(rows, "VEC4", "rows")
    # bytes-ok: the float32 rounding of the same doubles (IEEE, exact)
    assert bytes(blocks.data) == bytes(whole.data) == rows.astype("<f4").tobytes()
    assert blocks.views == whole.views and blocks.accessors == whole.accessors
    rows[31, 2] = 1e39  # beyond float32: named by its row, as before
    with pytest.raises(ValueError, match=r"rows: element 31 is not a finite float32"):
        gltf._Buffer().add(rows, "VEC4", "rows")


def test_quaternions_seen_in_gltf_axes_are_those_of_the_converted_matrices() -> None:
    rng = np.random.default_rng(6)
    angles = rng.uniform(-180.0, 180.0, (3, 500, 8))
    x, y = skeleton.rot_x(np.radians(angles[1])), skeleton.rot_y(np.radians(angles[2]))
    m = ik.rot_z(angles[0]) @ x @ y  # any rotations
    c = gltf._WORLD_TO_GLTF
    expected = rig.quaternions(c @ m @ c.T)
    got = gltf._quaternions_to_gltf(rig.quaternions(m))
    np.testing.assert_allclose(got * np.sign(np.sum(got * expected, axis=-1, keepdims=True)), expected, atol=1e-12)
