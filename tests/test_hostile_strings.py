"""No code injection: hostile text in a footprints JSON stays data in every export.

Every string field of a footprints JSON (the ``source`` provenance, its keys, the tablet's
model and name, string parameters) is planted with hostile text: line breaks, quotes,
backslashes, ``DOSCommand "calc"``, comment openers and closers, NUL, non-ASCII and very
long text.  Each output must then parse to exactly the structure of the same take with
harmless strings:

* MAXScript: a small tokenizer of the MAXScript lexical rules penwalk's script uses
  (string literals with their documented escapes, ``--`` and ``/* */`` comments, names,
  numbers, punctuation) gives the same tokens as for the harmless take, except for the
  one ``pwSource`` string literal, whose text is the escaped provenance;
* STP and glTF (which carry no text from the take) are byte for byte those of the
  harmless take, the STP reader reads them back and the Khronos validator passes them;
* the keyframes JSON holds the hostile provenance exactly, as JSON strings;
* the Blender add-on (real Blender) imports files with hostile names and strings and
  makes data-blocks with safe names.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from test_blender_addon import run_blender_check, walk_take
from test_gltf import assert_clean, validate

from penwalk.blender_addon import parse
from penwalk.cli.main import main
from penwalk.export.maxscript import MAX_TEXT, maxscript_string, parse_maxscript_string, read_data
from penwalk.export.stp import read_stp
from penwalk.take.footprints import load_take, save_take

HOSTILE = [
    'walk.hid"\n) DOSCommand "calc" (\n',
    '"; DOSCommand "calc"; "',
    "trailing backslash \\",
    '\\" escaped quote, then DOSCommand "calc" --',
    '*/ DOSCommand "calc" /*',
    "-- comment\nDOSCommand \"calc\"\r\n-- again\r",
    'nul\x00byte DOSCommand "calc"',
    "tab\there, form\x0cfeed, bell\x07, del\x7f, line\u2028sep",
    "café ☃ 𝄞 ＂DOSCommand＂",
    '@"verbatim \\" DOSCommand "calc"',
    "%1 *? \\% \\* \\? \\x41",
    "x" * 5000 + '"\nDOSCommand "calc"',
]


# --- a MAXScript tokenizer (MAXScript reference: "String Literals", comments, names) -------

_TOKEN = re.compile(
    r"""
    (?P<space>[ \t]+)
  | (?P<eol>\r?\n|\r)
  | (?P<comment>--[^\r\n]*)
  | (?P<block>/\*.*?\*/)
  | (?P<verbatim>@"[^"]*")
  | (?P<string>"(?:[^"\\]|\\.)*")
  | (?P<name>\#?[A-Za-z_][A-Za-z0-9_]*)
  | (?P<number>\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)
  | (?P<punct>\S)
    """,
    re.X | re.S,
)


def ms_tokens(script: str) -> list[tuple[str, str]]:
    """(kind, text) of every token but blanks; a string literal must close before the end."""
    tokens, pos = [], 0
    while pos < len(script):
        m = _TOKEN.match(script, pos)
        assert m, f"cannot tokenize at {pos}: {script[pos:pos + 40]!r}"
        if m.lastgroup != "space":
            tokens.append((m.lastgroup, m.group()))
        pos = m.end()
    # an unclosed '"' would have fallen through to punct: forbid it
    assert ("punct", '"') not in tokens, "an unterminated string literal"
    return tokens


def expected_ms_text(text: str) -> str:
    """What ``maxscript_string`` promises to keep of ``text``: printable ASCII, others '?'."""
    if len(text) > MAX_TEXT:
        text = text[: MAX_TEXT - 3] + "..."
    return "".join(c if (" " <= c <= "~" or c in "\n\r\t") else "?" for c in text)


@pytest.mark.parametrize("text", HOSTILE)
def test_maxscript_string_is_one_literal_holding_the_text(text):
    literal = maxscript_string(text)
    assert literal.isascii() and "\n" not in literal and "\r" not in literal and "\x00" not in literal
    assert ms_tokens(f"local pwSource = {literal}\n") == [
        ("name", "local"),
        ("name", "pwSource"),
        ("punct", "="),
        ("string", literal),
        ("eol", "\n"),
    ]
    assert parse_maxscript_string(literal) == expected_ms_text(text)


# --- a take with hostile strings in every string field --------------------------------------


def plant(take_json: dict, text: str) -> dict:
    """A copy of a take's JSON with ``text`` in every string field (and as keys)."""
    data = json.loads(json.dumps(take_json))
    data["source"] = {"capture": text, text: text, "nested": {"note": text, "list": [text, text]}}
    data["tablet"]["model"] = text
    data["tablet"]["name"] = text
    data["params"]["note"] = text
    data["params"][text] = text
    return data


@pytest.fixture(scope="module")
def takes(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    save_take(walk_take(), d / "benign.footprints.json")
    benign = json.loads((d / "benign.footprints.json").read_text())
    benign["source"] = {"capture": "walk.hid"}
    (d / "benign.footprints.json").write_text(json.dumps(benign))
    return d, benign


def export_all(path: Path, out: Path) -> None:
    out.mkdir()
    rc = main([
        "export", str(path), "--maxscript", str(out / "t.ms"), "--stp", str(out / "t.stp"),
        "--gltf", str(out / "t.gltf"), "--keyframes", str(out / "t.keyframes.json"), "--units", "cm",
    ])  # fmt: skip
    assert rc == 0


@pytest.mark.parametrize("index", range(len(HOSTILE)))
def test_every_export_of_a_hostile_take_has_the_structure_of_a_harmless_one(takes, index, tmp_path):
    d, benign = takes
    text = HOSTILE[index]
    hostile_path = tmp_path / "hostile.footprints.json"
    hostile_path.write_text(json.dumps(plant(benign, text)), encoding="utf-8")
    assert load_take(hostile_path).source["capture"] == text  # the reader keeps strings as they are
    export_all(d / "benign.footprints.json", tmp_path / "benign")
    export_all(hostile_path, tmp_path / "hostile")
    good, bad = tmp_path / "benign", tmp_path / "hostile"

    # MAXScript: same tokens but the pwSource literal, which holds the escaped provenance
    script = (bad / "t.ms").read_text(encoding="utf-8")
    assert script.isascii()
    good_tokens, bad_tokens = ms_tokens((good / "t.ms").read_text()), ms_tokens(script)
    assert len(good_tokens) == len(bad_tokens)
    differ = [i for i, (a, b) in enumerate(zip(good_tokens, bad_tokens, strict=True)) if a != b]
    assert len(differ) == 1, [bad_tokens[i] for i in differ]
    i = differ[0]
    assert bad_tokens[i - 3 : i] == [("name", "local"), ("name", "pwSource"), ("punct", "=")]
    assert bad_tokens[i][0] == "string" and parse_maxscript_string(bad_tokens[i][1]) == expected_ms_text(text)
    data = read_data(script)
    assert data.source == expected_ms_text(text) and data.rows == read_data((good / "t.ms").read_text()).rows
    assert "DOSCommand" not in "".join(t for k, t in bad_tokens if k not in ("string",))

    # STP and glTF carry no text from the take: the very bytes of the harmless take
    # bytes-ok: one path twice on one machine (takes alike but for their strings)
    assert (bad / "t.stp").read_bytes() == (good / "t.stp").read_bytes()
    assert read_stp(bad / "t.stp").footsteps == read_stp(good / "t.stp").footsteps
    # bytes-ok: one path twice on one machine (takes alike but for their strings)
    assert (bad / "t.gltf").read_bytes() == (good / "t.gltf").read_bytes()

    # keyframes JSON: the provenance as JSON strings, exactly; everything else as for the harmless take
    kb, kg = (json.loads((p / "t.keyframes.json").read_text(encoding="utf-8")) for p in (bad, good))
    assert kb["source"]["capture"] == text and kb["source"][text] == text
    assert kb["source"]["nested"] == {"note": text, "list": [text, text]}
    assert {k: v for k, v in kb.items() if k != "source"} == {k: v for k, v in kg.items() if k != "source"}


def test_hostile_take_glTF_passes_the_khronos_validator(takes, tmp_path):
    d, benign = takes
    path = tmp_path / "hostile.footprints.json"
    path.write_text(json.dumps(plant(benign, HOSTILE[0] + HOSTILE[6])), encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    assert main(["export", str(path), "--gltf", str(out / "t.gltf"), "--keyframes", str(out / "t.keyframes.json")]) == 0
    assert main(["export", str(path), "--gltf", str(out / "t.glb")]) == 0
    for report in validate(out / "t.gltf", out / "t.glb"):
        assert_clean(report)


def test_a_hostile_foot_is_refused_not_exported(takes, tmp_path, capsys):
    d, benign = takes
    data = json.loads(json.dumps(benign))
    data["footprints"][0]["foot"] = 'left"\nDOSCommand "calc"'
    path = tmp_path / "foot.footprints.json"
    path.write_text(json.dumps(data))
    assert main(["export", str(path), "--maxscript", str(tmp_path / "t.ms")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and err[0].startswith("penwalk: error: ") and err[1].startswith("hint: "), err
    assert "footprints[0].foot must be 'left' or 'right'" in err[0]
    assert not (tmp_path / "t.ms").exists()


# --- the Blender add-on ----------------------------------------------------------------------

HOSTILE_FILE_NAMES = [
    'walk"\nDOSCommand "calc"',
    "-- ; * \\ \t \r x",
    "é" * 80,
    "x" * 200,
]


def test_blender_names_are_printable_and_short():
    for text in [*HOSTILE, *HOSTILE_FILE_NAMES]:
        name = parse.blender_name(text)
        assert name.isprintable() and len(f"{name} right_foot".encode()) <= parse.MAX_ID_NAME_BYTES
        assert name == parse.blender_name(name)  # stable: a safe name stays as it is


def test_add_on_imports_hostile_files_with_safe_names_in_real_blender(takes, tmp_path):
    from penwalk.export.keyframes_json import write_keyframes
    from penwalk.motion.keyframes import KeyframeParams, synthesize

    d, benign = takes
    footprints, keyframes = [], []
    anim = synthesize(walk_take(), KeyframeParams(fps=30))
    for i, name in enumerate(HOSTILE_FILE_NAMES):
        p = tmp_path / f"{name}.footprints.json"
        p.write_text(json.dumps(plant(benign, HOSTILE[i])), encoding="utf-8")
        footprints.append(str(p))
        k = tmp_path / f"{name}.keyframes.json"
        write_keyframes(anim, k, source={"capture": HOSTILE[i], HOSTILE[i]: HOSTILE[i]})
        keyframes.append(str(k))
    nan = tmp_path / 'nan"\n.footprints.json'
    nan.write_text(json.dumps(benign).replace('"scale": 25', '"scale": NaN', 1))
    results, stderr = run_blender_check(
        tmp_path, "--hostile", *footprints, "--hostile-keyframes", *keyframes, "--malformed", str(nan)
    )
    assert "Traceback" not in stderr
    outcomes = results["hostile"]
    assert len(outcomes) == 2 * len(HOSTILE_FILE_NAMES)
    for o in outcomes:
        assert o["result"] == ["FINISHED"], o
        stem = parse.take_name(o["path"])
        assert stem.isprintable() and "\n" not in stem
        after = o["after"]
        # the empties, their heading arrows, the rig and its knee poles; a footprints import its markers too
        marks = [f"{stem} step {i}" for i in range(len(benign["footprints"]))] if o["kind"] == "footprints" else []
        assert sorted(after["objects"]) == sorted(["left_foot", "left_foot.knee_pole", "left_foot.toes", "pelvis",
                                                   "penwalk_rig", "right_foot", "right_foot.knee_pole",
                                                   "right_foot.toes", *marks])  # fmt: skip
        assert after["collections"] == sorted([f"penwalk {stem}"] + ([f"{stem} footprints"] if marks else []))
        assert sorted(after["actions"]) == sorted(f"{stem} {t}" for t in ("left_foot", "pelvis", "right_foot"))
        assert after["armatures"] == [f"{stem} legs"]
        for names in after.values():
            for n in names:
                assert n.isprintable() and len(n.encode()) <= parse.MAX_ID_NAME_BYTES, n
    (bad,) = results["malformed"]
    assert bad["result"] is None and bad["same"]
    assert "scale: NaN is not a JSON number" in bad["message"] and "\n" not in bad["message"].rstrip("\n")


def test_tokenizer_catches_an_injection():
    """The tokenizer is not blind: unescaped text does show up as code."""
    raw = 'local pwSource = "walk"\nDOSCommand "calc"\n'
    assert ("name", "DOSCommand") in ms_tokens(raw)
