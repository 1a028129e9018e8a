"""Questions about a run directory, answered as plain data (lists of dicts, dataclasses).

Everything here reads what :mod:`evojax_morph.store.rundir` wrote and returns Python values with
no HTML, figure or MuJoCo in them; :mod:`evojax_morph.view.draw` draws them and
:mod:`evojax_morph.view.report` puts them on one page.

* :func:`summary`: one row per generation; :func:`versus_ant`: best vs the Ant per generation;
* :func:`population`: one row per body of a generation; :func:`curves`: its evaluation curves;
* :func:`lineage` (the whole run's family tree, :class:`Lineage`), :func:`ancestry` (one
  body's ancestors), :func:`births` (every child and its operators), :func:`describe_ops`.

Missing or non-finite numbers come back as None. Bad run directories raise RunDirError.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from evojax_morph.body import genome as G
from evojax_morph.config import RETIRED_FITNESS
from evojax_morph.evolve.diversity import diversity
from evojax_morph.store import rundir
from evojax_morph.store.generation import GenerationRecord, load_generation
from evojax_morph.store.metrics import read_metrics
from evojax_morph.store.summary import summarize
from evojax_morph.td3 import fitness as F

# ---------------------------------------------------------------------------------------
# Generations


def _finite_or_none(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _max_steps(g: GenerationRecord) -> int | None:
    s = g.env_steps[np.isfinite(g.env_steps)]
    return int(s.max()) if s.size else None


def summary(run_dir: str | os.PathLike) -> list[dict]:
    """One dict per complete generation, from fitness.csv (and metrics.csv when present).

    Keys: generation, bodies (evolved bodies), children (bodies born this generation),
    best_individual, best_fitness, mean_fitness (over finite fitness values), ant_fitness,
    best_minus_ant, best_over_ant (None unless both are finite and the Ant's fitness is > 0),
    vs_ant (the comparison as text; all of these the generation's ``store.summary.summarize``), env_steps
    (per body), wall_s, the evolved bodies' diversity (:func:`evojax_morph.evolve.diversity.diversity`,
    from the genomes, so runs written before metrics.csv had it show it too): distinct_legs,
    distinct_joints, genome_distance; trained (bodies trained in the generation: all but the
    kept survivors, the Ant included) and never_beat_t0 (how many of them have a fitness no
    better than their t = 0 evaluation, :func:`evojax_morph.td3.fitness.no_better_than_t0`)."""
    run_dir = os.fspath(run_dir)
    gens = rundir.generations(run_dir)
    metrics = {}
    if os.path.isfile(os.path.join(run_dir, rundir.METRICS)):
        metrics = {m["generation"]: m for m in read_metrics(run_dir)}
    rows = []
    for gen in gens:
        g = load_generation(run_dir, gen)
        evolved = [i for i in range(g.size) if g.roles[i] == rundir.ROLE_EVOLVED]
        s = summarize(g.fitness, g.roles)
        best, ant_f = _finite_or_none(s.best), _finite_or_none(s.ant)
        m = metrics.get(gen, {})
        children = sum(1 for i in evolved if g.lineage[i].get("parents"))
        trained = trained_rows(g)
        rows.append({
            "generation": gen,
            "bodies": len(evolved),
            "children": children,
            "best_individual": s.best_index,
            "best_fitness": best,
            "mean_fitness": _finite_or_none(s.mean),
            "ant_fitness": ant_f,
            "best_minus_ant": best - ant_f if best is not None and ant_f is not None else None,
            "best_over_ant": s.ratio,
            "vs_ant": s.versus,
            "env_steps": m.get("env_steps", _max_steps(g)),
            "wall_s": m.get("wall_s"),
            **diversity([g.genomes[i] for i in evolved]),
            "trained": len(trained),
            "never_beat_t0": int(F.no_better_than_t0(g.fitness[trained], g.t0_return[trained]).sum()),
        })
    return rows


def trained_rows(g: GenerationRecord) -> list[int]:
    """The rows of a generation that trained in it: all but the kept survivors (whose row is
    the training of an earlier generation, lineage ``trained_in``)."""
    return [i for i in range(g.size) if g.lineage[i].get("trained_in", g.generation) == g.generation]


def fitness_rule(config: dict) -> str:
    """The run.fitness of a run's config dict (a config.json from before run.fitness: what its
    td3.fitness was, see ``config.RETIRED_FITNESS``; "max" when neither says)."""
    run, td3 = config.get("run"), config.get("td3")
    if isinstance(run, dict) and isinstance(run.get("fitness"), str):
        return run["fitness"]
    old = td3.get("fitness") if isinstance(td3, dict) else None
    return RETIRED_FITNESS[old][0] if old in RETIRED_FITNESS else "max"


def versus_ant(rows: Sequence[dict]) -> list[dict]:
    """The best evolved body against the Ant, one dict per :func:`summary` row: generation,
    best_evolved, ant, vs_ant, beats_ant (None when either is missing)."""
    return [{"generation": r["generation"], "best_evolved": r["best_fitness"], "ant": r["ant_fitness"],
             "vs_ant": r["vs_ant"], "beats_ant": None if r["best_fitness"] is None or r["ant_fitness"] is None
             else bool(r["best_fitness"] > r["ant_fitness"])} for r in rows]


# ---------------------------------------------------------------------------------------
# The bodies of one generation


_OPS_SHORT = {
    "micro:body": "body", "micro:range": "range", "micro:axis": "axis", "micro:length": "length",
    "macro:remove_leg": "-leg", "macro:add_leg": "+leg", "macro:remove_segment": "-seg",
    "macro:append_segment": "+seg", "macro:length": "length", "macro:flip_joint": "flip",
}


def describe_ops(ops: Sequence[str]) -> str:
    """A short text for a lineage ``ops`` list, e.g. ``"micro(axis,length) macro(+leg)"``."""
    ops = list(ops)
    if not ops:
        return ""
    if ops == ["init"]:
        return "init"
    if any(o.startswith("baseline") for o in ops):
        return "baseline"
    parts = []
    for kind in ("micro", "macro"):
        if kind in ops or any(o.startswith(kind + ":") for o in ops):
            detail = [_OPS_SHORT.get(o, o.split(":", 1)[1]) for o in ops if o.startswith(kind + ":")]
            parts.append(f"{kind}({','.join(detail)})" if detail else kind)
    other = [o for o in ops if o not in ("breed", "micro", "macro") and not o.startswith(("micro:", "macro:"))]
    return " ".join(other + parts)  # "seed micro(length) macro(flip)"


def _origin(gen: int, entry: dict) -> str:
    parents, ops = list(entry.get("parents", [])), list(entry.get("ops", []))
    if any(str(o).startswith("baseline") for o in ops):
        return "baseline"
    if parents:
        return "child"
    if gen == 0 or "init" in ops:
        return "initial"
    return "survivor"


def _body_text(genome: G.Genome) -> str:
    b = genome.body
    return f"sphere r={b.radius:.2f}" if b.shape == "sphere" else f"capsule r={b.radius:.2f} l={b.length:.2f}"


def population(run_dir: str | os.PathLike, gen: int | None = None) -> list[dict]:
    """One dict per body of generation ``gen`` (default: the last complete one).

    Keys: individual, role, fitness, fitness_step (the env step of the evaluation that gave
    it), train_return (that evaluation's training return: the fitness return is what
    ``env.fitness`` weighs, the same number unless it sets a weight), t0_return (its
    evaluation at t = 0), best (fittest evolved body), origin (initial,
    survivor, child, baseline), parents, ops (short text, see :func:`describe_ops`), body,
    legs, segments, hinges, balls, last_eval (the latest evaluation return)."""
    gen = rundir.last_generation(run_dir) if gen is None else gen
    g = load_generation(run_dir, gen)
    best = summarize(g.fitness, g.roles).best_index
    rows = []
    for i in range(g.size):
        genome, e = g.genomes[i], g.lineage[i]
        joints = [s.joint for leg in genome.legs for s in leg.segments]
        last = g.latest_eval(i)
        rows.append({
            "individual": i,
            "role": g.roles[i],
            "fitness": _finite_or_none(g.fitness[i]),
            "fitness_step": None if np.isnan(g.fitness_step[i]) else int(g.fitness_step[i]),
            "train_return": _finite_or_none(g.train_return(i)),
            "t0_return": _finite_or_none(g.t0_return[i]),
            "best": i == best,
            "origin": _origin(gen, e),
            "parents": list(e.get("parents", [])),
            "ops": describe_ops(e.get("ops", [])),
            "body": _body_text(genome),
            "legs": len(genome.legs),
            "segments": genome.num_segments,
            "hinges": joints.count("hinge"),
            "balls": joints.count("ball"),
            "last_eval": None if last is None else _finite_or_none(last[1]),
        })
    return rows


def curves(run_dir: str | os.PathLike, gen: int | None = None) -> list[dict]:
    """The evaluation curves of generation ``gen`` (default: the last), one dict per body:
    individual, role, env_steps (list, per evaluation), returns (list: the fitness returns,
    what run.fitness ranks; None where an evaluation is missing or not finite) and
    train_returns (the training returns of the same evaluations)."""
    gen = rundir.last_generation(run_dir) if gen is None else gen
    g = load_generation(run_dir, gen)
    def listed(values, i):
        return [_finite_or_none(v) for v, s in zip(values[i], g.env_steps[i]) if np.isfinite(s)]
    return [{"individual": i, "role": g.roles[i],
             "env_steps": [int(s) for s in g.env_steps[i] if np.isfinite(s)],
             "returns": listed(g.curves, i), "train_returns": listed(g.train_curves, i)}
            for i in range(g.size)]


# ---------------------------------------------------------------------------------------
# Lineage


@dataclass(frozen=True)
class Lineage:
    """The whole run's family tree.

    nodes: ``(generation, individual) -> dict(generation, individual, role, fitness, origin,
    ops (list), best)``; edges: dicts ``(src, dst, kind)`` with src/dst node keys and kind
    ``"survived"`` (the same genome kept into the next generation; also the Ant baseline),
    ``"parent"`` (the parent whose body the child has) or ``"co-parent"`` (the other parent,
    whose legs were pooled in)."""

    generations: list[int]
    nodes: dict
    edges: list[dict]

    def ancestors(self, gen: int, ind: int) -> set:
        """Node keys of (gen, ind) and everything it descends from."""
        parents: dict = {}
        for e in self.edges:
            parents.setdefault(e["dst"], []).append(e["src"])
        seen, stack = set(), [(gen, ind)]
        while stack:
            k = stack.pop()
            if k in seen or k not in self.nodes:
                continue
            seen.add(k)
            stack.extend(parents.get(k, []))
        return seen


def lineage(run_dir: str | os.PathLike) -> Lineage:
    """Nodes and edges of every complete generation (see :class:`Lineage`).

    A child's lineage entry names its parents in the previous generation; a survivor (no
    parents, no ops) is the same slot of the previous generation."""
    gens = rundir.generations(run_dir)
    nodes, edges = {}, []
    prev = None
    for gen in gens:
        g = load_generation(run_dir, gen)
        best = summarize(g.fitness, g.roles).best_index
        for i in range(g.size):
            e = g.lineage[i]
            origin = _origin(gen, e)
            nodes[(gen, i)] = {
                "generation": gen, "individual": i, "role": g.roles[i], "fitness": _finite_or_none(g.fitness[i]),
                "origin": origin, "ops": list(e.get("ops", [])), "best": i == best,
            }
            if prev is None or prev != gen - 1:
                continue  # generation 0, or a gap in the run (no previous generation on disk)
            parents = e.get("parents", [])
            if not isinstance(parents, list) or not all(isinstance(p, int) and not isinstance(p, bool) for p in parents):
                raise rundir.RunDirError(f"{os.path.join(rundir.gen_dir(run_dir, gen), rundir.LINEAGE)}: entry {i}: parents must be "
                                    f"a list of individual indices, got {parents!r}")
            if parents:
                for k, p in enumerate(parents):
                    if (prev, p) in nodes:
                        edges.append({"src": (prev, p), "dst": (gen, i), "kind": "parent" if k == 0 else "co-parent"})
            elif origin in ("survivor", "baseline") and (prev, i) in nodes and nodes[(prev, i)]["role"] == g.roles[i]:
                edges.append({"src": (prev, i), "dst": (gen, i), "kind": "survived"})
        prev = gen
    return Lineage(gens, nodes, edges)


def _parent_edges(lin: Lineage) -> dict:
    """dst node -> its incoming edges."""
    out: dict = {}
    for e in lin.edges:
        out.setdefault(e["dst"], []).append(e)
    return out


def ancestry(run_dir: str | os.PathLike, gen: int | None = None, ind: int | None = None) -> list[dict]:
    """The ancestors of one body (default: the fittest evolved body of the last
    generation), itself first, then by generation descending. Each row: generation,
    individual, fitness, origin, parents (indices in the generation before), ops, how
    (a sentence)."""
    lin = lineage(run_dir)
    if not lin.generations:
        raise rundir.RunDirError(f"{os.fspath(run_dir)}: no complete generation yet")
    gen = lin.generations[-1] if gen is None else gen
    if ind is None:
        g = load_generation(run_dir, gen)
        ind = g.best(rundir.ROLE_EVOLVED)
    if (gen, ind) not in lin.nodes:
        raise rundir.RunDirError(f"{rundir.gen_dir(run_dir, gen)}: no individual {ind}")
    keys = sorted(lin.ancestors(gen, ind), key=lambda k: (-k[0], k != (gen, ind), k[1]))
    parents = _parent_edges(lin)
    rows = []
    for k in keys:
        n = lin.nodes[k]
        ps = [e["src"][1] for e in parents.get(k, []) if e["kind"] != "survived"]
        if n["origin"] == "child":
            how = f"bred from {' x '.join(str(p) for p in ps)} of generation {k[0] - 1}; {describe_ops(n['ops'])}"
        elif n["origin"] == "survivor":
            how = f"survived from generation {k[0] - 1}"
        elif n["origin"] == "baseline":
            how = "the Ant baseline"
        else:
            how = "random initial body"
        rows.append({"generation": k[0], "individual": k[1], "fitness": n["fitness"], "origin": n["origin"],
                     "parents": ps, "ops": describe_ops(n["ops"]), "how": how})
    return rows


def births(lin: Lineage | str | os.PathLike) -> list[dict]:
    """Every child of the run, in order: generation, individual, parents (indices in the
    generation before), ops (the lineage's operators, comma-separated), fitness."""
    lin = lin if isinstance(lin, Lineage) else lineage(lin)
    parents = _parent_edges(lin)
    return [{"generation": k[0], "individual": k[1],
             "parents": [e["src"][1] for e in parents.get(k, []) if e["kind"] != "survived"],
             "ops": ", ".join(lin.nodes[k]["ops"]), "fitness": lin.nodes[k]["fitness"]}
            for k in sorted(lin.nodes) if lin.nodes[k]["origin"] == "child"]
