"""The figures the README quotes, made from the data committed beside this script, so that none
is typed by hand and every place that quotes one agrees:

    python benchmarks/readme_figures.py            # rewrite README.md's blocks and benchmarks/learning.png
    python benchmarks/readme_figures.py --check    # exit 1 naming each block that differs from its data

A block of README.md is ``<!-- readme_figures: NAME -->`` ... ``<!-- /readme_figures -->``;
everything between the two lines is this script's (``tests/test_readme_figures.py`` fails when
one differs from what the data gives now). The blocks:

* ``learning``: what our TD3 reaches on the Ant (a row per line of RUNS) beside the outside TD3s
  of the same task (ANCHORS), and the plot of all their curves (``benchmarks/learning.png``);
* ``speed``: ``paper-fast``'s generation 0 per GPU call (SPEED: ``end_to_end.py``'s JSON);
* ``first-hour``: what the first hour takes on 2 CPU cores (``benchmarks/first_hour.csv``);
* ``headline``: the prose sentence of what the learner reaches in about 10 minutes (HEADLINE's CSVs).

The paper's experiment's block is the package's: ``python -m evojax_morph experiment RUN_DIR...
--label L...`` (docs/run-directory.md).

New learning curves (``benchmarks/parity/<device-date>/<task>/<side>_ant_seedS.csv``, one CSV
per seed, ``step,eval_return,wall_s``): add a line to RUNS and run the first command above.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import re
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
README = os.path.join(ROOT, "README.md")
PLOT = os.path.join(HERE, "learning.png")
FIRST_HOUR = os.path.join(HERE, "first_hour.csv")
BLOCK = re.compile(r"(<!-- readme_figures: (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /readme_figures -->)", re.S)


@dataclasses.dataclass(frozen=True)
class Curves:
    """The learning curves of one learner on one task: ``benchmarks/<folder>/<side>_ant_seedS.csv``."""

    task: str  # the reward (``--env.task``); one panel of the plot
    folder: str  # under benchmarks/
    side: str
    label: str


# Our TD3 on the Ant (the table's rows, the plot's solid lines). A new run: one more line.
RUNS = (
    Curves("walk", "parity/walk", "ours", "ours, CPU"),
    Curves("walk", "parity/h100-2026-12-23/walk", "ours-fast", "ours, fast recipe, H100"),
    Curves("walk-ant-v5", "parity/walk-ant-v5", "ours", "ours, CPU"),
    Curves("walk-ant-v5", "parity/h100-2026-12-23/walk-ant-v5", "ours-fast", "ours, fast recipe, H100"),
    Curves("walk-ant-v4", "parity/walk-ant-v4", "ours-rk4", "ours, CPU"),
    Curves("walk-ant-v4", "parity/h200-2026-12-24/walk-ant-v4-utd05", "ours-fast",
           "ours, 0.5 updates per env step, H200"),
    Curves("walk-ant-v4", "parity/h100-2026-12-24/walk-ant-v4-rk4-utd1", "ours-fast",
           "ours, 1 update of 256 per env step, H100"),
    Curves("walk-ant-v4", "parity/h100-2026-12-24/walk-ant-v4-parallel-e256", "ours-parallel",
           "ours, parallel recipe (256 envs a body), H100"),
    Curves("walk-ant-v4", "parity/h100-2026-12-25/walk-ant-v4-parallel-e256-10min", "ours-parallel",
           "ours, parallel recipe, about 10 min of training, H100"),
)
# Outside TD3s on the same tasks (dashed; provenance: benchmarks/anchors/README.md)
ANCHORS = (
    Curves("walk", "parity/walk", "reference", "the paper's code"),
    Curves("walk", "parity/walk", "sb3", "SB3"),
    Curves("walk-ant-v5", "parity/walk-ant-v5", "sb3", "SB3"),
    Curves("walk-ant-v4", "parity/walk-ant-v4", "sb3", "SB3"),
    Curves("walk-ant-v4", "anchors", "cleanrl", "CleanRL (published)"),
)
TASK_NAMES = {"walk": "`walk` (the paper's reward)", "walk-ant-v5": "`walk-ant-v5` (Ant-v5's weights)",
              "walk-ant-v4": "`walk-ant-v4` (Ant-v4's weights)"}
# paper-fast's generation 0, one line per GPU call (end_to_end.py --json)
SPEED = (
    ("gpu_results/2026-12-24-h200/e2e_fast.json", "the evaluations ride along training (`td3.eval_lanes`)"),
    ("gpu_results/2026-12-22-h100/e2e_fast.json", "the evaluations run after training, in sequence"),
)


def rows(c: Curves) -> dict[int, list[dict]]:
    """{seed: its CSV's rows} of ``c``, by seed; SystemExit naming the folder when it has none."""
    folder = os.path.join(HERE, c.folder)
    out = {}
    for name in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
        m = re.fullmatch(rf"{re.escape(c.side)}_ant_seed(\d+)\.csv", name)
        if m:
            with open(os.path.join(folder, name), newline="") as f:
                out[int(m.group(1))] = list(csv.DictReader(f))
    if not out:
        raise SystemExit(f"error: benchmarks/{c.folder}: no {c.side}_ant_seed*.csv")
    return dict(sorted(out.items()))


def read(c: Curves) -> dict[int, dict[int, float]]:
    """{seed: {step: eval_return}} of ``c``."""
    return {seed: {int(r["step"]): float(r["eval_return"]) for r in rs} for seed, rs in rows(c).items()}


def common(curves: dict[int, dict[int, float]]) -> tuple[list[int], np.ndarray]:
    """(the steps every seed has, returns (seeds, steps))."""
    steps = sorted(set.intersection(*(set(c) for c in curves.values())))
    return steps, np.array([[c[t] for t in steps] for c in curves.values()])


def num(x: float) -> str:
    """A return as the tables give it: 1 decimal below 100, whole with thousands above."""
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.1f}"


def steps_text(n: int) -> str:
    return f"{n / 1e6:g}M" if n >= 1e6 and n % 10_000 == 0 else f"{n:,}"


def at_step(curves, end: int) -> tuple[int, float, int] | None:
    """(step, seed-mean, seeds) of an anchor at its last common step not past ``end`` (1 % slack:
    the fast recipe's steps are multiples of 32 envs): where it ends before, its end; None where
    it starts after (a published figure at 1M beside a run to 200k says nothing of that run)."""
    steps, v = common(curves)
    ok = [i for i, t in enumerate(steps) if t <= end * 1.01]
    if not ok or steps[ok[-1]] == 0:
        return None
    return steps[ok[-1]], float(v[:, ok[-1]].mean()), v.shape[0]


def seeds_text(n: int) -> str:
    return f"{n} seed{'s' if n != 1 else ''}"


def learning_block() -> str:
    rows = ["| task | run | env steps | ours at the end: seed-mean (range) | untrained (t = 0) | outside TD3s on the task (seeds) |",
            "|---|---|---|---|---|---|"]
    for run in RUNS:
        steps, v = common(read(run))
        end = v[:, -1]
        peers = []
        for a in (a for a in ANCHORS if a.task == run.task):
            if (at := at_step(read(a), steps[-1])) is None:
                continue
            step, mean, n = at
            where = "" if abs(step - steps[-1]) <= steps[-1] * 0.01 else f" at {steps_text(step)}"
            peers.append(f"{a.label} {num(mean)}{where} ({n})")
        rows.append(f"| {TASK_NAMES[run.task]} | {run.label}, {seeds_text(v.shape[0])} | {steps_text(steps[-1])} | "
                    f"**{num(end.mean())}** ({num(end.min())} to {num(end.max())}) | {num(v[:, 0].mean())} | "
                    f"{'; '.join(peers)} |")
    return "\n".join(rows) + "\n"


def speed_block() -> str:
    rows = ["| `paper-fast`, generation 0 | GPU, date | its wall | agent-steps/s over it, compile included | "
            "the preset's 9 generations, extrapolated |", "|---|---|---|---|---|"]
    for path, how in SPEED:
        with open(os.path.join(HERE, path)) as f:
            data = json.load(f)
        row = data["rows"][0]
        g = row["generations"][0]
        device = data["meta"]["device"].replace("NVIDIA ", "").split()[0]
        date = os.path.basename(os.path.dirname(path))[:10]
        done = "all its chunks" if g["complete"] else f"stopped after {g['chunks']} of its chunks"
        rate = g["bodies"] * g["steps"] / g["wall_s"]
        rows.append(f"| {g['bodies']} bodies, {how} | {device}, {date} | {g['wall_s']:.0f} s ({done}) | "
                    f"**{rate:,.0f}** | **{row['full_ours_s_extrapolated'] / 3600:.1f} h** |")
    return "\n".join(rows) + "\n"


def first_hour_block() -> str:
    with open(FIRST_HOUR, newline="") as f:
        rows = list(csv.DictReader(f))
    out = ["| on 2 CPU cores | wall | machine, date |", "|---|---|---|"]
    for r in rows:
        out.append(f"| {r['what']} | {float(r['seconds']):.0f} s | {r['machine']}, {r['date']} |")
    return "\n".join(out) + "\n"


# The run the README's prose quotes: training time is the number of chunks done times a chunk's
# median wall (the first chunk and a resumed call's first hold compilation; the lanes' evaluations
# ride inside the chunks), and HEADLINE_S the budget it is read at.
HEADLINE = RUNS[-1]
HEADLINE_S = 600


def columns(c: Curves) -> dict[str, np.ndarray]:
    """{column: (seeds, evaluations)} of ``c``'s CSVs (step, eval_return, fitness_return, wall_s),
    to the evaluations every seed has."""
    per_seed = list(rows(c).values())
    n = min(len(r) for r in per_seed)
    return {k: np.array([[float(r[i][k]) for i in range(n)] for r in per_seed]) for k in per_seed[0][0]}


def headline_block() -> str:
    c = columns(HEADLINE)
    steps, wall = c["step"][0], c["wall_s"][0]
    chunk_s = float(np.median(np.diff(wall)))
    trained = np.arange(len(steps)) * chunk_s  # the policy at evaluation i: i chunks of training
    i = int(np.flatnonzero(trained <= HEADLINE_S)[-1])

    def at(k: str, j: int) -> str:
        v = c[k][:, j]
        return f"{num(v.mean())} ({num(v.min())} to {num(v.max())})"

    return (f"Under Ant-v4's weights ours walks now: the parallel recipe took {c['step'].shape[0]} Ants to "
            f"**{at('eval_return', i)}** in {trained[i]:.0f} s of an H100 after compilation ({steps[i]:,.0f} env steps "
            f"each), and to {at('eval_return', -1)} by {trained[-1]:.0f} s. Under the paper's return the same "
            f"episodes score {num(c['fitness_return'][:, i].mean())} and {num(c['fitness_return'][:, -1].mean())} "
            f"(the paper's Ant: about 3,000).\n")


BLOCKS = {"headline": headline_block, "learning": learning_block, "speed": speed_block, "first-hour": first_hour_block}


def body(name: str) -> str:
    if name not in BLOCKS:
        raise SystemExit(f"error: {README}: no block named {name!r} (there are {', '.join(BLOCKS)})")
    return BLOCKS[name]()


def stale(text: str) -> list[str]:
    """The names of the blocks whose text differs from what the data gives now."""
    return [m["name"] for m in BLOCK.finditer(text) if body(m["name"]) != m["body"]]


def rewrite(text: str) -> str:
    return BLOCK.sub(lambda m: m.group(1) + body(m["name"]) + m.group(4), text)


def plot(path: str = PLOT) -> None:
    """A panel per task: each run's seed-mean (solid) and range (band), each anchor's (dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(dict.fromkeys(r.task for r in RUNS))
    fig, axes = plt.subplots(1, len(tasks), figsize=(5.2 * len(tasks), 3.8), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        for i, c in enumerate(x for x in RUNS + ANCHORS if x.task == task):
            steps, v = common(read(c))
            ours = c in RUNS
            style = dict(color=f"C{i}", ls="-" if ours else "--", lw=1.6 if ours else 1.2)
            label = f"{c.label} ({seeds_text(v.shape[0])})"
            if len(steps) == 1:  # a published figure: one point per seed
                ax.plot([steps[0]] * v.shape[0], v[:, 0], "o", color=f"C{i}", label=label)
                continue
            ax.plot(steps, v.mean(0), label=label, **style)
            if v.shape[0] > 1:
                ax.fill_between(steps, v.min(0), v.max(0), color=f"C{i}", alpha=0.15)
        ax.set_title(f"the Ant, task {task}")
        ax.set_xlabel("env steps")
        ax.set_ylabel("evaluation return (10 episodes)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80, metadata={"Software": None})
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--check", action="store_true", help="exit 1 if a block differs from its data (writes nothing)")
    a = p.parse_args(argv)
    with open(README, encoding="utf-8") as f:
        text = f.read()
    names = [m["name"] for m in BLOCK.finditer(text)]
    from rows import check_or_rewrite  # a sibling, standard library only

    stale_names = [f"the block '{name}'" for name in stale(text)] if a.check else []
    rc, changed = check_or_rewrite(README, text, a.check, stale_names, rewrite, "readme_figures.py")
    if a.check:
        return rc
    plot()
    print(f"{README}: blocks {', '.join(names)}: {'rewritten' if changed else 'already current'}; wrote {PLOT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
