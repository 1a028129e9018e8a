"""Test-wide settings: the OpenGL backend, a persistent XLA compilation cache so the many
subprocess runs of the same smoke programs (train, resume, render, notebook) compile once
per machine instead of once per process, and the order the test files are handed out in:
the suite runs on two pytest-xdist workers, one file per worker at a time (``-n 2 --dist
loadfile`` in pyproject.toml), and the files that run whole training jobs go first, so that
neither worker is left with a long one at the end.

OpenGL: chosen before anything imports mujoco, the way the command line chooses it
(``render.setup_gl``: ``MUJOCO_GL`` kept when set, else a headless backend whose library
loads), so the tests render wherever ``python -m evojax_morph.render`` does. A test that
renders asks for the ``gl`` fixture; where nothing can render, it is skipped with the
missing library and how to install it (``-rs`` in pyproject.toml prints the reason), and
the other tests run without OpenGL, as training does."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(ROOT, ".jax_cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")

from evojax_morph import render  # noqa: E402  (imports neither mujoco nor JAX)

# Why nothing renders, once known: the xdist workers inherit it from the controller, whose
# choice may have replaced an unusable MUJOCO_GL with "disable" (so theirs cannot see why).
NO_GL_VAR = "EVOJAX_TESTS_NO_GL"


def choose_gl() -> tuple[str | None, str | None]:
    """(the backend render.setup_gl chose, None), or (None, why none is usable). An unusable
    MUJOCO_GL becomes "disable", as train does (cli.gl_off_if_unusable): importing mujoco
    with it is PyOpenGL's traceback, and only the tests that render need OpenGL."""
    if os.environ.get(NO_GL_VAR):
        return None, os.environ[NO_GL_VAR]
    try:
        return render.setup_gl(), None
    except render.RenderError as e:
        if os.environ.get("MUJOCO_GL"):
            os.environ["MUJOCO_GL"] = "disable"
        os.environ[NO_GL_VAR] = " ".join(str(e).split())
        return None, os.environ[NO_GL_VAR]


GL_BACKEND, GL_MISSING = choose_gl()

# A library that loads is not yet a context that draws (libEGL without a driver): one tiny
# picture in a fresh interpreter (MuJoCo reads MUJOCO_GL once, when first imported).
GL_PROBE = ("import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody>"
            "</mujoco>'); r = mujoco.Renderer(m, 8, 8); r.render(); r.close()")
GL_INSTALL = "apt-get install libosmesa6 (MUJOCO_GL=osmesa), or libegl1 and a GPU driver (MUJOCO_GL=egl)"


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


# the files whose tests train real runs (seconds on the 2-core CI machine, roughly), longest first
SLOW_FILES = ("test_train.py", "test_survivors.py", "test_notebook.py", "test_env.py", "test_brax_env.py", "test_tasks.py")


def pytest_collection_modifyitems(items):
    def rank(item):
        name = os.path.basename(str(item.fspath))
        return SLOW_FILES.index(name) if name in SLOW_FILES else len(SLOW_FILES)

    items.sort(key=rank)  # stable: each file's tests keep their order
