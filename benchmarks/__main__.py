"""The named benchmarks, one entry point, run from the repository root (benchmarks/README.md says more):

    python -m benchmarks NAME [--size tiny|paper|large] [--max-wall S] [--out DIR] [-- SCRIPT OPTIONS]
    python -m benchmarks list

NAME runs the commands of its size (BENCHMARKS), each ``python benchmarks/X.py`` in a process of its own,
into a run folder, then appends one row to benchmarks/results/NAME.csv: when, where and how it ran, then
its figures: the flat ``figures`` dict of its first script's --json, copied as the script names them
(learn: of its curves, ``learn_figures``). ``--max-wall S`` is the run's budget: a script that stops
itself is given S less a margin; one still running at S is stopped (its row says ``timeout``). Exit 0:
done; 3: stopped by the budget; 1: a script failed; 2: bad input. This module imports no script
(tests/test_layers.py holds it) and no JAX: rows are written with the standard library.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import datetime
import fcntl
import glob
import importlib.metadata
import json
import os
import re
import shlex
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT, RESULTS = os.path.dirname(HERE), os.path.join(HERE, "results")
WALL = {"tiny": 900.0, "paper": 540.0, "large": 540.0}  # s: tiny a CPU test, the others one GPU call
VERSIONS = ("jax", "mujoco", "flax")

# -- the benchmarks: their --help line and, per size, the commands they run (a script of benchmarks/
# and its flags; {run}: the run folder, {wall}: the budget less a margin; the first command of all but
# learn also gets --json {run}/NAME.json, whose "figures" the row copies).

LEARN = ("parity.py ours --task {task} {flags} --save-every 0 --out {{run}}/{task} --max-wall {{wall}}",
         "parity.py compare --task {task} --dir {{run}}/{task}")
LEARN_SIZES = {"tiny": ("walk", "--steps 300 --seeds 0 1 --warmup-steps 50 --eval-every 100 "
                                "--eval-episodes 2 --episode-length 50 --buffer-size 1000"),
               "paper": ("walk", "--steps 200000 --seeds 0 1 2"),
               "large": ("walk-ant-v4", "--recipe parallel --steps 20000000 --seeds 0 1 2 3 4 5 6 7")}
BENCHMARKS = {
    "physics": ("MJX physics steps/s: padded mixed bodies against the plain Ant, the env step (physics.py)", {
        "tiny": ["physics.py --pop 2 --envs 2 --steps 5 --repeats 2"],
        "paper": ["physics.py --plain-only --template fit --pop 256 --envs 32 --steps 20"],
        "large": ["physics.py --plain-ant --pop 256 --envs 4 32 --steps 20"]}),
    "train": ("training agent-steps/s against P, against rejax and the paper's loop (train_throughput.py)", {
        "tiny": ["train_throughput.py --pop 2 --envs 1 --steps 5 --reference-steps 0"],
        "paper": ["train_throughput.py --pop 1 10 64 256 --envs 1 --steps 200 --buffer 50000 "
                  "--reference-steps 1000 --rejax --rejax-steps 2000 --plot {run}/scaling.png"],
        "large": ["train_throughput.py --pop 1 64 256 --envs 1 16 --steps 200 --buffer 50000 --fast "
                  "--reference-steps 0 --plot {run}/scaling.png"]}),
    "learn": ("the Ant's learning curves, seeds at once, against the task's anchors (parity.py)",
              {size: [c.format(task=t, flags=f) for c in LEARN] for size, (t, f) in LEARN_SIZES.items()}),
    "e2e": ("a preset's generations, the full schedule extrapolated, vs the paper's loop (end_to_end.py)", {
        "tiny": ["end_to_end.py --preset smoke --generations 1 --reference-steps 0 --max-wall {wall}"],
        "paper": ["end_to_end.py --preset paper --reference-steps 1000 --max-wall {wall}"],
        "large": ["end_to_end.py --preset large --reference-steps 0 --max-wall {wall}"]}),
    "fidelity": ("MJX's padded batch against each genome alone in MuJoCo C: torso gaps in mm (fidelity.py)", {
        "tiny": ["fidelity.py --physics default --genomes ant five-legs --seconds 0.5"],
        "paper": ["fidelity.py"],
        "large": ["fidelity.py --physics default --genomes ant capsule-ball sphere-hinge ball-only five-legs "
                  "six-legs --random 10 --random-seed 1 --sequences 8 --mjx-own"]}),
}


def commands(name: str, size: str) -> list[str]:
    """The commands NAME runs at SIZE, the --json of its first script's included."""
    first, *rest = BENCHMARKS[name][1][size]
    return [first + ("" if name == "learn" else f" --json {{run}}/{name}.json"), *rest]


def listing() -> str:
    """What ``list`` prints: per benchmark its line, then per size the commands it runs."""
    out = []
    for name, (line, sizes) in BENCHMARKS.items():
        out += [f"{name}: {line}"] + [f"  {s:<5}  benchmarks/{c}" for s in sizes for c in commands(name, s)]
    return "\n".join(out) + "\n"


def learn_anchors(run: str, size: str) -> str:
    """Before learn's commands: the task's committed peer curves (every side but ours; under walk-ant-v4
    also CleanRL's published points, anchors/) beside the new ones, for compare -> the task."""
    task = "walk-ant-v4" if size == "large" else "walk"
    os.makedirs(os.path.join(run, task), exist_ok=True)
    extra = glob.glob(os.path.join(HERE, "anchors", "*_ant_seed*.csv")) if task == "walk-ant-v4" else []
    for p in glob.glob(os.path.join(HERE, "parity", task, "*_ant_seed*.csv")) + extra:
        if not os.path.basename(p).startswith("ours"):
            shutil.copy(p, os.path.join(run, task))
    return task


def figures(run: str, name: str, task: str) -> dict:
    """The row's figures: the ``figures`` of the first script's --json; learn's (it writes none): the
    last evaluation each seed of our side reached, and compare's verdict per anchor."""
    if not task:
        with open(os.path.join(run, f"{name}.json"), encoding="utf-8") as f:
            return json.load(f)["figures"]
    paths = sorted(glob.glob(os.path.join(run, task, "ours*_ant_seed*.csv")))
    last = [read(p)[-1] for p in paths]
    returns = [float(x["eval_return"]) for x in last]
    out = {"task": task, "side": os.path.basename(paths[0]).split("_ant_")[0], "seeds": len(paths),
           "env_steps": min(int(x["step"]) for x in last), "return_mean": round(statistics.mean(returns), 1),
           "return_min": round(min(returns), 1), "return_max": round(max(returns), 1),
           "train_wall_s": round(max(float(x["wall_s"]) for x in last), 1)}
    with contextlib.suppress(OSError), open(os.path.join(run, "compare.txt"), encoding="utf-8") as f:
        out |= {f"vs_{m[1]}": m[2] for m in re.finditer(r"^ours\S* vs (\S+?): (.+?) \(", f.read(), re.M)}
    return out


# -- a row: provenance, then figures; written whole under a lock ---------------------------------------


def version(package: str) -> str:
    try:
        return importlib.metadata.version(package)  # the installed distribution's, without importing it
    except importlib.metadata.PackageNotFoundError:
        return "-"


def commit() -> str:
    """HEAD's short hash, ``+dirty`` when tracked files outside benchmarks/results/ differ from it;
    ``$BENCH_COMMIT`` where there is no git (a copy of the tree on a lent machine), else '-'."""
    def git(*args):
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=30)

    with contextlib.suppress(OSError, subprocess.TimeoutExpired):
        if (head := git("rev-parse", "--short=12", "HEAD")).returncode == 0:
            dirty = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":!benchmarks/results")
            return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    return os.environ.get("BENCH_COMMIT", "-")


def device() -> str:
    """The GPU's name (``NAME x N`` for several), else the CPU's model and the cores this process may use."""
    names, model = [], "CPU"
    with contextlib.suppress(OSError, subprocess.TimeoutExpired):
        out = subprocess.run(["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"], capture_output=True,
                             text=True, timeout=30)
        names = [x.strip() for x in out.stdout.splitlines() if x.strip()] if out.returncode == 0 else []
    if names:
        return names[0] + (f" x {len(names)}" if len(names) > 1 else "")
    with contextlib.suppress(OSError), open("/proc/cpuinfo", encoding="utf-8") as f:
        model = next((x.split(":", 1)[1].strip() for x in f if x.startswith("model name")), model)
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
    """Add ``row`` to the CSV at ``path`` (made with its folder if missing) -> the file's row count. Its
    columns: the file's, then the row's new ones. The file is rewritten whole to a temporary file renamed
    over it, under a lock on the folder: a reader, a killed run or a second run at once never leaves half
    a file or loses a row."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    lock = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX)
        rows = read(path) + [{k: "" if v is None else v for k, v in row.items()}]
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=os.path.basename(path) + ".", suffix=".tmp")
        try:
            os.chmod(tmp, 0o644)  # mkstemp makes it private; a results file is for anyone to read
            with os.fdopen(fd, "w", newline="", encoding="utf-8") as f:
                w = csv.DictWriter(f, list(dict.fromkeys(k for x in rows for k in x)), restval="")
                w.writeheader()
                w.writerows(rows)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
        return len(rows)
    finally:
        os.close(lock)  # releases the lock


# -- running one benchmark -----------------------------------------------------------------------------


def run_script(argv: list[str], log_path: str, timeout: float) -> int | None:
    """``python benchmarks/ARGV[0] ARGV[1:]``, its output to the terminal and ``log_path`` -> its exit
    code, or None when it was still running at ``timeout`` s (then stopped, with what it started)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    path = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    if ROOT not in map(os.path.abspath, path):  # this checkout's package, behind the GPU's .site
        env["PYTHONPATH"] = os.pathsep.join([*path, ROOT])
    base = env.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    env.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(base, "evojax_morph", "xla"))  # train's cache
    with open(log_path, "a", encoding="utf-8") as log:
        log.write(f"$ python benchmarks/{shlex.join(argv)}\n")
        log.flush()
        p = subprocess.Popen([sys.executable, os.path.join(HERE, argv[0]), *argv[1:]], cwd=ROOT, env=env,
                             text=True, errors="replace", stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             start_new_session=True)

        def copy():
            for line in p.stdout:
                sys.stdout.write(line)
                log.write(line)

        tee = threading.Thread(target=copy, daemon=True)
        tee.start()
        try:
            rc = p.wait(timeout=max(timeout, 1.0))
        except subprocess.TimeoutExpired:
            rc = None
            os.killpg(p.pid, signal.SIGTERM)  # its own session: the script and what it started
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        tee.join(timeout=10)
    return rc


def run_benchmark(a: argparse.Namespace, extra: list[str]) -> int:
    budget, stamp = a.max_wall or WALL[a.size], time.strftime("%Y%m%d-%H%M%S")
    run = os.path.abspath(a.out or os.path.join(ROOT, "runs", "bench", f"{a.name}-{a.size}-{stamp}"))
    os.makedirs(run, exist_ok=True)
    options = " ".join(([f"--max-wall {budget:g}"] if budget != WALL[a.size] else [])
                       + ([f"-- {shlex.join(extra)}"] if extra else []))
    row, t0, status = provenance(a.size, options), time.monotonic(), "ok"  # the date: the start
    task = learn_anchors(run, a.size) if a.name == "learn" else ""
    margin = max(30.0, 0.1 * budget)  # the scripts' start (imports) and end (tables, files) around their stop
    for i, command in enumerate(commands(a.name, a.size)):
        left = budget - (time.monotonic() - t0)
        wall = f"{max(left - margin, 1.0):.0f}"
        argv = [x.replace("{run}", run).replace("{wall}", wall) for x in shlex.split(command)]
        argv += extra if i == 0 else []
        rc = run_script(argv, os.path.join(run, "compare.txt" if "compare" in argv[:2] else "log.txt"), left)
        if rc != 0:
            status = "timeout" if rc is None else "stopped" if rc == 3 else f"failed (exit {rc})"
            if rc != 3:
                break
    try:
        found = figures(run, a.name, task)
    except (OSError, ValueError, KeyError, IndexError) as e:
        found = {}  # a run stopped before it wrote its files: the row keeps its status
        print(f"no figures: {type(e).__name__}: {e}", file=sys.stderr)
    wall_s = time.monotonic() - t0
    n = append(path := os.path.join(a.results, f"{a.name}.csv"),
               {**row, "status": status, "wall_s": round(wall_s, 1), **found})
    print(f"\n{a.name} ({a.size}): {status} in {wall_s:.0f} s; row {n} of {path}; run folder {run}")
    print("  " + ", ".join(f"{k} {v}" for k, v in found.items()))
    return 0 if status == "ok" else 3 if status in ("stopped", "timeout") else 1


# -- the command line ---------------------------------------------------------------------------------


def fail(message: str, code: int = 2) -> int:
    print(f"error: {message}", file=sys.stderr)
    return code


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as the project's commands do
        sys.exit(fail(f"{message} (python -m benchmarks --help)"))


def parser() -> Parser:
    names = "".join(f"  {n:<9} {line}\n" for n, (line, _) in BENCHMARKS.items())
    p = Parser(prog="python -m benchmarks", formatter_class=argparse.RawDescriptionHelpFormatter,
               usage="python -m benchmarks NAME [--size tiny|paper|large] [--max-wall S] [-- OPTIONS]",
               description=f"benchmarks:\n{names}  list      each benchmark's commands, per size",
               epilog="Each run appends a row to benchmarks/results/NAME.csv (benchmarks/README.md).")
    p.add_argument("name", metavar="NAME", help="a benchmark above")
    p.add_argument("--size", choices=WALL, default="tiny", help="tiny (CPU, minutes; default), paper, large")
    p.add_argument("--max-wall", type=float, metavar="S", help="the run's budget in s (900 tiny, else 540)")
    p.add_argument("--out", metavar="DIR", help="the run folder (default runs/bench/NAME-SIZE-DATE)")
    p.add_argument("--results", metavar="DIR", default=RESULTS, help="where NAME.csv is (benchmarks/results)")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ours, extra = (argv[:argv.index("--")], argv[argv.index("--") + 1:]) if "--" in argv else (argv, [])
    if ours[:1] == ["list"]:
        Parser(prog="python -m benchmarks list", description="each benchmark's commands").parse_args(ours[1:])
        print(listing(), end="")
        return 0
    a = parser().parse_args(ours)
    if a.name not in BENCHMARKS:
        return fail(f"no benchmark {a.name!r}; the names: {', '.join(BENCHMARKS)}, list")
    if a.max_wall is not None and a.max_wall <= 0:
        return fail(f"--max-wall {a.max_wall:g}: give seconds > 0")
    return run_benchmark(a, extra)


if __name__ == "__main__":
    sys.exit(main())
