"""penwalk.take.status: report rates per pen over the last second and the latency percentile."""

import numpy as np
import pytest

from penwalk import SAMPLE_DTYPE, Kind
from penwalk.take.status import LiveStatus, p99


@pytest.mark.parametrize("n", [1, 2, 7, 500])
def test_p99_is_numpys_99th_percentile(n):
    values = np.random.default_rng(n).exponential(2.0, n)
    assert p99(__import__("collections").deque(values.tolist())) == pytest.approx(np.percentile(values, 99),
                                                                                 rel=1e-12)


def _batch(serial, times_ms, kind=Kind.PEN):
    b = np.zeros(len(times_ms), SAMPLE_DTYPE)
    b["t_ns"] = np.asarray(times_ms, np.int64) * 1_000_000
    b["serial"], b["kind"] = serial, kind
    return b


def test_rates_count_data_reports_of_the_last_second_per_pen_and_known_pens_without_any_are_0():
    status = LiveStatus()
    status.observe(_batch(1, [0], kind=Kind.ENTER))  # proximity records are not reports of a pen's motion
    status.observe(_batch(2, [500]))  # long ago by the end
    status.observe(_batch(1, range(600, 2600, 10)))  # 100/s for two seconds
    assert status.reports_per_s([1, 2, 3]) == {1: 100.0, 2: 0.0, 3: 0.0}


def test_latency_is_none_until_a_live_batch_brings_one():
    status = LiveStatus()
    status.observe(_batch(1, [0]))
    assert status.latency_p99_ms() is None
    status.observe(_batch(1, [10]), latency_ms=1.5)
    assert status.latency_p99_ms() == 1.5


def test_batches_noted_and_settled_later_count_as_batches_observed_one_by_one():
    """A live take notes each batch (``note``, one C call) and settles them in bulk: the same status."""
    observed, noted = LiveStatus(), LiveStatus()
    for i in range(3000):  # three seconds at 1000 reports/s, noted without a settle
        batch = _batch(1, [i])
        observed.observe(batch, latency_ms=0.001 * (i % 97))
        noted.note((int(batch["t_ns"][-1]), batch, 0.001 * (i % 97)))
    assert noted.reports_per_s([1]) == observed.reports_per_s([1]) == {1: 1000.0}
    assert noted.latency_p99_ms() == observed.latency_p99_ms()
