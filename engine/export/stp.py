r"""STP (Character Studio step file) writer and reader, in penwalk's documented grammar.

>>> import os, tempfile
>>> from penwalk.take.footprints import Footprint, Take
>>> from penwalk.export.stp import read_stp, write_stp
>>> take = Take.new(model="XD-0912-U", scale=25, fps=30)
>>> _ = take.add(Footprint(0, "left", 0.0, 0.5, 152.4, 115.3, 10.0, serial=1))
>>> _ = take.add(Footprint(0, "right", 0.4, 1.0, 162.4, 95.3, 0.0, serial=2))
>>> path = os.path.join(tempfile.mkdtemp(), "walk.stp")
>>> written = write_stp(take, path, fps=30, units="cm")
>>> back = read_stp(path)
>>> back.fps, back.units, [(f.foot, f.start_frame, f.end_frame) for f in back.footsteps]
(30, 'cm', [('left', 0, 15), ('right', 12, 30)])

**UNVERIFIED** against a file saved by 3ds Max (for a native .stp, run the MAXScript
export in 3ds Max); the grammar, what reading refuses and why no value can add a line:
docs/STP.md.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from typing import Final

from ..errors import ParameterError, TakeFormatError
from ..run.fileio import atomic_write_text
from ..take.footprints import Take
from .biped import UNITS, Footstep, plan_for_max, ticks_per_frame, validate

MAGIC: Final = "STP penwalk 1"
SIDES: Final = {"left": "L", "right": "R"}
FIELD: Final = re.compile(r"[A-Za-z0-9_.+-]+")
STP_HELP: Final = (
    "write a Character Studio step file (.stp) in penwalk's documented STP grammar (docs/STP.md). "
    "UNVERIFIED against a file saved by 3ds Max: 3ds Max may not load it; for a native .stp use "
    "--maxscript and save the step file from 3ds Max"
)


@dataclass(frozen=True)
class StpFile:
    """A step file's contents.

    Attributes:
        units: unit of the positions in the file.
        fps: frame rate of its frame numbers.
        footsteps: the footsteps, positions converted back to world metres.
    """

    units: str
    fps: int
    footsteps: list[Footstep]


def _num(v: float) -> str:
    if not math.isfinite(v):
        raise ParameterError(f"STP export: {v!r} is not a finite number", hint="check the take's values")
    s = f"{v:.6f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _record(*fields: object) -> str:
    """One STP record: its fields joined by blanks, each checked against ``FIELD``.

    Raises:
        ParameterError: a field is empty or holds a character outside the grammar.
    """
    texts = [str(f) for f in fields]
    for t in texts:
        if not FIELD.fullmatch(t):
            raise ParameterError(f"STP export: {t[:40]!r} is not a field of the STP grammar (docs/STP.md)")
    return " ".join(texts)


def render_stp(footsteps: list[Footstep], *, fps: int, units: str) -> str:
    """The STP text for legal footsteps (see the module for the grammar)."""
    tpf = ticks_per_frame(fps)
    k = UNITS[units]
    lines = [
        MAGIC,
        "; penwalk STP grammar, docs/STP.md. UNVERIFIED against a file saved by 3ds Max.",
        _record("UNITS", units),
        _record("FPS", fps),
        _record("TICKS_PER_FRAME", tpf),
        _record("FOOTSTEPS", len(footsteps)),
    ]
    for f in footsteps:
        lines.append(
            _record("FS", f.index, SIDES[f.foot], f.start_frame, f.end_frame, f.start_frame * tpf,
                    f.end_frame * tpf, _num(f.x * k), _num(f.y * k), 0, _num(f.heading_deg))
        )  # fmt: skip
    lines.append("END")
    return "\n".join(lines) + "\n"


def write_stp(
    take: Take,
    path: str | os.PathLike[str],
    *,
    fps: int = 30,
    units: str = "inches",
    repair: bool = True,
) -> list[Footstep]:
    """Write the take's footsteps as an STP file (atomically).

    Args:
        take: the take.
        path: the ``.stp`` file.
        fps: frame rate (must divide 4800).
        units: ``inches`` (default), ``feet``, ``mm``, ``cm`` or ``m``.
        repair: repair takes that break Biped's rules (see ``penwalk.export.biped``).

    Returns:
        The footsteps written.

    Raises:
        ParameterError: unknown units, unusable fps, empty take, or rules broken with
            ``repair=False``.
    """
    steps, fps = plan_for_max(take, fps, units, repair=repair)
    atomic_write_text(path, render_stp(steps, fps=fps, units=units))
    return steps


def read_stp(path: str | os.PathLike[str]) -> StpFile:
    """Read an STP file written in penwalk's grammar.

    Raises:
        TakeFormatError: naming the file and line of the first thing that is wrong, or
            the footsteps that break a Biped rule.
    """
    with open(path, encoding="ascii", errors="replace") as fh:
        text = fh.read()
    return parse_stp(text, str(path))


def parse_stp(text: str, where: str = "<stp>") -> StpFile:
    """Parse STP text in penwalk's grammar (``where`` names it in errors).

    Raises:
        TakeFormatError: as ``read_stp``.
    """
    records = [
        (n, line.split())
        for n, line in enumerate(text.splitlines(), 1)
        if line.strip() and not line.lstrip().startswith(";")
    ]

    def fail(line: int, reason: str) -> TakeFormatError:
        return TakeFormatError(f"{where}:{line}: {reason}" if line else f"{where}: {reason}")

    if not records or " ".join(records[0][1]) != MAGIC:
        raise fail(records[0][0] if records else 0, f"not a penwalk STP file (first line must be {MAGIC!r})")
    header: dict[str, tuple[int, str]] = {}
    pos = 1
    for key in ("UNITS", "FPS", "TICKS_PER_FRAME", "FOOTSTEPS"):
        if pos >= len(records) or records[pos][1][0] != key or len(records[pos][1]) != 2:
            line = records[pos][0] if pos < len(records) else records[-1][0]
            raise fail(line, f"expected '{key} <value>'")
        header[key] = (records[pos][0], records[pos][1][1])
        pos += 1
    units = header["UNITS"][1]
    if units not in UNITS:
        raise fail(header["UNITS"][0], f"unknown unit {units!r} (one of {', '.join(UNITS)})")
    try:
        fps = int(header["FPS"][1])
        tpf = ticks_per_frame(fps)
    except (ValueError, ParameterError) as exc:
        raise fail(header["FPS"][0], f"bad FPS: {exc}") from exc
    if header["TICKS_PER_FRAME"][1] != str(tpf):
        raise fail(header["TICKS_PER_FRAME"][0], f"TICKS_PER_FRAME must be {tpf} at {fps} fps")
    try:
        count = int(header["FOOTSTEPS"][1])
    except ValueError as exc:
        raise fail(header["FOOTSTEPS"][0], "FOOTSTEPS must be a whole number") from exc
    k = UNITS[units]
    by_letter = {v: key for key, v in SIDES.items()}
    steps: list[Footstep] = []
    for line, fields in records[pos:]:
        if fields == ["END"]:
            break
        if fields[0] != "FS" or len(fields) != 11:
            raise fail(line, "expected 'FS <index> <L|R> <start> <end> <start_tick> <end_tick> <x> <y> <z> <heading>'")
        if fields[2] not in by_letter:
            raise fail(line, f"side must be L or R, not {fields[2]!r}")
        try:
            index, start, end, t0, t1 = (int(v) for v in (fields[1], *fields[3:7]))
            x, y, z, heading = (float(v) for v in fields[7:11])
        except ValueError as exc:
            raise fail(line, f"bad number ({exc})") from exc
        if index != len(steps):
            raise fail(line, f"footstep index {index} out of sequence (expected {len(steps)})")
        if (t0, t1) != (start * tpf, end * tpf):
            raise fail(line, f"ticks {t0} {t1} do not match frames {start} {end} at {tpf} ticks per frame")
        if z != 0.0:
            raise fail(line, f"z must be 0 (footprints lie on the floor), not {z}")
        steps.append(Footstep(index, by_letter[fields[2]], start, end, x / k, y / k, heading))  # type: ignore[arg-type]
    else:
        raise fail(records[-1][0], "missing END line")
    if len(steps) != count:
        raise fail(header["FOOTSTEPS"][0], f"FOOTSTEPS says {count} but {len(steps)} FS lines follow")
    problems = validate(steps)
    if problems:
        raise fail(0, "footsteps break Biped's rules: " + "; ".join(map(str, problems)))
    return StpFile(units, fps, steps)
