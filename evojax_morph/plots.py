"""Figures of a run directory (PNG through matplotlib's Agg canvas; no display needed).

* :func:`fitness_curves` — the paper's figure: evaluation return against env steps, one
  line per body of a generation, baselines dashed, the fittest evolved body in bold.
  Written to ``RUN/gen_GGG/fitness_curves.png``.
* :func:`best_vs_ant` — best (and mean) evolved fitness per generation against the Ant
  baseline's fitness. Written to ``RUN/best_vs_ant.png``.

Both read only what :mod:`evojax_morph.rundir` wrote (fitness.csv and curves.csv), so they
can be regenerated at any time: ``python -m evojax_morph.plots RUN_DIR``.
"""

from __future__ import annotations

import argparse
import io
import os
import sys

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from evojax_morph import rundir as R

_LEGEND_MAX = 12  # bodies labelled individually up to this many


def _save(fig: Figure, path: str) -> str:
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    R._atomic_write(path, buf.getvalue())
    return path


def _finite(x: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(x), x, np.nan)


def fitness_curves(run_dir: str | os.PathLike, gen: int, out: str | None = None) -> str:
    """Plot eval return over training for every body of generation ``gen``; returns the PNG path."""
    g = R.load_generation(run_dir, gen)
    path = out or os.path.join(R.gen_dir(run_dir, gen), "fitness_curves.png")
    fig = Figure(figsize=(8, 5))
    ax = fig.add_subplot()
    evolved = [i for i in range(g.size) if g.roles[i] == R.ROLE_EVOLVED]
    best = g.best(R.ROLE_EVOLVED) if evolved else None
    cmap = matplotlib.colormaps["tab20"]
    label_all = g.size <= _LEGEND_MAX
    for i in range(g.size):
        ok = ~np.isnan(g.env_steps[i])
        x, y = g.env_steps[i][ok], _finite(g.curves[i][ok])
        if len(x) == 0:
            continue
        fit = g.fitness[i]
        baseline = g.roles[i] != R.ROLE_EVOLVED
        name = g.roles[i].split(":", 1)[1] if baseline and ":" in g.roles[i] else R.ind_name(i)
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
    ax.set_xlabel("env steps (per body)")
    ax.set_ylabel("evaluation return")
    ax.set_title(f"Generation {gen}: evaluation return per body ({g.size} bodies)")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best", ncol=2 if g.size > 6 else 1, title="body (fitness)", title_fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def best_vs_ant(run_dir: str | os.PathLike, out: str | None = None) -> str:
    """Plot best/mean evolved fitness and the Ant's fitness per generation; returns the PNG path."""
    run_dir = os.fspath(run_dir)
    gens = R.generations(run_dir)
    if not gens:
        raise R.RunDirError(f"{run_dir}: no complete generation to plot")
    best, mean, ant = [], [], []
    for gen in gens:
        g = R.load_generation(run_dir, gen)
        f = _finite(g.fitness)
        ev = np.array([f[i] for i in range(g.size) if g.roles[i] == R.ROLE_EVOLVED])
        a = np.array([f[i] for i in range(g.size) if g.roles[i] == R.ROLE_ANT])
        best.append(np.nanmax(ev) if len(ev) and not np.all(np.isnan(ev)) else np.nan)
        mean.append(np.nanmean(ev) if len(ev) and not np.all(np.isnan(ev)) else np.nan)
        ant.append(np.nanmax(a) if len(a) and not np.all(np.isnan(a)) else np.nan)
    path = out or os.path.join(run_dir, "best_vs_ant.png")
    fig = Figure(figsize=(7, 4.5))
    ax = fig.add_subplot()
    marker = "o" if len(gens) <= 50 else None
    ax.plot(gens, best, marker=marker, linewidth=2, label="best evolved")
    ax.plot(gens, mean, marker=marker, linewidth=1, alpha=0.6, label="mean evolved")
    if not np.all(np.isnan(ant)):
        ax.plot(gens, ant, color="black", linestyle="--", marker=marker, linewidth=1.8, label="Ant (baseline)")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness")
    ax.set_title("Best evolved body vs the hand-designed Ant")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    if len(gens) <= 20:
        ax.set_xticks(gens)
    fig.tight_layout()
    return _save(fig, path)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m evojax_morph.plots", description="(Re)draw a run directory's figures.")
    p.add_argument("run_dir")
    p.add_argument("--generation", type=int, help="only this generation's fitness curves (default: all)")
    args = p.parse_args(argv)
    try:
        gens = [args.generation] if args.generation is not None else R.generations(args.run_dir)
        for gen in gens:
            print(fitness_curves(args.run_dir, gen))
        if R.generations(args.run_dir):
            print(best_vs_ant(args.run_dir))
    except R.RunDirError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
