"""The generated blocks of ``benchmarks/RESULTS.md``, ``benchmarks/README.md`` and ``README.md`` and
their plots, written from the data committed beside this script, so that no figure is typed by hand or
drifts from its data:

    python benchmarks/results_doc.py            # rewrite every block and learning.png
    python benchmarks/results_doc.py --check    # exit 1 naming each block that differs (writes nothing)

A benchmarks/ block is ``<!-- results_doc: COMMAND -->`` and a ``text`` fence of what COMMAND prints:
``parity.py compare ...`` (on ``parity/<task>/*.csv``), ``rows NAME FIGURE ...`` (the latest row of each
configuration, device, size and options, of ``results/NAME.csv``: its day, commit and device, then the
figures named) or ``python -m benchmarks list``. README.md's is ``<!-- readme_figures: NAME -->`` ...
``<!-- /readme_figures -->``, NAME one of BLOCKS: ``learning``, the runs of ``curves.csv`` (our TD3 on
the Ant: a new run is a line there) beside the outside TD3s of the same task, and learning.png;
``speed``, ``paper-fast``'s generation 0 per GPU call (SPEED); ``first-hour`` (``first_hour.csv``);
``headline``, the sentence of what the learner reaches in about 10 minutes. (The paper's experiment's
block is the package's: ``python -m evojax_morph experiment``.)
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import csv
import io
import json
import os
import re
import shlex
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS, README = os.path.join(HERE, "RESULTS.md"), os.path.join(os.path.dirname(HERE), "README.md")
BENCH_README = os.path.join(HERE, "README.md")  # its block: python -m benchmarks list
RESULTS_DIR = os.path.join(HERE, "results")  # python -m benchmarks's rows
PLOT = os.path.join(HERE, "learning.png")
# a block: its marker (group 1), the name it is made from, its body, its end (group 4)
BLOCK = re.compile(r"(<!-- results_doc: (?P<name>[^\n]*?) -->\n```text\n)(?P<body>.*?)(```\n)", re.S)
README_BLOCK = re.compile(r"(<!-- readme_figures: (?P<name>[\w-]+) -->\n)(?P<body>.*?)"
                          r"(<!-- /readme_figures -->)", re.S)


def read_csv(path: str) -> list[dict]:
    """The rows of a CSV (no file: none), each a dict of strings."""
    if not os.path.exists(path):
        return []
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


# -- RESULTS.md: the rows of benchmarks/results/ and parity.py compare ------------------------------


def latest(path: str) -> list[dict]:
    """The rows of a results CSV, the last of each configuration (device, size, options), by date."""
    last = {}
    for r in sorted(read_csv(path), key=lambda r: r["date"]):  # stable: a day's rows stay in file order
        last[(r["device"], r["size"], r["options"])] = r
    return sorted(last.values(), key=lambda r: r["date"])


def rows_table(name: str, figures: list[str]) -> str:
    """A text table of ``latest`` rows of ``RESULTS_DIR/NAME.csv``: day, commit, device, size, status,
    the ``figures`` (blank where a row has none), then the options."""
    path = os.path.join(RESULTS_DIR, f"{name}.csv")
    rs = latest(path)
    if not rs:
        raise SystemExit(f"error: rows {name}: no rows in {path}")
    if unknown := [f for f in figures if f not in rs[0]]:
        raise SystemExit(f"error: rows {name}: no column {', '.join(unknown)} in {path}")
    head = ["day", "commit", "device", "size", "status", *figures, "options"]
    body = [[r["date"][:10], r["commit"], r["device"].removeprefix("NVIDIA "), r["size"], r["status"],
             *(r[f] for f in figures), r["options"]] for r in rs]
    width = [max(len(str(x)) for x in col) for col in zip(head, *body)]
    lines = ["  ".join(str(x).ljust(w) for x, w in zip(line, width)).rstrip() for line in [head, *body]]
    return "\n".join(lines) + "\n"


def output(cmd: str) -> str:
    """What ``cmd`` (``parity.py compare ...``, ``rows NAME FIGURE ...`` or ``python -m benchmarks
    list``) prints: the first two run in this process."""
    argv = shlex.split(cmd)
    if argv[:1] == ["rows"] and len(argv) >= 2:
        return rows_table(argv[1], argv[2:])
    if argv == ["python", "-m", "benchmarks", "list"]:  # the entry point's table of commands
        return subprocess.run([sys.executable, *argv[1:]], cwd=os.path.dirname(HERE), capture_output=True,
                              text=True, check=True).stdout
    if argv[:2] != ["parity.py", "compare"]:
        raise SystemExit(f"error: results_doc runs only 'parity.py compare ...', 'rows NAME ...' and "
                         f"'python -m benchmarks list', got {cmd!r}")
    import parity  # a sibling, on sys.path as this script's folder (tests/test_results_doc.py puts it there)

    buf = io.StringIO()
    # run where the command is written from (a --dir is relative to benchmarks/), whatever the caller's folder
    with contextlib.redirect_stdout(buf), contextlib.chdir(HERE):
        rc = parity.main(argv[1:])
    if rc:
        raise SystemExit(f"error: {cmd!r} exited {rc}")
    return buf.getvalue()


# -- README.md: the learning curves, paper-fast's speed, the first hour --------------------------------


# The learning curves of one learner on one task, benchmarks/FOLDER/SIDE_ant_seedS.csv; a task is a panel
# of the plot.
Curves = collections.namedtuple("Curves", "task folder side label")
# Our TD3 on the Ant (role "run": the table's rows, the plot's solid lines) and outside TD3s on the same
# tasks ("anchor": dashed; provenance: benchmarks/anchors/README.md)
CURVES = [(r.pop("role"), Curves(**r)) for r in read_csv(os.path.join(HERE, "curves.csv"))]
RUNS = tuple(c for role, c in CURVES if role == "run")
ANCHORS = tuple(c for role, c in CURVES if role == "anchor")
TASK_NAMES = {"walk": "`walk` (the paper's reward)", "walk-ant-v5": "`walk-ant-v5` (Ant-v5's weights)",
              "walk-ant-v4": "`walk-ant-v4` (Ant-v4's weights)"}
# paper-fast's generation 0, one line per GPU call (end_to_end.py --json)
SPEED = (
    ("gpu_results/2026-12-24-h200/e2e_fast.json", "the evaluations ride along training (`td3.eval_lanes`)"),
    ("gpu_results/2026-12-22-h100/e2e_fast.json", "the evaluations run after training, in sequence"),
)
# The run the README's prose quotes: training time is the number of chunks done times a chunk's
# median wall (the first chunk and a resumed call's first hold compilation; the lanes' evaluations
# ride inside the chunks), and HEADLINE_S the budget it is read at.
HEADLINE = RUNS[-1]
HEADLINE_S = 600


def curves(c: Curves, column: str = "eval_return") -> tuple[list[int], np.ndarray]:
    """(the steps every seed has, ``column`` at them (seeds, steps), by seed) of ``c``'s CSVs;
    SystemExit naming the folder when it has none."""
    folder = os.path.join(HERE, c.folder)
    names = sorted(os.listdir(folder)) if os.path.isdir(folder) else []
    pattern = rf"{re.escape(c.side)}_ant_seed(\d+)\.csv"
    seeds = sorted((int(m[1]), n) for n in names if (m := re.fullmatch(pattern, n)))
    if not seeds:
        raise SystemExit(f"error: benchmarks/{c.folder}: no {c.side}_ant_seed*.csv")
    per_seed = [{int(r["step"]): float(r[column]) for r in read_csv(os.path.join(folder, n))}
                for _, n in seeds]
    steps = sorted(set.intersection(*(set(x) for x in per_seed)))
    return steps, np.array([[x[t] for t in steps] for x in per_seed])


def num(x: float) -> str:
    """A return as the tables give it: 1 decimal below 100, whole with thousands above."""
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.1f}"


def steps_text(n: int) -> str:
    return f"{n / 1e6:g}M" if n >= 1e6 and n % 10_000 == 0 else f"{n:,}"


def seeds_text(n: int) -> str:
    return f"{n} seed{'s' if n != 1 else ''}"


def at_step(c: Curves, end: int) -> tuple[int, float, int] | None:
    """(step, seed-mean, seeds) of an anchor at its last step not past ``end`` (1 % slack: the fast
    recipe's steps are multiples of 32 envs): where it ends before, its end; None where it starts
    after (a published figure at 1M beside a run to 200k says nothing of that run)."""
    steps, v = curves(c)
    ok = [i for i, t in enumerate(steps) if t <= end * 1.01]
    if not ok or steps[ok[-1]] == 0:
        return None
    return steps[ok[-1]], float(v[:, ok[-1]].mean()), v.shape[0]


def table(head: list[str], lines: list[str]) -> str:
    """A markdown table: the header ``head``, then ``lines`` (each already ``| ... |``)."""
    return "\n".join([f"| {' | '.join(head)} |", "|" + "---|" * len(head), *lines]) + "\n"


def learning_block() -> str:
    lines = []
    for run in RUNS:
        steps, v = curves(run)
        end, peers = v[:, -1], []
        for a in ANCHORS:
            if a.task == run.task and (at := at_step(a, steps[-1])) is not None:
                where = "" if abs(at[0] - steps[-1]) <= steps[-1] * 0.01 else f" at {steps_text(at[0])}"
                peers.append(f"{a.label} {num(at[1])}{where} ({at[2]})")
        ours = f"**{num(end.mean())}** ({num(end.min())} to {num(end.max())})"
        lines.append(f"| {TASK_NAMES[run.task]} | {run.label}, {seeds_text(v.shape[0])} | "
                     f"{steps_text(steps[-1])} | {ours} | {num(v[:, 0].mean())} | {'; '.join(peers)} |")
    return table(["task", "run", "env steps", "ours at the end: seed-mean (range)", "untrained (t = 0)",
                  "outside TD3s on the task (seeds)"], lines)


def speed_block() -> str:
    lines = []
    for path, how in SPEED:
        with open(os.path.join(HERE, path), encoding="utf-8") as f:
            data = json.load(f)
        row = data["rows"][0]
        g = row["generations"][0]
        device, day = data["meta"]["device"].replace("NVIDIA ", "").split()[0], path.split("/")[1][:10]
        done = "all its chunks" if g["complete"] else f"stopped after {g['chunks']} of its chunks"
        lines.append(f"| {g['bodies']} bodies, {how} | {device}, {day} | {g['wall_s']:.0f} s ({done}) | "
                     f"**{g['bodies'] * g['steps'] / g['wall_s']:,.0f}** | "
                     f"**{row['full_ours_s_extrapolated'] / 3600:.1f} h** |")
    head = ["`paper-fast`, generation 0", "GPU, date", "its wall", "agent-steps/s over it, compile included",
            "the preset's 9 generations, extrapolated"]
    return table(head, lines)


def first_hour_block() -> str:
    return table(["on 2 CPU cores", "wall", "machine, date"],
                 [f"| {r['what']} | {float(r['seconds']):.0f} s | {r['machine']}, {r['date']} |"
                  for r in read_csv(os.path.join(HERE, "first_hour.csv"))])


def headline_block() -> str:
    steps, ret = curves(HEADLINE)
    wall, fit = curves(HEADLINE, "wall_s")[1][0], curves(HEADLINE, "fitness_return")[1]
    trained = np.arange(len(steps)) * float(np.median(np.diff(wall)))  # the policy of evaluation i: i chunks
    i = int(np.flatnonzero(trained <= HEADLINE_S)[-1])

    def at(j: int) -> str:
        return f"{num(ret[:, j].mean())} ({num(ret[:, j].min())} to {num(ret[:, j].max())})"

    return (f"Under Ant-v4's weights ours walks now: the parallel recipe took {ret.shape[0]} Ants "
            f"to **{at(i)}** in {trained[i]:.0f} s of an H100 after compilation "
            f"({steps[i]:,.0f} env steps each), and to {at(-1)} by {trained[-1]:.0f} s. Under "
            f"the paper's return the same episodes score {num(fit[:, i].mean())} and "
            f"{num(fit[:, -1].mean())} (the paper's Ant: about 3,000).\n")


BLOCKS = {"headline": headline_block, "learning": learning_block, "speed": speed_block,
          "first-hour": first_hour_block}


def readme_body(name: str) -> str:
    if name not in BLOCKS:
        raise SystemExit(f"error: {README}: no block named {name!r} (there are {', '.join(BLOCKS)})")
    return BLOCKS[name]()


# -- both files: check, rewrite, plot ---------------------------------------------------------------

# a file: its blocks, and what makes one from its name
DOCS = {RESULTS: (BLOCK, output), README: (README_BLOCK, readme_body), BENCH_README: (BLOCK, output)}


def stale(text: str, doc: str = RESULTS) -> list[str]:
    """The names of ``doc``'s blocks in ``text`` whose body differs from what their data gives now."""
    block, make = DOCS[doc]
    return [m["name"] for m in block.finditer(text) if make(m["name"]) != m["body"]]


def rewrite(text: str, doc: str = RESULTS) -> str:
    block, make = DOCS[doc]
    return block.sub(lambda m: m.group(1) + make(m["name"]) + m.group(4), text)


def plot() -> None:
    """learning.png: a panel per task, each run's seed-mean (solid) and range (band), each anchor's
    (dashed; a published figure: a point per seed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(dict.fromkeys(r.task for r in RUNS))
    fig, axes = plt.subplots(1, len(tasks), figsize=(5.2 * len(tasks), 3.8), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        for i, c in enumerate(x for x in RUNS + ANCHORS if x.task == task):
            steps, v = curves(c)
            label, ours = f"{c.label} ({seeds_text(v.shape[0])})", c in RUNS
            if len(steps) == 1:
                ax.plot([steps[0]] * v.shape[0], v[:, 0], "o", color=f"C{i}", label=label)
                continue
            ax.plot(steps, v.mean(0), label=label, color=f"C{i}", ls="-" if ours else "--",
                    lw=1.6 if ours else 1.2)
            if v.shape[0] > 1:
                ax.fill_between(steps, v.min(0), v.max(0), color=f"C{i}", alpha=0.15)
        ax.set(title=f"the Ant, task {task}", xlabel="env steps", ylabel="evaluation return (10 episodes)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(PLOT, dpi=80, metadata={"Software": None})
    plt.close(fig)
    print(f"wrote {PLOT}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--check", action="store_true", help="exit 1 if a block differs from its data (no writes)")
    check, rc = p.parse_args(argv).check, 0
    for doc in DOCS:
        with open(doc, encoding="utf-8") as f:
            text = f.read()
        for name in stale(text, doc) if check else []:
            print(f"{doc}: the block '{name}' differs from its data (python benchmarks/results_doc.py "
                  "rewrites it)")
            rc = 1
        if not check and (new := rewrite(text, doc)) != text:
            with open(doc, "w", encoding="utf-8") as f:
                f.write(new)
            print(f"rewrote {doc}")
    if not check:
        plot()
    return rc


if __name__ == "__main__":
    sys.exit(main())
