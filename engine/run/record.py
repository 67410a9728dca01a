"""The recorder stage: a take's capture as it is recorded, its pause marks, and its files.

>>> import asyncio, os, tempfile
>>> from penwalk.run.pipeline import TakeConfig, run_take
>>> from penwalk.run.record import write_take_files
>>> from penwalk.simulate.intuos import simulate_walk
>>> from penwalk.sources import MemoryReplaySource
>>> walk = simulate_walk(path="straight", steps=2, seed=4)
>>> stem = os.path.join(tempfile.mkdtemp(), "walk")
>>> session = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, TakeConfig(output=stem), save=False))
>>> [os.path.basename(p) for p in write_take_files(session)]
['walk.footprints.json']

What a take leaves on disk, in one place: ``CaptureTee`` (the live capture, written by the
consumer so disk writes never touch the reader), ``mark_pauses`` (pause marks a replay
follows) and ``write_take_files`` (the footprints JSON, checked first by ``save_checked_take``,
a replay's copy of what was replayed, the sample table; staged with the exports in an
``OutputPlan``).  Fed by ``penwalk.run.pipeline``; never reaches back into it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import IO, Any

import numpy as np

from .. import _native
from .._dtypes import RAW_DTYPE, SAMPLE_DTYPE
from ..errors import OutputError
from ..formats.hidrecord import pause_comment
from ..sources.base import DEFAULT_RING_CAPACITY
from ..take.checks import check_take
from ..take.footprints import save_take
from .fileio import active_plan, atomic_open

TEE_BATCH = 8192  # raw reports moved per drain of the tee's ring
COPY_BLOCK = 1 << 20  # bytes read at a time copying a replayed capture


class CaptureTee:
    """Every raw report of a live source, written to a capture by the consumer (a ``sources.ReportSink``).

    The recorder stage makes it and hands it to the source (``FdSource(fd, tee=...)``,
    ``HidapiSource(tablet, tee=...)``): the source knows only the sink it is given.

    The producer (the native reader thread, or the hidapi read thread) pushes each
    report as read, stamped like its samples, into ``ring`` (``RAW_DTYPE`` records in
    sample-sized slots); the consumer empties it on each wake, so disk writes never touch
    the producer.  With the extension the lines are formatted and held in C (``lines``, a
    ``penwalk._intuos.CaptureLines``, which the native reader runs in its own wake call)
    and handed to the ``CaptureWriter`` when due (``hand_on``: at the writer's flush
    interval, or before anything else is written to it); else each drain writes them.
    ``quantize`` truncates sample times to the capture's whole microseconds from its first
    report, so that replaying the capture reproduces the take exactly.
    """

    def __init__(self, writer: Any, capacity: int = DEFAULT_RING_CAPACITY) -> None:
        self.writer = writer
        self.ring = _native.make_ring(capacity)
        self.lines: Any = None
        if hasattr(writer, "append_lines"):  # a CaptureWriter (tests may hand a writer of their own)
            self.lines = _native.make_capture_lines(self.ring, writer.flush_interval_s, *writer.held_lines_state())
        if self.lines is not None:
            writer.hold(self._collect)
        else:
            self._buffer = np.zeros(min(capacity, TEE_BATCH), SAMPLE_DTYPE)
            self._raw = self._buffer.view(RAW_DTYPE)  # made once: a view per wake costs more than the write
            self._first_report_ns: int | None = None

    @property
    def first_report_ns(self) -> int | None:
        """The take's first report's time, once drained."""
        return self.lines.first_report_ns if self.lines is not None else self._first_report_ns

    def drain(self) -> None:
        """Write every report waiting in the ring (consumer side); held lines only when due."""
        if self.lines is not None:
            if self.lines.drain():
                self.hand_on()
            return
        while True:
            n = self.ring.drain_into(self._buffer)
            if not n:
                break
            if self._first_report_ns is None:
                self._first_report_ns = int(self._raw["t_ns"][0])
            self.writer.write_raw(self._raw, n)  # the batch's lines in one call and one write
        self.writer.flush_if_due()

    def hand_on(self) -> None:
        """Write the held lines and flush the capture (the lines said they are due)."""
        self.writer.flush()  # which collects them first (``CaptureWriter.hold``)
        self.lines.flushed()  # the second counts from the flush, as the writer's own policy

    def _collect(self) -> None:
        lines = self.lines
        if lines.pending:
            text, n, clamped = lines.take()
            self.writer.append_lines(text, n, lines.first_report_ns, lines.last_rel_ns, clamped)

    def quantize(self, batch: np.ndarray) -> np.ndarray:
        """Sample times in the capture's resolution (whole microseconds from its first report)."""
        first = self.first_report_ns
        if first is not None:
            _native.quantize_times(batch, first)
        return batch


def mark_pauses(session: Any, writer: Any) -> None:
    """Mark each pause and resume of ``session`` in the capture ``writer`` (a comment line with its time)."""
    session.on_pause_change = lambda paused, t: writer.comment(pause_comment(paused, t))


def save_checked_take(take: Any, path: str | os.PathLike[str]) -> None:
    """Check ``take`` (its warnings and pauses set afresh, ``penwalk.take.checks``), then save it as it is.

    The one way a take's stage saves its footprints: the checks run here, before the save,
    and ``penwalk.take.footprints.save_take`` only serialises what it is given.
    """
    check_take(take)
    save_take(take, path)


def write_take_files(session: Any) -> list[Path]:
    """Save what the take has so far; returns the paths written (all atomic).

    Inside an ``OutputPlan`` (``penwalk.run.fileio``) the files are staged into it and
    renamed together with the take's exports.  Called outside one (Ctrl+S during a
    take) for a session bound to its take's plan (``session.output_plan``, set by the
    CLI), they are saved at once by that plan's rules (``OutputPlan.checkpoint``): a
    name someone else took since the take was checked is never replaced, and the
    refusal is said on stderr instead of ending the take.  A replay's ``TAKE.hid``
    (``.evemu``, ``.pointer.jsonl``) holds exactly what was replayed (``copy_replayed_part``).
    """
    plan = getattr(session, "output_plan", None)
    if plan is None or active_plan() is not None:
        return _write_take_files(session)
    try:
        with plan.checkpoint() as saving:
            _write_take_files(session)
    except OutputError as exc:
        print(f"penwalk: not saved now: {exc}", file=sys.stderr)
        return []
    return saving.written


def _write_take_files(session: Any) -> list[Path]:
    written: list[Path] = []
    cfg = session.config
    fp_path = cfg.footprints_path
    if fp_path is not None:
        save_checked_take(session.take, fp_path)
        written.append(fp_path)
    hid = cfg.path(cfg.capture_suffix)
    if hid is not None and cfg.capture_copy_from is not None:
        src = Path(cfg.capture_copy_from)
        if not (hid.exists() and os.path.samefile(src, hid)):  # a plan refuses that; the library keeps it
            with atomic_open(hid, "wb") as out:
                copy_replayed_part(src, out, session._source)
        written.append(hid)
    if session.full_frame or session.has_samples:
        npz = cfg.path(".samples.npz")
        if npz is not None:
            from ..fullframe.samples import save_samples

            save_samples(npz, session.samples(), t0_ns=session.t0_ns or 0, tablet=session.tablet.to_json())
            written.append(npz)
    editor = getattr(session, "editor", None)  # footstep edits made in the window (docs/edits.md)
    if editor is not None and (edits := editor.save()) is not None:
        written.append(edits)
    if session.on_save is not None:
        session.on_save()
    return written


def copy_replayed_part(src: str | os.PathLike[str], out: IO[bytes], source: Any) -> None:
    """Copy what ``source``, a replay of the capture ``src``, fed to its take: replayed, the copy gives its footprints.

    All of ``src`` when the replay ran to its end; what it had fed when it was stopped.

    A source that says how many bytes of its input it fed (``fed_end``: the header, then
    whole evemu frames or pointer-log lines) has the file's first ``fed_end`` bytes copied;
    a hid-recorder replay says how many reports (``reports``): ``copy_replayed_capture``.
    Copied in blocks: a long take's capture is never held whole.
    """
    end = getattr(source, "fed_end", None)
    if end is None:
        copy_replayed_capture(src, out, getattr(source, "reports", None))
        return
    with open(src, "rb") as f:
        while end > 0 and (block := f.read(min(COPY_BLOCK, end))):
            out.write(block)
            end -= len(block)


def copy_replayed_capture(src: str | os.PathLike[str], out: IO[bytes], reports: int | None = None) -> int:
    """Copy a capture's lines up to its ``reports``-th ``E:`` line (all of them if None).

    Header and comment lines before that event are kept, and after the last event too
    when every report was replayed; a last line cut off without its newline (a take
    that ended mid-write) is not copied, since it was not replayed.  So the copy is the
    capture of exactly what a (perhaps interrupted) replay fed to the segmenter.  The
    file is copied in blocks of whole lines, the events counted by ``bytes.count``: a
    long take's capture is never held whole, nor split into lines in Python.

    Returns:
        The number of ``E:`` lines copied.
    """
    copied = 0
    tail = b""  # whole lines after the last copied event: written only if another event is copied
    partial = b""  # a line whose end is in the next block
    with open(src, "rb") as f:
        while chunk := f.read(COPY_BLOCK):
            block = partial + chunk
            end = block.rfind(b"\n") + 1
            block, partial = block[:end], block[end:]
            events = block.count(b"\nE:") + block.startswith(b"E:")  # a block starts at a line's start
            if reports is not None and copied + events > reports:
                keep = reports - copied  # this block's events still copied
                if keep == 0:  # the lines before its first event: the header, or a tail dropped
                    if not copied:
                        out.write(block[: _event_start(block, 0)])
                    return copied
                out.write(tail)
                out.write(block[: block.index(b"\n", _event_start(block, keep - 1)) + 1])
                return reports
            if events:
                last = block.rfind(b"\nE:") + 1  # 0 when the only event starts the block
                stop = block.index(b"\n", last) + 1
                out.write(tail)
                out.write(block[:stop])
                tail = block[stop:]
                copied += events
            elif copied:
                tail += block
            else:
                out.write(block)
    out.write(tail)  # every event was copied: the lines after the last one too (not a cut-off last line)
    return copied


def _event_start(block: bytes, k: int) -> int:
    """Where the ``k``-th (from 0) ``E:`` line of a block of whole lines starts."""
    at = 0 if block.startswith(b"E:") else block.index(b"\nE:") + 1
    for _ in range(k):
        at = block.index(b"\nE:", at) + 1
    return at
