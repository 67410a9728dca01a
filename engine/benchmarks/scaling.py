"""Benchmark: a take's cost against its size (1x, 4x, 16x), every stage, pauses every ~12 steps.

>>> from penwalk.benchmarks.scaling import WALK_PATHS, walk_plan
>>> [path for path, _, _ in walk_plan(5)] == list(WALK_PATHS)
True

``pausing_capture(walks)`` simulates a take as animators make them, two pens all along: walks of 12 steps
(``WALK_STEPS``) in turn straight, slide, run, turn and curve (slides, both gaits), the pens
lifted out of range between walks for ``PAUSE_S`` (a pause every ~12 steps), and every
``JUMP_EVERY``-th walk landing from its pause as a jump (the lower side switch held at the
touch-down).  Each size is replayed with every default export in a fresh interpreter
(``penwalk.benchmarks.stages``); a zero-size run's start-up time and memory (the imports, no
take) are subtracted from each row.  Target (issue 26): the 16x row costs at most 18x the 1x
row.  Run: ``python -m penwalk.benchmarks.scaling [--quick]``.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Final

import numpy as np

from . import command_line
from .stages import STAGES, outputs, replay_summary, run_child
from .table import targets_note

WALK_STEPS: Final = 12  # footprints between pauses
WALK_PATHS: Final = ("straight", "slide", "run", "turn", "curve")
PAUSE_S: Final = 1.5  # both pens out of range between walks
JUMP_EVERY: Final = 4  # every 4th walk lands from its pause as a jump
JUMP_HOLD_S: Final = 0.8  # the lower switch is held this long from the walk's first report
SIZES: Final = (1, 4, 16)
BASE_WALKS: Final = {False: 25, True: 4}  # walks of the 1x take (300 footprints; quick: 48)
TARGET_RATIO: Final = 18.0
SEED: Final = 26

# Pen data packets (docs/protocol.md 4.4): report 2, d[1] bits 7 and 5 set, packet type 0..3 in bits 4..1
# (the side switches select it); bit 1 is the lower switch (BTN_STYLUS).
_TOOL_REPORT: Final = 0x02
_DATA_BITS: Final = 0xA0
_LOWER_SWITCH: Final = 0x02
_ENTER_BITS: Final = 0xC2  # an enter packet's d[1], its channel bit aside


def walk_plan(walks: int, seed: int = SEED) -> Iterator[tuple[str, int, bool]]:
    """(path, seed, lands as a jump) of each walk of a take of ``walks`` walks."""
    for i in range(walks):
        yield WALK_PATHS[i % len(WALK_PATHS)], seed + i, i % JUMP_EVERY == JUMP_EVERY - 1


def _serial_of_enter(report: bytes) -> int | None:
    """The serial of an enter-proximity packet (docs/protocol.md 4.1), None for any other report."""
    if len(report) < 8 or report[0] != _TOOL_REPORT or report[1] & 0xFE != _ENTER_BITS:
        return None
    return ((report[3] & 0x0F) << 28) | (report[4] << 20) | (report[5] << 12) | (report[6] << 4) | (report[7] >> 4)


def _with_lower_switch(report: bytes) -> bytes:
    """A general pen packet with its lower side switch held (other reports as they are)."""
    if len(report) > 1 and report[0] == _TOOL_REPORT and report[1] & _DATA_BITS == _DATA_BITS \
            and (report[1] >> 1) & 0xF <= 3:  # fmt: skip
        return bytes([report[0], report[1] | _LOWER_SWITCH]) + report[2:]
    return report


def capture_path(walks: int) -> Path:
    """Where the simulated capture of ``walks`` walks is kept between runs."""
    return Path(tempfile.gettempdir()) / f"penwalk-bench-pausing-v2-{walks}x{WALK_STEPS}-{SEED}.hid"


def pausing_capture(walks: int) -> tuple[Path, bool]:
    """The cached capture of ``walks`` pausing walks, simulated first if missing: (path, made now).

    Written walk by walk (a 2.5-hour take never sits in memory), staged and renamed: a run
    interrupted mid-write leaves no cut capture behind.
    """
    path = capture_path(walks)
    if path.is_file():
        return path, False
    from ..devices.encode import enter
    from ..formats.hidrecord import CaptureWriter
    from ..simulate.intuos import GRIP_PEN_ID, USB_BUS, simulate_walk

    with tempfile.TemporaryDirectory(prefix=path.name + ".", dir=path.parent) as staging:
        staged = Path(staging) / path.name
        offset_ns = 0
        writer: CaptureWriter | None = None
        pens: dict[str, int] = {}  # the take's two pens: every walk's are renamed to the first walk's
        with open(staged, "wb") as f:
            for path_name, seed, jump in walk_plan(walks):
                walk = simulate_walk(path=path_name, steps=WALK_STEPS, seed=seed, pause=False)
                if writer is None:
                    spec, pens = walk.spec, walk.pens
                    writer = CaptureWriter(f, walk.descriptor, walk.name, USB_BUS, spec.vendor_id, spec.product_id)
                    writer.comment(f"penwalk bench: {walks} simulated walks of {WALK_STEPS} steps "
                                   f"({', '.join(WALK_PATHS)} in turn), {PAUSE_S:g} s pauses between them, "
                                   f"every {JUMP_EVERY}th landing a jump (synthetic)")  # fmt: skip
                hold_ns = round(JUMP_HOLD_S * 1e9) if jump else -1
                same_pen = {walk.pens[foot]: pens[foot] for foot in pens}
                for t_ns, report in walk.events:
                    serial = _serial_of_enter(report)
                    if serial is not None:  # the same two pens all take long
                        report = enter(report[1] & 1, GRIP_PEN_ID, same_pen[serial])
                    elif t_ns <= hold_ns:
                        report = _with_lower_switch(report)
                    writer.write(offset_ns + t_ns, report)
                offset_ns += walk.events[-1][0] + round(PAUSE_S * 1e9)
            if writer is not None:
                writer.close()
        os.replace(staged, path)
    return path, True


def replay_row(capture: Path) -> dict:
    """The child's figures for one capture's replay with every default export (and what it wrote)."""
    with tempfile.TemporaryDirectory(prefix="penwalk-bench-scaling-") as folder:
        child = run_child(str(capture), str(Path(folder) / "take"))
        child["outputs"] = dict(outputs(Path(folder)))
    return child


def run(quick: bool = False) -> dict:
    """Replay takes of 1x, 4x and 16x the size, less a zero-size run's start-up."""
    zero = run_child("--zero")
    base = BASE_WALKS[quick]
    rows, figures, notes = [], [], []
    for size in SIZES:
        capture, made = pausing_capture(base * size)
        child = replay_row(capture)
        seconds = child["seconds"] - zero["seconds"]
        rss = child["peak_rss_mib"] - zero["peak_rss_mib"]
        figures.append({"size": size, "walks": base * size, "seconds": seconds, "peak_rss_mib": rss,
                        "stages": child["stages"], "outputs": child["outputs"]})  # fmt: skip
        per_1x = seconds / figures[0]["seconds"] / size if figures[0]["seconds"] > 0 else float("nan")
        stages = child["stages"]
        top = sorted((s for s in STAGES if s != "other"), key=lambda s: -stages[s])[:3]
        rows.append([f"{size}x", base * size * WALK_STEPS, seconds, per_1x, rss,
                     ", ".join(f"{s} {stages[s]:.2f}" for s in top)])  # fmt: skip
        notes.append(f"{size}x: {replay_summary(child)}" + (" (capture simulated now)" if made else ""))
    ratio = figures[-1]["seconds"] / figures[0]["seconds"] if figures[0]["seconds"] > 0 else float("nan")
    targets = {f"16x_le_{TARGET_RATIO:g}x_the_1x": bool(ratio <= TARGET_RATIO)}
    per_stage = {s: [f["stages"][s] for f in figures] for s in STAGES}
    growth = {s: v[-1] / v[0] for s, v in per_stage.items() if v[0] > 0.005}
    notes += [
        f"zero-size run (start-up: the imports, no take): {zero['seconds']:.2f} s, {zero['peak_rss_mib']:.0f} MiB, "
        "subtracted from each row",
        "stage growth 16x/1x: " + ", ".join(f"{s} {g:.1f}x" for s, g in sorted(growth.items(), key=lambda kv: -kv[1])),
        f"16x row / 1x row: {ratio:.1f}x; " + targets_note(targets),
    ]
    return {
        "name": "scaling",
        "title": f"a take's cost by its size: walks of {WALK_STEPS} steps, a pause between each, slides, runs, jumps",
        "columns": ["size", "steps", "seconds", "s per 1x", "peak MiB", "largest stages (s)"],
        "rows": rows,
        "sizes": figures,
        "zero": {"seconds": zero["seconds"], "peak_rss_mib": zero["peak_rss_mib"]},
        "ratio": ratio,
        "stage_growth": growth,
        "stage_seconds": per_stage,
        "targets": targets,
        "notes": notes,
        "median_s_per_step": float(np.median([f["seconds"] / (f["walks"] * WALK_STEPS) for f in figures])),
    }


def main(argv: list[str] | None = None) -> int:
    """``python -m penwalk.benchmarks.scaling [--quick]``."""
    return command_line(run, "Time takes of 1x, 4x and 16x the size, stage by stage.", "a 48-step 1x take", argv)


if __name__ == "__main__":
    raise SystemExit(main())
