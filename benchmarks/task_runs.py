"""One small run per registered task, as a user would make it: ``python -m evojax_morph.train
--env.task NAME`` (the smoke preset unless told otherwise), then ``report`` on its run
directory. Prints a table per task: exit codes, wall time, generations saved, best evolved
and Ant fitness of the last generation, the report's size.

    python benchmarks/task_runs.py                      # every task, smoke preset, runs/tasks/NAME
    python benchmarks/task_runs.py --tasks jump goal --out /tmp/tasks -- --run.generations 1

Arguments after ``--`` go to every train command. A task whose run or report fails makes the
script exit 1 (after the table).
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import time

from evojax_morph import tasks  # no JAX: the registry is plain Python

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(cmd: list[str], log) -> tuple[int, float]:
    t0 = time.time()
    rc = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
    return rc, time.time() - t0


def last_row(run_dir: str) -> dict:
    path = os.path.join(run_dir, "metrics.csv")
    if not os.path.isfile(path):
        return {}
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return rows[-1] if rows else {}


def main() -> int:
    argv = sys.argv[1:]
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[: argv.index("--")] if "--" in argv else argv
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tasks", nargs="+", default=tasks.names(), choices=tasks.names())
    p.add_argument("--out", default=os.path.join(ROOT, "runs", "tasks"), help="one run directory per task here")
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    rows, failed = [], False
    for name in args.tasks:
        run_dir = os.path.join(args.out, name)
        with open(os.path.join(args.out, f"{name}.log"), "w") as log:
            train_rc, wall = run([sys.executable, "-m", "evojax_morph.train", "--env.task", name,
                                  "--run-dir", run_dir, *extra], log)
            report = os.path.join(run_dir, "report.html")
            report_rc, _ = run([sys.executable, "-m", "evojax_morph.report", run_dir], log)
        last = last_row(run_dir)
        size = os.path.getsize(report) if os.path.isfile(report) else 0
        failed |= train_rc != 0 or report_rc != 0 or size == 0
        rows.append((name, train_rc, report_rc, wall, last.get("generation", "-"), last.get("best_fitness", "-"),
                     last.get("ant_fitness", "-"), size // 1024))
        print(f"{name}: train rc {train_rc}, report rc {report_rc}, {wall:.0f} s", flush=True)
    print(f"\n{'task':<12} {'train rc':>8} {'report rc':>9} {'wall s':>7} {'last gen':>8} "
          f"{'best':>9} {'ant':>9} {'report kB':>9}")
    for name, trc, rrc, wall, gen, best, ant, kb in rows:
        fmt = (lambda v: f"{float(v):9.2f}" if v not in ("-", "") else f"{'-':>9}")
        print(f"{name:<12} {trc:>8} {rrc:>9} {wall:>7.0f} {gen:>8} {fmt(best)} {fmt(ant)} {kb:>9}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
