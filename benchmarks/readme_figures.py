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

The paper's experiment, from its run directories (not yet a block of README.md: its runs are
to come; see :func:`experiment_main`)::

    python benchmarks/readme_figures.py experiment RUN_DIR [RUN_DIR ...] --label L [--label L ...]
        [--device D ...] [--out DIR]

writes ``DIR/experiment.md`` (a block ``experiment``: a table row per run, the plot, the renders
that exist) and ``DIR/experiment.png``, and prints the ``render`` commands for the best bodies.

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


# ---------------------------------------------------------------------------------------
# The paper's experiment: its arms' run directories as a table, a plot and render commands

PAPER_RATIO = 0.70  # the paper's best evolved body over the Ant: about 2100 against 3000
NOT_RECORDED = "not recorded by the run"


@dataclasses.dataclass(frozen=True)
class Generation:
    """One complete generation of a run under the run's own fitness: the fittest evolved body
    (``best``, its index ``individual``), the evolved bodies' mean and the Ant's."""

    generation: int
    individual: int
    best: float
    mean: float
    ant: float


@dataclasses.dataclass(frozen=True)
class Arm:
    """One run of the experiment: its label, directory, config.json (a dict), its complete
    generations in order, the sum of metrics.csv's wall_s over them (None: not recorded) and
    the GPU it ran on as given on the command line (None: not given)."""

    label: str
    run_dir: str
    config: dict
    generations: tuple[Generation, ...]
    wall_s: float | None
    device: str | None

    @property
    def top(self) -> Generation:
        """The generation holding the best evolved body of the run (ties: the earlier)."""
        return max(self.generations, key=lambda g: (np.nan_to_num(g.best, nan=-np.inf), -g.generation))

    @property
    def kind(self) -> str:
        """seeded, micro (macro mutation off) or macro: which arm of the experiment it is."""
        ev = self.config["evolve"]
        return "seeded" if ev.get("seed_genomes") else "micro" if ev["p_macro"] == 0 else "macro"


def read_arm(run_dir: str, label: str, device: str | None = None) -> Arm:
    """The :class:`Arm` of ``run_dir``, read through the public API (generations,
    load_generation) and the store's summary of a generation; SystemExit with one line when it
    is not a run directory or holds no complete generation."""
    import evojax_morph as em

    try:
        done = em.generations(run_dir)
        with open(os.path.join(run_dir, "config.json"), encoding="utf-8") as f:
            config = json.load(f)
        gens = []
        for g in done:
            r = em.load_generation(run_dir, g)
            s = em.summarize(r.fitness, r.roles)
            gens.append(Generation(g, s.best_index, s.best, s.mean, s.ant))
    except em.RunDirError as e:  # its message names the path
        raise SystemExit(f"error: {' '.join(str(e).split())}") from None
    except (OSError, ValueError) as e:
        raise SystemExit(f"error: {run_dir}: {' '.join(str(e).split())}") from None
    if not gens:
        raise SystemExit(f"error: {run_dir}: no complete generation (no gen_GGG/fitness.csv): nothing to report yet")
    return Arm(label, run_dir, config, tuple(gens), wall_of(run_dir, done), device)


def wall_of(run_dir: str, done: list[int]) -> float | None:
    """The sum of metrics.csv's wall_s (each generation's training, compilation included) over
    the complete generations ``done``; None where the file lacks one of them."""
    try:
        with open(os.path.join(run_dir, "metrics.csv"), newline="", encoding="utf-8") as f:
            wall = {int(r["generation"]): float(r["wall_s"]) for r in csv.DictReader(f)}
    except (OSError, KeyError, ValueError):
        return None
    return sum(wall[g] for g in done) if all(g in wall and np.isfinite(wall[g]) for g in done) else None


def ratio(best: float, ant: float) -> float | None:
    """best / Ant where both are finite and the Ant's > 0 (else a ratio of returns means nothing)."""
    return best / ant if np.isfinite(best) and np.isfinite(ant) and ant > 0 else None


def ratio_text(best: float, ant: float) -> str:
    r = ratio(best, ant)
    return f"{r:.2f}x" if r is not None else "n/a (Ant <= 0)"


def wall_text(a: Arm) -> str:
    return NOT_RECORDED if a.wall_s is None else f"{a.wall_s / 60:.1f} min"


def beats_gen0(a: Arm) -> str:
    """Whether the run's best body beats generation 0's best by fitness, with best/Ant of both
    generations beside (under the linear budget a later generation trains longer; the Ant,
    trained in the same batch, shows how much that alone gives)."""
    first, top = a.generations[0], a.top
    if len(a.generations) == 1:
        return "n/a: only generation 0 is done"
    if top.generation == first.generation:
        return f"no: its best body is in generation 0 ({num(first.best)})"
    return (f"yes: {num(top.best)} in gen {top.generation} against {num(first.best)} in gen 0 (best/Ant "
            f"{ratio_text(first.best, first.ant)} and {ratio_text(top.best, top.ant)})")


def experiment_rows(arms: list[Arm]) -> list[str]:
    out = ["| run | generations | best evolved (gen, body) | the Ant, same gen | evolved/Ant | against the paper's "
           "0.70x | beats its gen 0? | wall (metrics.csv) | GPU |", "|---|---|---|---|---|---|---|---|---|"]
    for a in arms:
        t = a.top
        r = ratio(t.best, t.ant)
        against = f"{r / PAPER_RATIO:.2f} of it" if r is not None else "n/a"
        out.append(f"| {a.label} | {len(a.generations)} of {a.config['run']['generations']} | **{num(t.best)}** "
                   f"(gen {t.generation}, ind {t.individual}) | {num(t.ant)} | **{ratio_text(t.best, t.ant)}** | "
                   f"{against} | {beats_gen0(a)} | {wall_text(a)} | {a.device or NOT_RECORDED} |")
    return out


def fitness_line(arms: list[Arm]) -> str:
    """What each run ranks by, read from its config.json: its evolved bodies and its Ant train in
    the same batch and are ranked by the same rule, so the ratio compares like with like."""
    def one(a: Arm) -> str:
        weights = {k: v for k, v in (a.config["env"].get("fitness") or {}).items() if v is not None}
        scored = ", ".join(f"{k} {v:g}" for k, v in weights.items()) if weights else "its training reward"
        return (f"{a.label}: task `{a.config['env']['task']}`, `run.fitness {a.config['run']['fitness']}` "
                f"of episodes scored by {scored}")

    return ("The same fitness for both: each run's evolved bodies and its Ant train in one batch and are ranked "
            f"by one rule ({'; '.join(one(a) for a in arms)}).\n")


def macro_line(arms: list[Arm]) -> str:
    """Whether macro mutation helps: the macro arms' best/Ant against the micro arms', and on
    how many seeds (run.seed) each rests."""
    by = {k: [a for a in arms if a.kind == k] for k in ("micro", "macro")}
    if not by["micro"] or not by["macro"]:
        return "Macro mutation: not compared (needs a micro-only run and a micro + macro run).\n"
    mean = {k: [ratio(a.top.best, a.top.ant) for a in v] for k, v in by.items()}
    if any(r is None for v in mean.values() for r in v):
        return "Macro mutation: not compared (a run's Ant fitness is <= 0).\n"
    m = {k: float(np.mean(v)) for k, v in mean.items()}
    seeds = {k: len({a.config["run"]["seed"] for a in v}) for k, v in by.items()}
    verdict = "helps" if m["macro"] > m["micro"] else "does not help"
    return (f"Macro mutation {verdict} here: best/Ant {m['macro']:.2f} with micro + macro against {m['micro']:.2f} "
            f"with micro only (the paper: 2100 against 1100), on {seeds_text(seeds['macro'])} of micro + macro "
            f"and {seeds_text(seeds['micro'])} of micro only (distinct run.seed).\n")


def slug(label: str) -> str:
    return re.sub(r"[^\w-]+", "-", label).strip("-").lower() or "run"


def render_command(a: Arm, out: str) -> tuple[str, str]:
    """(the render command of the arm's best body, the stem of the still and GIF it writes)."""
    t, d = a.top, os.path.join(out, slug(a.label))
    stem = os.path.join(d, f"gen_{t.generation:03d}_ind_{t.individual:02d}")
    return (f"python -m evojax_morph render {a.run_dir} --generation {t.generation} --individual {t.individual} "
            f"--out {d}"), stem


def experiment_block(arms: list[Arm], out: str) -> str:
    """The Results block: the table, the macro line, the plot and each best body's still and GIF
    (those rendered already; the others: the command that makes them)."""
    lines = experiment_rows(arms) + ["", fitness_line(arms).rstrip(), "", macro_line(arms).rstrip(), "",
                                     f"![best and mean evolved fitness per generation beside the Ant's]"
                                     f"({_rel(os.path.join(out, 'experiment.png'))})", ""]
    for a in arms:
        cmd, stem = render_command(a, out)
        if os.path.exists(stem + ".png") and os.path.exists(stem + ".gif"):
            still, gif = _rel(stem + ".png"), _rel(stem + ".gif")
            lines += [f"![{a.label}: the best body]({still}) ![{a.label}: its policy]({gif})", ""]
        else:
            lines += [f"{a.label}: not rendered yet (`{cmd}`)", ""]
    return "\n".join(lines).rstrip() + "\n"


def _rel(path: str) -> str:
    """A path as the README links it: from the repository root where it lies under it."""
    path = os.path.abspath(path)
    return os.path.relpath(path, ROOT) if path.startswith(ROOT + os.sep) else path


def experiment_plot(arms: list[Arm], path: str) -> None:
    """A panel per run: the best and mean evolved fitness and the Ant's, per generation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(arms), figsize=(4.2 * len(arms), 3.4), squeeze=False, sharey=True)
    for ax, a in zip(axes[0], arms):
        x = [g.generation for g in a.generations]
        ax.plot(x, [g.best for g in a.generations], "o-", color="C0", label="best evolved")
        ax.plot(x, [g.mean if np.isfinite(g.mean) else np.nan for g in a.generations], "s--", color="C0",
                alpha=0.6, label="mean evolved")
        ax.plot(x, [g.ant for g in a.generations], "^-", color="C3", label="the Ant")
        ax.set_title(a.label, fontsize=9)
        ax.set_xlabel("generation")
        ax.set_xticks(x)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("fitness (the run's rule)")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80, metadata={"Software": None})
    plt.close(fig)


def experiment_main(argv: list[str]) -> int:
    """``experiment RUN_DIR ... --label L ...``: DIR/experiment.md and DIR/experiment.png of the
    runs, and the render commands of their best bodies. Bad input: one line, exit 2."""
    p = argparse.ArgumentParser(prog="python benchmarks/readme_figures.py experiment",
                                description="The paper's experiment's Results block from its run directories.")
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    p.add_argument("--label", action="append", required=True, help="one per RUN_DIR, in order (e.g. paper-micro)")
    p.add_argument("--device", action="append", help="the GPU each run ran on, one per RUN_DIR (a run records none)")
    p.add_argument("--out", default=os.path.join(HERE, "experiment"), help="where the block and plot go")
    a = p.parse_args(argv)
    if len(a.label) != len(a.run_dirs) or (a.device and len(a.device) != len(a.run_dirs)):
        p.error(f"{len(a.run_dirs)} RUN_DIRs need as many --label (got {len(a.label)}) and --device, if given")
    try:
        arms = [read_arm(d, lab, dev) for d, lab, dev in zip(a.run_dirs, a.label, a.device or [None] * len(a.label))]
    except SystemExit as e:
        print(e, file=sys.stderr)
        return 2
    os.makedirs(a.out, exist_ok=True)
    experiment_plot(arms, os.path.join(a.out, "experiment.png"))
    md = os.path.join(a.out, "experiment.md")
    with open(md, "w", encoding="utf-8") as f:
        f.write(f"<!-- readme_figures: experiment -->\n{experiment_block(arms, a.out)}<!-- /readme_figures -->\n")
    print(f"wrote {md} and {os.path.join(a.out, 'experiment.png')}; the best bodies' still and GIF:")
    for arm in arms:
        print("  " + render_command(arm, a.out)[0])
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["experiment"]:
        return experiment_main(argv[1:])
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
