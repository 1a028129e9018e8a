"""A run directory's layout: the name of every file, what counts as a run directory and which
of its generations are complete.

Layout (``RUN`` is the run directory; ``GGG`` a zero-padded generation, ``II`` an
individual, both as written by :func:`gen_dir` / :func:`ind_name`)::

    RUN/config.json               resolved config (run_config.py: fields.to_dict, read back by fields.from_dict)
    RUN/checkpoint.json           the evolution state the next generation starts from (checkpoint.py)
    RUN/survivors_genNNN.npz      --run.survivors continue: the rows generation NNN continues from
    RUN/inherit_genNNN.npz        --run.inherit parent: the agents generation NNN's children start from
    RUN/.lock                     held (flock) by the run writing RUN; a second one is refused (lock.py)
    RUN/max_wall.json             the last --max-wall stop inside a generation: which, the budget, how many jobs
                                  in a row stopped in it (max_wall.py, for loop.stopping; absent if none)
    RUN/metrics.csv               (metrics.py) generation,best_fitness,mean_fitness,ant_fitness,wall_s,env_steps,
                                  distinct_legs,distinct_joints,genome_distance (evolve.diversity; files
                                  written before have the first six columns, read as NaN for the others)
    RUN/tb/                       TensorBoard scalars (tensorboard.py, for loop/progress.py)
    RUN/best_vs_ant.png           (figures.py)
    RUN/renders/, RUN/report.html (view/render.py, view/report.py)
    RUN/gen_GGG/                  one generation (generation.py):
    RUN/gen_GGG/ind_II.json       genome file (genome.dumps)
    RUN/gen_GGG/ind_II.xml        the genome's own MJCF (mjcf.to_mjcf(genome, physics))
    RUN/gen_GGG/curves.csv        individual,eval_index,env_steps,eval_return,fitness_return: each evaluation's
                                  mean training return and fitness return of the same episodes (env.fitness;
                                  what run.fitness ranks). Files written before have the first four columns:
                                  their eval_return is both
    RUN/gen_GGG/lineage.json      [{"index", "parents", "ops"}, ...]; a survivor: "ops": ["survivor"] (kept with
                                  its fitness: also "trained_in": the generation whose training its row is)
    RUN/gen_GGG/actors.npz        "ind_II/<param path joined by '/'>" -> float32 array (no pickle); with
                                  td3.obs_norm also "ind_II/obs_stats/mean" and ".../std" (obs,): what the actor
                                  normalises its observations by (absent in runs from before they were saved)
    RUN/gen_GGG/template.json     the padded template the generation trained in (template.TemplateSpec: the
                                  layout of its actors' observations and actions; absent in runs from before
                                  fitted templates: the full capacity template)
    RUN/gen_GGG/fitness.csv       individual,fitness,role,fitness_step,t0_return   (written last: marks the
                                  generation complete). fitness_step: the env step of the evaluation that gave
                                  the fitness under run.fitness (mean-last: the first averaged); t0_return: the
                                  fitness return of the evaluation at t = 0 (before any update); NaN where none. Files written before
                                  have the first three columns: both are then read off curves.csv
    RUN/gen_GGG/fitness_curves.png (figures.py)
    RUN/gen_GGG/so_far.csv        individual,role,eval_index,env_steps,eval_return,fitness_return: while the
                                  generation trains, every evaluation that has ended, rewritten after each
                                  evaluation chunk, so that a generation stopped before its end (--max-wall,
                                  Ctrl-C) still tells how its bodies were learning (the report's verdict);
                                  removed once the generation is written
    RUN/gen_GGG/paused.npz        a generation stopped between its chunks: its whole training state (store/paused.py:
                                  agents, the filled replay, env states, evaluations, keys), which --resume continues
                                  from when its bodies and settings match (run.pause_state); removed once written

Every file is written by ``files.atomic_write``, so a reader, a crash or a full disk leaves
the old file or the new one, never a part of one; ``fitness.csv`` is written last, so a
generation directory without it is an interrupted write and is not listed by
:func:`generations`. Nothing is pickled: JSON, CSV and ``numpy.savez`` of plain arrays,
read back with ``allow_pickle=False``.

Reading errors are :class:`RunDirError` with a one-line message that names the path.
"""

from __future__ import annotations

import os
import re

CONFIG = "config.json"
CHECKPOINT = "checkpoint.json"
LOCK = ".lock"
MAX_WALL = "max_wall.json"
METRICS = "metrics.csv"
TENSORBOARD = "tb"
RENDERS = "renders"
REPORT = "report.html"
BEST_VS_ANT = "best_vs_ant.png"
FITNESS = "fitness.csv"
CURVES = "curves.csv"
LINEAGE = "lineage.json"
TEMPLATE = "template.json"
ACTORS = "actors.npz"
FITNESS_CURVES = "fitness_curves.png"
SO_FAR = "so_far.csv"
PAUSED = "paused.npz"
ROLE_EVOLVED = "evolved"
ROLE_ANT = "baseline:ant"

_GEN_RE = re.compile(r"^gen_(\d+)$")
_SURVIVORS_RE = re.compile(r"^(?:survivors|inherit)_gen(\d+)\.npz$")


class RunDirError(Exception):
    """A directory is not a run directory, or one of its files is missing or damaged."""


# ---------------------------------------------------------------------------------------
# Names


def gen_dir(run_dir: str | os.PathLike, gen: int) -> str:
    return os.path.join(os.fspath(run_dir), f"gen_{gen:03d}")


def paused_path(run_dir: str | os.PathLike, gen: int) -> str:
    """``gen_GGG/paused.npz``: where a generation stopped between chunks keeps its state."""
    return os.path.join(gen_dir(run_dir, gen), PAUSED)


def remove_paused(run_dir: str | os.PathLike, gen: int) -> None:
    """The paused state, and a partial write of one a second Ctrl-C cut short (store/paused.py's tmp name)."""
    path = os.path.join(gen_dir(run_dir, gen), PAUSED)
    for p in (path, path + ".tmp.npz"):
        if os.path.exists(p):
            os.remove(p)


def ind_name(ind: int) -> str:
    return f"ind_{ind:02d}"


def run_file(run_dir: str | os.PathLike, name: str) -> str:
    """``RUN/name`` for a file named above (CONFIG, CHECKPOINT, METRICS, TENSORBOARD, ...)."""
    return os.path.join(os.fspath(run_dir), name)


def survivors_path(run_dir: str | os.PathLike, generation: int) -> str:
    return os.path.join(os.fspath(run_dir), f"survivors_gen{generation:03d}.npz")


def inherit_path(run_dir: str | os.PathLike, generation: int) -> str:
    return os.path.join(os.fspath(run_dir), f"inherit_gen{generation:03d}.npz")


def remove_survivors_before(run_dir: str | os.PathLike, generation: int) -> None:
    """Delete the survivors (and inherit) files of generations before ``generation`` (the
    checkpoint has moved on)."""
    for name in os.listdir(run_dir):
        m = _SURVIVORS_RE.match(name)
        if m and int(m.group(1)) < generation:
            os.remove(os.path.join(run_dir, name))


def check_run_dir(run_dir: str | os.PathLike) -> str:
    """The path, if it is a run directory (a directory holding config.json)."""
    run_dir = os.fspath(run_dir)
    if not os.path.isdir(run_dir):
        what = "it is not a directory" if os.path.exists(run_dir) else "no such directory"
        raise RunDirError(f"{run_dir}: not a run directory ({what})")
    if not os.path.isfile(os.path.join(run_dir, CONFIG)):
        raise RunDirError(f"{run_dir}: not a run directory (no {CONFIG})")
    return run_dir


def generations(run_dir: str | os.PathLike) -> list[int]:
    """Complete generations (those with fitness.csv), ascending."""
    run_dir = check_run_dir(run_dir)
    out = []
    for name in os.listdir(run_dir):
        m = _GEN_RE.match(name)
        if m and os.path.isfile(os.path.join(run_dir, name, FITNESS)):
            out.append(int(m.group(1)))
    return sorted(out)


def last_generation(run_dir: str | os.PathLike) -> int:
    gens = generations(run_dir)
    if not gens:
        raise RunDirError(f"{os.fspath(run_dir)}: no complete generation yet (no gen_*/{FITNESS})")
    return gens[-1]


def generation_dir(run_dir: str | os.PathLike, gen: int) -> str:
    run_dir = check_run_dir(run_dir)
    d = gen_dir(run_dir, gen)
    if gen < 0 or not os.path.isfile(os.path.join(d, FITNESS)):
        have = generations(run_dir)
        listing = f"generations: {have[0]}..{have[-1]}" if have else "no complete generation yet"
        where = d if gen >= 0 else f"{run_dir}: generation {gen}"  # not a gen_-01 that nothing names
        raise RunDirError(f"{where}: no such generation ({listing})")
    return d
