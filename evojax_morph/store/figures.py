"""Figures of a run directory (PNG through matplotlib's Agg canvas; no display needed).

* :func:`fitness_curves` — the paper's figure: evaluation return against env steps, one
  line per body of a generation, baselines dashed, the fittest evolved body in bold.
  Written to ``RUN/gen_GGG/fitness_curves.png``.
* :func:`best_vs_ant` — best (and mean) evolved fitness per generation against the Ant
  baseline's fitness. Written to ``RUN/best_vs_ant.png``.

Both read only a generation's files (fitness.csv and curves.csv, ``generation.py``), so they
can be redrawn at any time (``view.draw`` redraws them into memory for the report); their
numbers and titles are the generation's summary (``summary.py``), as everywhere else.
"""

from __future__ import annotations

import io
import os

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from evojax_morph import files
from evojax_morph.store import rundir
from evojax_morph.store.generation import load_generation
from evojax_morph.store.summary import ant_comparison, summarize

_LEGEND_MAX = 12  # bodies labelled individually up to this many


def _save(fig: Figure, path: str) -> str:
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    files.atomic_write(path, buf.getvalue())
    return path


def _finite(x: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(x), x, np.nan)


def fitness_curves(run_dir: str | os.PathLike, gen: int, out: str | None = None) -> str:
    """Plot eval return over training for every body of generation ``gen`` (the fitness return;
    where env.fitness scores otherwise, the best's and the baselines' training returns dotted
    beside theirs); returns the PNG path."""
    path = out or os.path.join(rundir.gen_dir(run_dir, gen), rundir.FITNESS_CURVES)
    return _save(fitness_curves_figure(run_dir, gen), path)


def fitness_curves_figure(run_dir: str | os.PathLike, gen: int) -> Figure:
    """The figure of :func:`fitness_curves`, not saved."""
    g = load_generation(run_dir, gen)
    fig = Figure(figsize=(8, 5))
    ax = fig.add_subplot()
    s = summarize(g.fitness, g.roles)
    best = s.best_index
    cmap = matplotlib.colormaps["tab20"]
    label_all = g.size <= _LEGEND_MAX
    # the training return is drawn too (dotted, the best and the baselines) where env.fitness scores otherwise
    scored = g.scored
    for i in range(g.size):
        ok = ~np.isnan(g.env_steps[i])
        x, y = g.env_steps[i][ok], _finite(g.curves[i][ok])
        if len(x) == 0:
            continue
        fit = g.fitness[i]
        baseline = g.roles[i] != rundir.ROLE_EVOLVED
        name = g.roles[i].split(":", 1)[1] if baseline and ":" in g.roles[i] else rundir.ind_name(i)
        label = f"{name} ({fit:.0f})" if np.isfinite(fit) else f"{name} (n/a)"
        style = dict(marker="." if len(x) < 30 else None, linewidth=1.2)
        if baseline:
            style.update(color="black", linestyle="--", linewidth=1.8)
        else:
            style.update(color=cmap(i % 20), alpha=0.85)
            if i == best:
                style.update(linewidth=2.6, alpha=1.0)
                label += " best"
        show = label_all or baseline or i == best
        ax.plot(x, y, label=label if show else None, **style)
        if scored and (baseline or i == best):
            ax.plot(x, _finite(g.train_curves[i][ok]), label=f"{name} training return",
                    **{**style, "linestyle": ":", "linewidth": 1.2, "marker": None})
    what = "fitness return" if scored else "evaluation return"
    ax.set_xlabel("env steps (per body)")
    ax.set_ylabel(what + (" (dotted: training return)" if scored else ""))
    title = f"Generation {gen}: {what} per body ({g.size} bodies)"
    if best is not None and rundir.ROLE_ANT in g.roles:
        title += f"\n{s.versus}"
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best", ncol=2 if g.size > 6 else 1, title="body (fitness)", title_fontsize=7)
    fig.tight_layout()
    return fig


def best_vs_ant(run_dir: str | os.PathLike, out: str | None = None) -> str:
    """Plot best/mean evolved fitness and the Ant's fitness per generation; returns the PNG path."""
    return _save(best_vs_ant_figure(run_dir), out or rundir.run_file(run_dir, rundir.BEST_VS_ANT))


def best_vs_ant_figure(run_dir: str | os.PathLike) -> Figure:
    """The figure of :func:`best_vs_ant`, not saved."""
    run_dir = os.fspath(run_dir)
    gens = rundir.generations(run_dir)
    if not gens:
        raise rundir.RunDirError(f"{run_dir}: no complete generation to plot")
    best, mean, ant = [], [], []
    for gen in gens:
        g = load_generation(run_dir, gen)
        s = summarize(g.fitness, g.roles)
        for series, value in ((best, s.best), (mean, s.mean), (ant, s.ant)):
            series.append(value if np.isfinite(value) else np.nan)  # NaN: nothing to draw there
    fig = Figure(figsize=(7, 4.5))
    ax = fig.add_subplot()
    marker = "o" if len(gens) <= 50 else None
    ax.plot(gens, best, marker=marker, linewidth=2, label="best evolved")
    ax.plot(gens, mean, marker=marker, linewidth=1, alpha=0.6, label="mean evolved")
    if not np.all(np.isnan(ant)):
        ax.plot(gens, ant, color="black", linestyle="--", marker=marker, linewidth=1.8, label="Ant (baseline)")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness")
    title = "Best evolved body vs the hand-designed Ant"
    if not np.all(np.isnan(ant)):
        title += f"\ngeneration {gens[-1]}: {ant_comparison(best[-1], ant[-1])}"
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    if len(gens) <= 20:
        ax.set_xticks(gens)
    fig.tight_layout()
    return fig
