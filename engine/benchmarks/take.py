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

import resource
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


def hex_loop_seconds(path: Path, cpu: list[float] | None = None) -> float:
    """Seconds for plain Python to read ``path`` and turn each event line's hex into bytes.

    The floor any reader of the text format pays: ``E: <seconds> <length> <hex bytes>``.
    ``cpu``: gets the loop's CPU seconds appended (this process's).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    with open(path, encoding="ascii") as f:
        for line in f:
            if line.startswith("E:"):
                bytes.fromhex(line.split(maxsplit=3)[3])
    if cpu is not None:
        cpu.append(time.process_time() - c0)
    return time.perf_counter() - t0


def replay_in_child(capture: Path, stem: Path) -> dict[str, Any]:
    """``penwalk replay`` with every default export in a fresh interpreter, stage by stage (``stages``).

    Its JSON line, and ``cpu_s``: the child's CPU seconds (user and system, ``getrusage``).
    """
    before = _children_cpu_s()
    child = run_child(str(capture), str(stem))
    child["cpu_s"] = _children_cpu_s() - before
    return child


def start_up_cpu_s() -> float:
    """CPU seconds of a child that imports what a replay imports and replays nothing (``stages --zero``)."""
    before = _children_cpu_s()
    run_child("--zero")
    return _children_cpu_s() - before


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _profile_table(child: dict[str, Any]) -> list[str]:
    stages, peaks, seconds = child["stages"], child["stage_peak_mib"], child["seconds"]
    rows = [[stage, stages[stage], f"{100 * stages[stage] / seconds:.0f} %", peaks[stage]] for stage in STAGES]
    return [*format_table(f"where the replay's time and memory go (each stage's own; penwalk.benchmarks.stages; "
                          f"{child['start_peak_mib']:.0f} MiB peak before the replay)",
                          ["stage", "seconds", "share", "raised peak MiB"], rows).splitlines(),
            f"the garbage collector within those stages: {child['gc_collections']} collections, "
            f"{child['gc_seconds']:.3g} s (penwalk.cli._tuning.batch_tuning)"]  # fmt: skip


def run(quick: bool = False) -> dict[str, Any]:
    """Replay the long (quick: short) pausing take with its exports, beside a hex loop over it."""
    walks = WALKS[quick]
    made_s = time.perf_counter()
    capture, made = pausing_capture(walks)
    made_s = time.perf_counter() - made_s
    hex_cpu: list[float] = []
    hex_s = hex_loop_seconds(capture, hex_cpu)
    with tempfile.TemporaryDirectory(prefix="penwalk-bench-take-") as folder:
        child = replay_in_child(capture, Path(folder) / "take")
        written = dict(outputs(Path(folder)))
    replay_cpu_s = child["cpu_s"] - start_up_cpu_s()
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
        # CPU seconds beside the wall's: on a machine others share, the wall time holds their load too.
        f"CPU seconds: the replay {replay_cpu_s:.3g} (less a child's that imports and replays nothing), the hex "
        f"loop {hex_cpu[0]:.3g}: {replay_cpu_s / hex_cpu[0]:.2f}x (the targets are the wall times')",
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
        "replay_cpu_s": replay_cpu_s,
        "hex_loop_cpu_s": hex_cpu[0],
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
