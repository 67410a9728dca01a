"""Full-frame exports pinned byte for byte: ``write_fullframe_exports`` of simulated takes.

The digests below were taken with penwalk at commit 661b1c9, before the synthesis was
vectorised (issue 13, outcome 2): the array-at-a-time synthesis must write the very
same ``.fullframe.glb`` and ``.fullframe.keyframes.json`` bytes.  The walks cover hover
arcs, lifts out of range (gaps bridged by arcs), a pause, slides, turns and the tilt
read backward, at 60 and 30 fps; the 4D-mouse case has a rotation heading and no footprints.
"""

from __future__ import annotations

import asyncio
import hashlib

import numpy as np
import pytest

from penwalk._dtypes import SAMPLE_DTYPE, Kind, ToolClass
from penwalk.footprints import Take
from penwalk.fullframe import write_fullframe_exports
from penwalk.fullframe_samples import SampleTable
from penwalk.pipeline import TakeConfig, run_take
from penwalk.simulate import simulate_walk
from penwalk.sources import MemoryReplaySource

# (path, steps, seed, fps, simulate options, take params) -> sha256[:16] of the .glb and the keyframes JSON.
BEFORE = {
    ("straight", 12, 5, 60.0, (), ()): ("60c2833a481f1003", "b6d54bf4a5543627"),
    ("tour", 40, 11, 60.0, (), ()): ("d3aafd7f873e14f7", "f123c94368a673a6"),
    ("slide", 6, 2, 60.0, (("slide_threshold_mm", 5.0),), ()): ("fad92ef792c92990", "be1e612ce4aa0a7c"),
    ("turn", 8, 4, 30.0, (), (("tilt", "backward"),)): ("376d942830a8878e", "5a6b50d2c11ad4ce"),
}
MOUSE4D = ("c6685467f8d37342", "24d182ebaae957a5")


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def recorded(path, steps, seed, fps, simulate, take_params):
    walk = simulate_walk(path, steps=steps, seed=seed, **dict(simulate))
    config = TakeConfig(full_frame=True, fps=fps)
    session = asyncio.run(run_take(MemoryReplaySource(walk.events), walk.spec, config))
    take = session.take
    if take_params:
        take.params = {**(take.params or {}), **dict(take_params)}
    return SampleTable(session.samples(), int(session.t0_ns or 0)), take


@pytest.mark.parametrize("case", sorted(BEFORE), ids=lambda c: f"{c[0]}-{c[1]}-{c[3]:g}fps")
def test_fullframe_exports_keep_their_bytes(case, tmp_path):
    table, take = recorded(*case)
    written = write_fullframe_exports(table, take, tmp_path / "walk", case[3])
    assert [p.name for p in written] == ["walk.fullframe.glb", "walk.fullframe.keyframes.json"]
    assert tuple(digest(p) for p in written) == BEFORE[case]


def test_a_4d_mouse_take_keeps_its_bytes(tmp_path):
    """A puck bound to the left foot, no footprints: rotation headings, the right foot standing by."""
    n = 300
    rows = np.zeros(n + 2, SAMPLE_DTYPE)
    rows["serial"] = 7
    rows["tool_class"] = ToolClass.MOUSE4D
    rows["t_ns"] = np.arange(n + 2) * 10_000_000
    rows["kind"] = np.where(np.arange(n + 2) % 2, Kind.ROTATION, Kind.MOUSE4D)
    rows["kind"][[0, -1]] = Kind.ENTER, Kind.EXIT
    rows["x"] = 10000 + np.rint(3000 * np.sin(np.arange(n + 2) / 40.0)).astype(np.int64)
    rows["y"] = 12000 + 7 * np.arange(n + 2)
    rows["distance"] = 5 + (np.arange(n + 2) // 20) % 10
    rows["rotation"] = np.where(rows["kind"] == Kind.ROTATION, (np.arange(n + 2) * 7) % 1800 - 900, 0)
    take = Take.new()
    take.bindings = {7: "left"}
    written = write_fullframe_exports(SampleTable(rows, 0), take, tmp_path / "puck", 60.0)
    assert tuple(digest(p) for p in written) == MOUSE4D
