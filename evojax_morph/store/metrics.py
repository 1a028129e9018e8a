"""``RUN/metrics.csv``: one row per generation (best, mean and Ant fitness, wall time, env
steps, diversity), added or replaced as each generation is written.
"""

from __future__ import annotations

import os

from evojax_morph.files import atomic_write
from evojax_morph.store.formats import csv_text, float_text, parse_float, parse_int, read_csv, step_text
from evojax_morph.store.rundir import METRICS

METRICS_FIELDS = ("generation", "best_fitness", "mean_fitness", "ant_fitness", "wall_s", "env_steps",
                  "distinct_legs", "distinct_joints", "genome_distance")
METRICS_FIELDS_V1 = METRICS_FIELDS[:6]  # metrics.csv before the diversity columns


def write_metrics(
    run_dir: str | os.PathLike,
    generation: int,
    best_fitness: float,
    mean_fitness: float,
    ant_fitness: float,
    wall_s: float,
    env_steps: int,
    diversity: dict | None = None,
) -> str:
    """Add (or replace) generation's row of ``RUN/metrics.csv``; rows stay sorted.
    ``diversity``: :func:`evolve.diversity` of the generation's evolved bodies (None: NaN).
    An older file (without the diversity columns) is rewritten with them, NaN in its rows."""
    run_dir = os.fspath(run_dir)
    path = os.path.join(run_dir, METRICS)
    rows = {r["generation"]: r for r in read_metrics(run_dir)} if os.path.exists(path) else {}
    diversity = diversity or {}
    rows[int(generation)] = dict(
        generation=int(generation), best_fitness=float(best_fitness), mean_fitness=float(mean_fitness),
        ant_fitness=float(ant_fitness), wall_s=float(wall_s), env_steps=int(env_steps),
        **{f: float(diversity.get(f, float("nan"))) for f in METRICS_FIELDS[6:]},
    )
    out = [
        (r["generation"], float_text(r["best_fitness"]), float_text(r["mean_fitness"]), float_text(r["ant_fitness"]), float_text(r["wall_s"]),
         r["env_steps"], *(step_text(r[f]) for f in METRICS_FIELDS[6:8]), float_text(r["genome_distance"]))
        for _, r in sorted(rows.items())
    ]
    os.makedirs(run_dir, exist_ok=True)
    atomic_write(path, csv_text(METRICS_FIELDS, out))
    return path


def read_metrics(run_dir: str | os.PathLike) -> list[dict]:
    """Rows of ``RUN/metrics.csv`` as dicts (generation and env_steps ints, others floats;
    the diversity columns NaN where unknown: in a file written before them, every row)."""
    path = os.path.join(os.fspath(run_dir), METRICS)
    out = []
    for k, r in enumerate(read_csv(path, METRICS_FIELDS, METRICS_FIELDS_V1)):
        row = {f: parse_float(r.get(f, "nan"), path, k) for f in METRICS_FIELDS if f not in ("generation", "env_steps")}
        row["generation"], row["env_steps"] = parse_int(r["generation"], path, k), parse_int(r["env_steps"], path, k)
        out.append({f: row[f] for f in METRICS_FIELDS})
    return out
