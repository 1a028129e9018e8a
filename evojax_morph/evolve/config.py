"""``EvolveConfig``: every number of the seed's evolution (its defaults reproduce it), validated
on construction, and :func:`check_capacity` (initial genomes within the run's template).
Free of JAX and MuJoCo: the command line reads it first.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from evojax_morph.body import genome as G
from evojax_morph.errors import ConfigError
from evojax_morph.fields import described

CONE_MAX = 180.0  # the genome format's largest ball cone (degrees)
SELECTIONS = ("truncation", "tournament", "aging")
SEED_ANT = "ant"  # the seed_genomes entry for genome.ant()


@dataclass(frozen=True)
class EvolveConfig:
    """Every number of the seed's evolution; the defaults reproduce it.

    Ranges given as ``(lo, hi)`` pairs of ints are inclusive. Probabilities are per event
    (per genome, per leg or per segment, as each field's description says).
    """

    # Generation loop
    population: int = described(10, "evolved bodies per generation (the Ant baseline comes on top)")
    num_parents: int = described(2, "truncation: the fittest bodies selected as parents (tournament, aging: unused)")
    breeds: int = described(3, "breedings per generation; each makes 2 children, which replace the least fit (aging:"
                               " the oldest)")
    p_micro: float = described(1.0, "probability of a micro mutation, per child")
    p_macro: float = described(1.0, "probability of a macro mutation, per child")
    selection: str = described("truncation", "truncation = the fittest breed, children replace the least fit (the "
                                             "seed's); tournament = parents by k-tournaments, children replace the "
                                             "least fit; aging = parents by k-tournaments, children replace the "
                                             "oldest (ties: the least fit), DERL-style",
                                             short="who breeds and who leaves (docs/populations.md)")
    tournament_size: int = described(4, "tournament, aging: bodies drawn per tournament (its fittest becomes a "
                                        "parent)")

    # Seeding
    seed_genomes: tuple[str, ...] = described((), "the first population from these genomes instead of random ones: "
                                                  "\"ant\" or genome JSON files, then mutated copies of them (e.g. "
                                                  "--evolve.seed_genomes ant)")
    seed_unmutated: int = described(1, "unmutated copies of each seed genome in the first population (mutated copies"
                                       " fill the rest)")

    # Initialisation
    init_legs: tuple[int, int] = described((1, 5), "[min, max] legs of an initial body (inclusive)")
    init_segments: tuple[int, int] = described((1, 4), "[min, max] segments per leg of an initial body (inclusive)")
    p_sphere: float = described(0.5, "probability that an initial body is a sphere, else a capsule")
    sphere_radius_mean: float = described(0.25, "initial sphere radius ~ N(mean, std), at most max")
    sphere_radius_std: float = described(0.1, "see sphere_radius_mean")
    sphere_radius_max: float = described(1.0, "see sphere_radius_mean")
    capsule_radius: float = described(0.08, "radius of an initial capsule body")
    capsule_length_mean: float = described(0.75, "initial capsule length ~ N(mean, std), at most max")
    capsule_length_std: float = described(0.1, "see capsule_length_mean")
    capsule_length_max: float = described(1.0, "see capsule_length_mean")
    segment_radius: float = described(0.08, "radius of every leg segment")
    segment_length_max: float = described(0.5, "initial segment length ~ U[0, this)")
    p_hinge: float = described(0.5, "probability that a segment's joint is a hinge, else a ball")
    hinge_axis_scale: float = described(3.0, "each component of an initial hinge axis ~ U[0, this)")
    p_restricted: float = described(0.5, "probability that a joint's range is restricted")
    range_lower: tuple[int, int] = described((-120, 119), "[lo, hi] of a restricted range's lower bound in degrees "
                                                          "(inclusive)")
    range_upper_max: int = described(120, "a restricted range's upper bound = randint(lower + 1, this), degrees")
    ball_cone_min: float = described(1.0, "a ball joint's cone = clip(|lower|, this, 180), degrees")
    attach_scale: float = described(1.05, "leg attachment radius = this x the body's extent")
    gear: float = described(G.DEFAULT_GEAR, "motor gear of every new segment")

    # Micro mutation
    p_body: float = described(0.1, "micro: probability per genome of resampling the body")
    p_range: float = described(0.75, "micro: probability per restricted segment of perturbing its range")
    range_sigma: float = described(10.0, "micro: std of a range perturbation, degrees")
    p_axis: float = described(0.75, "micro: probability per hinge segment of perturbing its axis")
    axis_sigma: float = described(1.0, "micro: each axis component *= 1 + N(0, this)")
    p_length: float = described(0.75, "micro: probability per segment of scaling its length")
    micro_length_mean: float = described(0.75, "micro: length *= min(|N(mean, std)|, max)")
    micro_length_std: float = described(0.1, "see micro_length_mean")
    micro_length_max: float = described(1.0, "see micro_length_mean")

    # Macro mutation
    p_remove_leg: float = described(0.1, "macro: probability per genome with more than 1 leg of removing one")
    p_add_leg: float = described(0.1, "macro: probability per genome below capacity of adding a leg")
    p_remove_segment: float = described(0.01, "macro: probability per leg with more than 1 segment of removing one "
                                              "(never the first)")
    p_append_segment: float = described(0.01, "macro: probability per leg below capacity of appending a segment")
    p_macro_length: float = described(0.3, "macro: probability per segment of length *= |N(mean, std)|")
    macro_length_mean: float = described(0.75, "see p_macro_length")
    macro_length_std: float = described(0.15, "see p_macro_length")
    p_flip_joint: float = described(0.1, "macro: probability per segment of switching hinge <-> ball (fresh axis and"
                                         " range)")

    # Limits
    min_size: float = described(0.02, "floor of every length and radius an operator writes, metres")

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name.startswith("p_"):
                _check(0 <= value <= 1, f.name, "must be in [0, 1]", value)
            elif isinstance(value, float):
                _check(math.isfinite(value), f.name, "must be finite", value)
        for name in ("population", "num_parents", "breeds", "range_upper_max", "tournament_size", "seed_unmutated"):
            _check(isinstance(getattr(self, name), int), name, "must be an int", getattr(self, name))
        _check(self.selection in SELECTIONS, "selection", f"must be one of {', '.join(SELECTIONS)}", self.selection)
        _check(self.tournament_size >= 1, "tournament_size", "must be >= 1", self.tournament_size)
        _check(isinstance(self.seed_genomes, tuple), "seed_genomes", "must be a list", self.seed_genomes)
        for k, name in enumerate(self.seed_genomes):
            _check(isinstance(name, str) and name.strip() != "", f"seed_genomes[{k}]",
                   f"must be {SEED_ANT!r} or a genome file's path", name)
        _check(len(self.seed_genomes) <= self.population, "seed_genomes",
               f"more seed genomes than the population of {self.population}", list(self.seed_genomes))
        _check(self.seed_unmutated >= 0, "seed_unmutated", "must be >= 0", self.seed_unmutated)
        _check(len(self.seed_genomes) * self.seed_unmutated <= self.population, "seed_unmutated",
               f"{len(self.seed_genomes)} seed genomes x this exceed the population of {self.population}",
               self.seed_unmutated)
        _check(self.num_parents >= 2, "num_parents", "must be >= 2 (breeding takes a pair)", self.num_parents)
        _check(self.breeds >= 0, "breeds", "must be >= 0", self.breeds)
        _check(
            self.population >= self.num_parents + 2 * self.breeds, "population",
            f"must be >= num_parents + 2 * breeds = {self.num_parents + 2 * self.breeds} "
            "(parents must survive their children)", self.population,
        )
        for name in ("init_legs", "init_segments"):
            lo, hi = getattr(self, name)
            _check(1 <= lo <= hi, name, "must satisfy 1 <= lo <= hi", (lo, hi))
        lo, hi = self.range_lower
        _check(lo <= hi < self.range_upper_max, "range_lower", "must satisfy lo <= hi < range_upper_max", self.range_lower)
        _check(0 < self.ball_cone_min <= CONE_MAX, "ball_cone_min", "must be in (0, 180]", self.ball_cone_min)
        _check(self.min_size > 0, "min_size", "must be > 0", self.min_size)
        for name in (
            "sphere_radius_max", "capsule_radius", "capsule_length_max", "segment_radius",
            "segment_length_max", "hinge_axis_scale", "attach_scale", "gear", "micro_length_max",
        ):
            _check(getattr(self, name) > 0, name, "must be > 0", getattr(self, name))
        for name in ("sphere_radius_std", "capsule_length_std", "range_sigma", "axis_sigma",
                     "micro_length_std", "macro_length_std"):
            _check(getattr(self, name) >= 0, name, "must be >= 0", getattr(self, name))

    @property
    def num_children(self) -> int:
        return 2 * self.breeds


def _check(ok: bool, name: str, what: str, value) -> None:
    if not ok:
        raise ConfigError(f"evolve.{name}", f"{what}, got {value!r}")


def check_capacity(cfg: EvolveConfig, capacity: G.Capacity, name: str = "capacity") -> None:
    """ConfigError if initial genomes could exceed ``capacity`` (``name``: how the message
    calls it, e.g. "env.capacity")."""
    for field_name, limit in (("init_legs", "max_legs"), ("init_segments", "max_segments")):
        hi = getattr(cfg, field_name)[1]
        _check(hi <= getattr(capacity, limit), field_name,
               f"upper end exceeds {name}.{limit} = {getattr(capacity, limit)}", getattr(cfg, field_name))
