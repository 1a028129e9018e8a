"""The named benchmarks, one entry point, run from the repository root (benchmarks/README.md says more):

    python -m benchmarks NAME [--size tiny|paper|large] [--max-wall S] [--out DIR] [-- SCRIPT OPTIONS]
    python -m benchmarks list [--readme]
    python -m benchmarks add NAME JSON --date YYYY-MM-DD [--size S] [--commit C] [--note TEXT]
    python -m benchmarks add learn FOLDER --task TASK --device D --date YYYY-MM-DD [--commit C]

NAME runs the commands of its size (BENCHMARKS), each ``python benchmarks/X.py`` in a process of its own,
into a run folder, then appends one row to benchmarks/results/NAME.csv: when, where and how it ran, then
the figures read from the files the scripts wrote (NAME_figures). ``--max-wall S`` is the run's budget: a
script that stops itself is given S less a margin; one still running at S is stopped (its row says
``timeout``). Exit 0: done; 3: stopped by the budget; 1: a script failed; 2: bad input. ``add`` appends
the row of a script's --json (learn: of a folder of its curves) that ran outside the suite. This module
imports no script (tests/test_layers.py holds it) and no JAX: rows are written with the standard library.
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
ROOT, RESULTS, README = os.path.dirname(HERE), os.path.join(HERE, "results"), os.path.join(HERE, "README.md")
WALL = {"tiny": 900.0, "paper": 540.0, "large": 540.0}  # s: tiny a CPU test, the others one GPU call
VERSIONS = ("jax", "mujoco", "flax")

# -- the figures of a run, read from the files its scripts wrote into the run folder ------------------


def load(run: str, name: str) -> dict:
    with open(os.path.join(run, name), encoding="utf-8") as f:
        return json.load(f)


def r(x, digits: int = 1):
    """``x`` rounded for the row (None, a figure the run did not make, stays None)."""
    return None if x is None else round(float(x), digits)


def physics_figures(run: str) -> dict:
    """The largest batch: bare physics of the padded mixed population against the plain Ant (one side
    alone under --only, a call's baseline), then the env step, mixed population against the Ant."""
    d, out = load(run, "physics.json"), {}
    if plain := {x["population"]: x for x in d["plain_rows"][-2:]}:
        x = next(iter(plain.values()))
        out.update(P=x["P"], E=x["E"], batch=x["P"] * x["E"])
        for side, key in (("mixed-padded", "padded_phys_s"), ("plain-ant", "plain_phys_s")):
            out[key] = r(plain[side]["physics_steps_per_s"], 0) if side in plain else None
        out["padded_over_plain"] = r(d["plain_ratios"][-1]["ratio"], 3) if d["plain_ratios"] else None
    if env := {x["population"]: x for x in d["rows"][-2:]}:
        m = env.get("mixed") or next(iter(env.values()))
        out.update(P=m["P"], E=m["E"], batch=m["P"] * m["E"], env_mixed_phys_s=r(m["physics_steps_per_s"], 0),
                   env_ant_phys_s=r(env.get("ant", {}).get("physics_steps_per_s"), 0),
                   mixed_over_ant=r(d["ratios"][-1]["throughput_ratio"], 3) if d["ratios"] else None,
                   scan_compile_s=r(m["compile_scan_s"]))
    return out


def train_figures(run: str) -> dict:
    """Ours (faithful) at the largest P of the first E, with rejax at that P where it ran."""
    d = load(run, "train.json")
    if not (ours := [x for x in d["rows"] if x["recipe"] == "faithful"]):
        return {}
    E = ours[0]["envs"]
    x = max((x for x in ours if x["envs"] == E), key=lambda x: x["pop"])
    peer = [p["agent_steps_s"] for p in d["rows"] if (p["recipe"], p["pop"]) == ("rejax", x["pop"])]
    rejax, ref, steps = (peer or [None])[0], d["meta"].get("reference_steps_s"), x["agent_steps_s"]
    return {"P": x["pop"], "E": E, "agent_steps_s": r(steps, 0),
            "agent_updates_s": r(x["agent_updates_s"], 0),
            "seq_step_ms": r(x["seq_step_ms"], 2), "compile_s": r(x["compile_s"]),
            "mib_body": r(x.get("mib_body")), "rejax_agent_steps_s": r(rejax, 0),
            "x_rejax": r(rejax and steps / rejax, 2), "reference_steps_s": r(ref),
            "x_reference": r(ref and steps / ref)}


def learn_figures(run: str) -> dict:
    """Our curves (the last evaluation each seed reached) and compare's verdict per anchor."""
    if not (paths := sorted(glob.glob(os.path.join(run, "*", "ours*_ant_seed*.csv")))):
        return {}
    last = [read(p)[-1] for p in paths]
    returns = [float(x["eval_return"]) for x in last]
    side = os.path.basename(paths[0]).split("_ant_")[0]
    out = {"task": os.path.basename(os.path.dirname(paths[0])), "side": side,
           "seeds": len(paths), "env_steps": min(int(x["step"]) for x in last),
           "return_mean": r(statistics.mean(returns)), "return_min": r(min(returns)),
           "return_max": r(max(returns)), "train_wall_s": r(max(float(x["wall_s"]) for x in last))}
    if os.path.exists(compare := os.path.join(run, "compare.txt")):
        with open(compare, encoding="utf-8") as f:
            out |= {f"vs_{m[1]}": m[2] for m in re.finditer(r"^ours\S* vs (\S+?): (.+?) \(", f.read(), re.M)}
    return out


def e2e_figures(run: str) -> dict:
    """The first preset: what ran, its wall and throughput, and its full schedule extrapolated."""
    if not (rows := load(run, "e2e.json")["rows"]):
        return {}
    x = rows[0]
    total, ref, done = x["total_s"], x["reference_s"], sum(g["complete"] for g in x["generations"])
    full = x["full_ours_s_extrapolated"] if x["partial"] else total
    return {"preset": x["preset"], "generations": f"{done}/{x['preset_generations']}",
            "stopped": x["stopped"], "gen0_s": r(x["gen0_s"]), "compile_s_est": r(x["compile_s_est"]),
            "total_s": r(total),
            "env_steps_all": x["env_steps_all"], "agent_steps_s": r(total and x["env_steps_all"] / total),
            "full_h_extrapolated": r(full and full / 3600, 3), "x_reference": r(ref and ref / total, 2),
            "x_reference_full": r(x["full_reference_s"] and full and x["full_reference_s"] / full, 2)}


def fidelity_figures(run: str) -> dict:
    """The first preset, over its genomes and sequences: the torso gap at the last checked time."""
    d = load(run, "fidelity.json")
    if not (rs := [x for x in d["rows"] if x["preset"] == d["rows"][0]["preset"]] if d["rows"] else []):
        return {}
    t = max(rs[0]["comparisons"]["mjx-pad vs C"]["mm"], key=lambda k: float(k[:-1]))
    gap = {c: [x["comparisons"][c]["mm"][t] for x in rs if c in x["comparisons"]]
           for c in ("mjx-pad vs C", "C-pad vs C", "mjx-pad vs C-pad")}
    return {"preset": rs[0]["preset"], "genomes": len({x["genome"] for x in rs}),
            "sequences": len({x["seed"] for x in rs}), "at": t,
            "mjx_pad_vs_c_mm_median": r(statistics.median(gap["mjx-pad vs C"]), 3),
            "mjx_pad_vs_c_mm_max": r(max(gap["mjx-pad vs C"]), 3),
            "c_pad_vs_c_mm_max": r(max(gap["C-pad vs C"]), 3),
            "mjx_pad_vs_c_pad_mm_max": r(max(gap["mjx-pad vs C-pad"]), 3),
            "nonfinite_runs": sum(bool(x["nonfinite"]) for x in rs)}


# -- the benchmarks: their --help line and, per size, the commands they run (a script of benchmarks/
# and its flags; {run}: the run folder, {wall}: the budget less a margin; the first command of all but
# learn also gets --json {run}/NAME.json). NAME_figures reads the row's figures from the run folder.

LEARN = ("parity.py ours --task {task} {flags} --save-every 0 --out {{run}}/{task} --max-wall {{wall}}",
         "parity.py compare --task {task} --dir {{run}}/{task}")
LEARN_SIZES = {"tiny": ("walk", "--steps 300 --seeds 0 1 --warmup-steps 50 --eval-every 100 "
                                "--eval-episodes 2 --episode-length 50 --buffer-size 1000"),
               "paper": ("walk", "--steps 200000 --seeds 0 1 2"),
               "large": ("walk-ant-v4", "--recipe parallel --steps 20000000 --seeds 0 1 2 3 4 5 6 7")}
BENCHMARKS = {
    "physics": ("MJX physics steps/s: padded mixed bodies against the plain Ant, the env step (physics.py)", {
        "tiny": ["physics.py --pop 2 --envs 2 --steps 5 --repeats 2 --no-step-compile"],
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


def learn_anchors(run: str, size: str) -> None:
    """Before learn's commands: the task's committed peer curves (every side but ours; under walk-ant-v4
    also CleanRL's published points, anchors/) beside the new ones, for compare."""
    task = "walk-ant-v4" if size == "large" else "walk"
    os.makedirs(os.path.join(run, task), exist_ok=True)
    extra = glob.glob(os.path.join(HERE, "anchors", "*_ant_seed*.csv")) if task == "walk-ant-v4" else []
    for p in glob.glob(os.path.join(HERE, "parity", task, "*_ant_seed*.csv")) + extra:
        if not os.path.basename(p).startswith("ours"):
            shutil.copy(p, os.path.join(run, task))


def listing() -> str:
    """What ``list`` prints: per benchmark its line, then per size the commands it runs."""
    out = []
    for name, (line, sizes) in BENCHMARKS.items():
        out += [f"{name}: {line}"] + [f"  {s:<5}  benchmarks/{c}" for s in sizes for c in commands(name, s)]
    return "\n".join(out) + "\n"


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

    try:
        if (head := git("rev-parse", "--short=12", "HEAD")).returncode == 0:
            dirty = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":!benchmarks/results")
            return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.TimeoutExpired):
        pass
    return os.environ.get("BENCH_COMMIT", "-")


def device() -> str:
    """The GPU's name (``NAME x N`` for several), else the CPU's model and the cores this process may use."""
    try:
        out = subprocess.run(["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"], capture_output=True,
                             text=True, timeout=30)
        names = [x.strip() for x in out.stdout.splitlines() if x.strip()] if out.returncode == 0 else []
    except (OSError, subprocess.TimeoutExpired):
        names = []
    if names:
        return names[0] + (f" x {len(names)}" if len(names) > 1 else "")
    model = "CPU"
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
        sys.stdout.flush()
    return rc


def run_benchmark(a: argparse.Namespace, extra: list[str]) -> int:
    budget = a.max_wall or WALL[a.size]
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run = os.path.abspath(a.out or os.path.join(ROOT, "runs", "bench", f"{a.name}-{a.size}-{stamp}"))
    os.makedirs(run, exist_ok=True)
    options = " ".join(([f"--max-wall {budget:g}"] if budget != WALL[a.size] else [])
                       + ([f"-- {shlex.join(extra)}"] if extra else []))
    row, t0, status = provenance(a.size, options), time.monotonic(), "ok"  # the date: the start
    if a.name == "learn":
        learn_anchors(run, a.size)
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
    wall_s = time.monotonic() - t0
    try:
        figures = globals()[f"{a.name}_figures"](run)
    except (OSError, ValueError, KeyError, IndexError, TypeError, statistics.StatisticsError) as e:
        figures = {}  # a run stopped before it wrote its files: the row keeps its status
        print(f"no figures: {type(e).__name__}: {e}", file=sys.stderr)
    path = os.path.join(a.results, f"{a.name}.csv")
    n = append(path, {**row, "status": status, "wall_s": round(wall_s, 1), **figures})
    print(f"\n{a.name} ({a.size}): {status} in {wall_s:.0f} s; row {n} of {path}; run folder {run}")
    print("  " + ", ".join(f"{k} {v}" for k, v in figures.items()))
    return 0 if status == "ok" else 3 if status in ("stopped", "timeout") else 1


def add_row(a: argparse.Namespace) -> int:
    """One row from a file that a benchmark's script wrote outside the suite (a GPU call's --json, kept
    in gpu_results/; learn: a folder of parity.py ours' per-seed CSVs of one side, kept in parity/): the
    figures as a run reads them; the device, versions and the script's flags from its meta (less the
    paths of the machine it ran on), learn's task and device as given."""
    with tempfile.TemporaryDirectory() as run:
        if a.name == "learn":
            csvs = glob.glob(os.path.join(a.json, "ours*_ant_seed*.csv"))
            sides = {os.path.basename(p).split("_ant_")[0] for p in csvs}
            if len(sides) != 1 or not a.task:
                return fail(f"add learn {a.json}: give --task and a folder of one side's ours*_ant_seed*.csv "
                            f"(sides there: {', '.join(sorted(sides)) or 'none'})")
            os.symlink(os.path.abspath(a.json), os.path.join(run, a.task))
            meta, command = {"device": a.device}, "parity.py ours"
        else:
            try:
                shutil.copy(a.json, os.path.join(run, f"{a.name}.json"))
                meta = load(run, f"{a.name}.json")["meta"]
            except (OSError, ValueError, KeyError) as e:
                return fail(f"{a.json}: not a script's --json ({type(e).__name__}: {e})")
            argv, out = meta.get("argv", []), ("--json", "--plot")  # an output's path: the other machine's
            flags = [x for before, x in zip([None, *argv], argv) if x not in out and before not in out]
            command = f"{BENCHMARKS[a.name][1]['tiny'][0].split()[0]} {shlex.join(flags)}"
        figures = globals()[f"{a.name}_figures"](run)
    versions = dict(zip(*[iter(meta.get("versions", "").split())] * 2))  # "jax 0.11.2  mujoco 3.17.0 ..."
    note = f"; {a.note}" if a.note else ""
    row = {"date": a.date, "commit": a.commit, "device": meta.get("device", "-"),
           **{v: meta.get(v) or versions.get(v) or "-" for v in VERSIONS}, "size": a.size,
           "options": f"{command} (added from {os.path.relpath(a.json, ROOT)}{note})",
           "status": "stopped" if a.name == "e2e" and figures.get("stopped") else "ok", "wall_s": None,
           **figures}
    out = os.path.join(a.results, f"{a.name}.csv")
    n = append(out, row)
    print(f"row {n} of {out}: {row['device']}, " + ", ".join(f"{k} {v}" for k, v in figures.items()))
    return 0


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
               description=f"benchmarks:\n{names}  list      each benchmark's commands, per size\n"
                           "  add       a row from a script's --json written outside the suite",
               epilog="Each run appends a row to benchmarks/results/NAME.csv (benchmarks/README.md).")
    p.add_argument("name", metavar="NAME", help="a benchmark above")
    p.add_argument("--size", choices=WALL, default="tiny", help="tiny (CPU, minutes; default), paper, large")
    p.add_argument("--max-wall", type=float, metavar="S", help="the run's budget in s (900 tiny, else 540)")
    p.add_argument("--out", metavar="DIR", help="the run folder (default runs/bench/NAME-SIZE-DATE)")
    p.add_argument("--results", metavar="DIR", default=RESULTS, help="where NAME.csv is (benchmarks/results)")
    return p


def add_parser() -> Parser:
    p = Parser(prog="python -m benchmarks add", description="a row from a --json written outside the suite")
    p.add_argument("name", metavar="NAME", choices=BENCHMARKS, help=", ".join(BENCHMARKS))
    p.add_argument("json", metavar="JSON", help="the file the script wrote (--json); learn: its CSVs' folder")
    p.add_argument("--date", required=True, help="the day it ran, YYYY-MM-DD")
    p.add_argument("--size", default="-", help="the size whose flags it ran, where it did (default -)")
    p.add_argument("--commit", default="-", help="the commit it ran (default -: unknown)")
    p.add_argument("--note", help="what the flags do not say (an environment variable set, say)")
    p.add_argument("--task", help="learn: the task the curves were trained under")
    p.add_argument("--device", default="-", help="learn: the device they ran on (the CSVs do not say)")
    p.add_argument("--results", metavar="DIR", default=RESULTS)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ours, extra = (argv[:argv.index("--")], argv[argv.index("--") + 1:]) if "--" in argv else (argv, [])
    if ours[:1] == ["list"]:
        lp = Parser(prog="python -m benchmarks list", description="each benchmark's commands, per size")
        lp.add_argument("--readme", action="store_true", help="write them into benchmarks/README.md "
                        "(python benchmarks/results_doc.py: every generated block)")
        if lp.parse_args(ours[1:]).readme:  # its block there, with the other generated ones
            return subprocess.call([sys.executable, os.path.join(HERE, "results_doc.py")])
        print(listing(), end="")
        return 0
    if ours[:1] == ["add"]:
        a = add_parser().parse_args(ours[1:])
        if not re.fullmatch(r"\d{4}-\d\d-\d\d", a.date):
            return fail(f"--date {a.date}: give YYYY-MM-DD")
        return add_row(a)
    a = parser().parse_args(ours)
    if a.name not in BENCHMARKS:
        return fail(f"no benchmark {a.name!r}; the names: {', '.join(BENCHMARKS)}, list, add")
    if a.max_wall is not None and a.max_wall <= 0:
        return fail(f"--max-wall {a.max_wall:g}: give seconds > 0")
    return run_benchmark(a, extra)


if __name__ == "__main__":
    sys.exit(main())
