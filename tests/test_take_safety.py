"""Nothing a user made is destroyed: the real CLI on real files, old files checked byte for byte.

Every refused or failed run must leave each file exactly as it was (and no temporary
file behind); a run that succeeds writes all of its take's files.  Full disks are a
tiny tmpfs when the tests may mount one (root), and a fake ``write`` at the capture's
boundary otherwise; interrupts are real signals.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from fakehid import FakeHidapi, FakeIntuos2, play_reports
from polling import signal_once_fed, wait_until

from penwalk.cli import export as export_cli
from penwalk.cli.main import main
from penwalk.devices import wacom as device
from penwalk.errors import OutputError
from penwalk.formats.guarded import GuardedWriter
from penwalk.run import fileio
from penwalk.run.fileio import OutputPlan, atomic_write_text
from penwalk.run.pipeline import TakeSession
from penwalk.simulate.intuos import simulate_walk
from penwalk.take.footprints import load_take


@pytest.fixture
def capture(tmp_path, walk):  # the conftest's walk, under another name than the takes these tests write
    path = tmp_path / "cap.hid"
    walk.write(path)
    return path


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (symlinks as their link text), by relative name."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for name in files + [d for d in dirs if os.path.islink(os.path.join(root, d))]:
            p = Path(root, name)
            rel = str(p.relative_to(folder))
            if p.is_symlink():
                out[rel] = b"->" + os.readlink(p).encode()
            elif p.is_file():
                out[rel] = p.read_bytes()
            else:
                out[rel] = b"<special>"
    return out


def no_temporaries(folder: Path) -> bool:
    return not [p for p in folder.rglob(".*") if p.name.endswith(".tmp")]


def refused(capsys, *texts: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("penwalk: error:")]
    assert len(lines) == 1, err
    assert "\nhint: " in err, err
    for text in texts:
        assert text in lines[0], err
    return err


def replay(capture: Path, out: Path, *extra: str) -> int:
    return main(["replay", str(capture), "-o", str(out), "--no-window", *extra])


# -- a take is never overwritten implicitly ----------------------------------------------------


def test_replay_refuses_an_existing_take_and_force_replaces_it_whole(capture, tmp_path, capsys):
    assert replay(capture, tmp_path / "t", "--stp") == 0
    assert (tmp_path / "t.stp").is_file()
    before = snapshot(tmp_path)
    capsys.readouterr()
    assert replay(capture, tmp_path / "t") == 2
    refused(capsys, "already exists")
    assert snapshot(tmp_path) == before
    # Only the footprints JSON of an old take exists: still a take of that name.
    (tmp_path / "u.footprints.json").write_bytes(b"mine")
    assert replay(capture, tmp_path / "u") == 2
    refused(capsys, "u.footprints.json already exists")
    assert (tmp_path / "u.footprints.json").read_bytes() == b"mine" and not (tmp_path / "u.hid").exists()
    # --force replaces the whole take: the old take's STP (not asked for now) goes too.
    assert replay(capture, tmp_path / "t", "--force", "--press-on", "0.2", "--press-off", "0.1") == 0
    err = capsys.readouterr().err
    assert "removed" in err and not (tmp_path / "t.stp").exists()
    assert (tmp_path / "t.hid").read_bytes() == capture.read_bytes()  # bytes-ok: a capture copied (integer reports)
    assert load_take(tmp_path / "t.footprints.json").params["press_on"] == 0.2
    assert no_temporaries(tmp_path)


def test_a_new_recording_over_an_old_take_never_inherits_its_footstep_edits(capture, tmp_path, monkeypatch, capsys):
    """``TAKE.edits.json`` fixes one performance: ``record`` refuses it without --force and removes it with it,
    in the commit of the new take; a replay of the take keeps and applies it (docs/edits.md)."""
    stem = tmp_path / "r"
    edits = tmp_path / "r.edits.json"
    assert replay(capture, stem) == 0
    first = load_take(tmp_path / "r.footprints.json").footprints[0]
    edits.write_text(json.dumps({"format": "penwalk.edits", "version": 1, "edits": [
        {"op": "delete", "foot": first.foot, "start": first.start}]}))
    assert replay(tmp_path / "r.hid", stem, "--force") == 0  # the same take replayed: its edits apply and stay
    assert "1 of 1 edits applied" in capsys.readouterr().err and edits.is_file()
    walk = simulate_walk(path="straight", steps=3, seed=5, pause=False)

    tablet = FakeIntuos2(b"/dev/fakehidraw0")
    backend = FakeHidapi(tablet)
    monkeypatch.setattr(device, "_backend", lambda platform=None: backend)

    # Only the edits file is left of the old take: a new take of that name is still refused without --force.
    for path in tmp_path.iterdir():
        if path.name.startswith("r.") and path != edits:
            path.unlink()
    before = snapshot(tmp_path)
    capsys.readouterr()
    assert main(["record", "-o", str(stem), "--no-window"]) == 2  # refused before the tablet is opened
    refused(capsys, "r.edits.json already exists")
    assert snapshot(tmp_path) == before
    # With --force the new take's commit removes it: the next replay has no edits of another performance to apply.
    player, _ = play_reports(tablet, walk.events)
    assert main(["record", "-o", str(stem), "--no-window", "--force"]) == 1  # the fake tablet goes at the walk's end
    player.join()
    err = capsys.readouterr().err
    assert f"removed {edits} (of the take it replaced)" in err and not edits.exists()
    assert "edits" not in load_take(tmp_path / "r.footprints.json").source
    assert replay(tmp_path / "r.hid", stem, "--force") == 0
    assert "edits applied" not in capsys.readouterr().err and no_temporaries(tmp_path)


def test_export_refuses_existing_outputs_unless_force(capture, tmp_path, capsys):
    assert replay(capture, tmp_path / "t") == 0
    before = snapshot(tmp_path)
    capsys.readouterr()
    assert main(["export", str(tmp_path / "t.footprints.json"), "--fps", "25"]) == 2
    refused(capsys, "t.glb already exists", "")
    assert snapshot(tmp_path) == before
    assert main(["export", str(tmp_path / "t.footprints.json"), "--fps", "25", "--force"]) == 0
    assert "wrote" in capsys.readouterr().err
    # bytes-ok: a file rewritten (inequality)
    assert (tmp_path / "t.ms").read_bytes() != before["t.ms"]  # 25 fps now


def test_demo_replaces_its_own_folder_but_not_a_take_elsewhere(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["demo", "--no-window"]) == 0
    first = snapshot(tmp_path / "penwalk-demo")
    assert main(["demo", "--no-window"]) == 0  # its own folder: replaced, the same take again
    assert snapshot(tmp_path / "penwalk-demo") == first
    capsys.readouterr()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "walk.hid").write_bytes(b"my take")
    assert main(["demo", "--no-window", "-o", str(mine / "walk")]) == 2
    refused(capsys, "walk.hid already exists")
    assert snapshot(mine) == {"walk.hid": b"my take"}


def test_blender_addon_refuses_an_existing_zip(tmp_path, capsys):
    zip_path = tmp_path / "addon.zip"
    zip_path.write_bytes(b"an older zip")
    assert main(["blender-addon", "-o", str(zip_path)]) == 2
    refused(capsys, "already exists")
    assert zip_path.read_bytes() == b"an older zip"
    assert main(["blender-addon", "-o", str(zip_path), "--force"]) == 0
    assert zip_path.read_bytes()[:2] == b"PK"


# -- an output that is an input ------------------------------------------------------------------


def test_an_output_that_is_an_input_is_refused_under_any_name(capture, tmp_path, capsys):
    assert replay(capture, tmp_path / "t") == 0
    fp = tmp_path / "t.footprints.json"
    (tmp_path / "sym.hid").symlink_to(capture)
    os.link(capture, tmp_path / "hard.hid")
    (tmp_path / "shot.png").symlink_to(capture)  # a screenshot name that is the capture under a .png name
    before = snapshot(tmp_path)
    capsys.readouterr()
    cases = [
        ["replay", str(capture), "-o", str(tmp_path / "n"), "--footprints", str(capture)],
        ["replay", str(capture), "-o", str(tmp_path / "n"), "--footprints", str(tmp_path / "hard.hid")],
        ["replay", str(capture), "-o", str(tmp_path / "n"), "--footprints", str(tmp_path / "." / "cap.hid")],
        ["replay", str(tmp_path / "sym.hid"), "-o", str(tmp_path / "n"), "--screenshot", str(tmp_path / "shot.png")],
        ["export", str(capture), "--maxscript", str(capture), "--force"],
        ["export", str(capture), "--maxscript", str(tmp_path / "sym.hid"), "--force"],
        ["export", str(fp), "--keyframes", str(fp), "--force"],
        ["export", str(fp), "--keyframes", str(tmp_path / "k.json"), "--gltf", str(tmp_path / "k.json")],
    ]
    for argv in cases:
        assert main([*argv, *(["--no-window"] if argv[0] == "replay" else [])]) == 2, argv
        err = refused(capsys)
        assert "would overwrite the input" in err or "cannot be two outputs" in err, (argv, err)
        assert snapshot(tmp_path) == before, argv
    assert no_temporaries(tmp_path)


# -- symlinks, special files, temporary files ----------------------------------------------------


def test_a_planted_symlink_is_never_written_through(capture, tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_bytes(b"precious")
    out = tmp_path / "out"
    out.mkdir()
    # The old fixed temporary name, and temporaries' usual prefix: planted links are never followed.
    (out / ".t.hid.tmp").symlink_to(victim)
    assert replay(capture, out / "t") == 0
    assert victim.read_bytes() == b"precious"
    assert (out / "t.hid").read_bytes() == capture.read_bytes()  # bytes-ok: a capture copied (integer reports)
    assert os.readlink(out / ".t.hid.tmp") == str(victim)
    # A symlink as a target is refused, even with --force; its target is left alone.
    (out / "u.glb").symlink_to(victim)
    capsys.readouterr()
    assert main(["export", str(out / "t.footprints.json"), "--gltf", str(out / "u.glb"), "--force"]) == 2
    refused(capsys, "symlink")
    assert victim.read_bytes() == b"precious" and (out / "u.glb").is_symlink()


def test_special_files_and_directories_are_refused(capture, tmp_path, capsys):
    assert replay(capture, tmp_path / "t") == 0
    fp = str(tmp_path / "t.footprints.json")
    os.mkfifo(tmp_path / "fifo.glb")
    (tmp_path / "dir.glb").mkdir()
    targets = {"fifo.glb": "not a regular file", "dir.glb": "is a directory"}
    try:
        os.mknod(tmp_path / "null.glb", stat.S_IFCHR | 0o666, os.makedev(1, 3))  # /dev/null's numbers
        targets["null.glb"] = "not a regular file"
    except PermissionError:
        pass  # not root: the FIFO stands for special files
    before = snapshot(tmp_path)
    capsys.readouterr()
    for name, reason in targets.items():
        assert main(["export", fp, "--gltf", str(tmp_path / name), "--force"]) == 2
        refused(capsys, reason)
        assert stat.S_IFMT(os.lstat(tmp_path / name).st_mode) != stat.S_IFREG
    assert snapshot(tmp_path) == before and no_temporaries(tmp_path)


def test_temporary_files_are_exclusive_and_never_left_behind(tmp_path):
    target = tmp_path / "a.json"
    plan = OutputPlan()
    plan.add(target)
    with pytest.raises(RuntimeError), plan:
        atomic_write_text(target, "staged")
        assert len(list(tmp_path.iterdir())) == 1  # the staged temporary
        raise RuntimeError("the run fails")
    assert list(tmp_path.iterdir()) == []
    plan = OutputPlan()
    plan.add(target)
    with pytest.raises(KeyboardInterrupt), plan:
        atomic_write_text(target, "staged")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


# -- all of a take's files or none ---------------------------------------------------------------


def test_a_failing_export_replaces_nothing(capture, tmp_path, capsys):
    assert replay(capture, tmp_path / "t") == 0
    before = snapshot(tmp_path)
    capsys.readouterr()
    # 7 fps passes the first checks; 3ds Max's 4800 ticks/s then refuse it, after the glTF is made.
    assert main(["export", str(tmp_path / "t.footprints.json"), "--fps", "7", "--force"]) == 2
    refused(capsys)
    assert snapshot(tmp_path) == before and no_temporaries(tmp_path)


def test_an_interrupted_export_writes_nothing_and_says_so(capture, tmp_path, capsys, monkeypatch):
    assert replay(capture, tmp_path / "t") == 0
    before = snapshot(tmp_path)
    capsys.readouterr()
    from penwalk.export import maxscript

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt  # Ctrl-C while the MAXScript is written, after the glTF and keyframes

    monkeypatch.setattr(maxscript, "write_maxscript", interrupted)
    assert main(["export", str(tmp_path / "t.footprints.json"), "--force"]) == 130
    err = capsys.readouterr().err
    assert "interrupted; no files written" in err and "wrote" not in err
    assert snapshot(tmp_path) == before and no_temporaries(tmp_path)


def failing_rename(monkeypatch, nth: int) -> None:
    """The ``nth`` rename of the run (``os.replace`` or the no-replace one) fails (EIO), once; the others work."""
    calls = [0]

    def failing(real):
        def rename(src, dst, **kwargs):
            calls[0] += 1
            if calls[0] == nth:
                raise OSError(errno.EIO, os.strerror(errno.EIO), str(dst))
            return real(src, dst, **kwargs)

        return rename

    monkeypatch.setattr(os, "replace", failing(os.replace))
    monkeypatch.setattr(fileio, "rename_noreplace", failing(fileio.rename_noreplace))


@pytest.mark.parametrize("force", [False, True])
@pytest.mark.parametrize("nth", [1, 2, 3])
def test_a_rename_failing_part_way_through_the_commit_puts_every_file_back(tmp_path, monkeypatch, force, nth):
    names = ["t.footprints.json", "t.glb", "t.ms"]
    if force:
        for name in names:
            (tmp_path / name).write_text(f"old {name}")
    before = snapshot(tmp_path)
    plan = OutputPlan(force=force)
    targets = [plan.add(tmp_path / name, "-o") for name in names]
    failing_rename(monkeypatch, nth)
    with pytest.raises(OutputError, match="Input/output error"):
        with plan:
            for target in targets:
                atomic_write_text(target, f"new {target.name}")
    assert snapshot(tmp_path) == before  # the old files back (or none, as before), nothing else


def test_a_commit_that_succeeds_leaves_no_second_names(tmp_path):
    (tmp_path / "t.ms").write_text("old")
    plan = OutputPlan(force=True)
    target = plan.add(tmp_path / "t.ms", "-o")
    with plan:
        atomic_write_text(target, "new")
    assert snapshot(tmp_path) == {"t.ms": b"new"}


def test_a_growing_capture_survives_a_failed_commit_beside_the_old_one(tmp_path, monkeypatch):
    (tmp_path / "t.hid").write_text("old capture")
    (tmp_path / "t.ms").write_text("old script")
    plan = OutputPlan(force=True)
    hid, ms = plan.add(tmp_path / "t.hid", "-o"), plan.add(tmp_path / "t.ms", "-o")
    failing_rename(monkeypatch, 2)
    with pytest.raises(OutputError):
        with plan:
            fd, growing = plan.create_in_place(hid)
            os.write(fd, b"the new recording")
            os.close(fd)
            atomic_write_text(ms, "new script")
    assert hid.read_text() == "old capture" and ms.read_text() == "old script"
    assert growing.read_bytes() == b"the new recording"  # kept under its temporary name, never thrown away
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".old")]


def test_an_empty_capture_with_force_replaces_the_whole_take(capture, tmp_path, capsys):
    assert replay(capture, tmp_path / "t", "--stp") == 0
    header = b"".join(line for line in capture.read_bytes().splitlines(keepends=True) if not line.startswith(b"E:"))
    empty = tmp_path / "empty.hid"
    empty.write_bytes(header)
    capsys.readouterr()
    assert replay(empty, tmp_path / "t", "--force") == 0
    assert (tmp_path / "t.hid").read_bytes() == header  # bytes-ok: a capture copied (integer reports)
    assert load_take(tmp_path / "t.footprints.json").footprints == []
    for suffix in (".glb", ".keyframes.json", ".ms", ".stp"):  # the old take's exports do not stay
        assert not (tmp_path / f"t{suffix}").exists(), suffix


def test_a_new_output_folder_with_footprints_elsewhere(capture, tmp_path, capsys):
    out = tmp_path / "new" / "deeper" / "t"
    fp = tmp_path / "other" / "new" / "t.json"
    assert replay(capture, out, "--footprints", str(fp)) == 0
    # bytes-ok: a capture copied (integer reports)
    assert load_take(fp).footprints and (out.parent / "t.hid").read_bytes() == capture.read_bytes()
    assert (out.parent / "t.glb").is_file() and not (out.parent / "t.footprints.json").exists()
    # A refused run creates no folder.
    (tmp_path / "flat").write_bytes(b"a file")
    capsys.readouterr()
    assert replay(capture, tmp_path / "fresh" / "t", "--footprints", str(tmp_path / "flat" / "x.json")) == 2
    refused(capsys, "not a folder")
    assert not (tmp_path / "fresh").exists()


# -- interrupts end a take like Ctrl-C -------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("signum, status", [(signal.SIGTERM, 143), (signal.SIGHUP, 129), (signal.SIGINT, 0)])
def test_a_signal_ends_the_replay_and_its_capture_holds_exactly_what_was_replayed(
        capture, tmp_path, capsys, monkeypatch, signum, status):
    killer = signal_once_fed(monkeypatch, 400, signum)
    out = tmp_path / "t"
    assert replay(capture, out, "--speed", "realtime") == status
    killer.join()
    err = capsys.readouterr().err
    assert f"interrupted ({signal.Signals(signum).name})" in err
    take = load_take(out.with_suffix(".footprints.json"))
    assert 0 < len(take.footprints) < 8
    copy = out.with_suffix(".hid").read_bytes()
    original = capture.read_bytes()
    assert original.startswith(copy) and copy.endswith(b"\n") and len(copy) < len(original)
    # Replaying the take's capture gives the take's footprints: it holds exactly what was replayed.
    assert replay(out.with_suffix(".hid"), tmp_path / "again") == 0
    again = load_take(tmp_path / "again.footprints.json")
    assert [f.to_json() for f in again.footprints] == [f.to_json() for f in take.footprints]


def test_sigterm_during_export_leaves_nothing(capture, tmp_path, monkeypatch, capsys):
    assert replay(capture, tmp_path / "t") == 0
    before = snapshot(tmp_path)
    capsys.readouterr()
    from penwalk.export import maxscript

    def terminated(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)  # the handler raises here, in the main thread
        raise AssertionError("SIGTERM did not interrupt the export")

    monkeypatch.setattr(maxscript, "write_maxscript", terminated)
    assert main(["export", str(tmp_path / "t.footprints.json"), "--force"]) == 143
    assert "no files written" in capsys.readouterr().err
    assert snapshot(tmp_path) == before and no_temporaries(tmp_path)


# -- output errors: one line, a hint, exit 2 -------------------------------------------------------


@pytest.fixture
def read_only_dir(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() == 0:
        if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(ro)],
                          capture_output=True).returncode != 0:
            pytest.skip("root, but cannot mount a read-only tmpfs")
        yield ro
        subprocess.run(["umount", str(ro)], check=True)
    else:
        ro.chmod(0o555)
        yield ro
        ro.chmod(0o755)


def test_output_errors_are_one_line_and_exit_2_for_every_verb(capture, tmp_path, read_only_dir, capsys):
    assert replay(capture, tmp_path / "t") == 0
    fp = str(tmp_path / "t.footprints.json")
    (tmp_path / "adir").mkdir()
    ro = read_only_dir
    cases = [
        (["record", "-o", str(ro / "t"), "--no-window"], "cannot write in"),  # refused before any tablet
        (["record", "-o", "", "--no-window"], "-o is empty"),
        (["record", "-o", str(tmp_path / "t"), "--no-window", "--footprints", str(tmp_path / "adir")],
         "is a directory"),
        (["replay", str(capture), "-o", str(ro / "t"), "--no-window"], "cannot write in"),
        (["demo", "--no-window", "-o", str(ro / "t")], "cannot write in"),
        (["export", fp, "--gltf", str(ro / "t.glb")], "cannot write in"),
        (["blender-addon", "-o", str(ro / "a.zip")], "cannot write in"),
        (["simulate", "-o", str(ro / "w.hid")], "cannot write"),
        (["replay", str(capture), "-o", "", "--no-window"], "-o is empty"),
        (["replay", str(capture), "-o", str(tmp_path / "sub") + "/", "--no-window"], "names a folder"),
        (["replay", str(capture), "-o", str(tmp_path / "adir"), "--no-window", "--footprints",
          str(tmp_path / "adir")], "is a directory"),
        (["export", fp, "--keyframes", ""], "--keyframes is empty"),
        (["export", fp, "--gltf", str(tmp_path / "adir")], ""),
        (["blender-addon", "-o", str(tmp_path / "adir")], "is a directory"),
        (["blender-addon", "-o", ""], "-o is empty"),
    ]
    for argv, text in cases:
        before = snapshot(tmp_path)
        assert main(argv) == 2, argv
        refused(capsys, text)
        assert snapshot(tmp_path) == before, argv
    assert list(ro.iterdir()) == []
    assert not (tmp_path / "sub").exists() and not (tmp_path / "sub" / ".hid").exists()


def _penwalk(args: list[str], **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "penwalk", *args], capture_output=kwargs.pop("capture", False),
                          text=True, timeout=120, **kwargs)


@pytest.mark.parametrize("argv", [["devices", "--json"], ["decode", "CAPTURE"], ["bench", "--only", "decode",
                                                                                   "--quick", "--json"],
                                  ["--version"], ["export", "--help"]])  # argparse dropped their write's error
@pytest.mark.slow
def test_stdout_full_or_closed_is_one_error_line(argv, capture):
    argv = [str(capture) if a == "CAPTURE" else a for a in argv]
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "penwalk", *argv], stdout=full, stderr=subprocess.PIPE,
                              text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr
    assert "penwalk: error: cannot write to stdout" in proc.stderr and "hint:" in proc.stderr
    closed = subprocess.run(f'"{sys.executable}" -m penwalk {" ".join(argv)} >&-', shell=True,
                            stderr=subprocess.PIPE, text=True, timeout=300)
    assert closed.returncode == 2, closed.stderr
    assert "penwalk: error: cannot write to stdout" in closed.stderr and "Traceback" not in closed.stderr


# -- a full disk ---------------------------------------------------------------------------------


def test_guarded_writer_keeps_what_fitted_and_drops_the_rest(tmp_path):
    fd = os.open(tmp_path / "c.hid", os.O_WRONLY | os.O_CREAT | os.O_EXCL)
    room = [100]
    seen = []

    def small_disk(fd: int, data) -> int:
        if room[0] <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = os.write(fd, bytes(data[: room[0]]))
        room[0] -= n
        return n

    w = GuardedWriter(fd, "c.hid", write=small_disk, on_error=seen.append)
    w.write(b"x" * 70)
    w.flush()
    w.write(b"y" * 70)
    w.flush()
    w.write(b"z" * 10)
    w.close()
    assert (tmp_path / "c.hid").read_bytes() == b"x" * 70 + b"y" * 30
    assert w.bytes_written == 100 and w.bytes_dropped == 50
    assert [e.errno for e in seen] == [errno.ENOSPC]


def test_export_reports_a_full_disk_and_leaves_nothing(capture, tmp_path, capsys):
    if os.geteuid() != 0:
        pytest.skip("needs root to mount a tiny tmpfs")
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8k", "tmpfs", str(disk)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs")
    try:
        assert main(["export", str(capture), "--gltf", str(disk / "t.glb"), "--keyframes",
                     str(disk / "t.keyframes.json")]) == 2
        refused(capsys, "No space left on device")
        assert list(disk.iterdir()) == []
    finally:
        subprocess.run(["umount", str(disk)], check=True)


def test_export_option_validation_happens_before_any_output(monkeypatch, capture, tmp_path, capsys):
    # A bad option is found before the capture is even segmented, and nothing is written.
    calls = []
    monkeypatch.setattr(export_cli, "load_input", lambda *a, **k: calls.append(a))
    assert main(["export", str(capture), "--gltf", str(tmp_path / "x.txt"), "--keyframes", ""]) == 2
    refused(capsys, "--keyframes is empty")
    assert calls == [] and sorted(os.listdir(tmp_path)) == ["cap.hid", "cap.truth.json"]


# -- every verb that writes follows the rules (simulate, decode -o, file modes) ------------------


def test_simulate_never_replaces_a_take_nor_writes_a_capture_under_another_formats_name(capture, tmp_path, capsys):
    assert replay(capture, tmp_path / "t") == 0
    before = snapshot(tmp_path)
    capsys.readouterr()
    cases = [
        (["simulate", "-o", str(tmp_path / "t.hid")], "t.hid already exists"),
        (["simulate", "--device", "touch", "-o", str(tmp_path / "t.footprints.json")], "whose name ends in .evemu"),
        (["simulate", "--device", "touch", "-o", str(tmp_path / "t.footprints.json"), "--force"], "ends in .evemu"),
        (["simulate", "-o", str(tmp_path / "w.evemu")], "whose name ends in .hid"),
        (["simulate", "--device", "pen-evdev", "-o", str(tmp_path / "w.hid")], "ends in .evemu"),
        (["simulate", "-o", str(tmp_path / "cap.hid"), "--force"], ""),  # allowed with --force: the next case
    ]
    for argv, text in cases[:-1]:
        assert main(argv) == 2, argv
        refused(capsys, text)
        assert snapshot(tmp_path) == before, argv
    (tmp_path / "v.truth.json").write_bytes(b"my notes")
    assert main(["simulate", "-o", str(tmp_path / "v.hid")]) == 2  # its truth would be replaced
    refused(capsys, "v.truth.json already exists")
    assert not (tmp_path / "v.hid").exists()
    assert main(["simulate", "-o", str(tmp_path / "w.hid"), "--steps", "3"]) == 0
    assert main(["simulate", "-o", str(tmp_path / "w.hid"), "--steps", "3"]) == 2
    assert main(["simulate", "-o", str(tmp_path / "w.hid"), "--steps", "4", "--force"]) == 0
    assert json.loads((tmp_path / "w.truth.json").read_text())["steps"] == 4
    assert main(["simulate", "--device", "touch", "-o", str(tmp_path / "f.evemu"), "--steps", "3"]) == 0
    assert (tmp_path / "f.evemu").read_bytes().startswith(b"# EVEMU") and (tmp_path / "f.truth.json").is_file()
    assert no_temporaries(tmp_path)


def test_decode_to_a_file_follows_the_output_rules(capture, tmp_path, capsys, monkeypatch):
    from penwalk.cli import decode as decode_cli

    out = tmp_path / "cap.csv"
    assert main(["decode", str(capture), "--csv", "-o", str(out)]) == 0
    assert out.read_text().startswith(decode_cli.CSV_HEADER + "\n") and out.read_text().count("\n") > 100
    capsys.readouterr()
    before = snapshot(tmp_path)
    assert main(["decode", str(capture), "--csv", "-o", str(out)]) == 2
    refused(capsys, "cap.csv already exists")
    assert main(["decode", str(capture), "--csv", "-o", str(capture), "--force"]) == 2
    refused(capsys, "would overwrite the input")
    assert snapshot(tmp_path) == before

    def broken(*args, **kwargs):
        raise RuntimeError("a bug while decoding")

    monkeypatch.setattr(decode_cli, "write_records", broken)
    with pytest.raises(RuntimeError):
        main(["decode", str(capture), "-o", str(out), "--force"])
    assert snapshot(tmp_path) == before and no_temporaries(tmp_path)


def test_every_file_a_verb_writes_has_the_mode_the_umask_gives(tmp_path, monkeypatch, capsys):
    old = os.umask(0o027)
    try:
        assert main(["simulate", "-o", str(tmp_path / "s.hid"), "--steps", "3"]) == 0
        assert main(["simulate", "--device", "touch", "-o", str(tmp_path / "f.evemu"), "--steps", "3"]) == 0
        assert main(["simulate", "-o", str(tmp_path / "s.hid"), "--steps", "4", "--force"]) == 0
        assert replay(tmp_path / "f.evemu", tmp_path / "e") == 0
        assert replay(tmp_path / "s.hid", tmp_path / "h") == 0
        assert main(["decode", str(tmp_path / "s.hid"), "-o", str(tmp_path / "s.txt")]) == 0
        assert main(["blender-addon", "-o", str(tmp_path / "addon.zip")]) == 0
        walk = simulate_walk(path="straight", steps=2, seed=3, pause=False)
        for force in (False, True):  # a growing capture: created at its name, or beside the old take
            tablet = FakeIntuos2(b"/dev/fakehidraw0")
            backend = FakeHidapi(tablet)
            monkeypatch.setattr(device, "_backend", lambda platform=None, backend=backend: backend)
            player, _ = play_reports(tablet, walk.events)
            assert main(["record", "-o", str(tmp_path / "r"), "--no-window", *(["--force"] if force else [])]) == 1
            player.join()
    finally:
        os.umask(old)
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in tmp_path.iterdir()}
    assert {"s.hid", "f.evemu", "e.evemu", "h.hid", "r.hid", "e.footprints.json", "h.glb", "addon.zip"} <= set(modes)
    assert set(modes.values()) == {0o640}, modes


# -- a failed run leaves every file as it was, --force or not ------------------------------------


def _fail_mid_replay(monkeypatch) -> None:
    feed, fed = TakeSession.feed, []

    def failing(self, batch, **kwargs):
        feed(self, batch, **kwargs)
        fed.append(len(batch))
        if len(self.take.footprints) >= 2:
            raise OverflowError("injected: a number too large, mid-take")

    monkeypatch.setattr(TakeSession, "feed", failing)


def _fail_in_an_exporter(monkeypatch) -> None:
    from penwalk.export import keyframes_json

    def failing(*args, **kwargs):
        raise RuntimeError("injected: an exporter's bug")

    monkeypatch.setattr(keyframes_json, "write_keyframes", failing)


@pytest.mark.parametrize("inject", [_fail_mid_replay, _fail_in_an_exporter], ids=["mid-take", "in-an-exporter"])
@pytest.mark.parametrize("force", [True, False])
def test_a_take_that_fails_writes_nothing_and_removes_nothing(capture, tmp_path, monkeypatch, capsys, inject, force):
    other = tmp_path / "other.hid"
    simulate_walk(path="straight", steps=5, seed=9).write(other)
    assert replay(other, tmp_path / "t", "--stp") == 0
    before = snapshot(tmp_path)
    inject(monkeypatch)
    with pytest.raises((OverflowError, RuntimeError), match="injected"):
        replay(capture, tmp_path / ("t" if force else "new"), *(["--force"] if force else []))
    assert snapshot(tmp_path) == before and no_temporaries(tmp_path)  # old take whole, nothing of the new one


def test_an_export_that_fails_with_any_exception_writes_nothing(capture, tmp_path, monkeypatch, capsys):
    assert replay(capture, tmp_path / "t") == 0
    before = snapshot(tmp_path)
    _fail_in_an_exporter(monkeypatch)
    with pytest.raises(RuntimeError, match="injected"):
        main(["export", str(tmp_path / "t.footprints.json"), "--force", "--fps", "25"])
    assert snapshot(tmp_path) == before and no_temporaries(tmp_path)


def test_a_failed_cli_run_exits_non_zero_and_leaves_the_take_as_it_was(capture, tmp_path):
    assert replay(capture, tmp_path / "t", "--stp") == 0
    before = snapshot(tmp_path)
    proc = subprocess.run([sys.executable, "-c", FAILING_EXPORTER, str(capture), str(tmp_path / "t")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "injected" in proc.stderr
    assert snapshot(tmp_path) == before and no_temporaries(tmp_path)


FAILING_EXPORTER = """
import sys
from penwalk.cli.main import main
from penwalk.export import maxscript

def failing(*args, **kwargs):
    raise OverflowError("injected: int too large to convert")

maxscript.write_maxscript = failing
sys.exit(main(["replay", sys.argv[1], "-o", sys.argv[2], "--no-window", "--force"]))
"""


def test_a_live_take_that_fails_keeps_its_capture_and_says_where(tmp_path, monkeypatch, capsys):
    tablet = FakeIntuos2(b"/dev/fakehidraw0")
    backend = FakeHidapi(tablet)
    monkeypatch.setattr(device, "_backend", lambda platform=None: backend)
    walk = simulate_walk(path="straight", steps=4, seed=11, pause=False, step_time_s=1.0)
    _fail_mid_replay(monkeypatch)
    player, _ = play_reports(tablet, walk.events)
    with pytest.raises(OverflowError):
        main(["record", "-o", str(tmp_path / "r"), "--no-window"])
    tablet.unplug()
    player.join()
    err = capsys.readouterr().err
    assert f"its capture is kept as {tmp_path / 'r.hid'}" in err
    assert (tmp_path / "r.hid").read_text().count("\nE: ") > 0
    assert sorted(os.listdir(tmp_path)) == ["r.hid"]  # the recording, and nothing else of the take


# -- a signal during the exports saves the take without them -----------------------------------------


STUCK_EXPORTER = """
import signal, sys
from pathlib import Path
from penwalk.cli.main import main
from penwalk.export import keyframes_json
from penwalk.run.fileio import atomic_open

def stuck(anim, path, *args, **kwargs):
    with atomic_open(path, "w") as f:
        f.write("{half a file")
        Path(sys.argv[1]).write_text("exporting")  # the test's cue
        signal.pause()  # until the test's signal
    raise AssertionError("the signal did not interrupt the export")

keyframes_json.write_keyframes = stuck
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_during_the_exports_saves_the_take_and_drops_the_unfinished_exports(capture, tmp_path, signum):
    other = tmp_path / "other.hid"
    simulate_walk(path="straight", steps=5, seed=9).write(other)
    assert replay(other, tmp_path / "t", "--stp") == 0
    old = snapshot(tmp_path)
    marker = tmp_path / "exporting"
    proc = subprocess.Popen([sys.executable, "-c", STUCK_EXPORTER, str(marker), "replay", str(capture), "-o",
                             str(tmp_path / "t"), "--no-window", "--force"], stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: marker.exists() or proc.poll() is not None, "the replay to reach its keyframes export",
                   timeout_s=300)
        assert marker.exists(), proc.communicate()[1]
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + signum, err
    assert "Traceback" not in err
    assert f"interrupted ({signal.Signals(signum).name}) while writing the exports" in err
    assert "exports not yet finished were dropped" in err
    # The take: the new capture and footprints.  The glTF was finished before the signal: kept.
    # bytes-ok: a capture copy is the input's integer reports
    assert (tmp_path / "t.hid").read_bytes() == capture.read_bytes()
    assert len(load_take(tmp_path / "t.footprints.json").footprints) == 8
    assert (tmp_path / "t.glb").read_bytes() != old["t.glb"]  # bytes-ok: the new take's file, not the old one
    # The old take's exports do not stay beside the new footprints, out of step: removed, and said.
    for name in ("t.keyframes.json", "t.ms", "t.stp"):
        assert not (tmp_path / name).exists(), name
        assert f"removed {tmp_path / name}" in err
    assert no_temporaries(tmp_path)


def test_a_take_in_another_capture_format_is_the_same_take(capture, tmp_path, capsys):
    from importlib import resources

    touch = tmp_path / "touch.evemu"
    touch.write_bytes((resources.files("penwalk.data") / "touch-walk.evemu").read_bytes())
    (tmp_path / "t.hid").write_bytes(b"a crashed record's capture")
    assert replay(touch, tmp_path / "t") == 2  # t.hid is a take of that name
    refused(capsys, "t.hid already exists")
    assert replay(capture, tmp_path / "u") == 0
    assert replay(touch, tmp_path / "u", "--force") == 0  # replaced whole: the old take's .hid goes too
    # bytes-ok: a capture copy is the input's integer events
    assert not (tmp_path / "u.hid").exists() and (tmp_path / "u.evemu").read_bytes() == touch.read_bytes()
    assert f"removed {tmp_path / 'u.hid'}" in capsys.readouterr().err
