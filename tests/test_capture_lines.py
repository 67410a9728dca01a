"""The capture tee's lines held in C (``_intuos.CaptureLines``): their bytes, their order, their flushes.

Hand-made raw records go through a ``CaptureTee`` on a ``CaptureWriter`` with the extension's
held lines, and the capture must be the one ``CaptureWriter.write`` per report makes, pause
comments where they were written; the held lines reach the file at a flush (the writer's
interval), before a comment, and at close.  Without the extension (or a writer that is not a
``CaptureWriter``) each drain is written by ``write_raw`` (tests/test_capture_tee_batch.py).
"""

import io
import sys
from pathlib import Path

import numpy as np
import pytest

from penwalk import _native
from penwalk.formats.hidrecord import CaptureWriter
from penwalk.run.record import CaptureTee

sys.path.insert(0, str(Path(__file__).parent))
from test_capture_tee_batch import BATCHES, HEADER, _Flushes, _one_by_one  # noqa: E402

needs_native = pytest.mark.skipif(not _native.NATIVE, reason="the extension is not built")


def _push(tee, batch):
    for t_ns, report in batch:
        assert tee.ring.push(_native.raw_record(t_ns, report)) == 1


@needs_native
def test_the_tee_writes_what_one_write_per_report_writes_comments_in_place():
    comments = {0: "paused 5.01", 2: "resumed 1234005.0"}
    buf = io.BytesIO()
    writer = CaptureWriter(buf, *HEADER)
    tee = CaptureTee(writer, capacity=64)
    assert tee.lines is not None  # the extension's route
    for i, batch in enumerate(BATCHES):
        _push(tee, batch)
        tee.drain()
        if i in comments:
            writer.comment(comments[i])  # after the held lines of the reports before it
    writer.close()  # the last held lines, then the file closed
    expected, clamped, written = _one_by_one(BATCHES, comments)
    assert buf.getvalue() == expected  # bytes-ok: integer text, one code path on one machine
    assert (writer.clamped, writer.reports_written) == (clamped, written)
    assert tee.first_report_ns == BATCHES[0][0][0]


@needs_native
def test_held_lines_wait_for_the_interval_then_reach_the_file_in_one_flush():
    out = _Flushes()
    writer = CaptureWriter(out, *HEADER, flush_interval_s=3600.0)
    tee = CaptureTee(writer, capacity=64)
    header = len(out.getvalue())
    _push(tee, BATCHES[0])
    tee.drain()
    assert len(out.getvalue()) == header and tee.lines.pending > 0 and not tee.lines.due  # held in C
    writer.flush()  # a flush collects them first
    assert out.flushed[-1] == len(out.getvalue()) > header
    assert tee.lines.pending == 0
    writer.close()


@needs_native
def test_lines_are_due_at_once_with_a_zero_interval():
    from penwalk._intuos import CaptureLines, Ring

    ring = Ring(64)
    lines = CaptureLines(ring, 0.0)
    assert not lines.drain() and lines.first_report_ns is None  # nothing held: never due
    ring.push(_native.raw_record(7_000, b"\x01\x02"))
    assert lines.drain() and lines.lines == 1
    text, n, clamped = lines.take()
    assert (text, n, clamped) == (b"E: 0.000000 2 01 02\n", 1, 0)
    assert (lines.pending, lines.due, lines.first_report_ns) == (0, False, 7_000)


@needs_native
def test_the_interval_counts_from_the_flush_not_from_a_comments_collect():
    out = _Flushes()
    writer = CaptureWriter(out, *HEADER, flush_interval_s=3600.0)
    tee = CaptureTee(writer, capacity=64)
    _push(tee, BATCHES[0])
    tee.drain()
    writer.comment("paused 5.01")  # the held lines go first, into the writer's buffer: no flush
    flushes = len(out.flushed)
    _push(tee, BATCHES[1])
    assert not tee.lines.drain() and len(out.flushed) == flushes  # still within the interval of the last flush
    tee.hand_on()  # as the source does when due: everything reaches the file, the interval restarts
    assert out.flushed[-1] == len(out.getvalue()) and not tee.lines.due
    writer.close()


@needs_native
def test_lines_go_on_from_the_writers_state_and_refuse_bad_arguments():
    from penwalk._intuos import CaptureLines, Reader, Ring

    ring = Ring(64)
    lines = CaptureLines(ring, 1.0, 1_000_000, 5_000_000)
    ring.push(_native.raw_record(2_000_000, b""))  # before the last line's time: held at it, counted
    lines.drain()
    assert lines.take() == (b"E: 0.005000 0 \n", 1, 1)
    with pytest.raises(ValueError):
        CaptureLines(ring, -1.0)
    with pytest.raises(ValueError):
        CaptureLines(ring, 1.0, None, -1)
    import socket

    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    try:
        reader = Reader(a.fileno(), Ring(64), raw_ring=Ring(64))
        with pytest.raises(ValueError):
            reader.tee_lines(lines)  # formats another ring than the reader's tee
    finally:
        a.close()
        b.close()


def test_a_writer_without_held_lines_state_gets_the_python_route():
    class Plain:
        def write_raw(self, raw, n):
            self.n = n

        def flush_if_due(self):
            return False

    tee = CaptureTee(Plain(), capacity=64)
    assert tee.lines is None
    _push(tee, BATCHES[1])
    tee.drain()
    assert tee.writer.n == len(BATCHES[1]) and tee.first_report_ns == BATCHES[1][0][0]
    batch = np.zeros(1, _native.SAMPLE_DTYPE)
    batch["t_ns"] = BATCHES[1][0][0] + 1999
    assert int(tee.quantize(batch)["t_ns"][0]) == BATCHES[1][0][0] + 1000
