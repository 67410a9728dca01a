"""SAMPLE_DTYPE and DECODER_COUNTERS against the C structs the compiler laid out."""

import os

import numpy as np
import pytest

from penwalk._dtypes import DECODER_COUNTERS, SAMPLE_DTYPE, SAMPLE_FIELDS, SAMPLE_SIZE

if os.environ.get("PENWALK_PUREPYTHON") == "1":
    pytest.skip("PENWALK_PUREPYTHON=1: the native extension is not used", allow_module_level=True)
_intuos = pytest.importorskip("penwalk._intuos", reason="native extension not built")


def test_sizeof_matches_itemsize():
    offsets = _intuos.sample_offsets()
    assert offsets["sizeof"] == SAMPLE_SIZE == SAMPLE_DTYPE.itemsize == _intuos.SAMPLE_SIZE


@pytest.mark.parametrize("field", SAMPLE_FIELDS)
def test_field_offset_and_size(field):
    offsets = _intuos.sample_offsets()
    dt, off = SAMPLE_DTYPE.fields[field][:2]
    assert off == offsets[field], f"{field}: dtype offset {off}, C offsetof {offsets[field]}"
    # The field's size is the gap to the next C field (fields are declared in order).
    ordered = sorted((v, k) for k, v in offsets.items() if k != "sizeof")
    nxt = [v for v, k in ordered if v > offsets[field]]
    assert dt.itemsize == (nxt[0] if nxt else offsets["sizeof"]) - offsets[field]


def test_reserved_bytes_are_the_tail():
    offsets = _intuos.sample_offsets()
    last = max(SAMPLE_DTYPE.fields[f][1] + SAMPLE_DTYPE.fields[f][0].itemsize for f in SAMPLE_FIELDS)
    assert offsets["reserved"] == last == 42


def test_decoder_counters_in_struct_order():
    offsets = _intuos.decoder_counter_offsets()
    assert set(offsets) == set(DECODER_COUNTERS)
    assert [offsets[name] for name in DECODER_COUNTERS] == [8 * i for i in range(len(DECODER_COUNTERS))]


def test_native_records_round_trip_through_dtype():
    dec = _intuos.Decoder()
    rec = dec.decode(bytes.fromhex("02c38529abcdef100000"), t_ns=-7)
    assert rec.dtype == SAMPLE_DTYPE
    raw = np.frombuffer(rec.tobytes(), np.uint8)
    assert raw[42:].tolist() == [0] * 6  # reserved bytes zero
    assert int(rec["t_ns"][0]) == -7 and int(rec["serial"][0]) == 0x9ABCDEF1 and int(rec["channel"][0]) == 1
