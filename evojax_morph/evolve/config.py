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

CONE_MAX = 180.0  # the genome format's largest ball cone (degrees)
SELECTIONS = ("truncation", "tournament", "aging")
SEED_ANT = "ant"  # the seed_genomes entry for genome.ant()


@dataclass(frozen=True)
class EvolveConfig:
    """Every number of the seed's evolution; the defaults reproduce it.

    Ranges given as ``(lo, hi)`` pairs of ints are inclusive. Probabilities are per event
    (per genome, per leg or per segment, as the field comment says).
    """

    # Generation loop
    population: int = 10
    num_parents: int = 2
    breeds: int = 3  # each breed makes 2 children, which replace the least fit
    p_micro: float = 1.0  # per child
    p_macro: float = 1.0  # per child
    # Selection (module docstring): "truncation" (the seed's), "tournament" or "aging"
    selection: str = "truncation"
    tournament_size: int = 4  # tournament and aging: bodies drawn per tournament (at most all)

    # Seeding (module docstring): the first population from these genomes, "ant" or genome
    # JSON files, instead of random ones; () = random (the seed's)
    seed_genomes: tuple[str, ...] = ()
    seed_unmutated: int = 1  # unmutated copies of each seed genome; mutated copies fill the rest

    # Initialisation
    init_legs: tuple[int, int] = (1, 5)
    init_segments: tuple[int, int] = (1, 4)  # per leg
    p_sphere: float = 0.5  # else capsule
    sphere_radius_mean: float = 0.25
    sphere_radius_std: float = 0.1
    sphere_radius_max: float = 1.0
    capsule_radius: float = 0.08
    capsule_length_mean: float = 0.75
    capsule_length_std: float = 0.1
    capsule_length_max: float = 1.0
    segment_radius: float = 0.08
    segment_length_max: float = 0.5  # U[0, max)
    p_hinge: float = 0.5  # else ball
    hinge_axis_scale: float = 3.0  # each component U[0, scale)
    p_restricted: float = 0.5
    range_lower: tuple[int, int] = (-120, 119)  # degrees, randint inclusive
    range_upper_max: int = 120  # upper = randint(lower + 1, this)
    ball_cone_min: float = 1.0  # cone = clip(|lower|, this, 180)
    attach_scale: float = 1.05  # attachment radius = this * body extent
    gear: float = G.DEFAULT_GEAR

    # Micro mutation
    p_body: float = 0.1  # per genome: resample the body
    p_range: float = 0.75  # per restricted segment
    range_sigma: float = 10.0  # degrees
    p_axis: float = 0.75  # per hinge segment
    axis_sigma: float = 1.0  # component *= 1 + N(0, sigma)
    p_length: float = 0.75  # per segment
    micro_length_mean: float = 0.75  # length *= min(|N(mean, std)|, max)
    micro_length_std: float = 0.1
    micro_length_max: float = 1.0

    # Macro mutation
    p_remove_leg: float = 0.1  # per genome with > 1 leg
    p_add_leg: float = 0.1  # per genome below capacity
    p_remove_segment: float = 0.01  # per leg with > 1 segment (never the first)
    p_append_segment: float = 0.01  # per leg below capacity
    p_macro_length: float = 0.3  # per segment: length *= |N(mean, std)|
    macro_length_mean: float = 0.75
    macro_length_std: float = 0.15
    p_flip_joint: float = 0.1  # per segment: hinge <-> ball with a fresh axis and range

    # Limits
    min_size: float = 0.02  # floor for every length and radius an operator writes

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
