"""Print every decoded report of a capture, one line each (raw device units).

    penwalk decode walk.hid
    penwalk decode walk.evemu --csv -o walk.csv

A hid-recorder capture gives its decoded reports; an evemu capture or a pointer log its
sample records, in the same columns.  The columns, the counters on stderr and what is
refused: docs/cli.md, "penwalk decode"; -o FILE follows docs/outputs.md.
"""

from __future__ import annotations

import argparse
import sys
from typing import IO

import numpy as np

import penwalk

from .._dtypes import DECODER_COUNTERS, ERROR_COUNTERS, Kind
from ..errors import PenwalkError
from ..formats.hidrecord import CaptureReader
from ..run.fileio import OutputPlan, atomic_open
from ..tablets import find_tablet
from ._capture_args import OpenedCapture, add_capture_arguments, open_capture

CSV_HEADER = "t,channel,kind,serial,tool_id,x,y,pressure,tilt_x,tilt_y,distance,buttons,proximity"
_LABELS = [Kind(i).label for i in range(len(Kind))]
_TABLE_HEADER = (
    f"{'t':>12} {'channel':>7} {'kind':<8} {'serial':>10} {'tool_id':>8} {'x':>6} {'y':>6} {'pressure':>8} "
    f"{'tilt_x':>6} {'tilt_y':>6} {'distance':>8} {'buttons':>7} {'proximity':>9}"
)
_FIELDS = ("t_ns", "channel", "kind", "serial", "tool_id", "x", "y", "pressure", "tilt_x", "tilt_y", "distance",
           "buttons", "proximity")  # fmt: skip


class NotAnIntuosError(PenwalkError):
    """A capture whose reports the Intuos decoder rejects, every one."""

    hint = "penwalk reads Wacom Intuos (GD) / Intuos2 (XD) captures in Wacom mode (10-byte reports with id 2)"
    exit_status = 2


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``penwalk decode``."""
    p.add_argument("capture", metavar="CAPTURE", help="hid-recorder (.hid), evemu-record capture or pointer log")
    p.add_argument("--csv", action="store_true", help="comma-separated values with a header line")
    p.add_argument("-o", "--output", metavar="FILE", help="write to FILE (all or nothing) instead of stdout")
    p.add_argument("--force", action="store_true", help="with -o: replace FILE if it exists")
    p.add_argument("--allow-truncated", action="store_true",
                   help="ignore a last line cut off without its newline (a take that crashed)")  # fmt: skip
    add_capture_arguments(p)


def _decode_chunk(decoder, times: np.ndarray, reports: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Records of one chunk: the native batch call when there is one, else report by report."""
    if hasattr(decoder, "decode_array"):
        return decoder.decode_array(reports, lengths, times)
    return decoder.decode_many([row[:n].tobytes() for row, n in zip(reports, lengths, strict=False)], times.tolist())


def _seconds(t_ns: int) -> str:
    """Exact microsecond formatting (t_ns >= 0: counted from the first report)."""
    return f"{t_ns // 1_000_000_000}.{t_ns % 1_000_000_000 // 1000:06d}"


def write_records(records: np.ndarray, out: IO[str], csv: bool) -> None:
    """Write decoded records as CSV rows or table rows."""
    columns = [records[name].tolist() for name in _FIELDS]
    lines = []
    if csv:
        for t, ch, kind, serial, tool, x, y, p, tx, ty, dist, btn, prox in zip(*columns, strict=False):
            lines.append(
                f"{_seconds(t)},{ch},{_LABELS[kind]},{serial},{tool},{x},{y},{p},{tx},{ty},{dist},{btn},{prox}"
            )
    else:
        for t, ch, kind, serial, tool, x, y, p, tx, ty, dist, btn, prox in zip(*columns, strict=False):
            lines.append(f"{_seconds(t):>12} {ch:>7} {_LABELS[kind]:<8} {serial:>10} {tool:>#8x} {x:>6} {y:>6} "
                         f"{p:>8} {tx:>6} {ty:>6} {dist:>8} {btn:>7} {prox:>9}")  # fmt: skip
    if lines:
        out.write("\n".join(lines) + "\n")


def summary(stats: dict[str, int]) -> str:
    """One line of decoder counters: totals, then every non-zero error and ignored count."""
    parts = [f"{stats['reports']} reports, {stats['samples']} records"]
    errors = {name: stats[name] for name in ERROR_COUNTERS if stats[name]}
    parts.append("errors: " + (", ".join(f"{name[4:]} {n}" for name, n in errors.items()) if errors else "none"))
    others = [f"{name} {stats[name]}" for name in DECODER_COUNTERS
              if name not in ERROR_COUNTERS and name not in ("reports", "samples") and stats[name]]  # fmt: skip
    if others:
        parts.append(", ".join(others))
    return "; ".join(parts)


def _decode_samples(capture: OpenedCapture, out: IO[str], csv: bool) -> int:
    """``penwalk decode`` of an evemu capture or a pointer log: its sample records, one line each.

    Times count from the first record, as a hid-recorder capture's from its first report.
    """
    out.write((CSV_HEADER if csv else _TABLE_HEADER) + "\n")
    n, t0 = 0, None
    try:
        for records in capture.samples():
            if not len(records):
                continue
            if t0 is None:
                t0 = int(records["t_ns"][0])
            records = records.copy()
            records["t_ns"] -= t0
            write_records(records, out, csv)
            n += len(records)
    finally:
        out.flush()
        print(f"penwalk decode: {n} records ({capture.format.name} capture)", file=sys.stderr)
    return 0


def run(args: argparse.Namespace) -> int:
    """Decode the capture to stdout or ``-o FILE``; 0 on success."""
    if args.output is None:
        return decode_to(args, sys.stdout)
    plan = OutputPlan(inputs=[args.capture], force=args.force)
    plan.add(args.output, "-o")
    with plan, atomic_open(args.output, "w") as out:
        status = decode_to(args, out)
    print(f"penwalk decode: wrote {args.output}", file=sys.stderr)
    return status


def decode_to(args: argparse.Namespace, out: IO[str]) -> int:
    """Decode the capture into ``out``; 0 on success."""
    decoder = penwalk.Decoder()
    capture = open_capture(args.capture, args)  # format, device and tablet; refused early when unknown
    if capture.format.name != "hid-recorder":  # told by content: kernel events or page messages, not HID reports
        return _decode_samples(capture, out, args.csv)
    with CaptureReader(args.capture, allow_truncated_tail=args.allow_truncated,
                       device_index=capture.device_index) as reader:
        header = reader.header
        out.write((CSV_HEADER if args.csv else _TABLE_HEADER) + "\n")
        try:
            for times, reports, lengths in reader.iter_event_arrays():
                write_records(_decode_chunk(decoder, times, reports, lengths), out, args.csv)
        finally:
            out.flush()
            print(f"penwalk decode: {summary(dict(decoder.stats))}", file=sys.stderr)
        if reader.truncated_tail:
            print("penwalk decode: dropped a truncated last line", file=sys.stderr)
    stats = dict(decoder.stats)
    if stats["reports"] and not stats["samples"]:
        device = f"{header.vendor_id:04x}:{header.product_id:04x} {header.name!r}"
        known = "" if find_tablet(header.vendor_id, header.product_id) else ", a device penwalk does not know"
        raise NotAnIntuosError(f"{args.capture}: not an Intuos capture: none of its {stats['reports']} reports "
                               f"decoded (device {device}{known})")  # fmt: skip
    return 0
