"""Evolution operators: determinism, validity (incl. MuJoCo compilation), what each operator
may change, capacity, breeding conservation, selection, the ask step, init statistics."""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evojax_morph.evolve import evolver as E
from evojax_morph.evolve import selection
from evojax_morph.evolve import operators
from evojax_morph.evolve import config as evolve_config
from evojax_morph.body import genome as G
from evojax_morph.body import mjcf

# Deterministic examples, no example database written into the repository.
SETTINGS = settings(max_examples=40, deadline=None, database=None, derandomize=True)
seeds = st.integers(min_value=0, max_value=2**63 - 1)

CFG = evolve_config.EvolveConfig()
CAP = G.Capacity()  # the default template, 6 legs x 4 segments
MICRO_OFF = dict(p_body=0.0, p_range=0.0, p_axis=0.0, p_length=0.0)
MACRO_OFF = dict(
    p_remove_leg=0.0, p_add_leg=0.0, p_remove_segment=0.0, p_append_segment=0.0, p_macro_length=0.0,
    p_flip_joint=0.0,
)


def cfg_with(**changes) -> evolve_config.EvolveConfig:
    return dataclasses.replace(CFG, **changes)


def rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def check(g: G.Genome, capacity: G.Capacity = CAP, compile_: bool = True) -> None:
    """Valid, within capacity, and MuJoCo compiles it alone and in the padded template."""
    G.validate(g, capacity)
    assert 1 <= len(g.legs) <= capacity.max_legs
    assert all(1 <= len(leg.segments) <= capacity.max_segments for leg in g.legs)
    assert g.body.radius >= CFG.min_size and (g.body.length is None or g.body.length >= CFG.min_size)
    assert all(s.length >= CFG.min_size and s.radius >= CFG.min_size for leg in g.legs for s in leg.segments)
    if compile_:
        mjcf.compile_model(g)
        mjcf.compile_model(g, capacity=capacity)


def structure(g: G.Genome):
    return (g.body.shape, tuple(tuple(s.joint for s in leg.segments) for leg in g.legs))


def segments(g: G.Genome):
    return [s for leg in g.legs for s in leg.segments]


# ---------------------------------------------------------------------------------------
# Determinism


def test_same_seed_same_population_different_seed_different():
    a = operators.init_population(rng(7), CFG)
    assert a == operators.init_population(rng(7), CFG)
    assert a != operators.init_population(rng(8), CFG)
    assert len(a) == CFG.population


def test_ask_is_deterministic_given_the_state():
    ev = E.Evolver(CFG, CAP)
    told = ev.tell(ev.init(rng(1)), list(range(CFG.population)))
    assert ev.ask(told) == ev.ask(told)  # ask leaves its argument as it was
    other = dataclasses.replace(told, rng=rng(3).bit_generator.state)
    assert ev.ask(told)[1] != ev.ask(other)[1]


# ---------------------------------------------------------------------------------------
# Every operator output validates, fits capacity and compiles


@SETTINGS
@given(seeds)
def test_operator_outputs_validate_and_compile(seed):
    r = rng(seed)
    p1, p2 = operators.random_genome(r, CFG), operators.random_genome(r, CFG)
    check(p1)
    outputs = [operators.micro_mutate(p1, r, CFG), operators.macro_mutate(p1, r, CFG), *operators.breed(p1, p2, r, CFG)]
    # Every structural operator at once, to stress capacity and validity.
    wild = cfg_with(**{k: 1.0 for k in MICRO_OFF}, **{k: 1.0 for k in MACRO_OFF})
    outputs += [operators.macro_mutate(operators.micro_mutate(p2, r, wild), r, wild)]
    for g in outputs:
        check(g)


@SETTINGS
@given(seeds)
def test_small_capacity_is_never_exceeded(seed):
    cap = G.Capacity(max_legs=2, max_segments=2)
    cfg = cfg_with(init_legs=(1, 2), init_segments=(1, 2), p_add_leg=1.0, p_append_segment=1.0)
    r = rng(seed)
    g, h = operators.random_genome(r, cfg), operators.random_genome(r, cfg)
    for _ in range(4):
        g = operators.macro_mutate(operators.micro_mutate(g, r, cfg, cap), r, cfg, cap)
        check(g, cap, compile_=False)
        g, h = operators.breed(g, h, r, cfg, cap)
        check(g, cap, compile_=False)
        check(h, cap, compile_=False)
    check(g, cap)


def test_long_run_stays_valid_and_compiles():
    # Many generations drive lengths to the floor and leg counts to capacity.
    ev, r = E.Evolver(CFG, CAP), rng(0)
    state = ev.init(r)
    for _ in range(60):
        state, pop = ev.ask(ev.tell(state, r.normal(size=len(state.population))))
        for g in pop:
            check(g, compile_=False)
    for g in pop:
        check(g)
        assert all(math.hypot(*s.axis) > 1e-3 for s in segments(g) if s.joint == "hinge")


# ---------------------------------------------------------------------------------------
# Micro mutation changes only what it should


@SETTINGS
@given(seeds)
def test_micro_all_off_is_identity(seed):
    g = operators.random_genome(rng(seed), CFG)
    assert operators.micro_mutate(g, rng(seed + 1), cfg_with(**MICRO_OFF)) == g


@SETTINGS
@given(seeds)
def test_micro_never_changes_structure(seed):
    r = rng(seed)
    g = operators.random_genome(r, CFG)
    m = operators.micro_mutate(g, r, cfg_with(p_body=0.0, p_range=1.0, p_axis=1.0, p_length=1.0))
    assert structure(m) == structure(g)
    assert [leg.attach for leg in m.legs] == [leg.attach for leg in g.legs] and m.body == g.body
    m = operators.micro_mutate(g, r, CFG)
    assert [len(leg.segments) for leg in m.legs] == [len(leg.segments) for leg in g.legs]
    assert [s.joint for s in segments(m)] == [s.joint for s in segments(g)]


@SETTINGS
@given(seeds)
def test_micro_axis_only_changes_hinge_axes(seed):
    r = rng(seed)
    g = operators.random_genome(r, CFG)
    m = operators.micro_mutate(g, r, cfg_with(**{**MICRO_OFF, "p_axis": 1.0}))
    assert m.body == g.body
    for a, b in zip(segments(g), segments(m)):
        assert dataclasses.replace(b, axis=a.axis) == a
        if a.joint == "hinge":
            assert b.axis != a.axis
            # The seed's direction change, at the old length (MuJoCo uses only the direction).
            assert math.isclose(math.hypot(*b.axis), math.hypot(*a.axis), rel_tol=1e-9)


@SETTINGS
@given(seeds)
def test_micro_range_only_changes_restricted_ranges(seed):
    r = rng(seed)
    g = operators.random_genome(r, CFG)
    m = operators.micro_mutate(g, r, cfg_with(**{**MICRO_OFF, "p_range": 1.0}))
    assert m.body == g.body
    for a, b in zip(segments(g), segments(m)):
        assert dataclasses.replace(b, range=a.range) == a
        if a.range is None:
            assert b.range is None
        elif a.joint == "ball":
            assert b.range[0] == 0.0 and 1.0 <= b.range[1] <= 180.0
        else:
            assert b.range[0] < b.range[1] and b.range != a.range


@SETTINGS
@given(seeds)
def test_micro_length_only_shrinks_lengths(seed):
    r = rng(seed)
    g = operators.random_genome(r, CFG)
    m = operators.micro_mutate(g, r, cfg_with(**{**MICRO_OFF, "p_length": 1.0}))
    assert m.body == g.body
    for a, b in zip(segments(g), segments(m)):
        assert dataclasses.replace(b, length=a.length) == a
        assert CFG.min_size <= b.length <= max(a.length, CFG.min_size)


@SETTINGS
@given(seeds)
def test_micro_body_only_resamples_the_body(seed):
    r = rng(seed)
    g = operators.random_genome(r, CFG)
    m = operators.micro_mutate(g, r, cfg_with(**{**MICRO_OFF, "p_body": 1.0}))
    assert m.body != g.body
    assert [leg.segments for leg in m.legs] == [leg.segments for leg in g.legs]
    for a, b in zip(g.legs, m.legs):  # attachment kept, unless it had to leave the centre line
        assert math.dist(a.attach, b.attach) <= operators._MIN_CONNECTOR


def test_mutations_never_modify_their_input():
    g = operators.random_genome(rng(3), CFG)
    before = G.dumps(g)
    wild = cfg_with(**{k: 1.0 for k in MICRO_OFF}, **{k: 1.0 for k in MACRO_OFF})
    m = operators.macro_mutate(operators.micro_mutate(g, rng(4), wild), rng(5), wild)
    operators.breed(g, m, rng(6), wild)
    assert G.dumps(g) == before and m != g


class _FixedNormal:
    """A stand-in Generator whose normal() returns preset values (to hit edge cases)."""

    def __init__(self, values):
        self.values = np.asarray(values, dtype=float)

    def normal(self, loc=0.0, scale=1.0, size=None):
        return self.values.copy() if size is not None else float(self.values[0])


def test_axis_mutation_that_cancels_the_axis_keeps_the_old_one():
    axis = (1.0, 2.0, 0.5)
    assert operators._mutate_axis(axis, _FixedNormal([-1.0, -1.0, -1.0]), CFG) == axis
    new = operators._mutate_axis(axis, _FixedNormal([0.0, -1.0, 1.0]), CFG)
    assert new[1] == 0.0 and math.isclose(math.hypot(*new), math.hypot(*axis))


def test_hinge_range_mutation_keeps_lower_strictly_below_upper():
    seg = G.Segment(length=0.2, radius=0.08, joint="hinge", axis=(0, 0, 1), range=(0.0, 10.0))

    class Gen:  # lower += 5, upper -= 5 -> equal
        calls = iter([0.5, -0.5])

        def normal(self):
            return next(self.calls)

    lo, hi = operators._mutate_range(seg, Gen(), CFG)
    assert lo < hi and math.isclose(lo, 5.0)
    ball = G.Segment(length=0.2, radius=0.08, joint="ball", range=(0.0, 175.0))
    assert operators._mutate_range(ball, _FixedNormal([3.0]), CFG) == (0.0, 180.0)
    assert operators._mutate_range(dataclasses.replace(ball, range=(0.0, 5.0)), _FixedNormal([-3.0]), CFG) == (0.0, 1.0)


# ---------------------------------------------------------------------------------------
# Macro mutation


@SETTINGS
@given(seeds)
def test_macro_add_leg_adds_one_below_capacity_and_never_exceeds_it(seed):
    cfg = cfg_with(**{**MACRO_OFF, "p_add_leg": 1.0})
    r = rng(seed)
    g = operators.random_genome(r, cfg)
    for _ in range(CAP.max_legs):
        m = operators.macro_mutate(g, r, cfg)
        expected = min(len(g.legs) + 1, CAP.max_legs)
        assert len(m.legs) == expected and m.legs[: len(g.legs)] == g.legs and m.body == g.body
        g = m
    assert len(g.legs) == CAP.max_legs


@SETTINGS
@given(seeds)
def test_macro_remove_leg_never_goes_below_one(seed):
    cfg = cfg_with(**{**MACRO_OFF, "p_remove_leg": 1.0})
    r = rng(seed)
    g = operators.random_genome(r, cfg)
    for _ in range(6):
        m = operators.macro_mutate(g, r, cfg)
        assert len(m.legs) == max(len(g.legs) - 1, 1)
        assert collections.Counter(m.legs) <= collections.Counter(g.legs)
        g = m


@SETTINGS
@given(seeds)
def test_macro_flip_changes_every_joint_type(seed):
    r = rng(seed)
    g = operators.random_genome(r, CFG)
    m = operators.macro_mutate(g, r, cfg_with(**{**MACRO_OFF, "p_flip_joint": 1.0}))
    for a, b in zip(segments(g), segments(m)):
        assert a.joint != b.joint
        assert (b.axis is None) == (b.joint == "ball")
        assert (a.length, a.radius, a.gear) == (b.length, b.radius, b.gear)
    check(m)


@SETTINGS
@given(seeds)
def test_macro_segments_append_and_remove_within_limits(seed):
    r = rng(seed)
    g = operators.random_genome(r, CFG)
    m = operators.macro_mutate(g, r, cfg_with(**{**MACRO_OFF, "p_append_segment": 1.0}))
    for a, b in zip(g.legs, m.legs):
        assert len(b.segments) == min(len(a.segments) + 1, CAP.max_segments)
        assert b.segments[: len(a.segments)] == a.segments
    m = operators.macro_mutate(g, r, cfg_with(**{**MACRO_OFF, "p_remove_segment": 1.0}))
    for a, b in zip(g.legs, m.legs):
        assert len(b.segments) == max(len(a.segments) - 1, 1)
        assert b.segments[0] == a.segments[0]  # the first segment is never removed


@SETTINGS
@given(seeds)
def test_macro_length_only_changes_lengths(seed):
    r = rng(seed)
    g = operators.random_genome(r, CFG)
    m = operators.macro_mutate(g, r, cfg_with(**{**MACRO_OFF, "p_macro_length": 1.0}))
    assert structure(m) == structure(g)
    for a, b in zip(segments(g), segments(m)):
        assert dataclasses.replace(b, length=a.length) == a and b.length >= CFG.min_size


@SETTINGS
@given(seeds)
def test_macro_all_off_is_identity(seed):
    g = operators.random_genome(rng(seed), CFG)
    assert operators.macro_mutate(g, rng(seed + 1), cfg_with(**MACRO_OFF)) == g


# ---------------------------------------------------------------------------------------
# Breeding


@SETTINGS
@given(seeds)
def test_breed_conserves_legs_exactly_on_sphere_bodies(seed):
    # On spheres no attachment point can need moving, so legs are conserved exactly.
    cfg = cfg_with(p_sphere=1.0)
    r = rng(seed)
    p1, p2 = operators.random_genome(r, cfg), operators.random_genome(r, cfg)
    c1, c2 = operators.breed(p1, p2, r, cfg)
    assert collections.Counter(c1.legs + c2.legs) == collections.Counter(p1.legs + p2.legs)
    assert c1.body == p1.body and c2.body == p2.body
    assert len(c1.legs) >= 1 and len(c2.legs) >= 1


@SETTINGS
@given(seeds)
def test_breed_conserves_legs_and_keeps_attachment_points(seed):
    r = rng(seed)
    p1, p2 = operators.random_genome(r, CFG), operators.random_genome(r, CFG)
    c1, c2 = operators.breed(p1, p2, r, CFG)
    assert c1.body == p1.body and c2.body == p2.body
    children, pool = c1.legs + c2.legs, p1.legs + p2.legs
    assert collections.Counter(leg.segments for leg in children) == collections.Counter(leg.segments for leg in pool)
    for leg in children:  # absolute attachment kept (moved <= 1 mm only off a centre line)
        assert min(math.dist(leg.attach, p.attach) for p in pool if p.segments == leg.segments) <= operators._MIN_CONNECTOR
    for c in (c1, c2):
        check(c)


@SETTINGS
@given(seeds)
def test_breed_drops_extra_legs_when_the_pool_exceeds_capacity(seed):
    big = cfg_with(init_legs=(3, 3))
    small = G.Capacity(max_legs=2, max_segments=4)
    r = rng(seed)
    p1, p2 = operators.random_genome(r, big), operators.random_genome(r, big)
    c1, c2 = operators.breed(p1, p2, r, CFG, small)
    assert len(c1.legs) == len(c2.legs) == 2
    pool = collections.Counter(leg.segments for leg in p1.legs + p2.legs)
    assert collections.Counter(leg.segments for leg in c1.legs + c2.legs) <= pool
    check(c1, small, compile_=False)
    check(c2, small, compile_=False)


def test_breed_child_leg_counts_cover_the_allowed_range():
    cfg = cfg_with(init_legs=(5, 5))
    r = rng(11)
    p1, p2 = operators.random_genome(r, cfg), operators.random_genome(r, cfg)
    counts = {len(operators.breed(p1, p2, r, cfg)[0].legs) for _ in range(300)}
    assert counts == {4, 5, 6}  # 10 legs in the pool, at most 6 per child


def test_leg_on_a_capsule_axis_is_moved_off_it():
    on_axis = G.Leg(attach=(0.1, 0.0, 0.0), segments=(operators.random_segment(rng(0), CFG),))
    sphere = G.Genome(G.Body("sphere", 0.3), (on_axis,))
    capsule = G.Genome(G.Body("capsule", 0.08, 1.0), (dataclasses.replace(on_axis, attach=(0.0, 0.3, 0.0)),))
    moved = 0
    for seed in range(10):
        c1, c2 = operators.breed(capsule, sphere, rng(seed), CFG)
        check(c1)
        check(c2)
        for leg in c1.legs:  # c1 has the capsule body
            if leg.segments == on_axis.segments and leg.attach[1] == 0.0:
                assert math.isclose(math.dist(leg.attach, on_axis.attach), operators._MIN_CONNECTOR)
                moved += 1
        assert c2.legs[0].attach in ((0.1, 0.0, 0.0), (0.0, 0.3, 0.0))  # nothing to move on the sphere
    assert moved > 0
    with pytest.raises(G.GenomeError):  # what the move prevents
        G.validate(G.Genome(capsule.body, (on_axis,)))


# ---------------------------------------------------------------------------------------
# Selection and the ask step


def test_select_parents_fittest_first_with_ties_nan_and_minus_inf_last():
    fit = [1.0, float("nan"), 5.0, -np.inf, 5.0, 0.0]
    assert selection.select_parents(fit, CFG) == [2, 4]
    assert selection.select_parents([float("nan"), -np.inf, -1e9], CFG) == [2, 0]
    assert selection.select_replaced(fit, 3, CFG) == [3, 1, 5]
    assert selection.select_replaced(fit, 0, CFG) == []


def test_ask_keeps_the_fittest_and_replaces_the_least_fit():
    ev, r = E.Evolver(CFG, CAP), rng(5)
    state = ev.init(r)
    pop = state.population
    fit = [3.0, -np.inf, 9.0, 1.0, float("nan"), 7.0, 2.0, 8.0, 0.0, 5.0]
    asked, new = ev.ask(ev.tell(state, fit))
    lineage = asked.lineage
    survivors, replaced = {2, 7, 5, 9}, {1, 4, 8, 3, 6, 0}
    assert len(new) == len(lineage) == 10 and list(asked.population) == new
    assert asked.generation == state.generation + 1
    for i in survivors:
        assert new[i] is pop[i] and lineage[i] == {"index": i, "parents": [], "ops": ["survivor"]}
        assert asked.fitness[i] == fit[i]  # a survivor keeps the fitness it was told
    for i in replaced:
        assert asked.fitness[i] is None  # a child has none yet
        entry = lineage[i]
        assert entry["index"] == i and sorted(entry["parents"]) == [2, 7]
        assert entry["ops"][:2] == ["breed", "micro"] and "macro" in entry["ops"]
        check(new[i], compile_=False)
    # Body parent first: each pair of siblings has one child with each parent's body.
    assert sorted(lineage[i]["parents"][0] for i in replaced) == [2, 2, 2, 7, 7, 7]
    for i in replaced:
        assert new[i].body == pop[lineage[i]["parents"][0]].body or "micro:body" in lineage[i]["ops"]


def test_lineage_records_the_sub_mutations_that_fired():
    cfg = cfg_with(**MICRO_OFF, **{**MACRO_OFF, "p_add_leg": 1.0}, init_legs=(1, 1))
    ev, r = E.Evolver(cfg, CAP), rng(9)
    told = ev.tell(ev.init(r), list(range(10)))
    children = [e for e in ev.ask(told)[0].lineage if e["parents"]]
    assert len(children) == 6
    for e in children:
        assert e["ops"] == ["breed", "micro", "macro", "macro:add_leg"]
    none = dataclasses.replace(cfg, p_micro=0.0, p_macro=0.0)
    lineage = E.Evolver(none, CAP).ask(told)[0].lineage
    assert all(e["ops"] == ["breed"] for e in lineage if e["parents"])


def test_tell_rejects_mismatched_fitness_and_ask_wants_it_told():
    ev = E.Evolver(CFG, CAP)
    state = ev.init(rng(0))
    with pytest.raises(ValueError, match="fitness"):
        ev.tell(state, [0.0] * 9)
    with pytest.raises(ValueError, match="tell the fitness"):
        ev.ask(state)


def test_init_tell_ask_state_round_trip():
    """init is generation 0 with no fitness; tell records every fitness and nothing else;
    the state's rng is where every draw continues from (the init Generator is not reused)."""
    ev, r = E.Evolver(CFG, CAP), rng(4)
    state = ev.init(r)
    assert state.generation == 0 and state.fitness == (None,) * CFG.population
    assert [e["ops"] for e in state.lineage] == [["init"]] * CFG.population
    assert state.rng == r.bit_generator.state
    told = ev.tell(state, np.arange(CFG.population))
    assert told.fitness == tuple(float(i) for i in range(CFG.population))
    assert dataclasses.replace(told, fitness=state.fitness) == state
    r.random()  # the caller's Generator moving on changes nothing
    assert ev.ask(told) == ev.ask(ev.tell(ev.init(rng(4)), np.arange(CFG.population)))


# ---------------------------------------------------------------------------------------
# Initial distributions (statistical sanity)


def test_init_distributions_match_the_seed():
    r = rng(2024)
    genomes = [operators.random_genome(r, CFG) for _ in range(2000)]
    legs = collections.Counter(len(g.legs) for g in genomes)
    assert set(legs) == {1, 2, 3, 4, 5} and all(300 <= legs[k] <= 500 for k in legs)
    segs = collections.Counter(len(leg.segments) for g in genomes for leg in g.legs)
    total = sum(segs.values())
    assert set(segs) == {1, 2, 3, 4} and all(abs(segs[k] / total - 0.25) < 0.03 for k in segs)
    spheres = [g.body for g in genomes if g.body.shape == "sphere"]
    capsules = [g.body for g in genomes if g.body.shape == "capsule"]
    assert abs(len(spheres) / 2000 - 0.5) < 0.05
    assert abs(np.mean([b.radius for b in spheres]) - 0.25) < 0.01 and max(b.radius for b in spheres) <= 1.0
    assert all(b.radius == 0.08 for b in capsules)
    assert abs(np.mean([b.length for b in capsules]) - 0.75) < 0.01 and max(b.length for b in capsules) <= 1.0
    for g in genomes:  # attachment on a sphere of 1.05 x the body extent
        for leg in g.legs:
            assert math.isclose(math.hypot(*leg.attach), 1.05 * g.body.extent, rel_tol=1e-9)
    attach_dirs = np.array([np.divide(leg.attach, math.hypot(*leg.attach)) for g in genomes for leg in g.legs])
    assert np.all(np.abs(attach_dirs.mean(axis=0)) < 0.05)

    ss = [s for g in genomes for s in segments(g)]
    hinges = [s for s in ss if s.joint == "hinge"]
    balls = [s for s in ss if s.joint == "ball"]
    assert abs(len(hinges) / len(ss) - 0.5) < 0.03
    axes = np.array([s.axis for s in hinges])
    assert axes.min() >= 0.0 and axes.max() < 3.0 and abs(axes.mean() - 1.5) < 0.05
    assert all(s.axis is None for s in balls)
    assert abs(sum(s.range is not None for s in ss) / len(ss) - 0.5) < 0.03
    for s in hinges:
        if s.range is not None:
            lo, hi = s.range
            assert lo == int(lo) and hi == int(hi) and -120 <= lo <= 119 and lo < hi <= 120
    cones = [s.range[1] for s in balls if s.range is not None]
    assert all(s.range[0] == 0.0 for s in balls if s.range is not None)
    assert min(cones) >= 1.0 and max(cones) <= 120.0
    lengths = np.array([s.length for s in ss])
    assert lengths.min() >= CFG.min_size and lengths.max() < 0.5 and abs(lengths.mean() - 0.25) < 0.01
    assert all(s.radius == 0.08 and s.gear == G.DEFAULT_GEAR for s in ss)


# ---------------------------------------------------------------------------------------
# Config validation


@pytest.mark.parametrize(
    "changes, message",
    [
        (dict(p_add_leg=1.5), r"evolve\.p_add_leg: must be in \[0, 1\], got 1\.5"),
        (dict(p_body=float("nan")), r"evolve\.p_body: must be in \[0, 1\]"),
        (dict(min_size=0.0), r"evolve\.min_size: must be > 0"),
        (dict(init_segments=(0, 3)), r"evolve\.init_segments\[0\]: must be >= 1, got 0"),
        (dict(init_segments=(3, 2)), r"evolve\.init_segments: must satisfy low <= high, got \(3, 2\)"),
        (dict(breeds=5), r"evolve\.population: must be >= num_parents \+ 2 \* breeds = 12"),
        (dict(num_parents=1), r"evolve\.num_parents: must be >= 2 \(breeding takes a pair\), got 1"),
        (dict(range_lower=(-120, 130)), r"evolve\.range_lower"),
        (dict(segment_radius=-0.1), r"evolve\.segment_radius: must be > 0"),
        (dict(gear=float("inf")), r"evolve\.gear: must be finite"),
    ],
)
def test_config_rejects_bad_values(changes, message):
    with pytest.raises(ValueError, match=message):
        cfg_with(**changes)


def test_the_evolver_refuses_initial_genomes_beyond_the_capacity():
    with pytest.raises(ValueError, match=r"evolve\.init_legs: upper end exceeds capacity\.max_legs = 6"):
        E.Evolver(cfg_with(init_legs=(1, 7)), CAP)
    with pytest.raises(ValueError, match=r"evolve\.init_segments: upper end exceeds capacity\.max_segments = 3"):
        E.Evolver(CFG, G.Capacity(max_legs=6, max_segments=3))
    assert "capacity" not in {f.name for f in dataclasses.fields(evolve_config.EvolveConfig)}  # the env's, given to it


def test_default_config_is_the_seeds():
    assert (CFG.population, CFG.num_parents, CFG.breeds, CFG.num_children) == (10, 2, 3, 6)
    assert (CFG.p_micro, CFG.p_macro, CFG.gear) == (1.0, 1.0, 100.0)
    assert CAP == G.Capacity(max_legs=6, max_segments=4)
