"""tools/trim_bvh.py: a full CMU BVH becomes a gait bench clip, root and legs, values copied as written."""

import importlib.util
from pathlib import Path

import pytest

from penwalk.benchmarks.mocap import CLIPS, clip_text, read_bvh

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("trim_bvh", ROOT / "tools" / "trim_bvh.py")
trim_bvh = importlib.util.module_from_spec(spec)
spec.loader.exec_module(trim_bvh)

# What the conversions have after the legs (the spine's first joint), written their way.
SPINE = ["\tJOINT LowerBack", "\t{", "\t\tOFFSET 0 0 0", "\t\tCHANNELS 3 Zrotation Yrotation Xrotation",
         "\t\tEnd Site", "\t\t{", "\t\t\tOFFSET 0.03142 2.10496 -0.11038", "\t\t}", "\t}"]  # fmt: skip
REST = "0 0 0 0 0 0 0 0 0 -21 0 0 0 0 0 0 0 0 0 0 0 0 0 0 21 0 0 0 0 0 0 0 0 0 0 0 0 0 0"


def _full(clip: str, frame_time: str = ".0083333", spine_first: bool = False) -> tuple[str, list[str]]:
    """A full-skeleton BVH made of a shipped clip: the spine after the legs, a rest pose, 3 more values a frame."""
    lines = clip_text(clip).splitlines()
    motion = lines.index("MOTION")
    root, legs = lines[:5], lines[5 : motion - 1]
    hierarchy = [*root, *SPINE, *legs] if spine_first else [*root, *legs, *SPINE]
    frames = lines[motion + 3 :]
    body = [f"{f} 1.25 -0.5000 3" for f in frames]
    header = ["}", "MOTION", f"Frames: {len(frames) + 1}", f"Frame Time: {frame_time}", REST]
    text = "\n".join([*hierarchy, *header, *body])
    return text + "\n", frames


@pytest.mark.parametrize("clip", [c for c in CLIPS if c != "35_26"])
def test_a_full_skeleton_trims_back_to_the_shipped_clip(clip):
    text, _ = _full(clip, frame_time=".0333333")  # the clips are at 30 fps already: stride 1
    assert trim_bvh.trim(text, stride=1) == clip_text(clip)  # bytes-ok: the tool copies tokens, never numbers


def test_the_stride_and_the_trials_frames_are_kept_as_written():
    text, frames = _full("16_58")
    out = read_bvh(trim_bvh.trim(text, stride=4, first=2, last=9))
    assert out.frame_time_s == pytest.approx(1 / 30, abs=1e-7)
    assert len(out.values) == 2  # trial frames 2 and 6 of 1..86
    lines = trim_bvh.trim(text, stride=4, first=2, last=9).splitlines()
    assert lines[-2:] == [frames[1], frames[5]]  # bytes-ok: the kept channels copied unchanged
    assert [j.name for j in out.joints] == list(trim_bvh.JOINTS) and out.values.shape[1] == trim_bvh.KEPT_CHANNELS


def test_a_skeleton_unlike_cmus_is_refused():
    text, _ = _full("16_58")
    with pytest.raises(ValueError, match="root and legs must be"):
        trim_bvh.trim(_full("16_58", spine_first=True)[0])
    with pytest.raises(ValueError, match="Zrotation Yrotation Xrotation"):
        swapped = "\t\t\tCHANNELS 3 Xrotation Yrotation Zrotation"
        trim_bvh.trim(text.replace("\t\t\tCHANNELS 3 Zrotation Yrotation Xrotation", swapped, 1))
    with pytest.raises(ValueError, match="frames 1..86"):
        trim_bvh.trim(text, last=87)
    with pytest.raises(ValueError, match="no MOTION"):
        trim_bvh._blocks(["HIERARCHY", "ROOT Hips", "{", "}"])


def test_the_command_writes_a_new_clip_and_never_overwrites_one(tmp_path, capsys):
    source = tmp_path / "16_58_full.bvh"
    source.write_text(_full("16_58", frame_time=".0333333")[0])
    out = tmp_path / "16_58.bvh"
    assert trim_bvh.main([str(source), str(out), "--stride", "1"]) == 0
    assert out.read_text() == clip_text("16_58")  # bytes-ok: tokens copied
    out.write_text("a take")
    assert trim_bvh.main([str(source), str(out), "--stride", "1"]) == 2
    assert out.read_text() == "a take"
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("trim_bvh: ") and err[1].startswith("hint: ")
    assert trim_bvh.main([str(tmp_path / "missing.bvh"), str(tmp_path / "new.bvh")]) == 2
    assert not (tmp_path / "new.bvh").exists()
