"""Keyframes JSON: versioned, documented, exact round trip, clear errors."""

import json
from pathlib import Path

import pytest

from penwalk.errors import TakeFormatError
from penwalk.export.keyframes_json import FORMAT, VERSION, keyframes_to_json, read_keyframes, write_keyframes
from penwalk.motion.keyframes import KeyframeParams, evaluate, synthesize


def walk():
    return [
        {
            "foot": "left" if i % 2 == 0 else "right",
            "start": 0.45 * i,
            "end": 0.45 * i + 0.6,
            "x": 0.1 * (-1) ** (i + 1),
            "y": 0.31 * i,
            "heading_deg": 175.0 + 7.3 * i,
        }
        for i in range(7)
    ]


@pytest.fixture
def anim():
    return synthesize(walk(), KeyframeParams(lift_m=0.07, pelvis_phase=0.3, pelvis_weight=0.55, fps=24.0))


def test_round_trip_is_exact(tmp_path, anim):
    path = tmp_path / "walk.keyframes.json"
    write_keyframes(anim, path, source={"take": "walk.footprints.json"})
    again = read_keyframes(path)
    assert again.params == anim.params
    for name, track in anim.tracks.items():
        assert again.tracks[name].keys == track.keys
        assert again.tracks[name].name == name
    assert [evaluate(again.tracks["pelvis"], t / 10) for t in range(40)] == [
        evaluate(anim.tracks["pelvis"], t / 10) for t in range(40)
    ]


def test_file_layout(tmp_path, anim):
    path = tmp_path / "walk.keyframes.json"
    write_keyframes(anim, path, source={"take": "walk.footprints.json"})
    data = json.loads(path.read_text())
    assert (data["format"], data["version"], data["units"], data["up"]) == ("penwalk.keyframes", 2, "m", "Z")
    assert data["fps"] == 24.0 and data["params"]["pelvis_weight"] == 0.55
    assert data["source"] == {"take": "walk.footprints.json"}
    assert list(data["tracks"]) == ["left_foot", "right_foot", "pelvis"]
    key = data["tracks"]["left_foot"]["keys"][1]
    assert set(key) == {
        "t",
        "position",
        "heading_deg",
        "in_tangent",
        "out_tangent",
        "heading_in_tangent",
        "heading_out_tangent",
        "footprint",
        "pitch_deg",
        "pitch_in_tangent",
        "pitch_out_tangent",
    }
    # The first footprint lands flat; its foot flat ends at 0.4 of it (0.24 s), then the heel rises.
    assert key["t"] == pytest.approx(0.24) and key["footprint"] == 0 and key["pitch_deg"] == 0.0
    # Lift-off: the walk faces about -Y (175 degrees) while stepping +Y, backward: it leaves from the heel, toes up.
    off = data["tracks"]["left_foot"]["keys"][3]
    assert (off["t"], off["pitch_deg"]) == (0.6, 30.0)
    assert off["out_tangent"][2] > 0 and off["pitch_out_tangent"] == 0.0


def test_documented_fields_match_the_doc():
    """docs/keyframes.md documents every field the writer emits."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "keyframes.md").read_text()
    data = keyframes_to_json(synthesize(walk()))
    fields = set(data) | set(data["params"]) | set(data["tracks"]["pelvis"]["keys"][0])
    missing = [f for f in sorted(fields) if f"`{f}`" not in doc]
    assert not missing, f"docs/keyframes.md does not mention {missing}"


def corrupt(tmp_path, anim, change):
    data = keyframes_to_json(anim)
    change(data)
    path = tmp_path / "bad.keyframes.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.update(format="penwalk.footprints"), "not a penwalk keyframes file"),
        (lambda d: d.update(version=3), "unsupported version 3"),
        (lambda d: d.update(version=True), "unsupported version True"),
        (lambda d: d.update(up="Y"), "up must be 'Z'"),
        (lambda d: d["tracks"].pop("pelvis"), "track 'pelvis' is missing"),
        (lambda d: d.pop("tracks"), "missing field 'tracks'"),
        (lambda d: d["tracks"]["left_foot"]["keys"][2].update(t=0.1), r"tracks.left_foot.keys\[2\].t 0.1 is not after"),
        (
            lambda d: d["tracks"]["right_foot"]["keys"][0].update(position=[1, 2]),
            r"keys\[0\].position must be a list of 3",
        ),
        (lambda d: d["tracks"]["pelvis"]["keys"][0].update(heading_deg="north"), "heading_deg must be a finite number"),
        (lambda d: d["params"].update(pelvis_weight=2.0), "KeyframeParams.pelvis_weight must be between 0 and 1"),
    ],
)
def test_bad_files_are_named(tmp_path, anim, change, message):
    path = corrupt(tmp_path, anim, change)
    with pytest.raises(TakeFormatError, match=message) as info:
        read_keyframes(path)
    assert str(path) in str(info.value)


def test_invalid_json_names_the_line(tmp_path):
    path = tmp_path / "broken.keyframes.json"
    path.write_text('{"format": "penwalk.keyframes",\n "version": 1,\n oops}\n')
    with pytest.raises(TakeFormatError, match=r"broken.keyframes.json:3: invalid JSON"):
        read_keyframes(path)


def test_constants():
    assert (FORMAT, VERSION) == ("penwalk.keyframes", 2)


FIXTURES = Path(__file__).resolve().parent / "fixtures" / "keyframes_v1"


@pytest.mark.parametrize("name", ["walk.keyframes.json", "fixed.keyframes.json"])
def test_version_1_files_written_by_the_earlier_penwalk_still_load(tmp_path, name):
    # Written by penwalk at main 20625ef (before the pitch channel): every key reads with pitch 0, the
    # params as the paper's flat feet (what made them), and a re-export writes them as version 2.
    path = FIXTURES / name
    old = json.loads(path.read_text())
    assert old["version"] == 1 and "pitch_deg" not in old["tracks"]["left_foot"]["keys"][0]
    anim = read_keyframes(path)
    assert anim.params.foot_mode == "flat" and anim.params.ankle_height_m == 0.0
    assert anim.params.pelvis_mode == old["params"]["pelvis_mode"]
    for track_name, track in anim.tracks.items():
        keys = old["tracks"][track_name]["keys"]
        assert [k.time_s for k in track.keys] == [k["t"] for k in keys]
        assert [list(k.position) for k in track.keys] == [k["position"] for k in keys]
        assert {(k.pitch_deg, k.pitch_in_tangent, k.pitch_out_tangent) for k in track.keys} <= {(0.0, 0.0, 0.0)}
    again = tmp_path / name
    write_keyframes(anim, again)
    assert json.loads(again.read_text())["version"] == 2
    assert read_keyframes(again).tracks == anim.tracks


def _long_anim():
    steps = [{"foot": "left" if i % 2 == 0 else "right", "start": 0.45 * i, "end": 0.45 * i + 0.6,
              "x": 0.1 * (-1) ** (i + 1), "y": 0.31 * i, "heading_deg": 175.0 + 7.3 * i}
             for i in range(1500)]  # fmt: skip
    return synthesize(steps, KeyframeParams(fps=30.0))


@pytest.mark.slow
@pytest.mark.parametrize("indent", [None, 0, 1, 2, 4])
def test_streamed_text_is_json_dumps_of_the_document(tmp_path, anim, indent):
    # Several chunks of keys (1500 footprints > CHUNK_KEYS) and the small take: byte for byte.
    for i, animation in enumerate((anim, _long_anim())):
        path = tmp_path / f"{i}.keyframes.json"
        source = {"take": "walk.footprints.json", "odd": 'a "quoted"\n\u2028 name'}
        write_keyframes(animation, path, source=source, indent=indent)
        doc = keyframes_to_json(animation, source)
        if indent is None:
            expected = json.dumps(doc, separators=(",", ":")) + "\n"
        else:
            expected = json.dumps(doc, indent=indent) + "\n"
        assert path.read_text() == expected
        assert read_keyframes(path).tracks["pelvis"].keys == animation.tracks["pelvis"].keys


def test_compact_by_default(tmp_path, anim):
    path = tmp_path / "walk.keyframes.json"
    write_keyframes(anim, path)
    text = path.read_text()
    assert text == json.dumps(json.loads(text), separators=(",", ":")) + "\n"  # no whitespace between tokens


def test_a_nan_in_a_key_is_named_and_nothing_written(tmp_path, anim):
    import dataclasses

    from penwalk.errors import ParameterError

    keys = anim.tracks["left_foot"].keys
    keys[1] = dataclasses.replace(keys[1], heading_deg=float("nan"))
    path = tmp_path / "walk.keyframes.json"
    with pytest.raises(ParameterError, match=r"tracks.*left_foot.*keys.*1.*heading_deg"):
        write_keyframes(anim, path)
    assert list(tmp_path.iterdir()) == []
