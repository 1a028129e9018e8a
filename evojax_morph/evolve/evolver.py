"""The generational loop as ``init`` / ``tell`` / ``ask`` over an explicit
:class:`EvolutionState` (evosax style): :class:`Evolver` draws the first population
(``operators``), records every genome's fitness, and breeds the next generation
(``selection`` picks parents and the slots their children take, ``operators`` breeds and
mutates them). ``checkpoint.json`` holds the state (``store/checkpoint.py``).

All randomness comes from an explicit ``numpy.random.Generator``; nothing here touches
global random state, so a seed reproduces a run exactly.

"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from evojax_morph.body import genome as G
from evojax_morph.body.template import TemplateSpec
from evojax_morph.evolve.config import EvolveConfig, check_capacity
from evojax_morph.evolve.operators import breed, init_population, load_seeds, mutate, seed_population
from evojax_morph.evolve.selection import select_leaving, select_pairs


@dataclass(frozen=True)
class EvolutionState:
    """What the evolution carries from one generation to the next; checkpoint.json holds
    exactly this (:mod:`evojax_morph.store.checkpoint`).

    ``population`` is what generation ``generation`` trains (``generation`` = generations
    completed so far). ``fitness[i]`` is what genome ``i`` already has: a survivor's from the
    generation that bred this one (``--run.survivors keep`` trains it no more), None for the
    others; after :meth:`Evolver.tell`, every genome's. ``lineage[i]`` is how genome ``i``
    came to be: ``{"index", "parents", "ops"}``; ``ops`` is ``["init"]``, ``["survivor"]``
    or the operators that changed a child (the survivor policy may add ``"trained_in"``).
    ``rng`` is the numpy Generator's state every random draw continues from; ask never
    draws from a Generator it did not rebuild from it, so the same state gives the same
    next generation. ``ages[i]``: the generations genome ``i`` has lived through before this
    one (0: born for this generation, by init or breeding); what ``aging`` selection
    replaces by. Left out, every age is 0.
    ``template``: the padded template (``template.TemplateSpec``) generation ``generation``
    trains in; the training loop sets it (``template.grow``; :meth:`Evolver.ask` leaves it
    None), a checkpoint without one means the full capacity template."""

    generation: int
    population: tuple[G.Genome, ...]
    fitness: tuple[float | None, ...]
    lineage: tuple[dict, ...]
    rng: dict
    ages: tuple[int, ...] = ()
    template: TemplateSpec | None = None

    def __post_init__(self):
        if not self.ages:
            object.__setattr__(self, "ages", (0,) * len(self.population))
        if len(self.ages) != len(self.population):
            raise ValueError(f"EvolutionState: {len(self.population)} genomes but {len(self.ages)} ages")

    def generator(self) -> np.random.Generator:
        bit_generator = getattr(np.random, self.rng["bit_generator"])()
        bit_generator.state = self.rng
        return np.random.Generator(bit_generator)


class Evolver:
    """The seed's generational loop: ``init`` draws the first population, ``tell`` records
    the fitness of every genome, ``ask`` breeds the next population from a told state.

        state = evolver.init(np.random.default_rng(seed))
        while ...:
            fitness = evaluate(state.population)
            state, genomes = evolver.ask(evolver.tell(state, fitness))

    A child's lineage lists the parent whose body it has first, and ``ops`` the operators
    that actually changed it, in order (each named once), e.g. ``["breed", "micro",
    "micro:length", "macro", "macro:add_leg"]``.
    """

    def __init__(self, cfg: EvolveConfig, capacity: G.Capacity):
        """``capacity``: the template every genome must fit (the run's ``env.capacity``)."""
        check_capacity(cfg, capacity)
        self.cfg, self.capacity = cfg, capacity

    def init(self, rng: np.random.Generator) -> EvolutionState:
        """Random genomes, or (``cfg.seed_genomes``) the seeds and mutated copies of them."""
        if self.cfg.seed_genomes:
            population, lineage = seed_population(load_seeds(self.cfg, self.capacity), rng, self.cfg, self.capacity)
        else:
            population = init_population(rng, self.cfg)
            lineage = [{"index": i, "parents": [], "ops": ["init"]} for i in range(len(population))]
        return EvolutionState(
            generation=0, population=tuple(population), fitness=(None,) * len(population),
            lineage=tuple(lineage), rng=rng.bit_generator.state,
        )

    def tell(self, state: EvolutionState, fitness: Sequence[float]) -> EvolutionState:
        if len(fitness) != len(state.population):
            raise ValueError(f"tell: {len(state.population)} genomes but {len(fitness)} fitness values")
        return dataclasses.replace(state, fitness=tuple(float(f) for f in fitness))

    def ask(self, state: EvolutionState) -> tuple[EvolutionState, list[G.Genome]]:
        """The next generation: ``cfg.selection`` picks the parent pairs and the slots their
        children take (module docstring; truncation: the children of the ``num_parents``
        fittest replace the least fit, fitness None); the others survive with their fitness,
        one generation older."""
        cfg, population, fitness = self.cfg, state.population, state.fitness
        if any(f is None for f in fitness):
            raise ValueError("ask: tell the fitness of every genome first")
        if len(population) < cfg.num_parents + cfg.num_children:
            raise ValueError(
                f"ask: population of {len(population)} is smaller than num_parents + children "
                f"= {cfg.num_parents + cfg.num_children}"
            )
        rng = state.generator()
        children = []
        for i, j in select_pairs(fitness, cfg, rng):  # truncation, the seed: one pair, bred 3 times
            c1, c2 = breed(population[i], population[j], rng, cfg, self.capacity)
            children += [(c1, [i, j]), (c2, [j, i])]
        new_pop, new_fit = list(population), list(fitness)
        ages = [a + 1 for a in state.ages]
        lineage = [{"index": k, "parents": [], "ops": ["survivor"]} for k in range(len(population))]
        for slot, (child, pair) in zip(select_leaving(state, cfg), children):
            new_pop[slot], ops = mutate(child, rng, cfg, self.capacity)
            new_fit[slot], ages[slot] = None, 0
            lineage[slot] = {"index": slot, "parents": pair, "ops": ["breed"] + ops}
        new = EvolutionState(state.generation + 1, tuple(new_pop), tuple(new_fit), tuple(lineage),
                             rng.bit_generator.state, tuple(ages))
        return new, new_pop
