"""One generation's bodies: who trains, compiled once, padded for the devices, and the
results put back in row order.

A generation has one row per body: the evolved population first, then the baselines (the
Ant). Kept survivors (``--run.survivors keep``) are rows that do not train; their row is
the one that earned their fitness (:class:`Row`, from :mod:`evojax_morph.loop.survivors`). The
rows that train are compiled by MuJoCo here, once each, in the generation's template; a
genome MuJoCo rejects trains as a stand-in (an accepted genome of the cohort, else the Ant, or
a one-legged body where the template cannot hold the Ant) and gets fitness -inf. The batch is
padded to a multiple of the device count with copies of its first body, whose results are
dropped (and, with ``at_least``, to that many rows).
"""

from __future__ import annotations

import dataclasses
from typing import Mapping, Sequence

import numpy as np

from evojax_morph.body import genome as G
from evojax_morph.body import padded
from evojax_morph.store.generation import OBS_STD
from evojax_morph.td3 import sharding


@dataclasses.dataclass(frozen=True)
class Row:
    """One body's results: its fitness, its evaluations (fitness returns, the env steps of
    each, and their training returns: None = the same) and its trained actor ({param path:
    array}, no population axis)."""

    fitness: float
    curve: np.ndarray
    steps: np.ndarray
    actor: dict
    train_curve: np.ndarray | None = None

    @property
    def trained_curve(self) -> np.ndarray:
        """The training returns of the evaluations (the fitness returns where none are given)."""
        return self.curve if self.train_curve is None else self.train_curve


@dataclasses.dataclass(frozen=True)
class Rows:
    """A generation's results, one row per body; curves of different lengths are padded
    with NaN ("no evaluation"). ``curves`` are the fitness returns (``env.fitness``: what
    ``run.fitness`` ranks), ``train_curves`` the training returns of the same evaluations
    (None: the same). ``actors`` is {param path: (n, ...) float32}, the paths of actors.npz."""

    fitness: np.ndarray  # (n,)
    curves: np.ndarray  # (n, k)
    steps: np.ndarray  # (n, k)
    actors: dict
    train_curves: np.ndarray | None = None  # (n, k)

    @property
    def trained_curves(self) -> np.ndarray:
        """(n, k) the training returns (the fitness returns where none are given)."""
        return self.curves if self.train_curves is None else self.train_curves

    def row(self, i: int) -> Row:
        ok = ~np.isnan(self.steps[i])
        return Row(float(self.fitness[i]), self.curves[i][ok].copy(), self.steps[i][ok].copy(),
                   {k: v[i].copy() for k, v in self.actors.items()}, self.trained_curves[i][ok].copy())


class Cohort:
    """The bodies of one generation. ``genomes``/``roles``: every row; ``kept``: the rows
    that do not train, with the row each keeps; ``devices``: what the batch is padded for;
    ``at_least``: the batch's smallest size (``--run.batch first``: generation 0's, so the
    compiled programs serve every generation)."""

    def __init__(self, genomes: Sequence[G.Genome], roles: Sequence[str], kept: Mapping[int, Row],
                 layout: padded.Layout, devices: int = 1, at_least: int = 0):
        self.genomes, self.roles, self.kept = list(genomes), list(roles), dict(kept)
        self.trained = [i for i in range(len(self.genomes)) if i not in self.kept]
        self.layout = layout
        self.models, self.ok = [], []
        for i in self.trained:
            try:
                self.models.append(padded.compile_padded(self.genomes[i], layout))
                self.ok.append(True)
            except G.GenomeError:
                self.models.append(None)
                self.ok.append(False)
        # the order of the trained rows in the batch: the rows, then padding copies of the first
        self.order = (sharding.pad_population(len(self.trained), devices, at_least) if self.trained
                      else np.zeros(0, np.int64))

    def bodies(self, obs_mask, healthy_fn=None) -> padded.Bodies:
        """The padded batch (``obs_mask``, ``healthy_fn``: the env's, see MorphEnv.obs_mask and
        MorphEnv.healthy_range)."""
        good = [k for k, ok in enumerate(self.ok) if ok]
        if good:
            stand_in, model = self.genomes[self.trained[good[0]]], self.models[good[0]]
        else:
            stand_in = G.ant() if self.layout.spec.holds(G.ant()) else padded.probe(self.layout.spec)
            model = padded.compile_padded(stand_in, self.layout)
        genomes = [self.genomes[self.trained[k]] if self.ok[k] else stand_in for k in self.order]
        models = [self.models[k] if self.ok[k] else model for k in self.order]
        return padded.build(genomes, self.layout, obs_mask, models, healthy_fn)

    def keys(self, key):
        """One PRNG key per body of the batch: the trained rows get the keys of an unpadded
        batch, so a run's results do not depend on the device count."""
        import jax

        return jax.random.split(key, len(self.trained))[self.order]

    def rows(self, trained: Rows | None) -> Rows:
        """Every row: the trained ones from ``trained`` (in the order of ``self.trained``;
        a genome MuJoCo rejected gets -inf), the kept ones from ``self.kept``."""
        n = len(self.genomes)
        kept = self.kept.values()
        width = max([len(r.curve) for r in kept] + ([trained.curves.shape[1]] if self.trained else []), default=0)
        fitness = np.full(n, -np.inf)
        curves, steps, train = (np.full((n, width), np.nan) for _ in range(3))
        if self.trained:
            fit = np.where(np.isfinite(trained.fitness) & np.asarray(self.ok), trained.fitness, -np.inf)
            fitness[self.trained] = fit
            curves[self.trained, : trained.curves.shape[1]] = trained.curves
            steps[self.trained, : trained.steps.shape[1]] = trained.steps
            train[self.trained, : trained.curves.shape[1]] = trained.trained_curves
        for i, r in self.kept.items():
            fitness[i] = r.fitness
            curves[i, : len(r.curve)] = r.curve
            steps[i, : len(r.steps)] = r.steps
            train[i, : len(r.curve)] = r.trained_curve
        like = trained.actors if self.trained else {k: v[None] for k, v in next(iter(kept)).actor.items()}
        actors = {}
        for name, leaf in like.items():
            out = np.zeros((n, *leaf.shape[1:]), np.float32)
            if self.trained:
                out[self.trained] = leaf
            for i, r in self.kept.items():
                # a survivor kept from a generation written before the observation statistics
                # were saved (td3.obs_norm) has none: the identity, what a replay fed it then
                out[i] = r.actor[name] if name in r.actor else float(name == OBS_STD)
            actors[name] = out
        return Rows(fitness, curves, steps, actors, train)
