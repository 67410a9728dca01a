"""A take's replay with every default export, in a fresh interpreter, timed stage by stage.

>>> from penwalk.benchmarks.stages import STAGES
>>> STAGES[0], STAGES[-1]
('parse and decode', 'other')

``python -m penwalk.benchmarks.stages CAPTURE STEM`` runs ``penwalk replay CAPTURE --no-window
--speed max -o STEM`` and prints one JSON line: its status, wall seconds, its own peak RSS
(``VmHWM``), the seconds of each of ``STAGES`` and how far each raised the peak
(``StageClock``), and the garbage collector's collections and seconds within them
(``CollectorClock``); ``--zero`` imports what a replay imports and writes nothing, the
start-up a benchmark subtracts.  Used by ``penwalk.benchmarks.scaling`` and
``penwalk.benchmarks.take``.
"""

from __future__ import annotations

import functools
import gc
import json
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Final

STAGES: Final = ("parse and decode", "segment", "checks", "synthesis", "glTF", "keyframes JSON", "MAXScript",
                 "take files", "fsync", "other")  # fmt: skip
_EXPORT_STAGES: Final = {"gltf": "glTF", "keyframes": "keyframes JSON", "maxscript": "MAXScript"}


class StageClock:
    """Seconds per stage on the calling threads, and how far each raised the peak RSS; each stage's own.

    A stage called inside another counts once, in the inner one (its time and peak growth are
    taken out of the outer one's).
    """

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self.peak_mib = dict.fromkeys(STAGES, 0.0)  # MiB each stage raised the process's peak RSS by
        self._local = threading.local()

    def wrap(self, stage: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        """``fn`` timed as ``stage``."""

        @functools.wraps(fn)
        def timed(*args: Any, **kwargs: Any) -> Any:
            stack: list[list[float]] = self._local.__dict__.setdefault("stack", [])
            # start, seconds of the stages inside it, peak RSS at the start, peak growth inside it
            stack.append([time.perf_counter(), 0.0, peak_rss_mib(), 0.0])
            try:
                return fn(*args, **kwargs)
            finally:
                start, inner, peak, inner_peak = stack.pop()
                spent, grown = time.perf_counter() - start, peak_rss_mib() - peak
                self.seconds[stage] += spent - inner
                self.peak_mib[stage] += grown - inner_peak
                if stack:
                    stack[-1][1] += spent
                    stack[-1][3] += grown

        return timed


def install(clock: StageClock) -> None:
    """Time the stages of a replay: the wrappers go where the CLI finds each stage."""
    from ..cli import _run
    from ..export import registry
    from ..motion import keyframes
    from ..run import pipeline, record
    from ..take import checks

    # The replay (parse, decode and the consumer) on the engine's loop; the segmenter's work inside it
    # is its own stage (the clock takes nested stages out).
    _run.run_engine = clock.wrap("parse and decode", _run.run_engine)  # type: ignore[attr-defined]
    pipeline.TakeSession.feed = clock.wrap("segment", pipeline.TakeSession.feed)  # type: ignore[method-assign]
    checks.check_take = record.check_take = clock.wrap("checks", checks.check_take)  # record imported it by name
    keyframes._synthesize = clock.wrap("synthesis", keyframes._synthesize)  # what the take's shared keys call
    record.write_take_files = clock.wrap("take files", record.write_take_files)
    os.fsync = clock.wrap("fsync", os.fsync)
    for exporter in registry.EXPORTERS:
        stage = _EXPORT_STAGES.get(exporter.kind)
        if stage is not None:
            object.__setattr__(exporter, "write", clock.wrap(stage, exporter.write))  # a frozen dataclass


class CollectorClock:
    """The garbage collector's collections and seconds while installed (``gc.callbacks``), on every thread."""

    def __init__(self) -> None:
        self.collections = 0
        self.seconds = 0.0
        self._started = 0.0  # collections never overlap: the collector holds the GIL throughout

    def __call__(self, phase: str, info: dict[str, Any]) -> None:
        """A ``gc.callbacks`` callback: a collection starts or stops."""
        if phase == "start":
            self._started = time.perf_counter()
        else:
            self.collections += 1
            self.seconds += time.perf_counter() - self._started


def peak_rss_mib() -> float:
    """This process's own peak resident set (VmHWM, proc(5)), MiB; NaN where there is no procfs.

    Not ``ru_maxrss``: Linux carries the larger of the pre-exec image's peak into it, and
    the child is forked from a benchmark process that may be several hundred MB by then.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as status_file:
            return next(int(line.split()[1]) for line in status_file if line.startswith("VmHWM:")) / 1024
    except (OSError, StopIteration):
        return float("nan")


def main(argv: list[str] | None = None) -> int:
    """``python -m penwalk.benchmarks.stages CAPTURE STEM`` or ``--zero``: one JSON line on stdout."""
    argv = sys.argv[1:] if argv is None else argv
    t0 = time.perf_counter()
    from ..cli.main import main as penwalk_main  # imported inside the timed span: start-up is the zero row's

    if argv == ["--zero"]:
        from ..export import gltf, keyframes_json, maxscript  # noqa: F401 - what a replay's exports import
        from ..motion import keyframes  # noqa: F401
        from ..sources import open_capture  # noqa: F401

        out: dict[str, Any] = {"status": 0, "seconds": time.perf_counter() - t0, "stages": {}, "stage_peak_mib": {}}
    else:
        capture, stem = argv
        clock, collector = StageClock(), CollectorClock()
        install(clock)
        peak0 = peak_rss_mib()
        gc.callbacks.append(collector)
        status = penwalk_main(["replay", capture, "--no-window", "--speed", "max", "-o", stem])
        gc.callbacks.remove(collector)
        seconds = time.perf_counter() - t0
        stages, peaks = dict(clock.seconds), dict(clock.peak_mib)
        stages["other"] = seconds - sum(stages.values())
        peaks["other"] = peak_rss_mib() - peak0 - sum(peaks.values())
        out = {"status": status, "seconds": seconds, "stages": stages, "stage_peak_mib": peaks,
               "start_peak_mib": peak0, "gc_collections": collector.collections,
               "gc_seconds": collector.seconds}  # fmt: skip
    out["peak_rss_mib"] = peak_rss_mib()
    print(json.dumps(out))
    return 0


def run_child(*args: str) -> dict[str, Any]:
    """``main(args)`` in a fresh interpreter: its JSON line (and its stderr, as ``stderr``).

    Raises:
        RuntimeError: the replay failed.
    """
    proc = subprocess.run([sys.executable, "-m", __name__, *args], capture_output=True, text=True, check=False)
    lines = proc.stdout.strip().splitlines()
    result: dict[str, Any] = json.loads(lines[-1]) if proc.returncode == 0 and lines else {}
    if not result or result["status"] != 0:
        raise RuntimeError(f"penwalk replay failed (exit {proc.returncode}): {proc.stderr.strip()[-500:]}")
    result["stderr"] = proc.stderr
    return result


def replay_summary(child: dict[str, Any]) -> str:
    """The child replay's summary line (footprints, samples, warnings, pauses), from its stderr."""
    lines = child["stderr"].splitlines()
    return next((line.removeprefix("penwalk: ") for line in lines if " footprints (" in line), "")


def outputs(folder: Path) -> Iterator[tuple[str, int]]:
    """(name, bytes) of the files a run wrote in ``folder``."""
    for path in sorted(folder.iterdir()):
        yield path.name, path.stat().st_size


if __name__ == "__main__":
    raise SystemExit(main())
