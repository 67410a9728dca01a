"""Benchmark: a whole 2.5-hour take with many pauses, ``penwalk replay`` with every default export.

>>> from penwalk.benchmarks.take import WALKS
>>> WALKS[False] > 50 * WALKS[True]
True

The capture is ``penwalk.benchmarks.scaling.pausing_capture`` (walks of 12 steps, a pause
between each: about 925 pauses), made once and kept in the temporary directory.  Timed side
by side in one run: the replay in a fresh interpreter, stage by stage, with its own peak RSS
(``penwalk.benchmarks.stages``), and a plain-Python loop turning each line's hex into bytes.
Targets (issue 26): at most 2x the hex loop, peak RSS <= 150 MB; docs/performance.md.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any, Final

from . import command_line
from .scaling import PAUSE_S, WALK_STEPS, pausing_capture
from .stages import STAGES, outputs, replay_summary, run_child
from .table import format_table, targets_note

WALKS: Final = {False: 925, True: 16}  # ~2.5 hours of pausing walks; quick: about 4 minutes
TARGET_RATIO: Final = 2.0
TARGET_RSS_MB: Final = 150.0


def hex_loop_seconds(path: Path) -> float:
    """Seconds for plain Python to read ``path`` and turn each event line's hex into bytes.

    The floor any reader of the text format pays: ``E: <seconds> <length> <hex bytes>``.
    """
    t0 = time.perf_counter()
    with open(path, encoding="ascii") as f:
        for line in f:
            if line.startswith("E:"):
                bytes.fromhex(line.split(maxsplit=3)[3])
    return time.perf_counter() - t0


def replay_in_child(capture: Path, stem: Path) -> dict[str, Any]:
    """``penwalk replay`` with every default export in a fresh interpreter, stage by stage (``stages``)."""
    return run_child(str(capture), str(stem))


def _profile_table(child: dict[str, Any]) -> list[str]:
    stages, peaks, seconds = child["stages"], child["stage_peak_mib"], child["seconds"]
    rows = [[stage, stages[stage], f"{100 * stages[stage] / seconds:.0f} %", peaks[stage]] for stage in STAGES]
    return format_table(f"where the replay's time and memory go (each stage's own; penwalk.benchmarks.stages; "
                        f"{child['start_peak_mib']:.0f} MiB peak before the replay)",
                        ["stage", "seconds", "share", "raised peak MiB"], rows).splitlines()  # fmt: skip


def run(quick: bool = False) -> dict[str, Any]:
    """Replay the long (quick: short) pausing take with its exports, beside a hex loop over it."""
    walks = WALKS[quick]
    made_s = time.perf_counter()
    capture, made = pausing_capture(walks)
    made_s = time.perf_counter() - made_s
    hex_s = hex_loop_seconds(capture)
    with tempfile.TemporaryDirectory(prefix="penwalk-bench-take-") as folder:
        child = replay_in_child(capture, Path(folder) / "take")
        written = dict(outputs(Path(folder)))
    replay_s, rss_mb = float(child["seconds"]), float(child["peak_rss_mib"])
    ratio = replay_s / hex_s
    size_mb = capture.stat().st_size / 1e6
    rows = [
        ["penwalk replay + default exports", replay_s, f"{ratio:.2f}x the hex loop", f"{rss_mb:.0f} MiB"],
        ["plain-Python hex loop (bytes.fromhex per line)", hex_s, "1x", "-"],
    ]
    targets = {
        f"le_{TARGET_RATIO:g}x_hex_loop": ratio <= TARGET_RATIO,
        f"rss_le_{TARGET_RSS_MB:g}MB": rss_mb * 1.048576 <= TARGET_RSS_MB,
    }
    notes = [
        f"capture: {capture.name}, {size_mb:.0f} MB: {walks} simulated walks of {WALK_STEPS} steps, "
        f"{PAUSE_S:g} s pauses between them"
        + (f" (simulated now in {made_s:.0f} s, kept for the next run)" if made else " (reused)"),
        f"the take: {replay_summary(child)}",
        "written: " + ", ".join(f"{name} {size / 1e6:.1f} MB" for name, size in written.items()),
        *_profile_table(child),
        targets_note(targets),
    ]
    return {
        "name": "take",
        "title": f"a whole take: replay with every default export ({size_mb:.0f} MB capture, "
                 f"{walks} pauses)",  # fmt: skip
        "columns": ["what", "seconds", "speed", "peak RSS"],
        "rows": rows,
        "replay_s": replay_s,
        "hex_loop_s": hex_s,
        "ratio": ratio,
        "peak_rss_mib": rss_mb,
        "stages": child["stages"],
        "stage_peak_mib": child["stage_peak_mib"],
        "outputs": written,
        "targets": targets,
        "notes": notes,
    }


def main(argv: list[str] | None = None) -> int:
    """``python -m penwalk.benchmarks.take [--quick]``."""
    return command_line(run, "Time a whole take's replay and exports beside a hex loop.", "a 16-walk take", argv)


if __name__ == "__main__":
    raise SystemExit(main())
