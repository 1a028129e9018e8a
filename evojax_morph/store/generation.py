"""One generation's directory, ``RUN/gen_GGG/``: written by :func:`write_generation` from a
:class:`GenerationRecord` (every file atomically, ``fitness.csv`` last), read back as one by
:func:`load_generation`; :func:`load_template` and the actors (:func:`load_actor`,
:func:`load_actor_arrays`) read the rest. The files are listed in ``rundir.py``.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass

import numpy as np

from evojax_morph.body import genome as G
from evojax_morph.body import mjcf
from evojax_morph.body.template import TemplateSpec
from evojax_morph.errors import one_line
from evojax_morph.files import atomic_write, jsonable, write_json, write_npz
from evojax_morph.store.formats import csv_text, float_text, parse_float, parse_int, read_csv, read_json, step_text
from evojax_morph.store.run_config import run_capacity
from evojax_morph.store.rundir import (ACTORS, CURVES, FITNESS, LINEAGE, ROLE_EVOLVED, RunDirError, SO_FAR,
    TEMPLATE, gen_dir, generation_dir, ind_name)
from evojax_morph.td3 import fitness as F
from evojax_morph.td3.pytrees import flatten_with_paths

FITNESS_FIELDS = ("individual", "fitness", "role", "fitness_step", "t0_return")
FITNESS_FIELDS_V1 = FITNESS_FIELDS[:3]  # fitness.csv before the columns saying where each fitness came from
CURVES_FIELDS = ("individual", "eval_index", "env_steps", "eval_return", "fitness_return")
CURVES_FIELDS_V1 = CURVES_FIELDS[:4]  # curves.csv before the fitness return: it is then the training return
SO_FAR_FIELDS = ("individual", "role") + CURVES_FIELDS[1:]
# td3.obs_norm: the mean and std the actor reads its observations through, beside its params in
# actors.npz (ind_II/obs_stats/mean, .../std; each (obs,)): without them the saved actor would be
# fed raw observations it never saw in training. Runs from before, or without obs_norm, have none.
OBS_MEAN, OBS_STD = "obs_stats/mean", "obs_stats/std"
OBS_STATS = (OBS_MEAN, OBS_STD)


@dataclass(frozen=True)
class GenerationRecord:
    """One generation whole: what the loop hands to :func:`write_generation` and what
    :func:`load_generation` gives back. P individuals, n evaluations (a row with fewer is padded
    with NaN, "no evaluation"). Built from arrays of any numeric type; each field is normalised
    and checked here (ValueError), so a record that exists can be written."""

    generation: int
    genomes: list  # (P,) body.genome.Genome
    fitness: np.ndarray  # (P,) float64, under the run's fitness rule (computed once, by the learner)
    roles: list  # (P,) str: rundir.ROLE_EVOLVED or a baseline's role
    curves: np.ndarray  # (P, n) float64 each evaluation's fitness return (env.fitness: what run.fitness ranks)
    env_steps: np.ndarray  # (P, n) float64 env step of each evaluation; (n,) is broadcast
    lineage: list  # (P,) {"index", "parents", "ops"}
    fitness_step: np.ndarray | None = None  # (P,) env step of the evaluation that gave the fitness, NaN if none
    t0_return: np.ndarray | None = None  # (P,) the evaluation at t = 0, NaN if none
    template: TemplateSpec | None = None  # the padded template it trained in (None: the capacity's full one)
    actors: dict | None = None  # {param path: (P, ...) float32}; None when read back (load_actor reads one)
    run_dir: str = ""  # the run it was read from ("" for one not yet written)
    train_curves: np.ndarray | None = None  # (P, n) the same evaluations' training returns (None: curves)

    def __post_init__(self):
        P = len(self.genomes)
        if P < 1:
            raise ValueError("generation record: no genomes")
        put = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731  (frozen)
        put("genomes", list(self.genomes))
        put("fitness", _vector("fitness", self.fitness, P))
        curves = np.asarray(self.curves, dtype=np.float64)
        put("curves", curves[None] if curves.ndim == 1 and P == 1 else curves)
        if self.curves.ndim != 2 or self.curves.shape[0] != P:
            raise ValueError(f"generation record: curves has shape {self.curves.shape}, expected ({P}, n_evals)")
        try:
            put("env_steps", np.broadcast_to(np.asarray(self.env_steps, dtype=np.float64), self.curves.shape).copy())
        except ValueError:
            raise ValueError(f"generation record: env_steps has shape {np.shape(self.env_steps)}, expected "
                             f"({self.curves.shape[1]},) or {self.curves.shape}") from None
        train = self.curves if self.train_curves is None else np.asarray(self.train_curves, dtype=np.float64)
        if train.shape != self.curves.shape:
            raise ValueError(f"generation record: train_curves has shape {train.shape}, expected {self.curves.shape}")
        put("train_curves", train.copy())
        put("roles", [ROLE_EVOLVED] * P if self.roles is None else [str(r) for r in self.roles])
        if len(self.lineage) != P or len(self.roles) != P:
            raise ValueError(f"generation record: {P} genomes but {len(self.lineage)} lineage entries and "
                             f"{len(self.roles)} roles")
        bad = [r for r in self.roles if not r or any(c in r for c in ',\n\r"')]
        if bad:
            raise ValueError(f"generation record: bad role {bad[0]!r}")
        # a record from before the two columns: what its curves can tell (a maximum's step, t = 0)
        if self.fitness_step is None:
            put("fitness_step", F.step_of(self.fitness, self.curves, self.env_steps))
        if self.t0_return is None:
            put("t0_return", F.t0_returns(self.curves, self.env_steps))
        put("fitness_step", _vector("fitness_step", self.fitness_step, P))
        put("t0_return", _vector("t0_return", self.t0_return, P))
        if self.actors is not None:
            put("actors", _actor_arrays(self.actors, P))

    @property
    def size(self) -> int:
        return len(self.genomes)

    def best(self, role: str | None = None) -> int:
        """Index of the fittest individual (of ``role`` if given); NaN counts as -inf,
        ties go to the lower index."""
        f = np.where(np.isnan(self.fitness), -np.inf, self.fitness)
        idx = [i for i in range(self.size) if role is None or self.roles[i] == role]
        if not idx:
            raise RunDirError(f"{gen_dir(self.run_dir, self.generation)}: no individual with role {role!r}")
        return max(idx, key=lambda i: (f[i], -i))

    @property
    def scored(self) -> bool:
        """Whether the fitness returns differ from the training returns (env.fitness set a weight)."""
        return not np.array_equal(self.curves, self.train_curves, equal_nan=True)

    def train_return(self, ind: int) -> float:
        """The training return of the evaluation that gave the individual's fitness (at
        ``fitness_step``), NaN where there is none."""
        hit = np.flatnonzero(self.env_steps[ind] == self.fitness_step[ind]) if np.isfinite(self.fitness_step[ind]) else []
        return float(self.train_curves[ind, hit[0]]) if len(hit) else float("nan")

    def latest_eval(self, ind: int) -> tuple[float, float] | None:
        """(env_steps, eval_return) of the individual's last recorded evaluation, or None:
        its training return (the reward a replay of the policy sums)."""
        row = self.train_curves[ind]
        ok = np.nonzero(~np.isnan(self.env_steps[ind]) & ~np.isnan(row))[0]
        if len(ok) == 0:
            return None
        k = ok[-1]
        return float(self.env_steps[ind, k]), float(row[k])


def _vector(name: str, value, P: int) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape != (P,):
        raise ValueError(f"generation record: {name} has shape {v.shape}, expected ({P},)")
    return v


def _actor_arrays(actors, P: int) -> dict:
    """{param path: (P, ...) float32} of the actors' params (a pytree or such a dict already)."""
    names, leaves, _ = flatten_with_paths(actors)
    out = {}
    for name, leaf in zip(names, leaves):
        a = np.asarray(leaf)
        if a.ndim < 1 or a.shape[0] != P:
            raise ValueError(f"generation record: actor param {name!r} has shape {a.shape}, expected leading axis {P}")
        if not np.issubdtype(a.dtype, np.floating):
            raise ValueError(f"generation record: actor param {name!r} has dtype {a.dtype}, expected floats")
        out[name] = np.ascontiguousarray(a, dtype=np.float32)
    return out


def write_generation(run_dir: str | os.PathLike, record: GenerationRecord, physics: mjcf.Physics) -> str:
    """Write ``RUN/gen_GGG/`` of ``record`` (which must hold its actors); returns that directory.
    ``physics``: the run's ``EnvConfig.physics``, written into every ind_II.xml. Every file is
    written atomically, fitness.csv last: a generation without it is incomplete. Raises
    ValueError before anything is written when a genome cannot be compiled."""
    r, P = record, record.size
    if r.actors is None:
        raise ValueError("write_generation: the record holds no actors (a record read back cannot be rewritten)")
    arrays = {f"{ind_name(i)}/{name}": a[i] for name, a in r.actors.items() for i in range(P)}
    lineage_json = json.dumps([jsonable(dict(e)) for e in r.lineage], indent=1) + "\n"
    xmls = [mjcf.to_mjcf(g, physics) for g in r.genomes]  # fails before anything is written

    d = gen_dir(run_dir, r.generation)
    os.makedirs(d, exist_ok=True)
    stale = os.path.join(d, FITNESS)
    if os.path.exists(stale):  # rewriting a generation: it is incomplete until fitness.csv is back
        os.remove(stale)
    for i, (g, xml) in enumerate(zip(r.genomes, xmls)):
        atomic_write(os.path.join(d, ind_name(i) + ".json"), G.dumps(g))
        atomic_write(os.path.join(d, ind_name(i) + ".xml"), xml)
    write_npz(os.path.join(d, ACTORS), arrays)
    if r.template is not None:
        write_json(os.path.join(d, TEMPLATE), r.template.to_dict())
    atomic_write(os.path.join(d, LINEAGE), lineage_json)
    n = r.curves.shape[1]
    rows = [(i, k, step_text(r.env_steps[i, k]), float_text(r.train_curves[i, k]), float_text(r.curves[i, k]))
            for i in range(P) for k in range(n)]
    atomic_write(os.path.join(d, CURVES), csv_text(CURVES_FIELDS, rows))
    atomic_write(os.path.join(d, FITNESS), csv_text(FITNESS_FIELDS, [
        (i, float_text(r.fitness[i]), r.roles[i], step_text(r.fitness_step[i]), float_text(r.t0_return[i]))
        for i in range(P)]))
    return d


# ---------------------------------------------------------------------------------------
# Reading


def load_generation(run_dir: str | os.PathLike, gen: int) -> GenerationRecord:
    """Generation ``gen`` read back: genomes, fitness, roles, curves, lineage and where each
    fitness came from, with the template it recorded (its actors stay on disk: load_actor)."""
    run_dir = os.fspath(run_dir)
    d = generation_dir(run_dir, gen)
    capacity = run_capacity(run_dir)

    path = os.path.join(d, FITNESS)
    rows = read_csv(path, FITNESS_FIELDS, FITNESS_FIELDS_V1)
    P = len(rows)
    if P == 0:
        raise RunDirError(f"{path}: no individuals")
    fitness, roles = np.empty(P), []
    at, t0 = np.full(P, np.nan), np.full(P, np.nan)
    sourced = "t0_return" in rows[0]  # a file from before the two columns: read off the curves below
    for k, r in enumerate(rows):
        i = parse_int(r["individual"], path, k)
        if i != k:
            raise RunDirError(f"{path}: row {k + 2}: individual {i}, expected {k} (rows must be 0..P-1 in order)")
        fitness[k] = parse_float(r["fitness"], path, k)
        roles.append(r["role"])
        if sourced:
            at[k], t0[k] = parse_float(r["fitness_step"], path, k), parse_float(r["t0_return"], path, k)

    genomes = []
    for i in range(P):
        gp = os.path.join(d, ind_name(i) + ".json")
        if not os.path.isfile(gp):
            raise RunDirError(f"{gp}: missing genome file ({FITNESS} lists {P} individuals)")
        try:
            genomes.append(G.load(gp, capacity))
        except G.GenomeError as e:  # a field's error names the field; say which file too
            text = one_line(e)
            raise RunDirError(text if text.startswith(gp) else f"{gp}: {text}") from None

    curves, steps, train = _load_curves(os.path.join(d, CURVES), P)

    path = os.path.join(d, LINEAGE)
    lineage = read_json(path)
    if not isinstance(lineage, list) or len(lineage) != P or not all(isinstance(e, dict) for e in lineage):
        raise RunDirError(f"{path}: must be a list of {P} objects")
    template = load_template(run_dir, gen) if os.path.isfile(os.path.join(d, TEMPLATE)) else None
    return GenerationRecord(gen, genomes, fitness, roles, curves, steps, lineage,
                            at if sourced else None, t0 if sourced else None, template, run_dir=run_dir,
                            train_curves=train)


def _load_curves(path: str, P: int):
    """curves.csv of P individuals -> (fitness returns, env steps, training returns), (P, n)
    each, NaN past a row's evaluations. A file from before the fitness_return column scored
    by the training return: its eval_return is both."""
    per: list[list[tuple[int, float, float, float]]] = [[] for _ in range(P)]
    for k, r in enumerate(read_csv(path, CURVES_FIELDS, CURVES_FIELDS_V1)):
        i = parse_int(r["individual"], path, k)
        if not 0 <= i < P:
            raise RunDirError(f"{path}: row {k + 2}: individual {i} out of range 0..{P - 1}")
        train = parse_float(r["eval_return"], path, k)
        fit = parse_float(r["fitness_return"], path, k) if "fitness_return" in r else train
        per[i].append((parse_int(r["eval_index"], path, k), parse_float(r["env_steps"], path, k), fit, train))
    n = max((len(p) for p in per), default=0)
    curves, steps, trains = (np.full((P, n), np.nan) for _ in range(3))
    for i, p in enumerate(per):
        p.sort()
        for k, (_, s, fit, train) in enumerate(p):
            steps[i, k], curves[i, k], trains[i, k] = s, fit, train
    return curves, steps, trains


@dataclass(frozen=True)
class SoFar:
    """A generation's evaluations that have ended while it trains (``gen_GGG/so_far.csv``): one
    row per trained body, in the cohort's order. curves, env_steps, train_curves: (n, k), NaN past
    a row's evaluations (as in a :class:`GenerationRecord`)."""

    individuals: list
    roles: list
    curves: np.ndarray
    env_steps: np.ndarray
    train_curves: np.ndarray


def write_so_far(run_dir: str | os.PathLike, gen: int, so_far: SoFar) -> None:
    """Replace ``gen_GGG/so_far.csv`` (atomically) with ``so_far``."""
    d = gen_dir(run_dir, gen)
    os.makedirs(d, exist_ok=True)
    rows = [(ind, so_far.roles[r], k, step_text(so_far.env_steps[r, k]), float_text(so_far.train_curves[r, k]),
             float_text(so_far.curves[r, k]))
            for r, ind in enumerate(so_far.individuals) for k in range(so_far.curves.shape[1])
            if np.isfinite(so_far.env_steps[r, k])]
    atomic_write(os.path.join(d, SO_FAR), csv_text(SO_FAR_FIELDS, rows))


def remove_so_far(run_dir: str | os.PathLike, gen: int) -> None:
    path = os.path.join(gen_dir(run_dir, gen), SO_FAR)
    if os.path.exists(path):
        os.remove(path)


def load_so_far(run_dir: str | os.PathLike, gen: int) -> SoFar | None:
    """``gen_GGG/so_far.csv`` read back, or None where there is none (the generation was written,
    or never trained)."""
    path = os.path.join(gen_dir(run_dir, gen), SO_FAR)
    if not os.path.isfile(path):
        return None
    per: dict[int, list] = {}
    roles: dict[int, str] = {}
    for k, r in enumerate(read_csv(path, SO_FAR_FIELDS)):
        i = parse_int(r["individual"], path, k)
        roles[i] = r["role"]
        per.setdefault(i, []).append((parse_int(r["eval_index"], path, k), parse_float(r["env_steps"], path, k),
                                      parse_float(r["fitness_return"], path, k), parse_float(r["eval_return"], path, k)))
    inds = sorted(per)
    n = max((len(p) for p in per.values()), default=0)
    curves, steps, trains = (np.full((len(inds), n), np.nan) for _ in range(3))
    for row, i in enumerate(inds):
        for k, (_, s, fit, train) in enumerate(sorted(per[i])):
            steps[row, k], curves[row, k], trains[row, k] = s, fit, train
    return SoFar(inds, [roles[i] for i in inds], curves, steps, trains)


def load_template(run_dir: str | os.PathLike, gen: int):
    """The ``template.TemplateSpec`` generation ``gen`` trained in (its actors' layout):
    gen_GGG/template.json, or, in a run from before fitted templates (no such file), the full
    template of the run's capacity."""
    d = generation_dir(run_dir, gen)
    path = os.path.join(d, TEMPLATE)
    if not os.path.isfile(path):
        capacity = run_capacity(os.fspath(run_dir))
        if capacity is None:
            raise RunDirError(f"{path}: missing, and the run's config.json gives no env.capacity")
        return TemplateSpec.full(capacity)
    try:
        return TemplateSpec.from_dict(read_json(path))
    except ValueError as e:
        raise RunDirError(f"{path}: {one_line(e)}") from None


def load_actor(run_dir: str | os.PathLike, gen: int, ind: int, template_params):
    """One individual's actor params, rebuilt in the structure of ``template_params`` (e.g.
    ``Actor.init(...)`` output for one body, or its ``jax.eval_shape``; no population
    axis). Leaves are float32 numpy arrays of the template's shapes."""
    d = generation_dir(run_dir, gen)
    path = os.path.join(d, ACTORS)
    names, leaves, treedef = flatten_with_paths(template_params)
    prefix = ind_name(ind) + "/"
    try:
        with _load_npz(path) as z:
            files = set(z.files)
            if not any(f.startswith(prefix) for f in files):
                raise RunDirError(f"{path}: no actor for individual {ind} (no '{prefix}*' arrays)")
            out = []
            for name, leaf in zip(names, leaves):
                key = prefix + name
                if key not in files:
                    raise RunDirError(f"{path}: missing array {key!r} (actor saved with another network shape?)")
                a = z[key]
                want = tuple(leaf.shape) if hasattr(leaf, "shape") else np.shape(leaf)
                if a.shape != want:
                    raise RunDirError(f"{path}: {key!r} has shape {a.shape}, the network expects {want}")
                out.append(a.astype(np.float32, copy=False))
            extra = sorted(f for f in files if f.startswith(prefix) and f[len(prefix):] not in {*names, *OBS_STATS})
            if extra:
                raise RunDirError(f"{path}: array {extra[0]!r} is not a parameter of the network")
    except RunDirError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as e:
        raise RunDirError(f"{path}: cannot read actor params: {one_line(e)}") from None
    import jax

    return jax.tree_util.tree_unflatten(treedef, out)


def load_obs_stats(run_dir: str | os.PathLike, gen: int, ind: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(mean, std), each (obs,) float32: the observation statistics one individual's actor was
    trained with (td3.obs_norm), or None where actors.npz holds none (obs_norm off, or a run
    from before they were saved)."""
    actor = load_actor_arrays(run_dir, gen, ind)
    if not any(k in actor for k in OBS_STATS):
        return None
    path = os.path.join(generation_dir(run_dir, gen), ACTORS)
    if not all(k in actor for k in OBS_STATS) or actor[OBS_MEAN].shape != actor[OBS_STD].shape:
        raise RunDirError(f"{path}: individual {ind}'s observation statistics are incomplete "
                          f"(expected {' and '.join(OBS_STATS)} of one shape)")
    return actor[OBS_MEAN].astype(np.float32), actor[OBS_STD].astype(np.float32)


def _load_npz(path: str):
    """np.load of an .npz file; a file that is no zip archive at all is a RunDirError
    (np.load would take it for a pickle and talk of allow_pickle)."""
    if os.path.isfile(path) and not zipfile.is_zipfile(path):
        raise RunDirError(f"{path}: cannot read actor params: not an .npz archive (damaged or not written by a run)")
    return np.load(path, allow_pickle=False)


def load_actor_arrays(run_dir: str | os.PathLike, gen: int, ind: int) -> dict:
    """One individual's actor as saved: {param path: float32 array}, without a network to
    check it against (see :func:`load_actor`)."""
    path = os.path.join(generation_dir(run_dir, gen), ACTORS)
    prefix = ind_name(ind) + "/"
    try:
        with _load_npz(path) as z:
            actor = {f[len(prefix):]: z[f] for f in z.files if f.startswith(prefix)}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as e:
        raise RunDirError(f"{path}: cannot read actor params: {one_line(e)}") from None
    if not actor:
        raise RunDirError(f"{path}: no actor for individual {ind} (no '{prefix}*' arrays)")
    return actor
