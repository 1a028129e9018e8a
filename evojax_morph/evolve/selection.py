"""Who breeds and whose slots the children take.

Selection (``evolve.selection``; beside the seed's, each an option):

* ``truncation`` (default, the seed's): the ``num_parents`` fittest are the parents (their
  pairs bred in turn: the seed's one pair bred ``breeds`` times); the children replace the
  ``2 * breeds`` least fit, so the fittest always survive (elitism). Draws nothing.
* ``tournament``: each breeding draws its two parents by k-tournaments (``tournament_size``
  bodies drawn uniformly without replacement, the fittest wins; the second tournament is
  held among the others, so a pair is two bodies); the children replace the least fit, as
  in truncation. Only who breeds changes: any body may become a parent, the fitter more
  often, while the fittest ``population - 2 * breeds`` still survive. (Replacing the
  tournament losers instead would let the fittest body die by chance.) ``num_parents`` is
  not used.
* ``aging`` (DERL-style, Gupta et al. 2021): every body has an age, the generations it has
  lived through (0 when born; a survivor's grows by 1 per generation); parents are drawn by
  k-tournaments as in ``tournament``, and the children replace the *oldest* instead of the
  least fit: the oldest leave first, ties broken by fitness (among equal ages the least fit
  leave first), so no body survives for ever however fit it is, and a young body has time
  to learn. In the first generation every age is 0 and aging replaces the least fit. With
  the seed's sizes (10 bodies, 6 children a generation) a body lives at most two
  generations.

The ages live in ``evolver.EvolutionState`` (``ages``) and with the Generator's state in the
checkpoint, so a resumed run selects exactly as an uninterrupted one.
"""

from __future__ import annotations

import itertools
from typing import Sequence

import numpy as np

from evojax_morph.evolve.config import EvolveConfig


def _ranking(fitness: Sequence[float]) -> np.ndarray:
    """Indices from fittest to least fit; ties by lower index; NaN counts as -inf."""
    f = np.asarray(fitness, dtype=float).reshape(-1)
    key = np.where(np.isnan(f), -np.inf, f)
    return np.argsort(-key, kind="stable")


def select_parents(fitness: Sequence[float], cfg: EvolveConfig) -> list[int]:
    """Indices of the ``num_parents`` fittest, fittest first (deterministic)."""
    if len(fitness) < cfg.num_parents:
        raise ValueError(f"select_parents: need >= {cfg.num_parents} fitness values, got {len(fitness)}")
    return [int(i) for i in _ranking(fitness)[: cfg.num_parents]]


def select_replaced(fitness: Sequence[float], n: int, cfg: EvolveConfig) -> list[int]:
    """Indices of the ``n`` least fit, least fit first (the exact reverse of the ranking)."""
    if not 0 <= n <= len(fitness):
        raise ValueError(f"select_replaced: n must be in [0, {len(fitness)}], got {n}")
    ranking = _ranking(fitness)
    return [int(i) for i in ranking[::-1][:n]]


def _fitness_key(fitness: Sequence[float]) -> np.ndarray:
    f = np.asarray(fitness, dtype=float).reshape(-1)
    return np.where(np.isnan(f), -np.inf, f)


def tournament(fitness: Sequence[float], k: int, rng: np.random.Generator, exclude: Sequence[int] = ()) -> int:
    """The winner of one k-tournament: ``min(k, candidates)`` bodies drawn uniformly without
    replacement from those not in ``exclude``; the fittest wins (NaN counts as -inf, ties go
    to the lower index)."""
    candidates = np.array([i for i in range(len(fitness)) if i not in set(exclude)])
    if len(candidates) == 0:
        raise ValueError("tournament: no candidates")
    drawn = np.sort(rng.choice(candidates, size=min(k, len(candidates)), replace=False))
    key = _fitness_key(fitness)
    return int(drawn[np.argmax(key[drawn])])  # argmax: the first (lowest index) of the ties


def select_pairs(fitness: Sequence[float], cfg: EvolveConfig, rng: np.random.Generator) -> list[tuple[int, int]]:
    """The ``breeds`` parent pairs of a generation. truncation: the ``num_parents``
    fittest, their pairs in turn (draws nothing); tournament and aging: two k-tournaments per
    pair, the second among the bodies other than the first winner."""
    if cfg.selection == "truncation":
        pairs = itertools.cycle(itertools.combinations(select_parents(fitness, cfg), 2))
        return [next(pairs) for _ in range(cfg.breeds)]
    out = []
    for _ in range(cfg.breeds):
        i = tournament(fitness, cfg.tournament_size, rng)
        out.append((i, tournament(fitness, cfg.tournament_size, rng, exclude=(i,))))
    return out


def select_oldest(ages: Sequence[int], fitness: Sequence[float], n: int) -> list[int]:
    """Indices of the ``n`` oldest, oldest first; among equal ages the least fit first (and
    among equal fitness the higher index, as :func:`select_replaced`), so with every age
    equal this is :func:`select_replaced`."""
    if not 0 <= n <= len(fitness) or len(ages) != len(fitness):
        raise ValueError(f"select_oldest: n must be in [0, {len(fitness)}] and one age per body")
    idx = np.arange(len(fitness))
    order = np.lexsort((-idx, _fitness_key(fitness), -np.asarray(ages)))
    return [int(i) for i in order[:n]]


def select_leaving(state, cfg: EvolveConfig) -> list[int]:
    """The slots the ``2 * breeds`` children take in ``state`` (an ``evolver.EvolutionState``
    told its fitness): the least fit (truncation, tournament) or the oldest (aging)."""
    if cfg.selection == "aging":
        return select_oldest(state.ages, state.fitness, cfg.num_children)
    return select_replaced(state.fitness, cfg.num_children, cfg)
