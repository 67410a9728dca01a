"""The reader's lifecycle and the ring's allocation in C: tests/native/reader_lifecycle.c, built here.

The plain build runs in every suite; the ThreadSanitizer build is an opt-in tier
(``pytest -m tsan``): TSan reports a data race or a double ``pthread_join`` and the
driver then exits non-zero (TSan's ``exitcode``, 66 by default).
"""

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DRIVER = ROOT / "tests" / "native" / "reader_lifecycle.c"
SOURCES = [DRIVER, ROOT / "ext" / "reader.c", ROOT / "ext" / "parse_intuos.c"]
RUN_TIMEOUT_S = 120  # a hang (a double join can block forever) fails instead of stalling the suite


def compiler():
    cc = os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc"
    argv = cc.split()
    if shutil.which(argv[0]) is None:
        pytest.skip(f"no C compiler ({argv[0]!r} not found)")
    return argv


def build(tmp_path, *flags):
    exe = tmp_path / "reader_lifecycle"
    cmd = [*compiler(), "-std=gnu11", "-g", "-Wall", "-Wextra", "-Werror", f"-I{ROOT / 'ext'}", *flags,
           *map(str, SOURCES), "-lpthread", "-o", str(exe)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, f"{' '.join(cmd)}\n{done.stderr}"
    return exe


def run(exe, *args, env=None):
    done = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=RUN_TIMEOUT_S,
                          env={**os.environ, **(env or {})})
    assert done.returncode == 0, f"{exe.name} {' '.join(args)} exited {done.returncode}\n{done.stderr}"
    return done.stdout


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    return build(tmp_path_factory.mktemp("plain"), "-O2")


def test_aligned_allocations_are_rounded_to_whole_cache_lines(plain):
    assert run(plain, "alloc") == "ok alloc\n"


def test_stop_from_many_threads_at_once_joins_once_and_every_caller_waits(plain):
    # Each round: 8 threads stop a running reader at the same moment, then a never-started
    # one, then stops race a start; a double pthread_join hangs or crashes here.
    assert run(plain, "stop-race", "300", "8") == "ok stop-race rounds=300 threads=8\n"


@pytest.fixture
def opted_in_tsan(request):
    if "tsan" not in (request.config.getoption("-m") or ""):
        pytest.skip("opt-in ThreadSanitizer tier: run with pytest -m tsan")


@pytest.mark.tsan
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the reader is Linux-only")
def test_thread_sanitizer_finds_no_race_in_the_reader_lifecycle(opted_in_tsan, tmp_path):
    exe = build(tmp_path, "-O1", "-fsanitize=thread")
    env = {"TSAN_OPTIONS": "halt_on_error=1 second_deadlock_stack=1"}
    assert run(exe, "alloc", env=env) == "ok alloc\n"
    assert run(exe, "stop-race", "100", "8", env=env) == "ok stop-race rounds=100 threads=8\n"
