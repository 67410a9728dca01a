"""The native hid-recorder `E:` line parser against a plain Python parse, and its error reports."""

import os
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

if os.environ.get("PENWALK_PUREPYTHON") == "1":
    pytest.skip("PENWALK_PUREPYTHON=1: the native parser is not used", allow_module_level=True)
_intuos = pytest.importorskip("penwalk._intuos", reason="native extension not built")
parse = _intuos.parse_hidrecord_events

FIXTURE = os.path.join(os.path.dirname(__file__), "fixtures", "penpartner-hidrecord.txt")  # copy of the shared fixture
EVENT = re.compile(r"E:[ \t]+(\d+)\.(\d{6})[ \t]+(\d+)((?:[ \t]+[0-9a-fA-F]{2})*)[ \t]*\r?")


def python_parse(text, first_line=1):
    """Independent plain-Python reading of docs/protocol.md section 8, for comparison."""
    times, rows, lengths = [], [], []
    consumed = 0
    pos = 0
    for line in text.split(b"\n")[:-1]:  # complete lines only
        s = line.decode()
        if s.strip() == "" or s.startswith("#"):
            pass
        elif s.startswith("E:"):
            m = EVENT.fullmatch(s)
            assert m, f"python_parse got a malformed line {s!r}"
            data = bytes(int(x, 16) for x in m.group(4).split())
            assert int(m.group(3)) == len(data) <= 64
            times.append(int(m.group(1)) * 1_000_000_000 + int(m.group(2)) * 1000)
            row = np.zeros(64, np.uint8)
            row[: len(data)] = np.frombuffer(data, np.uint8)
            rows.append(row)
            lengths.append(len(data))
        else:
            break
        pos += len(line) + 1
        consumed = pos
    return times, rows, lengths, consumed


def event_line(t_us, data, padded, upper, spaces):
    sec, usec = divmod(t_us, 1_000_000)
    stamp = f"{sec:06d}.{usec:06d}" if padded else f"{sec}.{usec:06d}"
    sep = " " * spaces
    hexes = sep.join(f"{x:02X}" if upper else f"{x:02x}" for x in data)
    return f"E:{sep}{stamp}{sep}{len(data)}" + (sep + hexes if data else "")


line_st = st.one_of(
    st.tuples(
        st.just("E"),
        st.integers(0, 5_000_000),
        st.binary(min_size=0, max_size=64),
        st.booleans(),
        st.booleans(),
        st.integers(1, 2),
        st.booleans(),
    ),
    st.tuples(st.just("#"), st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=30)),
    st.tuples(st.just("blank"), st.sampled_from(["", "  ", "\t"])),
)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(line_st, max_size=40),
    st.sampled_from(["", "D: 0\n", "E: 1.0000", "R: 3 01 02 03\n"]),
    st.integers(1, 10_000),
)
def test_matches_python_parse_on_generated_text(lines, tail, first_line):
    out, t = [], 0
    for spec in lines:
        if spec[0] == "E":
            _, dt, data, padded, upper, spaces, crlf = spec
            t += dt  # non-decreasing times
            out.append(event_line(t, data, padded, upper, spaces) + ("\r" if crlf else ""))
        elif spec[0] == "#":
            out.append("# " + spec[1])
        else:
            out.append(spec[1])
    text = ("\n".join(out) + ("\n" if out else "") + tail).encode()
    times, reports, lengths, consumed, error = parse(text, first_line)
    p_times, p_rows, p_lengths, p_consumed = python_parse(text)
    assert error is None
    assert times.dtype == np.int64 and reports.dtype == np.uint8 and lengths.dtype == np.uint16
    assert reports.shape == (len(p_times), 64)
    assert times.tolist() == p_times and lengths.tolist() == p_lengths
    assert [r.tolist() for r in reports] == [r.tolist() for r in p_rows]
    assert consumed == p_consumed
    if tail.startswith(("D:", "R:")):
        assert text[consumed:] == tail.encode()  # stops before the header line, for the Python reader


def test_both_timestamp_paddings_and_zero_fill():
    text = b"E: 0.000000 3 02 c2 85\nE: 000001.500000 2 01 FF\n"
    times, reports, lengths, consumed, error = parse(text, 1)
    assert error is None and consumed == len(text)
    assert times.tolist() == [0, 1_500_000_000] and lengths.tolist() == [3, 2]
    assert reports[0, :4].tolist() == [2, 0xC2, 0x85, 0] and reports[1, :3].tolist() == [1, 255, 0]


def test_partial_last_line_is_left_for_the_next_chunk():
    text = b"# comment\nE: 0.000000 1 02\nE: 0.000100 2 0"
    times, _, _, consumed, error = parse(text, 1)
    assert error is None and len(times) == 1 and text[consumed:] == b"E: 0.000100 2 0"


@pytest.mark.parametrize(
    ("bad", "reason"),
    [
        ("E: 0.000000 3 02 c2", "fewer bytes than the length 3"),
        ("E: 0.000000 1 02 c2", "more bytes than the length 1"),
        ("E: 0.000000 2 02 zz", "byte 2 is not two hex digits"),
        ("E: 0.000000 2 02 c", "byte 2 is not two hex digits"),
        ("E: 0.000000 2 02 c2c", "byte 2 is not two hex digits"),
        ("E: 0.00000 1 02", "usec must be 6 digits"),
        ("E: 0.0000001 1 02", "usec must be 6 digits"),
        ("E: abc 1 02", "bad timestamp"),
        ("E: 0.000000 x 02", "bad report length"),
        ("E: 0.000000 65 " + " ".join(["00"] * 65), "report length 65 exceeds 64 bytes"),
        ("E:0.000000 1 02", "expected a space"),
        ("E: 0.000000", "bad report length"),
        ("E: 0.000001 1 02\nE: 0.000000 1 02", "time goes backwards"),
    ],
)
def test_malformed_line_reports_line_number_and_reason(bad, reason):
    head = "# header comment\nE: 0.000000 1 02\n\n"
    text = (head + bad + "\nE: 0.000002 1 02\n").encode()
    times, _, _, consumed, error = parse(text, 41)
    bad_lines = bad.split("\n")
    line_no = 41 + 3 + len(bad_lines) - 1
    assert error is not None, f"accepted {bad!r}"
    assert error[0] == line_no and reason in error[1], error
    assert len(times) == len(bad_lines)  # the events before the bad line are returned
    assert text[consumed:].startswith(bad_lines[-1].encode())


def test_penpartner_fixture_events():
    if not os.path.exists(FIXTURE):
        pytest.fail("tests/fixtures/penpartner-hidrecord.txt is missing")
    data = open(FIXTURE, "rb").read()
    start = data.index(b"\nE:") + 1  # the Python reader handles the header lines itself
    times, reports, lengths, consumed, error = parse(data[start:], 1)
    p_times, p_rows, p_lengths, p_consumed = python_parse(data[start:])
    assert error is None and len(times) == 874 == len(p_times)
    assert times.tolist() == p_times and lengths.tolist() == p_lengths == [8] * 874
    assert consumed == p_consumed
    assert reports[8, :8].tolist() == [0x02, 0x90, 0xE0, 0x04, 0x4C, 0x04, 0x00, 0x00]


def test_accepts_bytes_like_and_str():
    text = "E: 0.000000 1 02\n"
    for chunk in (text, text.encode(), bytearray(text.encode()), memoryview(text.encode())):
        assert parse(chunk, 1)[0].tolist() == [0]
    assert parse(b"", 1)[3] == 0
