"""Test-wide settings: the OpenGL backend; one trained smoke run shared by the session; a
persistent XLA compilation cache, the train command's own (``cli.xla_cache``), so the many
subprocess runs of the same smoke programs (the shared run, resumes, interrupts, the
continue-mode run) compile once per machine instead of once per process, and not at all
after the README's first command (tracing them still takes every process a minute or so); and
the order the test files are handed out in: the suite runs on two pytest-xdist workers, one
file per worker at a time (``-n 2 --dist loadfile`` in pyproject.toml).

OpenGL: chosen before anything imports mujoco, the way the command line chooses it
(``view.gl.setup_gl``: ``MUJOCO_GL`` kept when set, else a headless backend whose library
loads), so the tests render wherever ``python -m evojax_morph.render`` does. A test that
renders asks for the ``gl`` fixture; where nothing can render, it is skipped with the
missing library and how to install it (``-rs`` in pyproject.toml prints the reason), and
the other tests run without OpenGL, as training does."""

import dataclasses
import fcntl
import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")

from evojax_morph.cli import xla_cache  # noqa: E402  (imports neither mujoco nor JAX)
from evojax_morph.view import gl as view_gl  # noqa: E402

# the train command's own cache folder: the README's first command (the smoke run) leaves
# its programs there, and the session's smoke run below is the same command
xla_cache.enable()

# Why nothing renders, once known: the xdist workers inherit it from the controller, whose
# choice may have replaced an unusable MUJOCO_GL with "disable" (so theirs cannot see why).
NO_GL_VAR = "EVOJAX_TESTS_NO_GL"


def choose_gl() -> tuple[str | None, str | None]:
    """(the backend view_gl.setup_gl chose, None), or (None, why none is usable). An unusable
    MUJOCO_GL becomes "disable", as train does (cli.gl_off_if_unusable): importing mujoco
    with it is PyOpenGL's traceback, and only the tests that render need OpenGL."""
    if os.environ.get(NO_GL_VAR):
        return None, os.environ[NO_GL_VAR]
    try:
        return view_gl.setup_gl(), None
    except view_gl.RenderError as e:
        if os.environ.get("MUJOCO_GL"):
            os.environ["MUJOCO_GL"] = "disable"
        os.environ[NO_GL_VAR] = " ".join(str(e).split())
        return None, os.environ[NO_GL_VAR]


GL_BACKEND, GL_MISSING = choose_gl()

# A library that loads is not yet a context that draws (libEGL without a driver): one tiny
# picture in a fresh interpreter (MuJoCo reads MUJOCO_GL once, when first imported).
GL_PROBE = ("import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody>"
            "</mujoco>'); r = mujoco.Renderer(m, 8, 8); r.render(); r.close()")
GL_INSTALL = "apt-get install libosmesa6 (MUJOCO_GL=osmesa), or libegl1 libgl1-mesa-dri (MUJOCO_GL=egl)"


@pytest.fixture(scope="session")
def gl() -> str:
    """The OpenGL backend the rendering tests draw with (its name); the test is skipped,
    naming the missing library and its install command, where nothing can render."""
    if GL_MISSING:
        pytest.skip(f"needs OpenGL to render: {GL_MISSING}")
    p = subprocess.run([sys.executable, "-c", GL_PROBE], capture_output=True, text=True, timeout=120)
    if p.returncode != 0:
        why = (p.stderr.strip().splitlines() or [f"exit {p.returncode}"])[-1]
        pytest.skip(f"needs OpenGL to render: MUJOCO_GL={GL_BACKEND} cannot draw here ({why}); {GL_INSTALL}")
    return GL_BACKEND


# ---------------------------------------------------------------------------------------
# One trained smoke run for the whole session


SMOKE_TIMEOUT = 1500  # s; a cold smoke run on 2 busy cores takes about 300-500


@dataclasses.dataclass(frozen=True)
class SmokeRun:
    """``python -m evojax_morph.train --preset smoke``, uninterrupted: its run directory, its
    output, and ``gen0``, a copy of the run directory taken when generation 0 was done (its
    checkpoint at generation 1, nothing of generation 1 written). Both are shared: read
    them, or copy them (``copy``) to run anything on them."""

    run_dir: str
    gen0: str
    stdout: str
    stderr: str

    def copy(self, which: str, dest) -> str:
        """A private copy of ``run_dir`` or ``gen0`` (which = "run" or "gen0") at ``dest``."""
        shutil.copytree(self.run_dir if which == "run" else self.gen0, dest)
        return os.fspath(dest)


def _shared_tmp(tmp_path_factory) -> pathlib.Path:
    """A folder every worker of this session sees: under pytest-xdist the parent of the
    workers' base temporary folders (xdist's documented pattern), else the base one."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def _checkpoint_generation(run_dir: pathlib.Path):
    try:  # written by an atomic rename: either the old file or the new one
        return json.loads((run_dir / "checkpoint.json").read_text())["generation"]
    except (OSError, ValueError, KeyError):
        return None


def _build_smoke(shared: pathlib.Path) -> None:
    """Run the smoke preset into ``shared/run``, copying it to ``shared/gen0`` the moment its
    checkpoint reaches generation 1 (generation 1 then trains for tens of seconds before it
    writes anything, far longer than the copy). ``shared/done`` or ``shared/failed`` last."""
    run_dir, gen0 = shared / "run", shared / "gen0"
    shared.mkdir(exist_ok=True)
    cmd = [sys.executable, "-m", "evojax_morph.train", "--preset", "smoke", "--run-dir", str(run_dir)]
    with open(shared / "stdout", "w") as out, open(shared / "stderr", "w") as err:
        proc = subprocess.Popen(cmd, cwd=ROOT, env={**os.environ, "PYTHONUNBUFFERED": "1"}, stdout=out, stderr=err)
        deadline = time.time() + SMOKE_TIMEOUT
        while proc.poll() is None and time.time() < deadline:
            if not gen0.exists() and _checkpoint_generation(run_dir) == 1:
                shutil.copytree(run_dir, gen0, ignore=shutil.ignore_patterns(".lock"))
            time.sleep(0.05)
        if proc.poll() is None:
            proc.kill()
        rc = proc.wait()
    why = None
    if rc != 0:
        why = f"exit {rc}" + (f" (killed after {SMOKE_TIMEOUT} s)" if rc == -9 else "")
    elif not gen0.exists() or _checkpoint_generation(gen0) != 1 or (gen0 / "gen_001").exists():
        why = "the copy of generation 0 was not taken before generation 1 was written"
    if why:
        tail = (shared / "stderr").read_text()[-3000:]
        (shared / "failed").write_text(f"the shared smoke run ({' '.join(cmd[1:])}) failed: {why}\n{tail}")
    else:
        (shared / "done").write_text("")


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory) -> SmokeRun:
    """The session's one smoke run (see SmokeRun): built by the first worker that asks, under
    a lock in the session's shared temporary folder, while any other worker asking waits on
    that lock; a failed build fails every test that asks, without a second try. A cold build
    is minutes of XLA compiling, which the persistent cache then spares every later run of
    the smoke programs (resumes, the continue-mode run)."""
    shared = _shared_tmp(tmp_path_factory) / "smoke"
    with open(f"{shared}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes, or the worker dies
        if not (shared / "done").exists() and not (shared / "failed").exists():
            shutil.rmtree(shared, ignore_errors=True)  # what a worker that died building left
            _build_smoke(shared)
    if (shared / "failed").exists():
        pytest.fail((shared / "failed").read_text(), pytrace=False)
    return SmokeRun(str(shared / "run"), str(shared / "gen0"), (shared / "stdout").read_text(),
                    (shared / "stderr").read_text())


# ---------------------------------------------------------------------------------------
# The order the files are handed out in

# pytest-xdist (--dist loadfile) hands the first two files of this order one to each
# worker, then the next file to whichever worker is nearly done with its own. Seconds are
# rough, cold, on 2 busy cores. test_train.py builds the shared smoke run first (~360 s),
# then resumes and interrupts copies of it (~300 s). Meanwhile the other worker compiles
# what needs no smoke run (test_env ~200 s, test_brax_env ~150, test_sharding ~120), so that by
# the time it reaches the files that wait for the smoke run (test_survivors, whose
# continue-mode run reuses its programs, ~140; test_notebook, which explores a copy of it,
# ~50) the run is there and neither worker idles on its lock. Then the toy learner's files
# (test_td3 ~270, test_td3_parallel ~230: dozens of small programs, each a few seconds to
# compile), before the files the order does not name, short ones mostly (test_tasks and
# test_template compile a few small programs), which fill in last, keeping the two workers'
# ends close.
ORDER = ("test_train.py", "test_env.py", "test_brax_env.py", "test_sharding.py", "test_survivors.py",
         "test_notebook.py", "test_td3.py", "test_td3_parallel.py", "test_tasks.py", "test_template.py")


def pytest_collection_modifyitems(items):
    def rank(item):
        name = os.path.basename(str(item.fspath))
        return ORDER.index(name) if name in ORDER else len(ORDER)

    items.sort(key=rank)  # stable: each file's tests keep their order
