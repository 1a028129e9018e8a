"""One generation's directory, ``RUN/gen_GGG/``: written by :func:`write_generation` (every
file atomically, ``fitness.csv`` last), read back by :func:`load_generation` (a
:class:`Generation`), :func:`load_template` and the actors (:func:`load_actor`,
:func:`load_actor_arrays`). The files are listed in ``rundir.py``.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from evojax_morph.body import genome as G
from evojax_morph.body import mjcf
from evojax_morph.body.template import TemplateSpec
from evojax_morph.errors import one_line
from evojax_morph.files import atomic_write, jsonable, write_json, write_npz
from evojax_morph.store.formats import csv_text, float_text, parse_float, parse_int, read_csv, read_json, step_text
from evojax_morph.store.run_config import env_config, read_config, run_capacity
from evojax_morph.store.rundir import (ACTORS, CURVES, FITNESS, LINEAGE, ROLE_EVOLVED, RunDirError, TEMPLATE,
    gen_dir, generation_dir, ind_name)
from evojax_morph.td3 import fitness as F
from evojax_morph.td3.pytrees import flatten_with_paths

FITNESS_FIELDS = ("individual", "fitness", "role", "fitness_step", "t0_return")
FITNESS_FIELDS_V1 = FITNESS_FIELDS[:3]  # fitness.csv before the columns saying where each fitness came from
CURVES_FIELDS = ("individual", "eval_index", "env_steps", "eval_return")


def write_generation(
    run_dir: str | os.PathLike,
    gen: int,
    genomes: Sequence[G.Genome],
    fitness: Sequence[float],
    curves,
    env_steps,
    lineage: Sequence[dict],
    actor_params,
    roles: Sequence[str] | None = None,
    physics: mjcf.Physics | None = None,
    template=None,
    fitness_step=None,
    t0_return=None,
) -> str:
    """Write ``RUN/gen_GGG/`` for one generation; returns that directory.

    genomes: P genomes; fitness: (P,); curves: (P, n_evals) eval returns (NaN = no eval);
    env_steps: (n_evals,) or (P, n_evals) env steps at each eval; lineage: P dicts
    ``{"index", "parents", "ops"}``; actor_params: the actors' params pytree with a leading
    axis of P on every leaf; roles: P strings ("evolved" or "baseline:ant"; default all
    "evolved"); physics: written into every ind_II.xml (the run's ``EnvConfig.physics``;
    None = read it from RUN/config.json, which must then exist); template: the generation's
    ``template.TemplateSpec``, written as template.json (None: none written, which readers
    take as the full capacity template); fitness_step, t0_return: (P,) the env step of the
    evaluation that gave each fitness and the t = 0 evaluation (None: read off the curves,
    the step as the first evaluation equal to the fitness, as for a file without them).
    Raises ValueError for inconsistent inputs (nothing is written then).
    """
    P = len(genomes)
    fitness = np.asarray(fitness, dtype=np.float64).reshape(-1)
    curves = np.asarray(curves, dtype=np.float64)
    if curves.ndim == 1 and P == 1:
        curves = curves[None]
    env_steps = np.asarray(env_steps)
    roles = [ROLE_EVOLVED] * P if roles is None else [str(r) for r in roles]
    if P < 1:
        raise ValueError("write_generation: no genomes")
    if fitness.shape != (P,):
        raise ValueError(f"write_generation: fitness has shape {fitness.shape}, expected ({P},)")
    if curves.ndim != 2 or curves.shape[0] != P:
        raise ValueError(f"write_generation: curves has shape {curves.shape}, expected ({P}, n_evals)")
    try:
        env_steps = np.broadcast_to(env_steps, curves.shape)
    except ValueError:
        raise ValueError(
            f"write_generation: env_steps has shape {env_steps.shape}, expected ({curves.shape[1]},) or {curves.shape}"
        ) from None
    if len(lineage) != P or len(roles) != P:
        raise ValueError(f"write_generation: {P} genomes but {len(lineage)} lineage entries and {len(roles)} roles")
    sources = {}
    for name, given, derived in (("fitness_step", fitness_step, lambda: F.step_of(fitness, curves, env_steps)),
                                 ("t0_return", t0_return, lambda: F.t0_returns(curves, env_steps))):
        sources[name] = np.asarray(derived() if given is None else given, dtype=np.float64).reshape(-1)
        if sources[name].shape != (P,):
            raise ValueError(f"write_generation: {name} has shape {sources[name].shape}, expected ({P},)")
    for r in roles:
        if not r or any(c in r for c in ",\n\r\""):
            raise ValueError(f"write_generation: bad role {r!r}")
    names, leaves, _ = flatten_with_paths(actor_params)
    arrays = {}
    for name, leaf in zip(names, leaves):
        a = np.asarray(leaf)
        if a.ndim < 1 or a.shape[0] != P:
            raise ValueError(f"write_generation: actor param {name!r} has shape {a.shape}, expected leading axis {P}")
        if not np.issubdtype(a.dtype, np.floating):
            raise ValueError(f"write_generation: actor param {name!r} has dtype {a.dtype}, expected floats")
        for i in range(P):
            arrays[f"{ind_name(i)}/{name}"] = np.ascontiguousarray(a[i], dtype=np.float32)
    if physics is None:
        try:
            physics = env_config(read_config(run_dir)).physics
        except RunDirError as e:
            raise ValueError(f"write_generation: physics not given and not readable from the run's config: {e}") from None
    lineage_json = json.dumps([jsonable(dict(e)) for e in lineage], indent=1) + "\n"
    xmls = [mjcf.to_mjcf(g, physics) for g in genomes]  # fails before anything is written

    d = gen_dir(run_dir, gen)
    os.makedirs(d, exist_ok=True)
    stale = os.path.join(d, FITNESS)
    if os.path.exists(stale):  # rewriting a generation: it is incomplete until fitness.csv is back
        os.remove(stale)
    for i, (g, xml) in enumerate(zip(genomes, xmls)):
        atomic_write(os.path.join(d, ind_name(i) + ".json"), G.dumps(g))
        atomic_write(os.path.join(d, ind_name(i) + ".xml"), xml)
    write_npz(os.path.join(d, ACTORS), arrays)
    if template is not None:
        write_json(os.path.join(d, TEMPLATE), template.to_dict())
    atomic_write(os.path.join(d, LINEAGE), lineage_json)
    rows = [
        (i, k, step_text(env_steps[i, k]), float_text(curves[i, k])) for i in range(P) for k in range(curves.shape[1])
    ]
    atomic_write(os.path.join(d, CURVES), csv_text(CURVES_FIELDS, rows))
    at, t0 = sources["fitness_step"], sources["t0_return"]
    atomic_write(os.path.join(d, FITNESS), csv_text(FITNESS_FIELDS, [(i, float_text(fitness[i]), roles[i], step_text(at[i]),
                                                                        float_text(t0[i])) for i in range(P)]))
    return d


# ---------------------------------------------------------------------------------------
# Reading


@dataclass(frozen=True)
class Generation:
    """One generation read back. P individuals, n evaluations (rows padded with NaN)."""

    run_dir: str
    generation: int
    genomes: list[G.Genome]
    fitness: np.ndarray  # (P,) float64
    roles: list[str]
    curves: np.ndarray  # (P, n) eval returns, NaN where an individual has fewer evals
    env_steps: np.ndarray  # (P, n) float64, NaN where absent
    lineage: list[dict]
    fitness_step: np.ndarray | None = None  # (P,) env step of the evaluation that gave the fitness, NaN if none
    t0_return: np.ndarray | None = None  # (P,) the evaluation at t = 0, NaN if none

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

    def latest_eval(self, ind: int) -> tuple[float, float] | None:
        """(env_steps, eval_return) of the individual's last recorded evaluation, or None."""
        row = self.curves[ind]
        ok = np.nonzero(~np.isnan(self.env_steps[ind]) & ~np.isnan(row))[0]
        if len(ok) == 0:
            return None
        k = ok[-1]
        return float(self.env_steps[ind, k]), float(row[k])


def load_generation(run_dir: str | os.PathLike, gen: int) -> Generation:
    """Read genomes, fitness, roles, curves and lineage of generation ``gen``."""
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

    path = os.path.join(d, CURVES)
    per: list[list[tuple[int, float, float]]] = [[] for _ in range(P)]
    for k, r in enumerate(read_csv(path, CURVES_FIELDS)):
        i = parse_int(r["individual"], path, k)
        if not 0 <= i < P:
            raise RunDirError(f"{path}: row {k + 2}: individual {i} out of range 0..{P - 1}")
        per[i].append((parse_int(r["eval_index"], path, k), parse_float(r["env_steps"], path, k), parse_float(r["eval_return"], path, k)))
    n = max((len(p) for p in per), default=0)
    curves, steps = np.full((P, n), np.nan), np.full((P, n), np.nan)
    for i, p in enumerate(per):
        p.sort()
        for k, (_, s, ret) in enumerate(p):
            steps[i, k], curves[i, k] = s, ret

    path = os.path.join(d, LINEAGE)
    lineage = read_json(path)
    if not isinstance(lineage, list) or len(lineage) != P or not all(isinstance(e, dict) for e in lineage):
        raise RunDirError(f"{path}: must be a list of {P} objects")
    if not sourced:
        at, t0 = F.step_of(fitness, curves, steps), F.t0_returns(curves, steps)
    return Generation(run_dir, gen, genomes, fitness, roles, curves, steps, lineage, at, t0)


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
            extra = sorted(f for f in files if f.startswith(prefix) and f[len(prefix):] not in set(names))
            if extra:
                raise RunDirError(f"{path}: array {extra[0]!r} is not a parameter of the network")
    except RunDirError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as e:
        raise RunDirError(f"{path}: cannot read actor params: {one_line(e)}") from None
    import jax

    return jax.tree_util.tree_unflatten(treedef, out)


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
