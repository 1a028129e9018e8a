"""``EvolveConfig``: every number of the seed's evolution (its defaults reproduce it), validated
on construction, and :func:`check_capacity` (initial genomes within the run's template).
Free of JAX and MuJoCo: the command line reads it first.
"""

from __future__ import annotations

from dataclasses import dataclass

from evojax_morph.body import genome as G
from evojax_morph.errors import ConfigError
from evojax_morph.fields import check_fields, setting

CONE_MAX = 180.0  # the genome format's largest ball cone (degrees)
SELECTIONS = ("truncation", "tournament", "aging")
SEED_ANT = "ant"  # the seed_genomes entry for genome.ant()


def probability(default: float, help: str, **rule):
    """A field that is a probability: in [0, 1]."""
    return setting(default, help, ge=0.0, le=1.0, **rule)


def _is_text(name: str) -> bool:
    return name.strip() != ""


@dataclass(frozen=True)
class EvolveConfig:
    """Every number of the seed's evolution; the defaults reproduce it.

    Ranges given as ``(lo, hi)`` pairs of ints are inclusive. Probabilities are per event
    (per genome, per leg or per segment, as each field's description says).
    """

    # Generation loop
    population: int = setting(10, "evolved bodies per generation (the Ant baseline comes on top)")
    num_parents: int = setting(2, "truncation: the fittest bodies selected as parents (tournament, aging: unused)",
                               ge=2, why="breeding takes a pair")
    breeds: int = setting(3, "breedings per generation; each makes 2 children, which replace the least fit (aging:"
                             " the oldest)", ge=0)
    p_micro: float = probability(1.0, "probability of a micro mutation, per child")
    p_macro: float = probability(1.0, "probability of a macro mutation, per child")
    selection: str = setting("truncation", "truncation = the fittest breed, children replace the least fit (the "
                                           "seed's); tournament = parents by k-tournaments, children replace the "
                                           "least fit; aging = parents by k-tournaments, children replace the "
                                           "oldest (ties: the least fit), DERL-style",
                             short="who breeds and who leaves (docs/populations.md)", choices=SELECTIONS)
    tournament_size: int = setting(4, "tournament, aging: bodies drawn per tournament (its fittest becomes a "
                                      "parent)", ge=1)

    # Seeding
    seed_genomes: tuple[str, ...] = setting((), "the first population from these genomes instead of random ones: "
                                                "\"ant\" or genome JSON files, then mutated copies of them (e.g. "
                                                "--evolve.seed_genomes ant)",
                                            check=(_is_text, f"must be {SEED_ANT!r} or a genome file's path"))
    seed_unmutated: int = setting(1, "unmutated copies of each seed genome in the first population (mutated copies"
                                     " fill the rest)", ge=0)

    # Initialisation
    init_legs: tuple[int, int] = setting((1, 5), "[min, max] legs of an initial body (inclusive)", ge=1, order="<=")
    init_segments: tuple[int, int] = setting((1, 4), "[min, max] segments per leg of an initial body (inclusive)",
                                             ge=1, order="<=")
    p_sphere: float = probability(0.5, "probability that an initial body is a sphere, else a capsule")
    sphere_radius_mean: float = setting(0.25, "initial sphere radius ~ N(mean, std), at most max")
    sphere_radius_std: float = setting(0.1, "see sphere_radius_mean", ge=0)
    sphere_radius_max: float = setting(1.0, "see sphere_radius_mean", gt=0)
    capsule_radius: float = setting(0.08, "radius of an initial capsule body", gt=0)
    capsule_length_mean: float = setting(0.75, "initial capsule length ~ N(mean, std), at most max")
    capsule_length_std: float = setting(0.1, "see capsule_length_mean", ge=0)
    capsule_length_max: float = setting(1.0, "see capsule_length_mean", gt=0)
    segment_radius: float = setting(0.08, "radius of every leg segment", gt=0)
    segment_length_max: float = setting(0.5, "initial segment length ~ U[0, this)", gt=0)
    p_hinge: float = probability(0.5, "probability that a segment's joint is a hinge, else a ball")
    hinge_axis_scale: float = setting(3.0, "each component of an initial hinge axis ~ U[0, this)", gt=0)
    p_restricted: float = probability(0.5, "probability that a joint's range is restricted")
    range_lower: tuple[int, int] = setting((-120, 119), "[lo, hi] of a restricted range's lower bound in degrees "
                                                        "(inclusive)")
    range_upper_max: int = setting(120, "a restricted range's upper bound = randint(lower + 1, this), degrees")
    ball_cone_min: float = setting(1.0, "a ball joint's cone = clip(|lower|, this, 180), degrees", gt=0, le=CONE_MAX)
    attach_scale: float = setting(1.05, "leg attachment radius = this x the body's extent", gt=0)
    gear: float = setting(G.DEFAULT_GEAR, "motor gear of every new segment", gt=0)

    # Micro mutation
    p_body: float = probability(0.1, "micro: probability per genome of resampling the body")
    p_range: float = probability(0.75, "micro: probability per restricted segment of perturbing its range")
    range_sigma: float = setting(10.0, "micro: std of a range perturbation, degrees", ge=0)
    p_axis: float = probability(0.75, "micro: probability per hinge segment of perturbing its axis")
    axis_sigma: float = setting(1.0, "micro: each axis component *= 1 + N(0, this)", ge=0)
    p_length: float = probability(0.75, "micro: probability per segment of scaling its length")
    micro_length_mean: float = setting(0.75, "micro: length *= min(|N(mean, std)|, max)")
    micro_length_std: float = setting(0.1, "see micro_length_mean", ge=0)
    micro_length_max: float = setting(1.0, "see micro_length_mean", gt=0)

    # Macro mutation
    p_remove_leg: float = probability(0.1, "macro: probability per genome with more than 1 leg of removing one")
    p_add_leg: float = probability(0.1, "macro: probability per genome below capacity of adding a leg")
    p_remove_segment: float = probability(0.01, "macro: probability per leg with more than 1 segment of removing one "
                                                "(never the first)")
    p_append_segment: float = probability(0.01, "macro: probability per leg below capacity of appending a segment")
    p_macro_length: float = probability(0.3, "macro: probability per segment of length *= |N(mean, std)|")
    macro_length_mean: float = setting(0.75, "see p_macro_length")
    macro_length_std: float = setting(0.15, "see p_macro_length", ge=0)
    p_flip_joint: float = probability(0.1, "macro: probability per segment of switching hinge <-> ball (fresh axis and"
                                           " range)")

    # Limits
    min_size: float = setting(0.02, "floor of every length and radius an operator writes, metres", gt=0)

    def __post_init__(self):
        check_fields(self, "evolve")
        _check(len(self.seed_genomes) <= self.population, "seed_genomes",
               f"more seed genomes than the population of {self.population}", list(self.seed_genomes))
        _check(len(self.seed_genomes) * self.seed_unmutated <= self.population, "seed_unmutated",
               f"{len(self.seed_genomes)} seed genomes x this exceed the population of {self.population}",
               self.seed_unmutated)
        _check(
            self.population >= self.num_parents + 2 * self.breeds, "population",
            f"must be >= num_parents + 2 * breeds = {self.num_parents + 2 * self.breeds} "
            "(parents must survive their children)", self.population,
        )
        lo, hi = self.range_lower
        _check(lo <= hi < self.range_upper_max, "range_lower", "must satisfy lo <= hi < range_upper_max",
               self.range_lower)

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
