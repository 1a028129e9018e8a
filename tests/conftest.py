"""Test-wide settings: headless rendering, a persistent XLA compilation cache so the
many subprocess runs of the same smoke programs (train, resume, render, notebook) compile
once per machine instead of once per process, and the order the test files are handed out
in: the suite runs on two pytest-xdist workers, one file per worker at a time
(``-n 2 --dist loadfile`` in pyproject.toml), and the files that run whole training jobs go
first, so that neither worker is left with a long one at the end."""

import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(ROOT, ".jax_cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")


# the files whose tests train real runs (seconds on the 2-core CI machine, roughly), longest first
SLOW_FILES = ("test_train.py", "test_survivors.py", "test_notebook.py", "test_env.py", "test_brax_env.py", "test_tasks.py")


def pytest_collection_modifyitems(items):
    def rank(item):
        name = os.path.basename(str(item.fspath))
        return SLOW_FILES.index(name) if name in SLOW_FILES else len(SLOW_FILES)

    items.sort(key=rank)  # stable: each file's tests keep their order
