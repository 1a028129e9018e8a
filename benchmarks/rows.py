"""Benchmark results as data: one CSV per benchmark, one row per run.

A row says when and on what a run ran (``date``, ``commit``, ``device``, the ``jax``,
``mujoco`` and ``flax`` versions), how (``size``, ``options``: what differs from the size's
defaults, ``status``, ``wall_s``), then the benchmark's own figures. ``append`` adds a row to
``benchmarks/results/NAME.csv`` (or any path); a figure column first seen in a later row is
added to the header, the earlier rows leaving it blank.

The file is rewritten whole to a temporary file in the same folder, then renamed over the old
one, under a lock on the folder: a reader, a killed run or a second run at the same moment
never leaves half a file or loses a row.

Standard library only: ``python -m benchmarks`` writes its rows with it before and without
importing JAX, and a script may import it (``from rows import append``) as it imports
``common``; ``check_or_rewrite`` is the check and rewrite of a file of generated blocks, so
that results_doc.py and readme_figures.py run without JAX too.
"""

from __future__ import annotations

import csv
import datetime
import fcntl
import importlib.metadata
import os
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "benchmarks", "results")
PROVENANCE = ("date", "commit", "device", "jax", "mujoco", "flax", "size", "options", "status", "wall_s")
VERSIONS = ("jax", "mujoco", "flax")


def version(package: str) -> str:
    """The installed distribution's version ('-' where it is missing), read without importing it."""
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "-"


def commit(root: str = ROOT) -> str:
    """HEAD's short hash, ``+dirty`` when tracked files outside benchmarks/results/ differ from
    it; ``$BENCH_COMMIT`` where there is no git (a copy of the tree on a lent machine), else '-'."""
    def git(*args):
        return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=30)

    try:
        head = git("rev-parse", "--short=12", "HEAD")
        if head.returncode == 0:
            dirty = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":!benchmarks/results")
            return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.TimeoutExpired):
        pass
    return os.environ.get("BENCH_COMMIT", "-")


def device() -> str:
    """The GPU's name (``NAME x N`` for several), else the CPU's model and the cores this process
    may use: what the numbers were measured on, without importing JAX."""
    try:
        out = subprocess.run(["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"], capture_output=True,
                             text=True, timeout=30)
        names = [line.strip() for line in out.stdout.splitlines() if line.strip()] if out.returncode == 0 else []
    except (OSError, subprocess.TimeoutExpired):
        names = []
    if names:
        return names[0] + (f" x {len(names)}" if len(names) > 1 else "")
    model = "CPU"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            model = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), model)
    except OSError:
        pass
    return f"{model} ({len(os.sched_getaffinity(0))} cores)"


def provenance(size: str, options: str) -> dict:
    """The row's first columns but ``status`` and ``wall_s``, which the run fills in."""
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return {"date": now, "commit": commit(), "device": device(), **{p: version(p) for p in VERSIONS},
            "size": size, "options": options}


def read(path: str) -> list[dict]:
    """The rows of a results CSV (no file: none), each a dict of strings."""
    if not os.path.exists(path):
        return []
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def append(path: str, row: dict) -> int:
    """Add ``row`` to the CSV at ``path`` (made with its folder if missing) -> the file's row count.
    Columns: the file's, then the row's new ones in its order."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    lock = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX)  # two runs appending at once: one after the other
        rows = read(path)
        columns = list(rows[0]) if rows else []
        columns += [k for k in row if k not in columns]
        rows.append({k: "" if v is None else v for k, v in row.items()})
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=os.path.basename(path) + ".", suffix=".tmp")
        try:
            os.chmod(tmp, 0o644)  # mkstemp makes it private; a results file is for anyone to read
            with os.fdopen(fd, "w", newline="", encoding="utf-8") as f:
                w = csv.DictWriter(f, columns, restval="")
                w.writeheader()
                w.writerows(rows)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
        return len(rows)
    finally:
        os.close(lock)  # releases the lock


# -- a file of generated blocks ---------------------------------------------------------------


def check_or_rewrite(path: str, text: str, check: bool, stale_names: list[str], rewrite, script: str):
    """A file of generated blocks (RESULTS.md by results_doc.py, the README by readme_figures.py): with
    ``check``, name each stale block and -> (1 if any else 0, False); else write
    ``rewrite(text)`` where it differs -> (0, whether it did)."""
    if check:
        for name in stale_names:
            print(f"{path}: {name} differs from its data (python benchmarks/{script} rewrites it)")
        return (1 if stale_names else 0), False
    new = rewrite(text)
    if new != text:
        with open(path, "w", encoding="utf-8") as f:
            f.write(new)
    return 0, new != text
