"""The native row formatter (``format_rows``) writes what ``%r`` / ``%s`` write, byte for byte.

The keyframes JSON writer hands it its compact key rows; the pure build (and any row
holding a value it does not write) keeps the Python route, so the file is the same text
either way.
"""

import dataclasses
import json

import numpy as np
import pytest

from penwalk import _native
from penwalk.export import keyframes_json
from penwalk.export.keyframes_json import keyframes_to_json, write_keyframes
from penwalk.motion.keyframes import KeyColumns, KeyframeParams, synthesize

native_only = pytest.mark.skipif(not _native.NATIVE, reason="the native extension is not built")

# Floats whose text is easy to get wrong: signed zero, the smallest subnormal, the switch
# from fixed to exponent form (1e16, 1e-4 / 1e-5), a sum that is not what it reads, the
# integers where doubles stop being every integer (2**53), the largest double.
AWKWARD = [
    -0.0, 0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e16, 9999999999999998.0, 1e22, 0.1 + 0.2,
    123456789012345680.0, 1e-7, 1e-5, 1e-4, 0.0001 - 1e-20, 0.001, 1e15, 1e15 + 1.0, 2.0**53, 2.0**53 - 1.0,
    -(2.0**53) + 1.0, 2.0**53 + 2.0, 2.0**63, -(2.0**63), 1.7976931348623157e308, -1.5, 1 / 3, 2 / 3,
    100.0, -7.0, 0.5, 1e300 * 1.5, 12345.678,
]  # fmt: skip
# Ints, which ``%r`` and ``%s`` both write as their digits (a key may hold them).
INTS = [0, 1, -7, 2**53 + 1, -(2**63), 2**63, 10**30, -(10**30)]


def template_of(pieces, conversions):
    """The ``%`` template that ``pieces`` and ``conversions`` stand for."""
    return "".join(p + "%" + c for p, c in zip(pieces, conversions, strict=False)) + pieces[-1]


def python_text(pieces, conversions, rows, sep):
    return sep.join(template_of(pieces, conversions) % row for row in rows)


PIECES = ('{"a":', ',"b":', ',"c":[', "],", "}")
CONVERSIONS = "rrrs"


def awkward_rows():
    """Each awkward value alone, twice in a row (one object), the row before's again, beside ints and "null"."""
    rows = []
    for x in AWKWARD:
        rows.append((x, x, -x, "null"))  # the same object twice in one row
        rows.append((x, 1.0, x, 3))  # the row before's value again, in columns 0 and 2
        rows.append((float(repr(x)), x * 1.0, 0.0, "null"))  # equal values, other objects
    rows += [(i, float(i), i, i) for i in INTS]
    return rows


@native_only
def test_awkward_floats_are_their_repr():
    rows = awkward_rows()
    for sep in (",", "", ";\n"):
        assert _native.format_rows(PIECES, CONVERSIONS, rows, sep) == python_text(PIECES, CONVERSIONS, rows, sep)
    # One by one as well: each value's text is exactly float.__repr__'s.
    for x in AWKWARD:
        assert _native.format_rows(("", ""), "r", [(x,)], ",") == repr(x)


@native_only
def test_many_floats_of_every_magnitude_are_their_repr():
    rng = np.random.default_rng(13)
    values = np.concatenate([
        rng.normal(size=20000) * 10.0 ** rng.integers(-30, 30, 20000),
        np.round(rng.normal(size=5000) * 1e6),  # whole numbers
        rng.integers(-(2**53), 2**53, 5000).astype(np.float64),
        np.repeat(rng.normal(size=500), 7),  # runs of one value, row after row
        np.nextafter(10.0 ** np.arange(-20, 21), np.inf), np.nextafter(10.0 ** np.arange(-20, 21), -np.inf),
    ]).tolist()  # fmt: skip
    rows = list(zip(values, values[1:] + [0.0], strict=True))
    assert _native.format_rows(("[", ",", "]"), "rr", rows, ",") == python_text(("[", ",", "]"), "rr", rows, ",")


@native_only
def test_values_met_again_rows_apart_are_their_repr():
    # A text written earlier in the call is copied for the same value met again (by its bits:
    # -0.0 is not 0.0), among more distinct values than the cache has slots.
    rng = np.random.default_rng(14)
    pool = [*AWKWARD, *rng.normal(size=9000).tolist(), 0.0, -0.0]
    values = [pool[i] for i in rng.integers(0, len(pool), 60000)]
    rows = list(zip(values[0::3], values[1::3], values[2::3], strict=True))
    pieces = ("[", ",", ",", "]")
    assert _native.format_rows(pieces, "rrr", rows, ",") == python_text(pieces, "rrr", rows, ",")


@native_only
@pytest.mark.parametrize(
    "value",
    [float("nan"), float("inf"), -float("inf"), True, False, np.float64(0.5), np.int64(3), None, [1.0], "0.5",
     type("Sub", (float,), {})(0.5)],  # fmt: skip
    ids=repr,
)
def test_what_it_does_not_write_gives_none(value):
    # NaN and infinities are not JSON, bools and NumPy scalars are texts of their own:
    # the caller's Python route writes (or refuses) them.  A str only goes where %s is.
    rows = [(0.25, 1.0, 2.0, "null"), (value, 1.0, 2.0, "null")]
    assert _native.format_rows(PIECES, CONVERSIONS, rows, ",") is None


@native_only
def test_rows_that_are_not_tuples_of_the_right_length_give_none():
    assert _native.format_rows(PIECES, CONVERSIONS, [(1.0, 2.0, 3.0)], ",") is None
    assert _native.format_rows(PIECES, CONVERSIONS, [[1.0, 2.0, 3.0, "null"]], ",") is None
    assert _native.format_rows(PIECES, CONVERSIONS, [], ",") == ""


@native_only
def test_a_template_that_does_not_add_up_is_refused():
    with pytest.raises(ValueError, match="conversions need"):
        _native.format_rows(("a", "b"), "rr", [(1.0, 2.0)], ",")
    with pytest.raises(ValueError, match="'r' or 's'"):
        _native.format_rows(("a", "b", "c"), "rd", [(1.0, 2.0)], ",")
    with pytest.raises(UnicodeEncodeError):
        _native.format_rows(("\u00e9", ""), "r", [(1.0,)], ",")


@pytest.mark.skipif(_native.NATIVE, reason="the pure build's answer")
def test_the_pure_build_leaves_the_rows_to_the_caller():
    assert _native.format_rows(PIECES, CONVERSIONS, awkward_rows(), ",") is None


def awkward_animation():
    """A long take's animation (its pelvis as ``KeyColumns``) with awkward floats in keys of every track."""
    steps = [{"foot": "left" if i % 2 == 0 else "right", "start": 0.45 * i, "end": 0.45 * i + 0.6,
              "x": 0.1 * (-1) ** (i + 1), "y": 0.31 * i, "heading_deg": 175.0 + 7.3 * i}
             for i in range(600)]  # fmt: skip
    anim = synthesize(steps, KeyframeParams(fps=30.0))
    assert isinstance(anim.tracks["pelvis"].keys, KeyColumns)
    for name in ("left_foot", "pelvis"):
        keys = anim.tracks[name].keys
        for n, x in enumerate(AWKWARD):
            j = 5 + 3 * n
            keys[j] = dataclasses.replace(keys[j], position=(x, -x, keys[j].position[2]), heading_deg=x,
                                          out_tangent=(x, 0.0, x), heading_in_tangent=x)  # fmt: skip
    return anim


def test_the_keyframes_file_is_the_same_text_natively_or_not(tmp_path, monkeypatch):
    anim = awkward_animation()
    native, python = tmp_path / "native.keyframes.json", tmp_path / "python.keyframes.json"
    write_keyframes(anim, native)
    with monkeypatch.context() as patch:  # the Python route alone, as in the pure build
        patch.setattr(keyframes_json, "NATIVE", False)
        patch.setattr(keyframes_json, "format_rows", lambda *args: None)
        write_keyframes(anim, python)
    # bytes-ok: text of the very same doubles (shortest repr, no arithmetic)
    assert native.read_bytes() == python.read_bytes()
    assert native.read_text() == json.dumps(keyframes_to_json(anim), separators=(",", ":")) + "\n"


def test_keys_holding_ints_bools_and_numpy_scalars_are_written_as_json_writes_them(tmp_path):
    # Values format_rows leaves alone (a bool, a NumPy scalar) send their chunk to the json
    # module's route; ints it writes itself: either way the text json.dumps gives.
    anim = awkward_animation()
    keys = anim.tracks["right_foot"].keys
    keys[0] = dataclasses.replace(keys[0], time_s=0, heading_deg=7, footprint=4)
    keys[2] = dataclasses.replace(keys[2], heading_out_tangent=np.float64(0.1 + 0.2))
    keys[3] = dataclasses.replace(keys[3], heading_in_tangent=True)
    path = tmp_path / "walk.keyframes.json"
    write_keyframes(anim, path)
    assert path.read_text() == json.dumps(keyframes_to_json(anim), separators=(",", ":")) + "\n"


# --- the indented documents (``write_indented``, behind ``jsonfile.write_json``) -------------


def awkward_document():
    """A document of every JSON type at several depths, with texts json escapes and awkward floats."""
    texts = ["", "left", 'a "quoted" \\ text', "tab\there\nnewline", "\u00e9\u4e2d\U0001f600", "\x7f\x00", "~ ok"]
    return {
        "floats": AWKWARD,
        "ints": INTS,
        "texts": texts,
        "flags": [True, False, None],
        "empty": {"list": [], "dict": {}, "tuple": ()},
        "tuple": (1, 2.5, ("x",)),
        "nested": [{"k": [{"deep": [[[]]]}]}],
        **{t: i for i, t in enumerate(texts)},
    }


@native_only
@pytest.mark.parametrize("indent", [0, 1, 2, 4])
def test_an_indented_document_is_the_text_json_writes(indent):
    doc = awkward_document()
    pieces = []
    assert _native.write_indented(pieces.append, doc, indent, 32) is True
    assert "".join(pieces) == json.dumps(doc, indent=indent)


@native_only
def test_a_long_document_is_handed_over_in_pieces():
    doc = {"footprints": [{"index": i, "x": i / 7, "warnings": ["w"] * (i % 3)} for i in range(5000)]}
    pieces = []
    assert _native.write_indented(pieces.append, doc, 1, 32, 4096) is True
    assert len(pieces) > 10 and max(map(len, pieces)) < 8192  # streamed: never the whole text at once
    assert "".join(pieces) == json.dumps(doc, indent=1)


@native_only
@pytest.mark.parametrize(
    "value",
    [float("nan"), float("inf"), np.float64(0.5), np.int64(3), type("Sub", (float,), {})(0.5), {1: "int key"},
     {"a": {"b": {}}}, object()],  # fmt: skip
    ids=repr,
)
def test_a_document_it_does_not_write_plainly_is_left_to_json_before_any_text(value):
    # Not JSON as it stands (NaN, a NumPy scalar, a non-str key ...) or deeper than allowed:
    # False, and nothing was written, so json's own route writes (or refuses) it whole.
    pieces = []
    doc = {"ok": [1.0, "x"], "bad": [value]}
    assert _native.write_indented(pieces.append, doc, 1, 3) is False
    assert pieces == []


def test_write_json_writes_the_text_json_writes_in_either_build():
    from penwalk.formats.jsonfile import write_json

    doc = awkward_document()
    pieces = []
    write_json(pieces.append, doc, "doc.json")
    assert "".join(pieces) == json.dumps(doc, indent=1)


@native_only
def test_the_plain_check_accepts_what_write_indented_writes_and_nothing_else():
    # dumps_json's fast path (``_check_writable``) asks it before walking the document in
    # Python; it must refuse every document write_indented refuses.
    assert _native.plain_document(awkward_document(), 32) is True
    for value in [float("nan"), float("inf"), np.float64(0.5), {1: "int key"}, {"a": {"b": {}}}, object()]:
        assert _native.plain_document({"ok": [1.0, "x"], "bad": [value]}, 3) is False, value


# A NumPy float is named as a float: the user reads "nan", not NumPy's repr "np.float64(nan)".
@pytest.mark.parametrize("bad, message", [(float("nan"), r"is nan,"), (float("-inf"), r"is -inf,"),
                                          (np.float64("nan"), r"is nan,")])
def test_dumps_json_names_the_field_json_cannot_hold_in_either_build(bad, message):
    from penwalk.errors import ParameterError
    from penwalk.formats.jsonfile import dumps_json

    with pytest.raises(ParameterError, match=r"cannot write take.json: tracks\.pelvis\[1\] " + message):
        dumps_json({"tracks": {"pelvis": [0.0, bad]}}, "take.json")
    assert dumps_json(awkward_document(), "take.json") == json.dumps(awkward_document(), indent=1)
