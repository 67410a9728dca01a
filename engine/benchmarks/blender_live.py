"""The live link's latency: a footprint committed in penwalk -> its marker in a headless Blender (loopback).

>>> from penwalk.benchmarks.blender_live import blender_python
>>> blender_python({"PENWALK_BLENDER_PYTHON": "/nonexistent/python"}) is None
True

Blender (PyPI ``bpy`` in the Blender venv) runs the add-on's listener through
``penwalk/blender_addon/headless.py``, which calls the panel's timer as Blender's event loop
would (every ``live.TICK_S``) and stamps each marker after the tick that made it; penwalk's
side is a take session whose footprints are committed at a walker's pace through the link of
``--blender`` (``penwalk.run.blender_link``).  Both stamps are ``CLOCK_MONOTONIC``, one machine.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import penwalk

from .web import percentiles

PACE_S = 0.1  # between footprints: five times a brisk walk's, so a run is short
START_S = 120.0


def blender_python(env: Mapping[str, str] = os.environ) -> Path | None:
    """The Blender venv's Python (``PENWALK_BLENDER_PYTHON``, else ``.venv-blender`` of the source tree), or None."""
    given = env.get("PENWALK_BLENDER_PYTHON")
    path = Path(given) if given else Path(penwalk.__file__).resolve().parents[1] / ".venv-blender" / "bin" / "python"
    return path if path.exists() else None


def _until(predicate: Any, what: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"no {what} after {timeout_s:g} s")
        time.sleep(0.005)


def measure(python: Path, steps: int) -> list[float]:
    """Milliseconds from each committed footprint to its marker in Blender."""
    from ..blender_addon.bundle import build_zip
    from ..run.blender_link import link_for_session
    from ..run.pipeline import TakeConfig, TakeSession
    from ..tablets import tablet_by_model
    from ..take.footprints import Footprint

    with tempfile.TemporaryDirectory(prefix="penwalk-bench-blender-") as folder:
        d = Path(folder)
        run = d / "run"
        run.mkdir()
        build_zip(d / "addon.zip")
        driver = Path(penwalk.__file__).resolve().parent / "blender_addon" / "headless.py"
        proc = subprocess.Popen([str(python), str(driver), "--zip", str(d / "addon.zip"), "--dir", str(run)],
                                env={**os.environ, "HOME": str(d / "home")}, cwd=d,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
        try:
            _until(lambda: (run / "address").exists() or proc.poll() is not None, "listening Blender", START_S)
            if proc.poll() is not None:
                raise RuntimeError((run / "error").read_text() if (run / "error").exists() else "Blender exited")
            session = TakeSession(tablet_by_model("XD-0912-U"), TakeConfig(output="bench"))
            link = link_for_session(session, (run / "address").read_text())
            _until(lambda: link.state != "connecting", "link", 30.0)
            committed: dict[int, int] = {}
            for i in range(steps):
                fp = Footprint(0, "left" if i % 2 == 0 else "right", 0.5 * i, 0.5 * i + 0.6,
                               150 + (4 if i % 2 else -4), 200 - 1.5 * i, 0.0, 1)  # fmt: skip
                session.take.add(fp)
                committed[fp.index] = time.monotonic_ns()
                session.dispatch_event("on_footprint", fp)
                time.sleep(PACE_S)
            link.finish(session.take)
            link.close()
            if link.problem:
                raise RuntimeError(link.problem)

            def ended() -> bool:
                progress = run / "progress.json"
                state = json.loads(progress.read_text())["takes"] if progress.exists() else {}
                return state.get("penwalk bench", {}).get("state") == "ended"

            _until(ended, "end of the take in Blender", 60.0)
            (run / "stop").touch()
            proc.wait(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        stamps = json.loads((run / "stamps.json").read_text())
    return [(stamps[f"bench step {i}"] - t) / 1e6 for i, t in committed.items()]


def run(quick: bool = False) -> dict[str, Any]:
    """The latency row (or a note why there is none); the result dict (title, columns, rows, notes)."""
    from ..blender_addon.listener import TICK_S

    steps = 20 if quick else 100
    python = blender_python()
    rows: list[list[Any]] = []
    figures: dict[str, Any] = {}
    notes = [f"Blender applies what arrived every {TICK_S * 1000:g} ms (bpy.app.timers): the marker waits up to "
             f"one tick; footprints committed every {PACE_S * 1000:g} ms"]
    if python is None:
        notes.append("row skipped: no Blender venv (tools/blender_venv.sh, or PENWALK_BLENDER_PYTHON)")
    else:
        latencies = measure(python, steps)
        p50, p99 = percentiles(latencies)
        rows.append(["footprint committed -> its marker in Blender (loopback)", len(latencies), p50, p99])
        figures["marker"] = {"n": len(latencies), "p50_ms": p50, "p99_ms": p99}
    return {"name": "blender_live", "title": "blender_live: live link latency, ms",
            "columns": ["path", "n", "p50 ms", "p99 ms"], "rows": rows, "notes": notes, **figures}


if __name__ == "__main__":
    from . import command_line

    raise SystemExit(command_line(run, "Live link latency into a headless Blender.", "fewer footprints"))
