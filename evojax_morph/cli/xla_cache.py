"""JAX's persistent compilation cache for the train command.

Most of a small run's time is XLA compiling (the smoke preset: about two of its three to four
minutes on 2 CPU cores), and every later run of the same programs (a ``--resume`` after
Ctrl-C, the same preset again, a test suite after the README's first command) compiles them
again unless the executables are kept on disk. JAX keeps them where
``JAX_COMPILATION_CACHE_DIR`` points; the train command points it at a folder of the user's
cache unless it is set already. ``JAX_ENABLE_COMPILATION_CACHE=false`` turns the cache off,
as for any JAX program. A cached executable is the one XLA compiled, so a run reads the same
numbers either way.

Imports nothing heavy: it must be set before JAX is imported (JAX reads the variables then).
"""

from __future__ import annotations

import os
import sys
from typing import Mapping, Optional

# JAX drops the least recently used entries beyond this (measured on CPU: the smoke preset's
# programs take 5 MB, everything the test suite compiles 23 MB)
MAX_BYTES = 4 << 30
# what JAX's own reading of a boolean variable takes as false (jax._src.config.bool_env)
_FALSE = ("n", "no", "f", "false", "off", "0")


def default_dir(environ: Mapping[str, str] = os.environ) -> str:
    """``$XDG_CACHE_HOME/evojax_morph/xla``, ``~/.cache/evojax_morph/xla`` without it."""
    base = environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "evojax_morph", "xla")


def chosen_dir(environ: Mapping[str, str] = os.environ) -> Optional[str]:
    """The folder the cache will use: the user's ``JAX_COMPILATION_CACHE_DIR`` if set, else
    :func:`default_dir`; None when ``JAX_ENABLE_COMPILATION_CACHE`` turns it off."""
    if environ.get("JAX_ENABLE_COMPILATION_CACHE", "").strip().lower() in _FALSE:
        return None
    return environ.get("JAX_COMPILATION_CACHE_DIR") or default_dir(environ)


def repair(path: str) -> int:
    """Give every entry of the cache folder ``path`` that lacks its ``-atime`` file one (time 0:
    the least recently used). JAX's size-capped cache writes an entry and then its atime as two
    files, so a process killed between them (Ctrl-C, a timeout) leaves an orphan, after which
    every later write fails with FileNotFoundError until one is added (jax-ml/jax#39880, fixed
    after jax 0.10.2 by treating a missing atime as 0, as here). -> how many were repaired."""
    try:
        names = set(os.listdir(path))
    except OSError:
        return 0
    orphans = [n[: -len("-cache")] for n in names if n.endswith("-cache") and n[: -len("-cache")] + "-atime" not in names]
    for key in orphans:
        try:
            with open(os.path.join(path, key + "-atime"), "xb") as f:
                f.write((0).to_bytes(8, "little"))
        except OSError:  # another process wrote it (or the entry) meanwhile
            pass
    return len(orphans)


def enable(environ=os.environ) -> Optional[str]:
    """Point JAX's persistent cache at :func:`chosen_dir` (the variables, and JAX's config if
    JAX is imported already: a caller in the same process). Must run before the first
    compile, which fixes the cache for the process. -> the folder, or None (off)."""
    path = chosen_dir(environ)
    if path is None:
        return None
    environ.setdefault("JAX_COMPILATION_CACHE_DIR", path)
    environ.setdefault("JAX_COMPILATION_CACHE_MAX_SIZE", str(MAX_BYTES))
    repair(environ["JAX_COMPILATION_CACHE_DIR"])
    jax = sys.modules.get("jax")
    if jax is not None and jax.config.jax_compilation_cache_dir is None:
        jax.config.update("jax_compilation_cache_dir", path)
        if jax.config.jax_compilation_cache_max_size == -1:
            jax.config.update("jax_compilation_cache_max_size", MAX_BYTES)
    return path
