"""The train command keeps XLA's executables in the user's cache (cli.xla_cache), so a second
run of the same programs (a resume, the tests after the README's first command) loads them
instead of compiling; a folder the user chose, or the cache turned off, is respected."""

import os
import shutil
import subprocess
import sys

from evojax_morph.cli import xla_cache


def test_the_folder_is_the_user_s_cache_unless_chosen_or_turned_off():
    home = os.path.expanduser("~")
    assert xla_cache.chosen_dir({}) == os.path.join(home, ".cache", "evojax_morph", "xla")
    assert xla_cache.chosen_dir({"XDG_CACHE_HOME": "/c"}) == os.path.join("/c", "evojax_morph", "xla")
    assert xla_cache.chosen_dir({"JAX_COMPILATION_CACHE_DIR": "/mine", "XDG_CACHE_HOME": "/c"}) == "/mine"
    for off in ("false", "0", "False", "off"):
        assert xla_cache.chosen_dir({"JAX_ENABLE_COMPILATION_CACHE": off}) is None
    env = {"JAX_ENABLE_COMPILATION_CACHE": "false"}
    assert xla_cache.enable(env) is None and "JAX_COMPILATION_CACHE_DIR" not in env


# a compile after enable(), JAX imported before it (a caller in the same process) or after it
_PROBE = """
import sys
if sys.argv[1] == "before":
    import jax
from evojax_morph.cli import xla_cache
print(xla_cache.enable())
import jax
jax.jit(lambda x: x * 3.0 + 1.0)(2.0).block_until_ready()
print(jax.config.jax_compilation_cache_dir, jax.config.jax_compilation_cache_max_size)
"""


def test_a_compile_lands_in_the_cache_whether_jax_was_imported_first_or_not(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_COMPILATION_CACHE")}
    env.update(XDG_CACHE_HOME=str(tmp_path), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
               JAX_PLATFORMS="cpu")
    folder = tmp_path / "evojax_morph" / "xla"
    for when in ("after", "before"):
        p = subprocess.run([sys.executable, "-c", _PROBE, when], env=env, capture_output=True, text=True,
                           timeout=300)
        assert p.returncode == 0, p.stderr
        chosen, config = p.stdout.split("\n")[:2]
        assert chosen == str(folder) and config == f"{folder} {xla_cache.MAX_BYTES}", (when, p.stdout)
        assert any(folder.iterdir()), f"{when}: nothing was written to {folder}"
        shutil.rmtree(folder)  # the second probe must write its own


# what the progress is told of a first call: tracing, compiling, or loading from the cache
_WATCH = """
import os, sys
os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"  # this small program is kept too
from evojax_morph.cli import xla_cache
xla_cache.enable()
import jax, jax.numpy as jnp
from evojax_morph.loop import xla_time
had = xla_time.cache_has_programs()
watch = xla_time.watch()
before = watch.totals()
jax.jit(lambda x: jnp.tanh(x @ x.T).sum())(jnp.ones((64, 64))).block_until_ready()
print(had, "|", watch.totals().since(before).words())
"""


def test_a_warm_cache_is_said_to_load_not_to_compile(tmp_path):
    """The first run compiles the program (and its cache was empty); the second loads it from the
    cache and says so, and says no compile (the progress said "compiling" either way)."""
    env = {**os.environ, "JAX_COMPILATION_CACHE_DIR": str(tmp_path / "xla"), "JAX_PLATFORMS": "cpu",
           "PYTHONPATH": os.path.dirname(os.path.dirname(os.path.abspath(__file__)))}
    said = [subprocess.run([sys.executable, "-c", _WATCH], env=env, capture_output=True, text=True, timeout=120)
            for _ in range(2)]
    (cold_had, cold), (warm_had, warm) = [tuple(p.stdout.strip().split(" | ")) for p in said]
    assert cold_had == "False" and cold.startswith("compiling ") and "loaded" not in cold, said[0]
    assert warm_had == "True" and "loaded from the XLA cache" in warm and "compiling" not in warm, said[1]


def test_an_entry_left_without_its_atime_is_repaired_so_later_writes_succeed(tmp_path):
    """A process killed between JAX writing an entry and its -atime file leaves an orphan;
    under a size cap JAX 0.10's every later write then fails. enable() repairs it first."""
    from jax._src.lru_cache import LRUCache

    (tmp_path / "old-cache").write_bytes(b"x" * 10)
    (tmp_path / "kept-cache").write_bytes(b"y")
    (tmp_path / "kept-atime").write_bytes((5).to_bytes(8, "little"))
    assert xla_cache.repair(str(tmp_path)) == 1
    assert (tmp_path / "old-atime").read_bytes() == bytes(8)
    assert (tmp_path / "kept-atime").read_bytes() == (5).to_bytes(8, "little")
    assert xla_cache.repair(str(tmp_path)) == 0
    LRUCache(str(tmp_path), max_size=1 << 20).put("new", b"z")
    assert (tmp_path / "new-cache").read_bytes() == b"z"
    assert xla_cache.repair(str(tmp_path / "absent")) == 0
