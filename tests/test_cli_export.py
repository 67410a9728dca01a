"""`penwalk export` end to end on a footprints JSON made with penwalk.footprints.Take; the plot."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest
from penwalk.cli.export import take_stem, write_default_exports
from penwalk.cli.main import main
from penwalk.export.keyframes import KeyframeParams, evaluate, synthesize
from penwalk.export.keyframes_json import read_keyframes
from penwalk.export.plot import COLOURS, plot_image
from penwalk.footprints import Footprint, Take, load_take, save_take
from PIL import Image

sys.path.insert(0, str(Path(__file__).parent))
from test_gltf import assert_clean, read_gltf, sample, validate  # noqa: E402


def make_take(n=6, fps=30.0):
    take = Take.new(model="XD-0912-U", scale=25, fps=fps)
    for i in range(n):
        foot = "left" if i % 2 == 0 else "right"
        take.add(Footprint(index=i, foot=foot, start=0.5 * i, end=0.5 * i + 0.7,
                           x_mm=148.0 if foot == "left" else 157.0, y_mm=160.0 - 12.0 * i,
                           heading_deg=4.0 * i, serial=0x1000 if foot == "left" else 0x2000))
    take.duration = 0.5 * n + 0.7
    return take


@pytest.fixture
def take_file(tmp_path):
    path = tmp_path / "walk.footprints.json"
    save_take(make_take(), path)
    return path


def run_cli(*argv):
    return main(["export", *map(str, argv)])


def test_every_exporter_end_to_end(tmp_path, take_file, capsys):
    out = tmp_path / "out"
    status = run_cli(take_file, "--gltf", out / "walk.glb", "--keyframes", out / "walk.keyframes.json",
                     "--maxscript", out / "walk.ms", "--stp", out / "walk.stp", "--plot", out / "walk.png",
                     "--lift", "0.1", "--pelvis-weight", "0.6", "--pelvis-phase", "0.3", "--pelvis-height", "1.0",
                     "--fps", "25", "--units", "cm")
    assert status == 0
    err = capsys.readouterr().err
    assert "exported 6 footprints" in err
    assert sorted(p.name for p in out.iterdir()) == ["walk.glb", "walk.keyframes.json", "walk.ms", "walk.png",
                                                     "walk.stp"]
    for name in ("walk.glb", "walk.keyframes.json", "walk.ms", "walk.stp", "walk.png"):
        assert f"wrote {out / name}" in err
    # The keys are the synthesis of the loaded take with the options given.
    take = load_take(take_file)
    params = KeyframeParams(lift_m=0.1, pelvis_phase=0.3, pelvis_weight=0.6, pelvis_height_m=1.0, fps=25.0)
    expected = synthesize(take, params)
    again = read_keyframes(out / "walk.keyframes.json")
    assert again.params == params
    for name, track in expected.tracks.items():
        assert again.tracks[name].keys == track.keys
    assert json.loads((out / "walk.keyframes.json").read_text())["source"] == {"take": str(take_file)}
    # glTF: validator clean, and the pelvis curve is the synthesised one.
    (report,) = validate(out / "walk.glb")
    assert_clean(report)
    _, curves = read_gltf(out / "walk.glb")
    x, y, z, _h = evaluate(expected.tracks["pelvis"], 1.3)
    assert sample(curves[("pelvis", "translation")], 1.3) == pytest.approx((x, z, -y), abs=1e-6)
    # Character Studio: the other helper's readers parse what we asked for.
    from penwalk.export.maxscript import read_data
    from penwalk.export.stp import read_stp

    data = read_data((out / "walk.ms").read_text())
    assert (data.units, data.fps, len(data.rows)) == ("cm", 25, 6)
    stp = read_stp(out / "walk.stp")
    assert (stp.units, stp.fps, len(stp.footsteps)) == ("cm", 25, 6)
    assert Image.open(out / "walk.png").size == (960, 720)


def test_gltf_variants_from_the_cli(tmp_path, take_file):
    assert run_cli(take_file, "--gltf", tmp_path / "a.gltf") == 0
    assert run_cli(take_file, "--gltf", tmp_path / "b.gltf", "--gltf-bin") == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gltf", "b.bin", "b.gltf", "walk.footprints.json"]
    assert json.loads((tmp_path / "a.gltf").read_text())["buffers"][0]["uri"].startswith("data:")
    assert json.loads((tmp_path / "b.gltf").read_text())["buffers"][0]["uri"] == "b.bin"
    for report in validate(tmp_path / "a.gltf", tmp_path / "b.gltf"):
        assert_clean(report)


def test_no_output_options_write_every_default_export_beside_the_take(tmp_path, take_file):
    assert run_cli(take_file) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["walk.footprints.json", "walk.glb", "walk.keyframes.json", "walk.ms", "walk.stp"]


def test_take_fps_is_the_default(tmp_path):
    path = tmp_path / "slow.footprints.json"
    save_take(make_take(fps=24.0), path)
    assert run_cli(path, "--keyframes", tmp_path / "k.json", "--stp", tmp_path / "s.stp") == 0
    assert read_keyframes(tmp_path / "k.json").params.fps == 24.0
    from penwalk.export.stp import read_stp

    assert read_stp(tmp_path / "s.stp").fps == 24


@pytest.mark.parametrize("option, value, message", [
    ("--pelvis-weight", "1.5", "--pelvis-weight must be between 0 and 1, not 1.5"),
    ("--pelvis-weight", "-0.1", "--pelvis-weight must be between 0 and 1"),
    ("--pelvis-phase", "2", "--pelvis-phase must be between 0 and 1, not 2.0"),
    ("--lift", "-0.01", "--lift must be >= 0 metres"),
    ("--lift", "nan", "--lift must be >= 0 metres, not nan"),
    ("--fps", "0", "--fps must be positive, not 0.0"),
    ("--units", "furlongs", "--units must be one of inches, feet, mm, cm, m, not 'furlongs'"),
])
def test_invalid_options_exit_2_with_a_reason(tmp_path, take_file, capsys, option, value, message):
    status = run_cli(take_file, option, value, "--keyframes", tmp_path / "k.json", "--maxscript", tmp_path / "t.ms")
    assert status == 2
    err = capsys.readouterr().err
    assert err.startswith("penwalk: error: ") and message in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.footprints.json"]  # nothing written


def test_fractional_fps_refused_for_3ds_max_only(tmp_path, take_file, capsys):
    assert run_cli(take_file, "--fps", "29.97", "--maxscript", tmp_path / "t.ms") == 2
    assert "--fps must be a whole number for --maxscript/--stp" in capsys.readouterr().err
    assert run_cli(take_file, "--fps", "29.97", "--keyframes", tmp_path / "k.json") == 0


def test_input_errors(tmp_path, capsys):
    assert run_cli(tmp_path / "missing.footprints.json", "--keyframes", tmp_path / "k.json") == 2
    assert "missing.footprints.json: no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.footprints.json"
    bad.write_text('{"format": "something else"}')
    assert run_cli(bad, "--keyframes", tmp_path / "k.json") == 2
    assert "not a penwalk footprints file" in capsys.readouterr().err
    empty = tmp_path / "empty.footprints.json"
    save_take(Take.new(model="XD-0912-U"), empty)
    assert run_cli(empty, "--gltf", tmp_path / "e.glb") == 2
    assert "has no footprints: nothing to export" in capsys.readouterr().err
    save_take(make_take(), tmp_path / "walk.footprints.json")
    assert run_cli(tmp_path / "walk.footprints.json", "--gltf", tmp_path / "x.fbx") == 2
    assert "--gltf" in capsys.readouterr().err
    (tmp_path / "walk.footprints.json").unlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.footprints.json", "empty.footprints.json"]


def test_self_overlapping_foot_is_a_take_error(tmp_path, capsys):
    take = make_take(2)
    # Two zero-length footprints of one foot at the same instant: no order can separate them.
    take.footprints[1].foot = "left"
    for f in take.footprints:
        f.start = f.end = 0.2
    path = tmp_path / "odd.footprints.json"
    save_take(take, path)
    assert run_cli(path, "--keyframes", tmp_path / "k.json") == 2
    assert "footprints 0 and 1 of the left foot overlap in time" in capsys.readouterr().err


def test_progress_bar_on_stderr(tmp_path, take_file, capsys):
    assert run_cli(take_file, "--keyframes", tmp_path / "k.json", "--progress", "on") == 0
    assert "export" in capsys.readouterr().err and (tmp_path / "k.json").exists()
    assert run_cli(take_file, "--keyframes", tmp_path / "k2.json", "--progress", "off") == 0
    assert "export:" not in capsys.readouterr().err


def test_write_default_exports_skips_what_cannot_be_made(tmp_path, capsys):
    take = make_take()
    written = write_default_exports(take, tmp_path / "rec", fps=29.97)
    assert sorted(p.name for p in written) == ["rec.glb", "rec.keyframes.json"]
    err = capsys.readouterr().err
    assert "skipped rec.ms" in err and "skipped rec.stp" in err
    assert write_default_exports(Take.new(model="XD-0912-U"), tmp_path / "none") == []
    assert "no footprints recorded" in capsys.readouterr().err


def test_take_stem():
    assert take_stem("a/walk.footprints.json") == Path("a/walk")
    assert take_stem("walk.hid") == Path("walk")
    assert take_stem("walk.json") == Path("walk")


def test_capture_input(tmp_path, capsys):
    pipeline = importlib.util.find_spec("penwalk.pipeline")
    simulate = importlib.util.find_spec("penwalk.simulate")
    if pipeline is None or simulate is None:
        pytest.skip("penwalk.pipeline.segment_capture / penwalk.simulate not available yet")
    from penwalk import simulate as sim

    if not hasattr(sim, "write_capture"):
        pytest.skip("penwalk.simulate has no write_capture to make a capture file")
    capture = tmp_path / "walk.hid"
    sim.write_capture(capture, path="straight", steps=6, seed=1)
    assert run_cli(capture, "--keyframes", tmp_path / "k.json") == 0
    anim = read_keyframes(tmp_path / "k.json")
    assert len(anim.tracks["pelvis"].keys) == 6


# --- the plot ---------------------------------------------------------------------------------------


def test_plot_shows_arcs_and_paths():
    steps = [{"foot": "left", "start": 0.0, "end": 0.5, "x": -0.1, "y": 0.0, "heading_deg": 0.0},
             {"foot": "right", "start": 0.4, "end": 1.0, "x": 0.1, "y": 0.3, "heading_deg": 0.0},
             {"foot": "left", "start": 0.9, "end": 1.5, "x": -0.1, "y": 0.6, "heading_deg": 0.0}]
    img = plot_image(synthesize(steps, KeyframeParams(lift_m=0.08)), size=(600, 500))
    px = img.load()
    blue = COLOURS["left_foot"]
    # Side panel rows 24 .. 190 (0.38 * 500), x from 48 to 576 over t 0 .. 1.5.  The left foot's apex
    # (t = 0.7, z = lift, drawn at 1 / 1.15 of the panel height) is blue; at mid-stance the blue
    # curve sits on the floor line, not in the air above it.
    x_apex = 48 + 0.7 / 1.5 * (576 - 48)
    y_apex = 190 - (190 - 24) / 1.15
    near = [px[int(x_apex) + dx, int(y_apex) + dy] for dx in range(-2, 3) for dy in range(-3, 4)]
    assert blue in near
    x_stance = int(48 + 0.25 / 1.5 * (576 - 48))
    column = [px[x_stance, y] for y in range(30, 180)]
    assert blue not in column
    assert any(px[x, y] == COLOURS["pelvis"] for x in range(600) for y in range(240, 500))


def test_plot_needs_keys():
    with pytest.raises(ValueError, match="plot: the animation has no keys"):
        plot_image(synthesize([]))
