"""Bad JSON input is one clean error, and no JSON penwalk writes holds NaN or an infinity.

Each damaged footprints JSON goes through ``penwalk export`` (in a subprocess, as a user
runs it): exit 2, exactly one ``penwalk: error:`` line naming the file and the field, one
``hint:`` line, no traceback, and no output file created.  The same files through the
keyframes reader, the height calibration and the Blender add-on's parser raise their
one-line errors.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from test_blender_addon import walk_take

from penwalk.blender_addon import parse
from penwalk.errors import ParameterError, TakeFormatError
from penwalk.export.keyframes_json import keyframes_to_json, read_keyframes, write_keyframes
from penwalk.formats.jsonfile import MAX_DEPTH, MAX_STRING, dumps_json, loads_json, write_json
from penwalk.fullframe.calib import HeightCalibration
from penwalk.motion.keyframes import KeyframeParams, synthesize
from penwalk.take.footprints import load_take, save_take

GOOD = json.loads(json.dumps(walk_take().to_json()))


def text_of(data: dict) -> str:
    return json.dumps(data)


def mutated(path: tuple, value_text: str) -> str:
    """The good take's JSON with the value at ``path`` replaced by raw JSON text."""
    data = json.loads(json.dumps(GOOD))
    node = data
    for p in path[:-1]:
        node = node[p]
    marker = "__PENWALK_MARKER__"
    node[path[-1]] = marker
    return json.dumps(data).replace(f'"{marker}"', value_text)


# (file bytes, what the error line must contain)
BAD_FILES = {
    "non-utf8": (b'{"format": "penwalk.footprints", "version": 1, "source": {"capture": "\xff\xfe"}}',
                 "not UTF-8 text (byte 70 is 0xff"),
    "deep": (b'{"format": "penwalk.footprints", "version": 1, "source": ' + b"[" * 100_000 + b"]" * 100_000 + b"}",
             "nested deeper than"),
    "deep-but-parsable": (
        b'{"format": "penwalk.footprints", "version": 1, "source": ' + b"[" * 200 + b"]" * 200 + b"}",
        "nested deeper than 32 levels"),
    "int-1e309": (mutated(("footprints", 0, "serial"), "1" + "0" * 309).encode(),
                  "footprints[0].serial: the integer '1000000000"),
    "huge-digits": (mutated(("scale",), "9" * 100_000).encode(), "scale: the integer '999999"),
    "float-overflow": (mutated(("footprints", 2, "x_mm"), "1e309").encode(),
        "footprints[2].x_mm: '1e309' is out of range"),
    "float32-overflow": (mutated(("footprints", 2, "x_mm"), "1e39").encode(),
                         "footprints[2].x_mm is 1e+39; it must be at least -100000 and at most 100000"),
    "infinite-fps": (mutated(("fps",), "1e308").encode(), "fps is 1e+308; it must be above 0 and at most 4800"),
    "zero-fps": (mutated(("fps",), "0").encode(), "fps is 0; it must be above 0"),
    "nan": (mutated(("footprints", 1, "start"), "NaN").encode(), "footprints[1].start: NaN is not a JSON number"),
    "infinity": (mutated(("duration",), "-Infinity").encode(), "duration: -Infinity is not a JSON number"),
    "nan-in-source": (mutated(("source",), '{"paused": [[0, NaN]]}').encode(), "source.paused[0][1]: NaN"),
    "string-scale": (mutated(("scale",), '"25"').encode(), "scale must be a number, not a text"),
    "bool-start": (mutated(("footprints", 0, "start"), "true").encode(),
        "footprints[0].start must be a number, not a boolean"),
    "string-slide": (mutated(("footprints", 0, "slide"), '"false"').encode(),
        "footprints[0].slide must be true or false"),
    "list-tablet": (mutated(("tablet",), "[1, 2]").encode(), "tablet must be an object, not a list"),
    "footprints-object": (mutated(("footprints",), "{}").encode(), "footprints must be a list, not an object"),
    "serial-negative": (mutated(("footprints", 0, "serial"), "-1").encode(), "footprints[0].serial is -1"),
    "binding-key": (mutated(("bindings",), '{"left pen\\n": "left"}').encode(), "bindings: key 'left pen\\n' is not"),
    "binding-foot": (mutated(("bindings",), '{"1": "middle"}').encode(), "bindings['1'] must be 'left' or 'right'"),
    "params-object": (mutated(("params",), '{"tilt": {"a": 1}}').encode(), "params.tilt must be a number, text"),
    # What full-frame synthesis reads of the segmentation's params (float(None) was a traceback there).
    "min-tilt-null": (mutated(("params", "min_tilt"), "null").encode(), "params.min_tilt must be a number, not null"),
    "tilt-sideways": (mutated(("params", "tilt"), '"sideways"').encode(),
                      "params.tilt must be 'forward' or 'backward', not 'sideways'"),
    "width-zero": (mutated(("tablet", "width_mm"), "0").encode(), "tablet.width_mm is 0"),
    "version-text": (mutated(("version",), '"1\\nDOSCommand"').encode(), "unsupported version '1\\nDOSCommand'"),
    "truncated": (text_of(GOOD)[:-40].encode(), "invalid JSON"),
    "bom": (b"\xef\xbb\xbf" + text_of(GOOD).encode(), "invalid JSON (Unexpected UTF-8 BOM"),
    "not-a-take": (b'[1, 2, 3]', "not a penwalk footprints file"),
}  # fmt: skip


def run_cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    cmd = [sys.executable, "-m", "penwalk", *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_export_of_a_bad_footprints_json_is_one_error_and_a_hint(tmp_path, case):
    raw, message = BAD_FILES[case]
    take = tmp_path / "bad.footprints.json"
    take.write_bytes(raw)
    out = tmp_path / "out"
    out.mkdir()
    proc = run_cli("export", str(take), "--maxscript", str(out / "t.ms"), "--gltf", str(out / "t.glb"),
                   "--keyframes", str(out / "t.keyframes.json"), "--stp", str(out / "t.stp"))  # fmt: skip
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert len(lines) == 2, proc.stderr[-2000:]
    assert lines[0].startswith(f"penwalk: error: {take}") and message in lines[0], lines[0][:300]
    assert lines[1].startswith("hint: ")
    assert len(lines[0]) < 400  # a 100 000-digit number is not echoed back
    assert list(out.iterdir()) == [] and sorted(os.listdir(tmp_path)) == ["bad.footprints.json", "out"]
    # the default exports beside the take (no output option) are not written either
    proc = run_cli("export", str(take))
    assert proc.returncode == 2 and sorted(os.listdir(tmp_path)) == ["bad.footprints.json", "out"]


def test_a_file_name_with_a_line_break_stays_on_the_error_line(tmp_path):
    take = tmp_path / 'walk\nDOSCommand "calc".footprints.json'
    take.write_bytes(BAD_FILES["nan"][0])
    proc = run_cli("export", str(take), "--maxscript", str(tmp_path / "t.ms"))
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2 and len(lines) == 2, proc.stderr
    assert 'walk\\nDOSCommand "calc".footprints.json: footprints[1].start: NaN' in lines[0]
    assert not (tmp_path / "t.ms").exists()


def test_a_fifo_or_a_directory_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "fifo.footprints.json"
    os.mkfifo(fifo)
    with pytest.raises(TakeFormatError, match="not a regular file"):
        load_take(fifo)
    with pytest.raises(TakeFormatError, match="not a regular file"):
        load_take(tmp_path)


@pytest.mark.parametrize("case", ["non-utf8", "deep", "int-1e309", "huge-digits", "nan", "infinite-fps", "bool-start"])
def test_the_add_on_gives_the_same_one_line_reasons(tmp_path, case):
    raw, message = BAD_FILES[case]
    take = tmp_path / "bad.footprints.json"
    take.write_bytes(raw)
    with pytest.raises(parse.ParseError) as err:
        parse.load_footprints(take)
    text = str(err.value)
    assert text.startswith("bad.footprints.json: ") and message in text and "\n" not in text, text[:300]


KEYFRAME_CASES = [
    (lambda t: t.replace('"fps": 30\n', '"fps": 1e308\n', 1), "params.fps is 1e+308; it must be above 0 and at most"),
    (lambda t: t.replace('"t": 0.2', '"t": NaN', 1), "NaN is not a JSON number"),
    (lambda t: t.replace('"t": 0.2', '"t": 1e300', 1), "keys[0].t is 1e+300; at most 1e+07"),
    (lambda t: t.replace('"heading_deg": 0.0', '"heading_deg": 1e39', 1), "heading_deg is 1e+39; at most 1e+15"),
    (lambda t: t.replace('"t": 0.2', '"t": ' + "1" * 5000, 1), "the integer '1111"),
]


@pytest.mark.parametrize("mutate, message", KEYFRAME_CASES)
def test_bad_keyframes_json_is_refused_by_engine_and_add_on(tmp_path, mutate, message):
    path = tmp_path / "bad.keyframes.json"
    write_keyframes(synthesize(walk_take(), KeyframeParams(fps=30)), path, indent=1)  # mutated by text
    text = path.read_text()
    assert mutate(text) != text
    path.write_text(mutate(text))
    with pytest.raises(TakeFormatError) as engine:
        read_keyframes(path)
    with pytest.raises(parse.ParseError) as addon:
        parse.load_keyframes(path)
    for err in (engine.value, addon.value):
        assert message in str(err) and "\n" not in str(err), str(err)[:300]
    assert engine.value.hint


def test_bad_height_calibrations_are_one_line_errors(tmp_path):
    good = HeightCalibration.default().to_json()
    cases = {
        "nan.json": json.dumps(good).replace('"out_of_range_mm": 15.0', '"out_of_range_mm": NaN'),
        "text.json": json.dumps({**good, "distance": ["0", "1"]}),
        "source.json": json.dumps({**good, "source": ["not", "text"]}),
        "deep.json": '{"format": "penwalk.height-calibration", "x": ' + "[" * 50_000 + "]" * 50_000 + "}",
        "latin1.json": json.dumps({**good, "source": "r\u00e9gle"}, ensure_ascii=False).encode("latin-1"),
    }
    reasons = {
        "nan.json": "out_of_range_mm: NaN is not a JSON number",
        "text.json": "distance[0] must be a number, not a text",
        "source.json": "source must be a text, not a list",
        "deep.json": "nested deeper than",
        "latin1.json": "not UTF-8 text",
    }
    for name, content in cases.items():
        p = tmp_path / name
        p.write_bytes(content if isinstance(content, bytes) else content.encode())
        with pytest.raises(TakeFormatError) as err:
            HeightCalibration.load(p)
        assert reasons[name] in str(err.value) and err.value.hint, str(err.value)[:300]


# --- writing: never NaN or an infinity ---------------------------------------------------------


def test_dumps_json_refuses_nan_and_infinities_naming_the_field():
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ParameterError, match=r"cannot write out.json: tracks.pelvis\[1\] is (nan|inf|-inf)"):
            dumps_json({"tracks": {"pelvis": [0.0, bad]}}, "out.json")
    deep: list = []
    for _ in range(MAX_DEPTH + 5):
        deep = [deep]
    with pytest.raises(ParameterError, match="nested deeper"):
        dumps_json({"x": deep}, "out.json")
    assert loads_json(dumps_json(GOOD, "x.json")) == GOOD


def test_no_writer_puts_nan_into_json(tmp_path):
    take = walk_take()
    take.source = {"paused": [[0.0, math.nan]]}
    with pytest.raises(ParameterError, match=r"source.paused\[0\]\[1\] is nan"):
        save_take(take, tmp_path / "t.footprints.json")
    anim = synthesize(walk_take(), KeyframeParams(fps=30))
    with pytest.raises(ParameterError, match=r"source.speed is inf"):
        write_keyframes(anim, tmp_path / "t.keyframes.json", source={"speed": math.inf})
    assert json.loads(json.dumps(keyframes_to_json(anim)))  # the good one is plain JSON
    assert list(tmp_path.iterdir()) == []


def test_every_json_write_in_the_owned_modules_goes_through_dumps_json():
    """json.dump(s) appears in engine/ only in the one helper and in files owned elsewhere."""
    root = Path(__file__).resolve().parent.parent / "engine"
    users = sorted(
        str(p.relative_to(root))
        for p in root.rglob("*.py")
        if "json.dump" in p.read_text(encoding="utf-8") and p.name != "jsonfile.py"
    )
    owned = ("export/", "blender_addon/", "take/footprints.py", "fullframe/samples.py", "fullframe/calib.py")
    assert not [u for u in users if u.startswith(owned)], users


# --- issue 20, outcome 10: our own limits never refuse our own output --------------------------


def test_the_string_limit_guards_reading_never_writing():
    text = "x" * (4 * MAX_STRING)
    written = dumps_json({"buffers": [{"uri": text}]}, "t.gltf")  # our own data: any length
    pieces: list[str] = []
    write_json(pieces.append, {"uri": text}, "t.gltf")
    assert json.loads(written)["buffers"][0]["uri"] == text and json.loads("".join(pieces))["uri"] == text
    with pytest.raises(TakeFormatError, match=rf"buffers\[0\].uri: a text of {4 * MAX_STRING} characters"):
        loads_json(written, "hostile.json")  # a file read: held to the limit


def long_take(steps: int):
    """A take of ``steps`` alternating footprints walking a wide circle (a long take's glTF: megabytes)."""
    from penwalk.take.footprints import Footprint, Take

    take = Take.new(model="XD-0912-U", scale=25, fps=30)
    cx, cy = take.mapping.width_mm / 2, take.mapping.height_mm / 2
    for i in range(steps):
        foot = "left" if i % 2 == 0 else "right"
        angle = math.radians(i * 360.0 / 60)  # once round every 60 steps
        radius = 80.0 + (-4.0 if foot == "left" else 4.0)
        x, y = cx + radius * math.cos(angle), cy - radius * math.sin(angle)
        take.add(Footprint(0, foot, 0.2 + 0.5 * i, 0.82 + 0.5 * i, x, y, math.degrees(angle),
                           serial=1 if foot == "left" else 2))  # fmt: skip
    return take


def test_the_embedded_gltf_of_a_long_take_is_written_and_valid(tmp_path, capsys):
    """`export --gltf t.gltf` of 12 steps failed: "buffers[0].uri a text of 66917 characters (at most 65536)"."""
    from test_gltf import assert_clean, validate

    from penwalk.cli.main import main

    for steps in (16, 400):  # 12 steps made 66917 characters then; 16 are over the limit with any motion model
        take = tmp_path / f"walk{steps}.footprints.json"
        save_take(long_take(steps), take)
        out = tmp_path / f"walk{steps}.gltf"
        assert main(["export", str(take), "--gltf", str(out)]) == 0, capsys.readouterr().err
        uri = json.loads(out.read_text())["buffers"][0]["uri"]
        assert uri.startswith("data:application/octet-stream;base64,") and len(uri) > MAX_STRING
        (report,) = validate(out)
        assert_clean(report)
    assert len(uri) > 20 * MAX_STRING  # the long take: megabytes in one string
