"""`penwalk export` end to end on a footprints JSON made with penwalk.take.footprints.Take; the plot."""

import importlib
import importlib.util
import json
import sys
from pathlib import Path

import pytest
from PIL import Image

from penwalk.cli.export import take_stem, write_default_exports
from penwalk.cli.main import main
from penwalk.export.keyframes_json import read_keyframes
from penwalk.motion.keyframes import KeyframeParams, evaluate, synthesize
from penwalk.take.footprints import Footprint, Take, load_take, save_take

sys.path.insert(0, str(Path(__file__).parent))
from test_gltf import assert_clean, read_gltf, sample, validate  # noqa: E402


def make_take(n=6, fps=30.0):
    take = Take.new(model="XD-0912-U", scale=25, fps=fps)
    for i in range(n):
        foot = "left" if i % 2 == 0 else "right"
        take.add(
            Footprint(
                index=i,
                foot=foot,
                start=0.5 * i,
                end=0.5 * i + 0.7,
                x_mm=148.0 if foot == "left" else 157.0,
                y_mm=160.0 - 12.0 * i,
                heading_deg=4.0 * i,
                serial=0x1000 if foot == "left" else 0x2000,
            )
        )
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
    status = run_cli(
        take_file,
        "--gltf",
        out / "walk.glb",
        "--keyframes",
        out / "walk.keyframes.json",
        "--maxscript",
        out / "walk.ms",
        "--stp",
        out / "walk.stp",
        "--plot",
        out / "walk.png",
        "--lift",
        "0.1",
        "--pelvis-weight",
        "0.6",
        "--pelvis-phase",
        "0.3",
        "--pelvis-height",
        "1.0",
        "--fps",
        "25",
        "--units",
        "cm",
    )
    assert status == 0
    err = capsys.readouterr().err
    assert "exported 6 footprints" in err
    assert sorted(p.name for p in out.iterdir()) == [
        "walk.glb",
        "walk.keyframes.json",
        "walk.ms",
        "walk.png",
        "walk.stp",
    ]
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
    # LINEAR keys within keyfit.POSE_TOLERANCE (0.5 mm per axis; docs/keyframes.md, "glTF 2.0")
    assert sample(curves[("pelvis", "translation")], 1.3) == pytest.approx((x, z, -y), abs=5.1e-4)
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
    assert names == ["walk.footprints.json", "walk.glb", "walk.keyframes.json", "walk.ms"]  # STP and BVH on request


def test_keyframes_compact_unless_indent(tmp_path, take_file):
    assert run_cli(take_file, "--keyframes", tmp_path / "c.json") == 0
    assert run_cli(take_file, "--keyframes", tmp_path / "i.json", "--indent", "2") == 0
    compact, indented = (tmp_path / "c.json").read_text(), (tmp_path / "i.json").read_text()
    assert json.loads(compact) == json.loads(indented)
    assert compact == json.dumps(json.loads(compact), separators=(",", ":")) + "\n"
    assert indented == json.dumps(json.loads(indented), indent=2) + "\n"


def test_take_fps_is_the_default(tmp_path):
    path = tmp_path / "slow.footprints.json"
    save_take(make_take(fps=24.0), path)
    assert run_cli(path, "--keyframes", tmp_path / "k.json", "--stp", tmp_path / "s.stp") == 0
    assert read_keyframes(tmp_path / "k.json").params.fps == 24.0
    from penwalk.export.stp import read_stp

    assert read_stp(tmp_path / "s.stp").fps == 24


@pytest.mark.parametrize(
    "option, value, message",
    [
        ("--pelvis-weight", "1.5", "--pelvis-weight must be between 0 and 1, not 1.5"),
        ("--pelvis-weight", "-0.1", "--pelvis-weight must be between 0 and 1"),
        ("--pelvis-phase", "2", "--pelvis-phase must be between 0 and 1, not 2.0"),
        ("--lift", "-0.01", "--lift must be >= 0 and <= 10 (metres)"),
        ("--lift", "nan", "--lift must be >= 0 and <= 10 (metres), not nan"),
        ("--fps", "0", "--fps must be >= 1 and <= 1000 (frames per second), not 0"),
        ("--pelvis-height", "1e308", "--pelvis-height must be >= 0 and <= 100 (metres), not 1e+308"),
        ("--fps", "1e308", "--fps must be >= 1 and <= 1000"),
        ("--units", "furlongs", "--units must be one of inches, feet, mm, cm, m, not 'furlongs'"),
        ("--indent", "17", "--indent must be >= 0 and <= 16 (spaces per level), not 17"),
        ("--indent", "-1", "--indent must be >= 0 and <= 16"),
    ],
)
def test_invalid_options_exit_2_with_a_reason(tmp_path, take_file, capsys, option, value, message):
    status = run_cli(take_file, option, value, "--keyframes", tmp_path / "k.json", "--maxscript", tmp_path / "t.ms")
    assert status == 2
    err = capsys.readouterr().err
    assert err.startswith("penwalk: error: ") and message in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.footprints.json"]  # nothing written


def test_fractional_fps_refused_for_3ds_max_only(tmp_path, take_file, capsys):
    assert run_cli(take_file, "--fps", "29.97", "--maxscript", tmp_path / "t.ms") == 2
    assert "--fps must be a whole number of frames per second for 3ds Max (MAXScript, STP)" in capsys.readouterr().err
    assert run_cli(take_file, "--fps", "29.97", "--keyframes", tmp_path / "k.json") == 0


def test_input_errors(tmp_path, capsys):
    assert run_cli(tmp_path / "missing.footprints.json", "--keyframes", tmp_path / "k.json") == 2
    assert "missing.footprints.json: no such take or capture file" in capsys.readouterr().err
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
    assert "skipped rec.ms" in err and "rec.stp" not in err
    assert write_default_exports(take, tmp_path / "st", fps=29.97, stp=True, bvh=True) == [
        tmp_path / "st.glb", tmp_path / "st.keyframes.json", tmp_path / "st.bvh"]
    assert "skipped st.stp" in capsys.readouterr().err
    assert write_default_exports(Take.new(model="XD-0912-U"), tmp_path / "none") == []
    assert "no footprints recorded" in capsys.readouterr().err


def test_take_stem():
    assert take_stem("a/walk.footprints.json") == Path("a/walk")
    assert take_stem("walk.hid") == Path("walk")
    assert take_stem("walk.json") == Path("walk")
    assert take_stem("d/walk.samples.npz") == Path("d/walk") and take_stem("walk") == Path("walk")


def write_walk_capture(path):
    """A real hid-recorder capture of two pens walking: 3 left and 2 right contacts, hovering between.

    Built with penwalk.devices.encode (the decoder's exact inverse) and penwalk.formats.hidrecord.CaptureWriter.
    """
    import penwalk
    from penwalk.devices import encode
    from penwalk.formats.hidrecord import CaptureWriter
    from penwalk.tablets import tablet_by_model

    spec = tablet_by_model("XD-0912-U")
    rdesc = (Path(penwalk.__file__).parent / "data" / "intuos2-9x12.rdesc").read_bytes()
    # Per channel: contacts (start s, end s, x mm, y mm); the pen hovers in a straight line between them.
    plan = {
        0: [(0.1, 0.5, 140.0, 150.0), (1.1, 1.5, 140.0, 120.0), (2.1, 2.5, 140.0, 90.0)],
        1: [(0.6, 1.0, 165.0, 135.0), (1.6, 2.0, 165.0, 105.0)],
    }
    with CaptureWriter(path, rdesc, spec.name, 3, spec.vendor_id, spec.product_id) as w:
        t_ns = 0
        for ch, serial in ((0, 0x1111), (1, 0x2222)):
            w.write(t_ns, encode.enter(ch, tool_id=0x852, serial=serial))
            t_ns += 5_000_000
        for step in range(300):  # 3 s; the two pens alternate, each reports every 10 ms
            t = step * 0.01
            for ch in (0, 1):
                contacts = plan[ch]
                x, y, pressure, distance = contacts[-1][2], contacts[-1][3], 0, 12
                for k, (a, b, cx, cy) in enumerate(contacts):
                    if a <= t <= b:
                        x, y, pressure, distance = cx, cy, 600, 0
                        break
                    if t < a:
                        if k > 0:
                            pa, pb, px, py = contacts[k - 1]
                            s = (t - pb) / (a - pb)
                            x, y = px + s * (cx - px), py + s * (cy - py)
                        else:
                            x, y = cx, cy
                        break
                # Tilt toward the tablet's top edge (tilt_y < 0: + is toward the user, the
                # kernel's ABS_TILT_Y sign): toes forward, heading 0 (docs/segmentation.md section 6).
                w.write(
                    t_ns,
                    encode.pen(
                        ch,
                        x=round(x * 100),
                        y=round(y * 100),
                        pressure=pressure,
                        tilt_x=0,
                        tilt_y=-30,
                        distance=distance,
                    ),
                )
                t_ns += 5_000_000


def test_capture_input_is_segmented_then_exported(tmp_path):
    found = importlib.util.find_spec("penwalk.run.pipeline")
    pipeline = importlib.import_module("penwalk.run.pipeline") if found else None
    if pipeline is None or not hasattr(pipeline, "segment_capture"):
        pytest.skip("penwalk.run.pipeline.segment_capture is not available")
    capture = tmp_path / "walk.hid"
    write_walk_capture(capture)
    # The paper's flat feet and the earlier reach pelvis (--foot, --pelvis): the key counts below by hand.
    assert run_cli(capture, "--keyframes", tmp_path / "k.json", "--gltf", tmp_path / "walk.glb", "--scale", "25",
                   "--foot", "flat", "--pelvis", "reach") == 0
    anim = read_keyframes(tmp_path / "k.json")
    assert json.loads((tmp_path / "k.json").read_text())["source"] == {"take": str(capture), "capture": str(capture)}
    # One pelvis key per footprint (--pelvis reach adds keys of its lowering, footprint None).
    assert len([k for k in anim.tracks["pelvis"].keys if k.footprint is not None]) == 5
    left = anim.tracks["left_foot"].keys
    assert len(left) == 6 and len(anim.tracks["right_foot"].keys) == 4
    # The first left contact at tablet (140, 150) mm: world ((140 - 152.4) * 0.025, (120.3 - 150) * 0.025).
    assert left[0].position == pytest.approx((-0.31, -0.7425, 0.0))
    assert left[0].time_s == pytest.approx(0.1, abs=0.02)
    assert all(k.heading_deg == pytest.approx(0.0, abs=1.0) for k in left)
    expected = synthesize(pipeline.segment_capture(capture, None, scale=25.0, fps=30.0),
                          KeyframeParams(foot_mode="flat", pelvis_mode="reach"))
    assert anim.tracks["left_foot"].keys == expected.tracks["left_foot"].keys
    (report,) = validate(tmp_path / "walk.glb")
    assert_clean(report)
