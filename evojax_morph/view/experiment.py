"""The paper's experiment from its runs' directories: a table row per run (its best evolved body
against the Ant of the same generation, that ratio against the paper's 0.70x, whether it beats
its own generation 0, its wall time), whether macro mutation helps, a plot of each run's fitness
per generation and each best body's still and GIF (or the ``render`` command that makes them).

    python -m evojax_morph experiment RUN_DIR [RUN_DIR ...] --label L [--label L ...] [--device D ...] [--out DIR]

writes ``DIR/experiment.md`` (the block, to paste into a README) and ``DIR/experiment.png``.
A run is read with :func:`evojax_morph.view.query.summary` (fitness.csv and metrics.csv) and
:func:`evojax_morph.store.run_config.read_config`; a run directory that is not one, or holds no
complete generation, raises :class:`~evojax_morph.store.rundir.RunDirError` naming it.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from typing import Sequence

import numpy as np

from evojax_morph.store import rundir
from evojax_morph.store.run_config import read_config
from evojax_morph.store.summary import best_over_ant
from evojax_morph.view import query

PAPER_RATIO = 0.70  # the paper's best evolved body over the Ant: about 2100 against 3000
NOT_RECORDED = "not recorded by the run"
BEGIN, END = "<!-- evojax_morph experiment -->\n", "<!-- /evojax_morph experiment -->\n"


@dataclasses.dataclass(frozen=True)
class Generation:
    """One complete generation of a run under the run's own fitness: the fittest evolved body
    (``best``, its index ``individual``), the evolved bodies' mean and the Ant's (NaN: none)."""

    generation: int
    individual: int | None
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


def _nan(x: float | None) -> float:
    return math.nan if x is None else float(x)


def read_arm(run_dir: str, label: str, device: str | None = None) -> Arm:
    """The :class:`Arm` of ``run_dir``; RunDirError naming it when it is not a run directory,
    a file of it is damaged, or it holds no complete generation."""
    config = read_config(run_dir)
    rows = query.summary(run_dir)
    if not rows:
        raise rundir.RunDirError(f"{run_dir}: no complete generation (no gen_GGG/{rundir.FITNESS}): "
                                 "nothing to report yet")
    gens = tuple(Generation(r["generation"], r["best_individual"], _nan(r["best_fitness"]), _nan(r["mean_fitness"]),
                            _nan(r["ant_fitness"])) for r in rows)
    return Arm(label, os.fspath(run_dir), config, gens, wall_of(rows), device)


def wall_of(rows: Sequence[dict]) -> float | None:
    """The sum of metrics.csv's wall_s (each generation's training, compilation included) over
    :func:`query.summary`'s rows; None where a row has none (no metrics.csv, or not that row)."""
    walls = [r["wall_s"] for r in rows]
    return float(sum(walls)) if all(w is not None and math.isfinite(w) for w in walls) else None


def num(x: float) -> str:
    """A fitness as the table gives it: 1 decimal below 100, whole with thousands above."""
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.1f}"


def seeds_text(n: int) -> str:
    return f"{n} seed{'s' if n != 1 else ''}"


def ratio_text(best: float, ant: float) -> str:
    r = best_over_ant(best, ant)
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


def experiment_rows(arms: Sequence[Arm]) -> list[str]:
    """The table's lines: its head, then a row per run."""
    out = ["| run | generations | best evolved (gen, body) | the Ant, same gen | evolved/Ant | against the paper's "
           "0.70x | beats its gen 0? | wall (metrics.csv) | GPU |", "|---|---|---|---|---|---|---|---|---|"]
    for a in arms:
        t = a.top
        r = best_over_ant(t.best, t.ant)
        against = f"{r / PAPER_RATIO:.2f} of it" if r is not None else "n/a"
        out.append(f"| {a.label} | {len(a.generations)} of {a.config['run']['generations']} | **{num(t.best)}** "
                   f"(gen {t.generation}, ind {t.individual}) | {num(t.ant)} | **{ratio_text(t.best, t.ant)}** | "
                   f"{against} | {beats_gen0(a)} | {wall_text(a)} | {a.device or NOT_RECORDED} |")
    return out


def fitness_line(arms: Sequence[Arm]) -> str:
    """What each run ranks by, read from its config.json: its evolved bodies and its Ant train in
    the same batch and are ranked by the same rule, so the ratio compares like with like."""
    def one(a: Arm) -> str:
        weights = {k: v for k, v in (a.config["env"].get("fitness") or {}).items() if v is not None}
        scored = ", ".join(f"{k} {v:g}" for k, v in weights.items()) if weights else "its training reward"
        return (f"{a.label}: task `{a.config['env']['task']}`, `run.fitness {query.fitness_rule(a.config)}` "
                f"of episodes scored by {scored}")

    return ("The same fitness for both: each run's evolved bodies and its Ant train in one batch and are ranked "
            f"by one rule ({'; '.join(one(a) for a in arms)}).\n")


def macro_line(arms: Sequence[Arm]) -> str:
    """Whether macro mutation helps: the macro arms' best/Ant against the micro arms', and on
    how many seeds (run.seed) each rests."""
    by = {k: [a for a in arms if a.kind == k] for k in ("micro", "macro")}
    if not by["micro"] or not by["macro"]:
        return "Macro mutation: not compared (needs a micro-only run and a micro + macro run).\n"
    ratios = {k: [best_over_ant(a.top.best, a.top.ant) for a in v] for k, v in by.items()}
    if any(r is None for v in ratios.values() for r in v):
        return "Macro mutation: not compared (a run's Ant fitness is <= 0).\n"
    m = {k: float(np.mean(v)) for k, v in ratios.items()}
    seeds = {k: len({a.config["run"]["seed"] for a in v}) for k, v in by.items()}
    verdict = "helps" if m["macro"] > m["micro"] else "does not help"
    return (f"Macro mutation {verdict} here: best/Ant {m['macro']:.2f} with micro + macro against {m['micro']:.2f} "
            f"with micro only (the paper: 2100 against 1100), on {seeds_text(seeds['macro'])} of micro + macro "
            f"and {seeds_text(seeds['micro'])} of micro only (distinct run.seed).\n")


def slug(label: str) -> str:
    return re.sub(r"[^\w-]+", "-", label).strip("-").lower() or "run"


def render_command(a: Arm, out: str) -> tuple[str, str]:
    """(the render command of the arm's best body, the stem of the still and GIF it writes:
    render writes OUT/gen_GGG_ind_II.png and .gif)."""
    t, d = a.top, os.path.join(out, slug(a.label))
    stem = os.path.join(d, f"gen_{t.generation:03d}_ind_{t.individual:02d}")
    return (f"python -m evojax_morph render {a.run_dir} --generation {t.generation} --individual {t.individual} "
            f"--out {d}"), stem


def link(path: str) -> str:
    """A path as the block links it: from the current directory where it lies under it (run
    from a repository's root, the block pastes into its README), else absolute."""
    path, here = os.path.abspath(path), os.getcwd()
    return os.path.relpath(path, here) if path.startswith(here + os.sep) else path


def experiment_block(arms: Sequence[Arm], out: str) -> str:
    """The Results block: the table, the fitness and macro lines, the plot and each best body's
    still and GIF (those rendered already; the others: the command that makes them)."""
    lines = experiment_rows(arms) + ["", fitness_line(arms).rstrip(), "", macro_line(arms).rstrip(), "",
                                     f"![best and mean evolved fitness per generation beside the Ant's]"
                                     f"({link(os.path.join(out, 'experiment.png'))})", ""]
    for a in arms:
        cmd, stem = render_command(a, out)
        if os.path.exists(stem + ".png") and os.path.exists(stem + ".gif"):
            lines += [f"![{a.label}: the best body]({link(stem + '.png')}) ![{a.label}: its policy]"
                      f"({link(stem + '.gif')})", ""]
        else:
            lines += [f"{a.label}: not rendered yet (`{cmd}`)", ""]
    return "\n".join(lines).rstrip() + "\n"


def experiment_plot(arms: Sequence[Arm], path: str) -> None:
    """A panel per run: the best and mean evolved fitness and the Ant's, per generation (PNG)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.2 * len(arms), 3.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(arms), squeeze=False, sharey=True)
    for ax, a in zip(axes[0], arms):
        x = [g.generation for g in a.generations]
        finite = [[v if np.isfinite(v) else np.nan for v in vs] for vs in
                  ([g.best for g in a.generations], [g.mean for g in a.generations], [g.ant for g in a.generations])]
        ax.plot(x, finite[0], "o-", color="C0", label="best evolved")
        ax.plot(x, finite[1], "s--", color="C0", alpha=0.6, label="mean evolved")
        ax.plot(x, finite[2], "^-", color="C3", label="the Ant")
        ax.set_title(a.label, fontsize=9)
        ax.set_xlabel("generation")
        ax.set_xticks(x)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("fitness (the run's rule)")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80, metadata={"Software": None})


def write(arms: Sequence[Arm], out: str) -> tuple[str, str]:
    """Write OUT/experiment.md (the block between BEGIN and END) and OUT/experiment.png; their paths."""
    os.makedirs(out, exist_ok=True)
    png, md = os.path.join(out, "experiment.png"), os.path.join(out, "experiment.md")
    experiment_plot(arms, png)
    with open(md, "w", encoding="utf-8") as f:
        f.write(BEGIN + experiment_block(arms, out) + END)
    return md, png
