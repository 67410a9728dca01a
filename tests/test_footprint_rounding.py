"""A take's footprints JSON rounds a column at a time (``footprints._rounded``) to exactly what ``round`` gives.

``Take.to_json`` rounds each field of every footprint at once; ``Footprint.to_json``, one
footprint, by ``round`` itself: the two must be the same numbers, of the same types.
"""

import json
import math

import numpy as np
import pytest

from penwalk.take.footprints import Footprint, Take, _rounded

DIGITS = (0, 1, 4, 6, 9, 12, 15, 22, 23)


def awkward_values():
    """Floats of every magnitude and sign, half-way decimals, the edges of exactness, non-floats."""
    rng = np.random.default_rng(26)
    floats = np.concatenate([
        rng.normal(size=40000) * 10.0 ** rng.integers(-10, 15, 40000),
        (np.arange(-5000, 5000) + 0.5) / 1e4,  # x.xxxx5: half-way in decimal, not quite in binary
        (np.arange(-5000, 5000) + 0.5) / 1e6,
        np.round(rng.normal(size=5000) * 1e4) / 1e4,  # already at 4 decimals
        [0.0, -0.0, 0.5, -0.5, 1.5, 2.5, -2.5, 1e-300, -1e-300, 5e-324, 1e300, -1e300, 2.0**52, 2.0**52 + 0.5,
         2.0**53, 2.0**53 + 2, 1e22, 1e23, math.nan, math.inf, -math.inf, 0.1 + 0.2, 9013.240734, 1.0000005],
    ]).tolist()  # fmt: skip
    return [*floats, 0, 7, -3, True, False, 2**60]


@pytest.mark.parametrize("digits", DIGITS)
def test_a_column_rounds_to_what_round_gives(digits):
    values = awkward_values()
    got = _rounded(values, digits)
    expected = [round(v, digits) for v in values]
    # repr: the same double (NaN equal to NaN, -0.0 told from 0.0) and the same type (an int stays an int)
    assert [(type(g), repr(g)) for g in got] == [(type(e), repr(e)) for e in expected]


def test_a_takes_footprints_json_is_each_footprints_own():
    take = Take.new(model="XD-0912-U", scale=25, fps=30)
    rng = np.random.default_rng(7)
    for i in range(2000):
        start = float(rng.uniform(0, 9000)) if i % 7 else i  # now and then an int, as a caller may give
        take.add(Footprint(i, "left" if i % 2 else "right", start, start + 0.5 + (i % 5) * 1e-7,
                           float(rng.uniform(-10, 310)), (i % 300) + 0.00005 * (i % 3), float(rng.normal(0, 90)),
                           serial=1 + i % 2, pressure_peak=float(rng.random())))  # fmt: skip
    document = take.to_json()["footprints"]
    each = [fp.to_json() for fp in take.footprints]
    assert json.dumps(document) == json.dumps(each)  # the same text: the same numbers, of the same types


def awkward_take(n=1300):
    """``n`` footprints (several of ``save_take``'s chunks) with warnings, a gait and a synthetic one."""
    take = Take.new(model="XD-0912-U", scale=25, fps=30)
    rng = np.random.default_rng(8)
    for i in range(n):
        start = i * 0.6 + float(rng.uniform(0, 0.1))
        fp = take.add(Footprint(i, "left" if i % 2 else "right", start, start + 0.45, float(rng.uniform(-10, 310)),
                                float(rng.uniform(0, 240)), float(rng.normal(0, 90)), serial=1 + i % 2))  # fmt: skip
        fp.warnings = ["stride: 1.9 m, \"long\"\n"] if i % 97 == 0 else []
        fp.gait = "walk" if i % 3 else None
        fp.synthetic = i == 700
    take.pauses = [{"start": 1.0, "end": 2.5, "held": True}]
    return take


def test_a_saved_take_is_the_text_of_its_document_its_footprints_streamed(tmp_path):
    from penwalk.formats.jsonfile import dumps_json
    from penwalk.take.footprints import save_take

    take = awkward_take()
    save_take(take, tmp_path / "t.footprints.json")
    assert (tmp_path / "t.footprints.json").read_text() == dumps_json(take.to_json(), "t.json") + "\n"
    empty = Take.new(model="XD-0912-U")
    save_take(empty, tmp_path / "e.footprints.json")
    assert (tmp_path / "e.footprints.json").read_text() == dumps_json(empty.to_json(), "e.json") + "\n"


def test_a_footprint_json_cannot_hold_in_a_late_chunk_is_named_and_nothing_is_written(tmp_path):
    from penwalk.errors import ParameterError
    from penwalk.take.footprints import save_take

    take = awkward_take()
    take.footprints[1100].x_mm = math.nan
    with pytest.raises(ParameterError, match=r"footprints\[1100\]\.x_mm is nan"):
        save_take(take, tmp_path / "t.footprints.json")
    assert list(tmp_path.iterdir()) == []
