"""Evolution operators on genomes: initialisation (random or seeded), micro/macro mutation,
breeding.

The operators reproduce the seed implementation's distributions and probabilities (every
number is a field of :class:`EvolveConfig`, with the seed's value as default). A generation
keeps the ``population - 2 * breeds`` fittest genomes unchanged (elitism), breeds the
``num_parents`` fittest ``breeds`` times (two children each), gives every child a micro and
a macro mutation, and lets the children replace the least fit. Micro mutation nudges values
(body resample p 0.1; per segment, p 0.75 each: joint range += 10·N(0,1), hinge axis
components *= 1+N(0,1), length *= min(|N(0.75,0.1)|,1)); macro mutation changes structure
(remove/add a leg p 0.1 each; per leg remove/append a segment p 0.01 each; per segment
length *= |N(0.75,0.15)| p 0.3 and hinge<->ball flip p 0.1). Breeding pools both parents'
legs, shuffles them and deals them to two children, which keep their parents' bodies; legs
keep their absolute attachment points.

Capacity enforcement (docs/genome.md, "Capacity"): every genome must fit the padded template of
``capacity.max_legs`` legs x ``capacity.max_segments`` segments (the run's
``env.capacity``, given to the operators and the :class:`Evolver`; not a field of
:class:`EvolveConfig`), so the operators are built never to produce a larger genome
(nothing is generated and then rejected). Initialisation draws at most ``max_legs`` legs
of at most ``max_segments`` segments (:func:`check_capacity` refuses init ranges beyond
the capacity); "add a leg" and "append a segment" simply do not fire on a genome or leg
that is already full, and "remove" never takes the last leg or a leg's first
segment. Breeding pools the two parents' legs (first dropping random extra legs if the pool
holds more than ``2 * max_legs``), shuffles them and deals child 1 a uniform number of them
between ``max(1, n - max_legs)`` and ``min(n - 1, max_legs)``, child 2 the rest, so both
children get at least one and at most ``max_legs`` legs. Every length or radius an operator
writes is floored at ``min_size`` (default 2 cm), because the seed's length mutation shrinks
on average and would otherwise drive lengths towards 0, which MuJoCo cannot compile. Every
operator's output passes ``genome.validate(g, capacity)``.

Deviations from the seed, all forced by the genome format or by long runs:

* A ball joint's range is ``(0, cone)`` with ``0 < cone <= 180``. The seed drew it as
  ``(0, lower)`` with ``lower = randint(-120, 119)``, which can be negative or zero (MuJoCo
  rejects that); here ``cone = clip(|lower|, 1, 180)``. Micro mutation: ``cone += 10·N(0,1)``,
  clipped to ``[1, 180]``.
* A mutated hinge range is kept strictly ordered (swapped; nudged apart if equal).
* A mutated hinge axis is rescaled to the old axis's length. MuJoCo uses only the axis
  direction, which the rescaling leaves exactly as the seed's mutation makes it; without it
  the axis length performs a multiplicative random walk that shrinks on average
  (E log|1+N(0,1)| ≈ -0.21), so over ~100 generations of descent axes would underflow the
  zero-axis check. A mutation that nearly cancels the axis (new length < 1e-6 of the old)
  keeps the old axis; a freshly drawn all-zero axis is redrawn.
* Sizes are floored at ``min_size``; an attachment point that (after breeding or a body
  resample) lies within 1 mm of the body's centre (line) is pushed out to 1 mm, so that the
  rigid connector has a length.

Seeding (``evolve.seed_genomes``, the paper's named future work): the first population is
made of given genomes, ``"ant"`` (:func:`genome.ant`) or genome files, instead of random
ones: ``seed_unmutated`` copies of each, unchanged, then mutated copies (a micro and a
macro mutation each, as a child gets, from the run's Generator; the seeds taken in turn)
until the population is full. Their lineage says ``"ops": ["seed", ...]`` with the
operators that changed them and ``"seed"``: the entry of ``seed_genomes`` they come from.
:func:`load_seeds` reads and checks the files (one :class:`ConfigError` naming the entry
and the file); the command line calls it before training starts, :meth:`Evolver.init` again.

All randomness comes from an explicit ``numpy.random.Generator``; nothing here touches
global random state, so a seed reproduces a run exactly.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from evojax_morph.body import genome as G
from evojax_morph.errors import ConfigError
from evojax_morph.evolve.config import CONE_MAX, EvolveConfig, SEED_ANT

_AXIS_EPS = 1e-6
_MIN_CONNECTOR = 1e-3  # metres: the shortest connector an operator leaves between body and leg


# ---------------------------------------------------------------------------------------
# Initial distributions


def _size(value: float, cfg: EvolveConfig) -> float:
    return max(float(value), cfg.min_size)


def _randint(rng: np.random.Generator, lo: int, hi: int) -> int:
    """Uniform int in [lo, hi], inclusive like Python's random.randint used by the seed."""
    return int(rng.integers(lo, hi + 1))


def random_body(rng: np.random.Generator, cfg: EvolveConfig) -> G.Body:
    """Sphere (radius min(|N(0.25,0.1)|,1)) or capsule (radius 0.08, length min(|N(0.75,0.1)|,1))."""
    if rng.random() < cfg.p_sphere:
        r = min(abs(rng.normal(cfg.sphere_radius_mean, cfg.sphere_radius_std)), cfg.sphere_radius_max)
        return G.Body("sphere", _size(r, cfg))
    length = min(abs(rng.normal(cfg.capsule_length_mean, cfg.capsule_length_std)), cfg.capsule_length_max)
    return G.Body("capsule", _size(cfg.capsule_radius, cfg), _size(length, cfg))


def _random_axis(rng: np.random.Generator, cfg: EvolveConfig) -> G.Vec3:
    while True:  # an all-zero draw (measure zero) would be an invalid axis
        axis = cfg.hinge_axis_scale * rng.random(3)
        if np.linalg.norm(axis) >= _AXIS_EPS:
            return tuple(float(v) for v in axis)


def _random_range(rng: np.random.Generator, joint: str, cfg: EvolveConfig) -> tuple[float, float] | None:
    """None (unrestricted) or the seed's randint range; a ball gets a cone from |lower|."""
    if rng.random() >= cfg.p_restricted:
        return None
    lower = _randint(rng, *cfg.range_lower)
    if joint == "ball":
        return (0.0, float(np.clip(abs(lower), cfg.ball_cone_min, CONE_MAX)))
    return (float(lower), float(_randint(rng, lower + 1, cfg.range_upper_max)))


def _random_joint(rng: np.random.Generator, joint: str, cfg: EvolveConfig) -> dict:
    """The joint fields of a segment (axis, range) drawn fresh for ``joint``."""
    axis = _random_axis(rng, cfg) if joint == "hinge" else None
    return {"joint": joint, "axis": axis, "range": _random_range(rng, joint, cfg)}


def random_segment(rng: np.random.Generator, cfg: EvolveConfig) -> G.Segment:
    """Length U[0,0.5) (floored), radius 0.08, hinge or ball, maybe restricted."""
    length = _size(rng.random() * cfg.segment_length_max, cfg)
    joint = "hinge" if rng.random() < cfg.p_hinge else "ball"
    return G.Segment(length=length, radius=_size(cfg.segment_radius, cfg), gear=cfg.gear,
                     **_random_joint(rng, joint, cfg))


def _random_attach(rng: np.random.Generator, body: G.Body, cfg: EvolveConfig) -> G.Vec3:
    """A uniform direction (normalised Gaussian) at 1.05 x the body's extent."""
    while True:
        v = rng.normal(size=3)
        n = np.linalg.norm(v)
        if n > 1e-12:
            break
    attach = tuple(float(x) for x in v / n * cfg.attach_scale * body.extent)
    return _clear_of_axis(body, attach)


def _clear_of_axis(body: G.Body, attach: G.Vec3) -> G.Vec3:
    """Push an attachment point to ``_MIN_CONNECTOR`` from the body's centre (line), since
    validate rejects a zero-length connector. A fresh draw never lands there, but a leg
    moved onto another body by breeding or a body resample can (rarely)."""
    start = np.asarray(G.connector_start(body, attach))
    offset = np.asarray(attach) - start
    d = float(np.linalg.norm(offset))
    if d >= _MIN_CONNECTOR:
        return attach
    direction = offset / d if d > 1e-12 else np.array([0.0, 0.0, 1.0])
    return tuple(float(v) for v in start + direction * _MIN_CONNECTOR)


def random_leg(rng: np.random.Generator, body: G.Body, cfg: EvolveConfig) -> G.Leg:
    """A leg of randint(1, 4) fresh segments attached on a sphere around ``body``."""
    attach = _random_attach(rng, body, cfg)
    n = _randint(rng, *cfg.init_segments)
    return G.Leg(attach=attach, segments=tuple(random_segment(rng, cfg) for _ in range(n)))


def random_genome(rng: np.random.Generator, cfg: EvolveConfig) -> G.Genome:
    """A random body with randint(1, 5) random legs."""
    body = random_body(rng, cfg)
    n = _randint(rng, *cfg.init_legs)
    return G.Genome(body=body, legs=tuple(random_leg(rng, body, cfg) for _ in range(n)))


def init_population(rng: np.random.Generator, cfg: EvolveConfig) -> list[G.Genome]:
    """``cfg.population`` independent random genomes."""
    return [random_genome(rng, cfg) for _ in range(cfg.population)]


def load_seeds(cfg: EvolveConfig, capacity: G.Capacity) -> list[G.Genome]:
    """The genomes of ``cfg.seed_genomes`` (``"ant"``: :func:`genome.ant`; otherwise a
    genome file), each checked against ``capacity``. A missing, unreadable or invalid file,
    or a genome too large for the template, is a ConfigError naming the entry and the file,
    e.g. ``evolve.seed_genomes[1]: bodies/x.json: legs[0].segments[0].radius: must be > 0``."""
    out = []
    for k, name in enumerate(cfg.seed_genomes):
        try:
            if name == SEED_ANT:
                out.append(G.validate(G.ant(), capacity))
            else:
                out.append(G.load(name, capacity))
        except G.GenomeError as e:
            text = " ".join(str(e).split())
            if isinstance(e, G.CapacityError):  # the run's option that makes room for it
                text += f" (env.capacity.{e.limit}: raise it with --env.capacity.{e.limit} {e.needed})"
            raise ConfigError(f"evolve.seed_genomes[{k}]", text if text.startswith(name) else f"{name}: {text}") from None
    return out


def seed_population(seeds: Sequence[G.Genome], rng: np.random.Generator, cfg: EvolveConfig,
                    capacity: G.Capacity) -> tuple[list[G.Genome], list[dict]]:
    """The first population from ``seeds`` (module docstring): ``cfg.seed_unmutated``
    copies of each, then mutated copies of them in turn (micro with ``p_micro``, macro with
    ``p_macro``) up to ``cfg.population``. Returns the genomes and their lineage entries."""
    names = cfg.seed_genomes
    population, lineage = [], []
    for k, g in enumerate(seeds):
        for _ in range(cfg.seed_unmutated):
            population.append(g)
            lineage.append({"index": len(lineage), "parents": [], "ops": ["seed"], "seed": names[k]})
    k = 0
    while len(population) < cfg.population:
        child, ops = mutate(seeds[k % len(seeds)], rng, cfg, capacity)
        population.append(child)
        lineage.append({"index": len(lineage), "parents": [], "ops": ["seed"] + ops, "seed": names[k % len(seeds)]})
        k += 1
    return population, lineage


def mutate(genome: G.Genome, rng: np.random.Generator, cfg: EvolveConfig,
           capacity: G.Capacity) -> tuple[G.Genome, list[str]]:
    """What a child gets after breeding: a micro mutation with probability ``p_micro``,
    then a macro one with ``p_macro``. Returns the genome and the operators that fired."""
    ops: list[str] = []
    if rng.random() < cfg.p_micro:
        ops.append("micro")
        genome = _micro(genome, rng, cfg, capacity, ops)
    if rng.random() < cfg.p_macro:
        ops.append("macro")
        genome = _macro(genome, rng, cfg, capacity, ops)
    return genome, ops


# ---------------------------------------------------------------------------------------
# Micro mutation: values change, structure (leg/segment counts, joint types) never does


def micro_mutate(genome: G.Genome, rng: np.random.Generator, cfg: EvolveConfig,
                 capacity: G.Capacity = G.Capacity()) -> G.Genome:
    """Body resample (p_body) and per-segment range/axis/length nudges. Returns a new genome."""
    return _micro(genome, rng, cfg, capacity, [])


def _micro(genome: G.Genome, rng: np.random.Generator, cfg: EvolveConfig, capacity: G.Capacity,
           ops: list[str]) -> G.Genome:
    body, legs = genome.body, genome.legs
    if rng.random() < cfg.p_body:
        body = random_body(rng, cfg)
        legs = tuple(dataclasses.replace(leg, attach=_clear_of_axis(body, leg.attach)) for leg in legs)
        _note(ops, "micro:body")
    legs = tuple(
        dataclasses.replace(leg, segments=tuple(_micro_segment(s, rng, cfg, ops) for s in leg.segments))
        for leg in legs
    )
    return G.validate(G.Genome(body=body, legs=legs), capacity)


def _micro_segment(s: G.Segment, rng: np.random.Generator, cfg: EvolveConfig, ops: list[str]) -> G.Segment:
    changes = {}
    if s.range is not None and rng.random() < cfg.p_range:
        changes["range"] = _mutate_range(s, rng, cfg)
        _note(ops, "micro:range")
    if s.joint == "hinge" and rng.random() < cfg.p_axis:
        changes["axis"] = _mutate_axis(s.axis, rng, cfg)
        _note(ops, "micro:axis")
    if rng.random() < cfg.p_length:
        factor = min(abs(rng.normal(cfg.micro_length_mean, cfg.micro_length_std)), cfg.micro_length_max)
        changes["length"] = _size(s.length * factor, cfg)
        _note(ops, "micro:length")
    return dataclasses.replace(s, **changes) if changes else s


def _mutate_range(s: G.Segment, rng: np.random.Generator, cfg: EvolveConfig) -> tuple[float, float]:
    if s.joint == "ball":
        cone = s.range[1] + cfg.range_sigma * rng.normal()
        return (0.0, float(np.clip(cone, cfg.ball_cone_min, CONE_MAX)))
    lo, hi = (float(v + cfg.range_sigma * rng.normal()) for v in s.range)
    lo, hi = min(lo, hi), max(lo, hi)
    if lo == hi:  # validate needs lower < upper strictly
        hi = lo + max(1e-3, abs(lo) * 1e-9)
    return (lo, hi)


def _mutate_axis(axis: G.Vec3, rng: np.random.Generator, cfg: EvolveConfig) -> G.Vec3:
    old = np.asarray(axis, dtype=float)
    new = old * (1.0 + cfg.axis_sigma * rng.normal(size=3))
    old_n, new_n = np.linalg.norm(old), np.linalg.norm(new)
    if new_n < _AXIS_EPS * old_n:
        return axis
    # Same direction as the seed's mutation; the length is kept (see module docstring).
    return tuple(float(v) for v in new * (old_n / new_n))


# ---------------------------------------------------------------------------------------
# Macro mutation: structure changes, within capacity


def macro_mutate(genome: G.Genome, rng: np.random.Generator, cfg: EvolveConfig,
                 capacity: G.Capacity = G.Capacity()) -> G.Genome:
    """Remove/add a leg, remove/append segments, big length changes, joint flips."""
    return _macro(genome, rng, cfg, capacity, [])


def _macro(genome: G.Genome, rng: np.random.Generator, cfg: EvolveConfig, capacity: G.Capacity,
           ops: list[str]) -> G.Genome:
    legs = list(genome.legs)
    if len(legs) > 1 and rng.random() < cfg.p_remove_leg:
        del legs[int(rng.integers(len(legs)))]
        _note(ops, "macro:remove_leg")
    if len(legs) < capacity.max_legs and rng.random() < cfg.p_add_leg:
        legs.append(random_leg(rng, genome.body, cfg))
        _note(ops, "macro:add_leg")
    legs = [_macro_leg(leg, rng, cfg, capacity, ops) for leg in legs]
    return G.validate(G.Genome(body=genome.body, legs=tuple(legs)), capacity)


def _macro_leg(leg: G.Leg, rng: np.random.Generator, cfg: EvolveConfig, capacity: G.Capacity,
               ops: list[str]) -> G.Leg:
    segments = list(leg.segments)
    if len(segments) > 1 and rng.random() < cfg.p_remove_segment:
        # The first segment stays: in the seed it carries the leg's attachment point.
        del segments[int(rng.integers(1, len(segments)))]
        _note(ops, "macro:remove_segment")
    if len(segments) < capacity.max_segments and rng.random() < cfg.p_append_segment:
        segments.append(random_segment(rng, cfg))
        _note(ops, "macro:append_segment")
    return dataclasses.replace(leg, segments=tuple(_macro_segment(s, rng, cfg, ops) for s in segments))


def _macro_segment(s: G.Segment, rng: np.random.Generator, cfg: EvolveConfig, ops: list[str]) -> G.Segment:
    changes = {}
    if rng.random() < cfg.p_macro_length:
        factor = abs(rng.normal(cfg.macro_length_mean, cfg.macro_length_std))
        changes["length"] = _size(s.length * factor, cfg)
        _note(ops, "macro:length")
    if rng.random() < cfg.p_flip_joint:
        changes.update(_random_joint(rng, "ball" if s.joint == "hinge" else "hinge", cfg))
        _note(ops, "macro:flip_joint")
    return dataclasses.replace(s, **changes) if changes else s


# ---------------------------------------------------------------------------------------
# Breeding


def breed(p1: G.Genome, p2: G.Genome, rng: np.random.Generator, cfg: EvolveConfig,
          capacity: G.Capacity = G.Capacity()) -> tuple[G.Genome, G.Genome]:
    """Two children: p1's and p2's bodies, with the parents' pooled legs dealt between them.

    Legs keep their absolute attachment points (moved off the new body's centre line only
    if they would lie on it). Both children get between 1 and ``capacity.max_legs`` legs.
    """
    pool = list(p1.legs) + list(p2.legs)
    cap = capacity.max_legs
    if len(pool) > 2 * cap:  # more legs than two children can hold: drop random extras
        keep = np.sort(rng.choice(len(pool), size=2 * cap, replace=False))
        pool = [pool[i] for i in keep]
    pool = [pool[i] for i in rng.permutation(len(pool))]
    n = len(pool)
    k = _randint(rng, max(1, n - cap), min(n - 1, cap))
    return _child(p1.body, pool[:k], capacity), _child(p2.body, pool[k:], capacity)


def _child(body: G.Body, legs: Sequence[G.Leg], capacity: G.Capacity) -> G.Genome:
    legs = tuple(dataclasses.replace(leg, attach=_clear_of_axis(body, leg.attach)) for leg in legs)
    return G.validate(G.Genome(body=body, legs=legs), capacity)


def _note(ops: list[str], op: str) -> None:
    if op not in ops:
        ops.append(op)
