"""Stages import one way (docs/architecture.md): no stage reaches back into one after it.

No module of the engine imports the window (penwalk.view) or pyglet: a headless take must
run where pyglet cannot even be imported; only the CLI (which opens the window when asked)
and the window's own benchmark reach into ``penwalk.view``.  The inputs never import the
run stage (the recorder, the pipeline), the CLI, the exporters or the window (the recorder
hands a source its ``sources.ReportSink``); the data model never imports what is made from
it (exports, the motion model, the checks); calibration never imports the simulator; and where the Linux
calls are missing, a replay and an export still run (``test_portable_*``).
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import penwalk

ENGINE = Path(penwalk.__file__).resolve().parent
# Where the window may be used: the window itself, the CLI verbs that open it, its benchmarks,
# and the Blender add-on (which never runs inside penwalk).
ALLOWED = ("view", "cli", "benchmarks", "blender_addon")


def _imports(path: Path) -> set[str]:
    """Absolute names of what a module imports (relative imports resolved against its package)."""
    package = ["penwalk", *path.relative_to(ENGINE).with_suffix("").parts[:-1]]
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = ".".join([*base, node.module] if node.module else base)
            names.add(module)
            names.update(f"{module}.{alias.name}" for alias in node.names)
    return names


def test_no_engine_module_imports_the_view_or_pyglet():
    offenders = []
    for path in sorted(ENGINE.rglob("*.py")):
        if path.relative_to(ENGINE).parts[0] in ALLOWED:
            continue
        bad = sorted(n for n in _imports(path) if n.startswith(("penwalk.view", "pyglet")))
        if bad:
            offenders.append(f"{path.relative_to(ENGINE)}: {', '.join(bad)}")
    assert not offenders, offenders


BLOCK_PYGLET = """
import importlib.abc, sys
class NoPyglet(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "pyglet" or name.startswith("pyglet."):
            raise ImportError("pyglet is not installed here (test)")
sys.meta_path.insert(0, NoPyglet())
"""


def test_a_headless_replay_runs_where_pyglet_cannot_be_imported(tmp_path):
    from penwalk.simulate.intuos import simulate_walk

    walk = simulate_walk(path="straight", steps=4, seed=5)
    capture = tmp_path / "walk.hid"
    walk.write(capture)
    script = BLOCK_PYGLET + f"""
import pkgutil, importlib, penwalk
for m in pkgutil.walk_packages(penwalk.__path__, "penwalk."):
    if m.name.split(".")[1] not in {ALLOWED!r} and m.name != "penwalk.__main__":
        importlib.import_module(m.name)
from penwalk.cli.main import main
status = main(["replay", {str(capture)!r}, "-o", {str(tmp_path / "take")!r}, "--speed", "max", "--no-window"])
assert "pyglet" not in sys.modules
sys.exit(status)
"""
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "take.footprints.json").exists()
    assert "4 footprints" in run.stderr


def test_the_motion_model_imports_no_exporter_check_or_window():
    """Exporters, checks and full-frame takes import the motion model (penwalk.motion), never the reverse."""
    downstream = ("penwalk.export", "penwalk.take", "penwalk.fullframe", "penwalk.view", "penwalk.cli",
                  "penwalk.run")  # fmt: skip
    offenders = []
    for path in sorted((ENGINE / "motion").rglob("*.py")):
        bad = sorted(n for n in _imports(path) if n.startswith(downstream))
        if bad:
            offenders.append(f"{path.relative_to(ENGINE)}: {', '.join(bad)}")
    assert not offenders, offenders
    assert sorted(p.name for p in (ENGINE / "motion").glob("*.py")) == [
        "__init__.py", "animation.py", "gait.py", "ik.py", "keyfit.py", "keyframes.py", "legs.py"]  # fmt: skip


# The motion model's synthesis: what the Blender add-on never bundles (it reads the keys penwalk export made).
SYNTHESIS = ("penwalk.motion.keyframes", "penwalk.motion.keyfit", "penwalk.motion.gait", "penwalk.motion.ik")


def test_the_add_on_imports_the_readers_not_the_synthesis():
    """The add-on's modules (those in its zip) import the keys' reader (penwalk.motion.animation), not the synthesis."""
    from penwalk.blender_addon.bundle import ADDON_FILES

    offenders = []
    for name in ADDON_FILES:
        bad = sorted(n for n in _imports(ENGINE / "blender_addon" / name) if n.startswith(SYNTHESIS))
        if bad:
            offenders.append(f"blender_addon/{name}: {', '.join(bad)}")
    assert not offenders, offenders
    assert "penwalk.motion.animation" in _imports(ENGINE / "blender_addon" / "parse.py")


# (the modules of a stage, the stages after it that they must never import)
ONE_WAY = (
    ("formats", ("penwalk.run", "penwalk.sources", "penwalk.take", "penwalk.cli", "penwalk.export", "penwalk.view")),
    ("devices", ("penwalk.run", "penwalk.sources", "penwalk.take", "penwalk.cli", "penwalk.export", "penwalk.view")),
    ("sources", ("penwalk.run", "penwalk.cli", "penwalk.export", "penwalk.view", "penwalk.motion")),
    ("take/footprints.py", ("penwalk.export", "penwalk.motion", "penwalk.take.checks", "penwalk.run.record")),
    ("fullframe/calib.py", ("penwalk.simulate",)),
    ("take/heading.py", ("penwalk.take.footprints",)),  # angle folding comes from penwalk._math, below the data model
    ("_math.py", ("penwalk.",)),  # the lowest module: everyone imports it, it imports nothing of penwalk
    ("motion/animation.py", SYNTHESIS),  # the keys' model and reader: the add-on vendors it without the synthesis
)


def _stage_files(stage: str) -> list[Path]:
    where = ENGINE / stage
    return sorted(where.rglob("*.py")) if where.is_dir() else [where]


@pytest.mark.parametrize(("stage", "after"), ONE_WAY, ids=[stage for stage, _ in ONE_WAY])
def test_a_stage_never_imports_the_stages_after_it(stage, after):
    offenders = []
    for path in _stage_files(stage):
        bad = sorted(n for n in _imports(path) if n.startswith(after))
        if bad:
            offenders.append(f"{path.relative_to(ENGINE)}: {', '.join(bad)}")
    assert _stage_files(stage) and not offenders, offenders


def test_the_imports_are_read_from_lazy_imports_too():
    """What the pins read: a function's own ``import`` counts, as the one save_take had once did."""
    names = _imports(ENGINE / "run" / "record.py")
    assert "penwalk.take.checks.check_take" in names and "penwalk.fullframe.samples.save_samples" in names


# Where the Linux calls are missing (Windows, macOS): no eventfd, no fcntl ioctls, no
# python-evdev, no hidapi.  Removed before penwalk is imported, as BLOCK_PYGLET blocks pyglet.
NOT_LINUX = """
import importlib.abc, os, sys
for name in ("eventfd", "eventfd_read", "eventfd_write"):
    delattr(os, name)
class NotLinux(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("evdev", "hid", "hidraw", "fcntl"):
            raise ImportError(name + " is not available here (test)")
sys.meta_path.insert(0, NotLinux())
"""


def test_portable_every_module_but_the_linux_inputs_imports_without_the_linux_calls():
    script = NOT_LINUX + """
import pkgutil, importlib, penwalk
failed = []
for m in pkgutil.walk_packages(penwalk.__path__, "penwalk."):
    if m.name.split(".")[1] != "blender_addon" and m.name != "penwalk.__main__":
        try:
            importlib.import_module(m.name)
        except ImportError as exc:
            failed.append(f"{m.name}: {exc}")
print("\\n".join(failed))
"""
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    # Only the Linux input itself needs them, and only once used (python-evdev is imported when a node is opened).
    assert run.stdout.strip() == "", run.stdout


def test_portable_a_replay_an_export_and_a_browser_take_run_without_the_linux_calls(tmp_path):
    from penwalk.simulate.intuos import simulate_walk

    walk = simulate_walk(path="straight", steps=4, seed=5)
    capture = tmp_path / "walk.hid"
    walk.write(capture)
    take, glb = tmp_path / "take", tmp_path / "again.glb"
    script = NOT_LINUX + BLOCK_PYGLET + f"""
import asyncio
from penwalk.cli.main import main
from penwalk.sources.base import make_wake
wake = make_wake()
assert wake.kind == "pipe"  # a pipe, not an eventfd
wake.close()
assert main(["replay", {str(capture)!r}, "-o", {str(take)!r}, "--speed", "max", "--no-window"]) == 0
assert main(["export", {str(take) + ".footprints.json"!r}, "--gltf", {str(glb)!r}]) == 0

# The browser route: a page's touches through the web source and a take, on the portable wake.
sys.path.insert(0, {str(Path(__file__).parent)!r})
from webtouches import four_touch_take
session = asyncio.run(four_touch_take())
assert len(session.take.footprints) == 4, session.take.footprints
assert "pyglet" not in sys.modules and "fcntl" not in sys.modules
"""
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stderr
    assert "4 footprints" in run.stderr
    assert glb.stat().st_size > 0 and (tmp_path / "take.footprints.json").exists()
