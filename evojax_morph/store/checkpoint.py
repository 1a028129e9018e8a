"""``RUN/checkpoint.json``: the evolution state (:class:`evolve.EvolutionState`) a run
continues from, as JSON (no pickle).

It is written once before the first generation and after every completed one, always
through the run store's atomic write, so a kill or a full disk leaves the previous
checkpoint whole. Format ``evojax-morph/checkpoint@1``::

    {"format": "evojax-morph/checkpoint@1", "generation": G,   # generations completed
     "population": [genome, ...], "fitness": [float or null, ...],
     "rng": numpy bit_generator.state, "lineage": [{"index", "parents", "ops", ...}, ...],
     "ages": [int, ...]}                                        # generations each genome has lived

Runs written before the evolution state had a name wrote the same fields, so they resume;
a checkpoint without ``ages`` (written before aging selection existed, so by a run whose
selection never read them) resumes with every age 0.
``"template"`` (``template.TemplateSpec``'s fields: legs, segments, hinge, ball, sphere,
capsule) is the padded template the generation about to be trained uses, so ``--resume``
rebuilds the same program; a checkpoint without it (from before fitted templates) means the
full template of the run's capacity.
"""

from __future__ import annotations

import dataclasses
import os

from evojax_morph import files
from evojax_morph.body import genome as G
from evojax_morph.body.template import TemplateSpec
from evojax_morph.evolve.evolver import EvolutionState
from evojax_morph.store import formats, rundir

FORMAT = "evojax-morph/checkpoint@1"


def save(run_dir: str | os.PathLike, state: EvolutionState) -> str:
    data = {
        "format": FORMAT,
        "generation": state.generation,
        "population": [G.to_dict(g) for g in state.population],
        "fitness": [None if f is None else float(f) for f in state.fitness],
        "rng": state.rng,
        "lineage": list(state.lineage),
        **({} if state.template is None else {"template": state.template.to_dict()}),
        "ages": [int(a) for a in state.ages],
    }
    # allow_nan: a genome MuJoCo could not compile has fitness -inf, and may survive
    return files.write_json(rundir.run_file(run_dir, rundir.CHECKPOINT), data, allow_nan=True)


def load(run_dir: str | os.PathLike, capacity: G.Capacity) -> EvolutionState:
    """The state in ``RUN/checkpoint.json``; RunDirError (one line) when it is missing,
    damaged or of another format."""
    path = rundir.run_file(run_dir, rundir.CHECKPOINT)
    if not os.path.isfile(path):
        raise rundir.RunDirError(f"{os.fspath(run_dir)}: not a run directory (no {rundir.CHECKPOINT})")
    try:
        data = formats.read_json(path)
    except rundir.RunDirError as e:  # "PATH: malformed JSON: ..."
        raise rundir.RunDirError(f"{path}: damaged checkpoint ({str(e).removeprefix(path + ': ')})") from None
    try:
        if not isinstance(data, dict):
            raise ValueError("not a JSON object")
        if data.get("format") != FORMAT:
            raise rundir.RunDirError(f"{path}: format {data.get('format')!r}, which this version cannot read "
                                     f"(it reads {FORMAT})")
        population = tuple(G.from_dict(g, capacity) for g in data["population"])
        fitness = tuple(None if f is None else float(f) for f in data["fitness"])
        lineage = tuple(dict(e) for e in data["lineage"])
        if not len(population) == len(fitness) == len(lineage):
            raise ValueError(f"{len(population)} genomes, {len(fitness)} fitness values, {len(lineage)} lineage entries")
        ages = tuple(int(a) for a in data.get("ages", [0] * len(population)))
        if len(ages) != len(population) or any(a < 0 for a in ages):
            raise ValueError(f"{len(population)} genomes but ages {list(ages)}")
        state = EvolutionState(int(data["generation"]), population, fitness, lineage, dict(data["rng"]), ages)
        template = data.get("template")
        spec = TemplateSpec.full(capacity) if template is None else TemplateSpec.from_dict(template)
        if not spec.within(capacity):
            raise ValueError(f"template {spec} exceeds the capacity {capacity.max_legs} x {capacity.max_segments}")
        state = dataclasses.replace(state, template=spec)
        state.generator()  # a bad rng state fails here, not in the middle of a generation
        return state
    except rundir.RunDirError:
        raise
    except (ValueError, KeyError, TypeError, AttributeError, G.GenomeError) as e:
        raise rundir.RunDirError(f"{path}: damaged checkpoint ({' '.join(str(e).split())})") from None


def completed(run_dir: str | os.PathLike) -> int:
    """Generations a run has completed, from its checkpoint (0 when there is none to read);
    for messages, without checking the rest of the file."""
    try:
        return int(formats.read_json(rundir.run_file(run_dir, rundir.CHECKPOINT))["generation"])
    except (rundir.RunDirError, KeyError, TypeError, ValueError):
        return 0
