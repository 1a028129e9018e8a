"""The named benchmarks, one entry point:

    python -m benchmarks NAME [--size tiny|paper|large] [--max-wall S] [--out DIR] [-- SCRIPT OPTIONS]
    python -m benchmarks list [--markdown | --readme]
    python -m benchmarks add NAME JSON --date YYYY-MM-DD [--size S] [--commit C] [--note TEXT]
    python -m benchmarks add learn FOLDER --task TASK --device D --date YYYY-MM-DD [--commit C]

Run it from the repository root: the package comes installed or from ``PYTHONPATH``, as for
the scripts. A name runs its script (learn: two) in a process of its own, ``python
benchmarks/X.py`` with the flags its size stands for (``BENCHMARKS`` below: ``tiny`` is a check
of a few minutes on 2 CPU cores, what the tests run; ``paper`` the standard measurement on one
GPU; ``large`` the largest), into a run folder (``--out``, default ``runs/bench/NAME-SIZE-DATE``:
the script's log and files), then appends one row to ``benchmarks/results/NAME.csv``
(``rows.py``): where and how it ran, then the figures read from the files the script wrote.
Options after ``--`` go to the (first) script as they are and are recorded in the row.

``--max-wall S`` is the run's budget (default: 900 s tiny, 540 s otherwise, one GPU call). A
script that can stop itself between chunks (end_to_end.py, parity.py ours) is given S less a
margin; one still running at S is stopped, and its row says ``timeout``. Exit 0: done; 3:
stopped by the budget; 1: a script failed; 2: bad input. ``add`` appends the row of a script's
``--json`` that ran outside the suite (a GPU call's, kept in gpu_results/). ``list`` says, for every script of
benchmarks/, which benchmark covers it (``--readme`` rewrites that table in benchmarks/README.md).

The scripts stay runnable on their own; this module only runs them, as a user would, and
imports none of them (tests/test_layers.py holds it).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import glob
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
from typing import Callable

from benchmarks import rows

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SIZES = ("tiny", "paper", "large")
WALL = {"tiny": 900.0, "paper": 540.0, "large": 540.0}  # s: tiny a CPU test, the others one GPU call


@dataclasses.dataclass(frozen=True)
class Benchmark:
    """One named benchmark: its --help line, per size the commands (a script of benchmarks/ and
    its flags; ``{run}``: the run folder, ``{wall}``: the budget less a margin), and ``figures``,
    which reads the row's figures from the run folder (keys in the CSV's order)."""

    line: str
    sizes: dict[str, list[str]]
    figures: Callable[[str], dict]
    prepare: Callable[[str, str], None] | None = None  # (run folder, size): before the first command


def _json(run: str, name: str) -> dict:
    with open(os.path.join(run, name), encoding="utf-8") as f:
        return json.load(f)


def _r(x, digits=1):
    return None if x is None else round(float(x), digits)


def physics_figures(run: str) -> dict:
    """The largest batch: bare physics of the padded mixed population against the plain Ant, then
    the full env step, mixed population against the Ant in the same template."""
    d = _json(run, "physics.json")
    out = {}
    plain = {r["population"]: r for r in d["plain_rows"][-2:]}
    if plain:  # both sides, or one alone (--only: a call's baseline)
        r = next(iter(plain.values()))
        out.update(P=r["P"], E=r["E"], batch=r["P"] * r["E"])
        for side, key in (("mixed-padded", "padded_phys_s"), ("plain-ant", "plain_phys_s")):
            out[key] = _r(plain[side]["physics_steps_per_s"], 0) if side in plain else None
        out["padded_over_plain"] = _r(d["plain_ratios"][-1]["ratio"], 3) if d["plain_ratios"] else None
    env = {r["population"]: r for r in d["rows"][-2:]}
    if env:
        m = env.get("mixed") or next(iter(env.values()))
        out.update(P=m["P"], E=m["E"], batch=m["P"] * m["E"], env_mixed_phys_s=_r(m["physics_steps_per_s"], 0),
                   env_ant_phys_s=_r(env.get("ant", {}).get("physics_steps_per_s"), 0),
                   mixed_over_ant=_r(d["ratios"][-1]["throughput_ratio"], 3) if d["ratios"] else None,
                   scan_compile_s=_r(m["compile_scan_s"]))
    return out


def train_figures(run: str) -> dict:
    """Ours (faithful) at the largest P of the first E, with the peers at that P where measured."""
    d = _json(run, "train.json")
    ours = [r for r in d["rows"] if r["recipe"] == "faithful"]
    if not ours:
        return {}
    E = ours[0]["envs"]
    r = max((r for r in ours if r["envs"] == E), key=lambda r: r["pop"])
    peer = next((p for p in d["rows"] if p["recipe"] == "rejax" and p["pop"] == r["pop"]), None)
    ref = d["meta"].get("reference_steps_s")
    return {"P": r["pop"], "E": E, "agent_steps_s": _r(r["agent_steps_s"], 0), "agent_updates_s": _r(r["agent_updates_s"], 0),
            "seq_step_ms": _r(r["seq_step_ms"], 2), "compile_s": _r(r["compile_s"]), "mib_body": _r(r.get("mib_body")),
            "rejax_agent_steps_s": _r(peer and peer["agent_steps_s"], 0),
            "x_rejax": _r(peer and r["agent_steps_s"] / peer["agent_steps_s"], 2),
            "reference_steps_s": _r(ref), "x_reference": _r(ref and r["agent_steps_s"] / ref)}


def learn_figures(run: str) -> dict:
    """Our curves (the last evaluation each seed reached) and compare's verdict per anchor."""
    paths = sorted(glob.glob(os.path.join(run, "*", "ours*_ant_seed*.csv")))
    if not paths:
        return {}
    last = []
    for p in paths:
        with open(p, newline="", encoding="utf-8") as f:
            last.append(list(csv.DictReader(f))[-1])
    returns = [float(r["eval_return"]) for r in last]
    out = {"task": os.path.basename(os.path.dirname(paths[0])), "side": os.path.basename(paths[0]).split("_ant_")[0],
           "seeds": len(paths), "env_steps": min(int(r["step"]) for r in last), "return_mean": _r(statistics.mean(returns)),
           "return_min": _r(min(returns)), "return_max": _r(max(returns)),
           "train_wall_s": _r(max(float(r["wall_s"]) for r in last))}
    compare = os.path.join(run, "compare.txt")
    if os.path.exists(compare):
        with open(compare, encoding="utf-8") as f:
            for m in re.finditer(r"^ours\S* vs (\S+?): (.+?) \(", f.read(), re.M):
                out[f"vs_{m[1]}"] = m[2]
    return out


def learn_anchors(run: str, size: str) -> None:
    """Copy the task's committed peer curves (every side but ours; under walk-ant-v4 also CleanRL's
    published points, anchors/) beside the new ones, for compare."""
    task = {"large": "walk-ant-v4"}.get(size, "walk")
    os.makedirs(os.path.join(run, task), exist_ok=True)
    extra = glob.glob(os.path.join(HERE, "anchors", "*_ant_seed*.csv")) if task == "walk-ant-v4" else []
    for p in glob.glob(os.path.join(HERE, "parity", task, "*_ant_seed*.csv")) + extra:
        if not os.path.basename(p).startswith("ours"):
            shutil.copy(p, os.path.join(run, task))


def e2e_figures(run: str) -> dict:
    """The first preset: what ran, its wall and throughput, and its full schedule extrapolated."""
    d = _json(run, "e2e.json")
    if not d["rows"]:
        return {}
    r = d["rows"][0]
    done = sum(g["complete"] for g in r["generations"])
    full = r["full_ours_s_extrapolated"] if r["partial"] else r["total_s"]
    return {"preset": r["preset"], "generations": f"{done}/{r['preset_generations']}", "stopped": r["stopped"],
            "gen0_s": _r(r["gen0_s"]), "compile_s_est": _r(r["compile_s_est"]), "total_s": _r(r["total_s"]),
            "env_steps_all": r["env_steps_all"], "agent_steps_s": _r(r["env_steps_all"] / r["total_s"] if r["total_s"] else None),
            "full_h_extrapolated": _r(full and full / 3600, 3),
            "x_reference": _r(r["reference_s"] and r["reference_s"] / r["total_s"], 2),
            "x_reference_full": _r(r["full_reference_s"] and full and r["full_reference_s"] / full, 2)}


def fidelity_figures(run: str) -> dict:
    """The first preset, over its genomes and sequences: the torso gap at the last checked time."""
    d = _json(run, "fidelity.json")
    rs = [r for r in d["rows"] if r["preset"] == d["rows"][0]["preset"]] if d["rows"] else []
    if not rs:
        return {}
    t = max(rs[0]["comparisons"]["mjx-pad vs C"]["mm"], key=lambda k: float(k[:-1]))

    def gaps(comp):
        return [r["comparisons"][comp]["mm"][t] for r in rs if comp in r["comparisons"]]

    end = gaps("mjx-pad vs C")
    return {"preset": rs[0]["preset"], "genomes": len({r["genome"] for r in rs}), "sequences": len({r["seed"] for r in rs}),
            "at": t, "mjx_pad_vs_c_mm_median": _r(statistics.median(end), 3), "mjx_pad_vs_c_mm_max": _r(max(end), 3),
            "c_pad_vs_c_mm_max": _r(max(gaps("C-pad vs C")), 3), "mjx_pad_vs_c_pad_mm_max": _r(max(gaps("mjx-pad vs C-pad")), 3),
            "nonfinite_runs": sum(bool(r["nonfinite"]) for r in rs)}


LEARN_TINY = ("--steps 300 --seeds 0 1 --warmup-steps 50 --eval-every 100 --eval-episodes 2 --episode-length 50 "
              "--buffer-size 1000")
BENCHMARKS = {
    "physics": Benchmark(
        "MJX physics steps/s: the padded mixed population against the plain Ant, and the env step (physics.py)",
        {"tiny": ["physics.py --pop 2 --envs 2 --steps 5 --repeats 2 --no-step-compile --json {run}/physics.json"],
         "paper": ["physics.py --plain-only --template fit --pop 256 --envs 32 --steps 20 --json {run}/physics.json"],
         "large": ["physics.py --plain-ant --pop 256 --envs 4 32 --steps 20 --json {run}/physics.json"]},
        physics_figures),
    "train": Benchmark(
        "training agent-steps/s against P, against rejax and the paper's loop (train_throughput.py, peers.py)",
        {"tiny": ["train_throughput.py --pop 2 --envs 1 --steps 5 --reference-steps 0 --json {run}/train.json"],
         "paper": ["train_throughput.py --pop 1 10 64 256 --envs 1 --steps 200 --buffer 50000 --reference-steps 1000 "
                   "--rejax --rejax-steps 2000 --json {run}/train.json --plot {run}/scaling.png"],
         "large": ["train_throughput.py --pop 1 64 256 --envs 1 16 --steps 200 --buffer 50000 --fast --reference-steps 0 "
                   "--json {run}/train.json --plot {run}/scaling.png"]},
        train_figures),
    "learn": Benchmark(
        "the Ant's learning curves, seeds at once, against the task's anchors (parity.py ours, then compare)",
        {"tiny": [f"parity.py ours --task walk {LEARN_TINY} --save-every 0 --out {{run}}/walk --max-wall {{wall}}",
                  "parity.py compare --task walk --dir {run}/walk"],
         "paper": ["parity.py ours --task walk --steps 200000 --seeds 0 1 2 --save-every 0 --out {run}/walk "
                   "--max-wall {wall}", "parity.py compare --task walk --dir {run}/walk"],
         "large": ["parity.py ours --task walk-ant-v4 --recipe parallel --steps 20000000 --seeds 0 1 2 3 4 5 6 7 "
                   "--save-every 0 --out {run}/walk-ant-v4 --max-wall {wall}",
                   "parity.py compare --task walk-ant-v4 --dir {run}/walk-ant-v4"]},
        learn_figures, learn_anchors),
    "e2e": Benchmark(
        "whole runs of a preset's generations, the full schedule extrapolated, against the paper's loop (end_to_end.py)",
        {"tiny": ["end_to_end.py --preset smoke --generations 1 --reference-steps 0 --max-wall {wall} --json {run}/e2e.json"],
         "paper": ["end_to_end.py --preset paper --reference-steps 1000 --max-wall {wall} --json {run}/e2e.json"],
         "large": ["end_to_end.py --preset large --reference-steps 0 --max-wall {wall} --json {run}/e2e.json"]},
        e2e_figures),
    "fidelity": Benchmark(
        "MJX's padded batch against each genome alone in MuJoCo C: torso gaps in mm (fidelity.py)",
        {"tiny": ["fidelity.py --physics default --genomes ant five-legs --seconds 0.5 --json {run}/fidelity.json"],
         "paper": ["fidelity.py --json {run}/fidelity.json"],
         "large": ["fidelity.py --physics default --genomes ant capsule-ball sphere-hinge ball-only five-legs six-legs "
                   "--random 10 --random-seed 1 --sequences 8 --mjx-own --json {run}/fidelity.json"]},
        fidelity_figures),
}

# Every file of benchmarks/ but this entry point and rows.py: the benchmark that covers it
# ("-": none yet) and what becomes of it. `python -m benchmarks list` prints it; the table in
# benchmarks/README.md is its --markdown (tests/test_benchmarks_suite.py holds both).
COVERAGE = {
    "physics.py": ("physics", "the benchmark's script; --stages: MJX's step cut into stages, --cost: XLA's cost of one "
                              "step on any backend (template_cost.py, stages.py, blowups.py, solver_cost.py retired: "
                              "results-log/2026-12-25.md)"),
    "train_throughput.py": ("train", "the benchmark's script; --breakdown: the env and the learner alone, --flops: "
                                     "an update's XLA cost and the TFLOP/s achieved"),
    "peers.py": ("train, e2e, learn", "the peers' sides: rejax (train --rejax), the paper's loop (--reference-steps), "
                                      "and the reference and SB3 anchor curves of learn (CPU, hours a seed)"),
    "parity.py": ("learn", "the benchmark's script: ours, then compare against the anchors; also plot, render"),
    "eval_share.py": ("-", "stays until its one GPU run: what evaluations cost, sequential against in lanes"),
    "end_to_end.py": ("e2e", "the benchmark's script"),
    "fidelity.py": ("fidelity", "the benchmark's script; --padding: padding's gap in CPU MuJoCo alone (was padding.py)"),
    "common.py": ("(all)", "the scripts' shared helpers"),
    "carry.py": ("-", "makes a GPU call's carry fit: slim wheels, and Warp's parts over two calls (warp_carry.sh)"),
    "results_doc.py": ("-", "writes RESULTS.md's and README.md's blocks and plots from the committed data (was "
                            "also readme_figures.py)"),
}
SUITE = ("__main__.py", "rows.py")  # the entry point itself
README = os.path.join(HERE, "README.md")
BEGIN, END = "<!-- python -m benchmarks list --readme -->", "<!-- end of the list -->"


def coverage_markdown() -> str:
    lines = ["| script | covered by | what becomes of it |", "|---|---|---|"]
    lines += [f"| `{s}` | {'`' + b + '`' if b[0].isalpha() else b} | {what} |" for s, (b, what) in COVERAGE.items()]
    return "\n".join(lines)


def list_scripts(markdown: bool, readme: bool) -> int:
    missing = sorted(set(n for n in os.listdir(HERE) if n.endswith(".py")) - set(COVERAGE) - set(SUITE))
    if missing:  # a new script: say here what covers it
        print(f"error: benchmarks/ has scripts the list does not name: {', '.join(missing)}", file=sys.stderr)
        return 1
    if readme:
        with open(README, encoding="utf-8") as f:
            text = f.read()
        if BEGIN not in text or END not in text:
            print(f"error: {README} has no {BEGIN} ... {END} block", file=sys.stderr)
            return 1
        head, rest = text.split(BEGIN, 1)
        new = f"{head}{BEGIN}\n{coverage_markdown()}\n{END}{rest.split(END, 1)[1]}"
        if new != text:
            with open(README, "w", encoding="utf-8") as f:
                f.write(new)
            print(f"rewrote the list in {README}")
        return 0
    if markdown:
        print(coverage_markdown())
        return 0
    for s, (b, what) in COVERAGE.items():
        print(f"{s:<22} {b:<11} {what}")
    return 0


# ---------------------------------------------------------------------------------------
# Running one benchmark


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as the project's commands do
        print(f"error: {message} (python -m benchmarks --help)", file=sys.stderr)
        sys.exit(2)


def parser() -> Parser:
    names = "\n".join(f"  {n:<9} {b.line}" for n, b in BENCHMARKS.items())
    p = Parser(prog="python -m benchmarks", formatter_class=argparse.RawDescriptionHelpFormatter,
               usage="python -m benchmarks NAME [--size tiny|paper|large] [--max-wall S] [--out DIR] [-- OPTIONS]",
               description=f"benchmarks:\n{names}\n  list      which benchmark covers each script of benchmarks/\n"
                           "  add       a row from a script's --json written outside the suite (a GPU call's)",
               epilog="Each run appends a row to benchmarks/results/NAME.csv; benchmarks/README.md says more.")
    p.add_argument("name", metavar="NAME", help="a benchmark above")
    p.add_argument("--size", choices=SIZES, default="tiny", help="tiny (CPU, minutes; default), paper (one GPU), large")
    p.add_argument("--max-wall", type=float, metavar="S", help="the run's budget in s (default 900 tiny, else 540)")
    p.add_argument("--out", metavar="DIR", help="the run folder (default runs/bench/NAME-SIZE-DATE)")
    p.add_argument("--results", metavar="DIR", default=rows.RESULTS, help="where NAME.csv is (default benchmarks/results)")
    return p


def child_env() -> dict:
    """The scripts' environment: this checkout's package importable (behind PYTHONPATH's own
    entries, e.g. the GPU's .site), and the train command's persistent XLA cache unless one is set."""
    env = dict(os.environ)
    path = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    if not any(os.path.abspath(p) == ROOT for p in path):
        env["PYTHONPATH"] = os.pathsep.join([*path, ROOT])
    base = env.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    env.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(base, "evojax_morph", "xla"))  # cli/xla_cache.py's
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def run_script(argv: list[str], log_path: str, timeout: float, env: dict) -> int | None:
    """``python benchmarks/ARGV[0] ARGV[1:]``, its output to the terminal and ``log_path`` ->
    its exit code, or None when it was still running at ``timeout`` s (then stopped)."""
    with open(log_path, "a", encoding="utf-8") as log:
        log.write(f"$ python benchmarks/{shlex.join(argv)}\n")
        log.flush()
        p = subprocess.Popen([sys.executable, os.path.join(HERE, argv[0]), *argv[1:]], cwd=ROOT, env=env, text=True,
                             errors="replace", stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)

        def tee():
            for line in p.stdout:
                sys.stdout.write(line)
                log.write(line)
            sys.stdout.flush()

        reader = threading.Thread(target=tee, daemon=True)
        reader.start()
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
        reader.join(timeout=10)
    return rc


def expand(command: str, run: str, wall: float) -> list[str]:
    return [a.replace("{run}", run).replace("{wall}", f"{wall:.0f}") for a in shlex.split(command)]


def run_benchmark(a: argparse.Namespace, extra: list[str]) -> int:
    bench = BENCHMARKS[a.name]
    budget = a.max_wall or WALL[a.size]
    run = os.path.abspath(a.out or os.path.join(ROOT, "runs", "bench", f"{a.name}-{a.size}-{time.strftime('%Y%m%d-%H%M%S')}"))
    os.makedirs(run, exist_ok=True)
    options = " ".join(([f"--max-wall {budget:g}"] if a.max_wall and a.max_wall != WALL[a.size] else [])
                       + ([f"-- {shlex.join(extra)}"] if extra else []))
    row = rows.provenance(a.size, options)  # before the run: its date is the start
    if bench.prepare:
        bench.prepare(run, a.size)
    env, t0, status = child_env(), time.monotonic(), "ok"
    margin = max(30.0, 0.1 * budget)  # the scripts' start (imports) and end (tables, files) around their own stop
    for i, command in enumerate(bench.sizes[a.size]):
        left = budget - (time.monotonic() - t0)
        argv = expand(command, run, max(left - margin, 1.0)) + (extra if i == 0 else [])
        log = os.path.join(run, "compare.txt" if argv[:2] == ["parity.py", "compare"] else "log.txt")
        rc = run_script(argv, log, left, env)
        if rc != 0:
            status = "timeout" if rc is None else "stopped" if rc == 3 else f"failed (exit {rc})"
            if rc != 3:
                break
    wall = time.monotonic() - t0
    try:
        figures = bench.figures(run)
    except (OSError, ValueError, KeyError, IndexError, TypeError, statistics.StatisticsError) as e:
        figures = {}  # a run stopped before it wrote its files: the row keeps its status
        print(f"no figures: {type(e).__name__}: {e}", file=sys.stderr)
    path = os.path.join(a.results, f"{a.name}.csv")
    n = rows.append(path, {**row, "status": status, "wall_s": round(wall, 1), **figures})
    print(f"\n{a.name} ({a.size}): {status} in {wall:.0f} s; row {n} of {path}; run folder {run}")
    print("  " + ", ".join(f"{k} {v}" for k, v in figures.items()))
    return 0 if status == "ok" else 3 if status in ("stopped", "timeout") else 1


SCRIPT = {"physics": "physics.py", "train": "train_throughput.py", "e2e": "end_to_end.py", "fidelity": "fidelity.py"}


def add_row(name: str, path: str, a: argparse.Namespace) -> int:
    """One row from a JSON file that the benchmark's script wrote outside the suite (a GPU call's
    --json, gpu_results/): the device and versions from its meta, the script's flags as the options
    (less the paths of the machine it ran on), the figures as a run of the suite reads them."""
    if name == "learn":
        return add_learn(path, a)
    if name not in SCRIPT:
        print(f"error: add takes {', '.join(SCRIPT)}, learn, got {name!r}", file=sys.stderr)
        return 2
    try:
        with open(path, encoding="utf-8") as f:
            d = json.load(f)
        meta = d["meta"]
    except (OSError, ValueError, KeyError) as e:
        print(f"error: {path}: not a script's --json ({type(e).__name__}: {e})", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as run:
        shutil.copy(path, os.path.join(run, f"{name}.json"))
        figures = BENCHMARKS[name].figures(run)
    versions = dict(zip(*[iter(meta.get("versions", "").split())] * 2))  # physics.py's "jax 0.11.2  mujoco 3.17.0 ..."
    argv, skip = [], False
    for arg in meta.get("argv", []):
        if not skip and arg not in ("--json", "--plot"):
            argv.append(arg)
        skip = arg in ("--json", "--plot")
    versions = {v: meta.get(v) or versions.get(v) for v in rows.VERSIONS}
    stopped = name == "e2e" and figures.get("stopped")
    return append_added(a, name, path, f"{SCRIPT[name]} {shlex.join(argv)}", meta.get("device", "-"), versions,
                        "stopped" if stopped else "ok", figures)


def add_learn(folder: str, a: argparse.Namespace) -> int:
    """One row from a folder of parity.py ours' per-seed CSVs of one side (a GPU call's, kept in
    benchmarks/parity/): the figures as learn reads them; task, device and commit as given."""
    paths = sorted(glob.glob(os.path.join(folder, "ours*_ant_seed*.csv")))
    sides = {os.path.basename(p).split("_ant_")[0] for p in paths}
    if len(sides) != 1 or not a.task:
        print(f"error: add learn {folder}: give --task and a folder of one side's ours*_ant_seed*.csv "
              f"(sides there: {', '.join(sorted(sides)) or 'none'})", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as run:
        os.symlink(os.path.abspath(folder), os.path.join(run, a.task))
        figures = learn_figures(run)
    return append_added(a, "learn", folder, "parity.py ours", a.device, {}, "ok", figures)


def append_added(a, name: str, source: str, command: str, device: str, versions: dict, status: str,
                 figures: dict) -> int:
    """Append ``add``'s row to NAME.csv: the options say the command and the file it came from."""
    note = f"; {a.note}" if a.note else ""
    row = {"date": a.date, "commit": a.commit, "device": device, **{v: versions.get(v) or "-" for v in rows.VERSIONS},
           "size": a.size, "options": f"{command} (added from {os.path.relpath(source, ROOT)}{note})",
           "status": status, "wall_s": None, **figures}
    out = os.path.join(a.results, f"{name}.csv")
    print(f"row {rows.append(out, row)} of {out}: {device}, " + ", ".join(f"{k} {v}" for k, v in figures.items()))
    return 0


def add_main(argv: list[str]) -> int:
    p = Parser(prog="python -m benchmarks add", description="a row from a script's --json written outside the suite")
    p.add_argument("name", metavar="NAME", help=", ".join([*SCRIPT, "learn"]))
    p.add_argument("json", metavar="JSON", help="the file the script wrote (--json); learn: the folder of its CSVs")
    p.add_argument("--date", required=True, help="the day it ran, YYYY-MM-DD")
    p.add_argument("--size", default="-", help="the size whose flags it ran, where it did (default -)")
    p.add_argument("--commit", default="-", help="the commit it ran (default -: unknown)")
    p.add_argument("--note", help="what the flags do not say (an environment variable set, say)")
    p.add_argument("--task", help="learn: the task the curves were trained under")
    p.add_argument("--device", default="-", help="learn: the device they ran on (the CSVs do not say)")
    p.add_argument("--results", metavar="DIR", default=rows.RESULTS)
    a = p.parse_args(argv)
    if not re.fullmatch(r"\d{4}-\d\d-\d\d", a.date):
        print(f"error: --date {a.date}: give YYYY-MM-DD", file=sys.stderr)
        return 2
    return add_row(a.name, a.json, a)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ours, extra = (argv[:argv.index("--")], argv[argv.index("--") + 1:]) if "--" in argv else (argv, [])
    if ours[:1] == ["list"]:
        lp = Parser(prog="python -m benchmarks list", description="which benchmark covers each script of benchmarks/")
        lp.add_argument("--markdown", action="store_true", help="as benchmarks/README.md's table")
        lp.add_argument("--readme", action="store_true", help="rewrite that table in benchmarks/README.md")
        la = lp.parse_args(ours[1:])
        return list_scripts(la.markdown, la.readme)
    if ours[:1] == ["add"]:
        return add_main(ours[1:])
    a = parser().parse_args(ours)
    if a.name not in BENCHMARKS:
        print(f"error: no benchmark {a.name!r}; the names: {', '.join(BENCHMARKS)}, list", file=sys.stderr)
        return 2
    if a.max_wall is not None and a.max_wall <= 0:
        print(f"error: --max-wall {a.max_wall:g}: give seconds > 0", file=sys.stderr)
        return 2
    return run_benchmark(a, extra)


if __name__ == "__main__":
    sys.exit(main())
