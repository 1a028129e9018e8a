"""Populations and selection (issue 14): seeding from the Ant or genome files, tournament and
aging selection beside the seed's truncation, the diversity figures, and weight inheritance
for children. Pure evolve tests on numpy Generators; the loop tests stub the training (no
MJX program is compiled), as tests/test_train.py does."""

from __future__ import annotations

import collections
import dataclasses
import json
import os

import numpy as np
import pytest

from evojax_morph.store import checkpoint
from evojax_morph.store import rundir
from evojax_morph.store import metrics as store_metrics
from evojax_morph.store import generation
from evojax_morph import config as C
from evojax_morph import fields
from evojax_morph import errors
from evojax_morph.evolve import evolver as E
from evojax_morph.evolve import selection as evolve_selection
from evojax_morph.evolve import operators
from evojax_morph.evolve import diversity
from evojax_morph.evolve import config as evolve_config
from evojax_morph.body import genome as G

CFG = evolve_config.EvolveConfig()
CAP = G.Capacity()


def rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def cfg_with(**changes) -> evolve_config.EvolveConfig:
    return dataclasses.replace(CFG, **changes)


def _fits(g: G.Genome, cap: G.Capacity) -> bool:
    G.validate(g, cap)
    return len(g.legs) <= cap.max_legs and all(len(leg.segments) <= cap.max_segments for leg in g.legs)


# ---------------------------------------------------------------------------------------
# Seeding


def test_seeding_gives_the_ant_and_mutated_copies_within_capacity_reproducibly():
    cap = G.Capacity(max_legs=4, max_segments=3)  # the smoke template: the Ant fills its legs
    cfg = cfg_with(seed_genomes=("ant",), init_legs=(1, 4), init_segments=(1, 3))
    ev = E.Evolver(cfg, cap)
    state = ev.init(rng(0))
    ant = G.ant()
    assert len(state.population) == cfg.population and state.population[0] == ant
    assert state.lineage[0] == {"index": 0, "parents": [], "ops": ["seed"], "seed": "ant"}
    assert state.fitness == (None,) * cfg.population and state.ages == (0,) * cfg.population
    for i, (g, e) in enumerate(zip(state.population[1:], state.lineage[1:]), start=1):
        assert g != ant and _fits(g, cap)
        assert e["index"] == i and e["parents"] == [] and e["seed"] == "ant"
        assert e["ops"][:2] == ["seed", "micro"] and "macro" in e["ops"]
    assert len(set(G.dumps(g) for g in state.population)) == cfg.population  # every copy its own
    assert ev.init(rng(0)) == state  # reproducible from the run's seed
    other = ev.init(rng(1))
    assert other.population[0] == ant and other.population[1:] != state.population[1:]
    assert state.rng == E.Evolver(cfg, cap).init(rng(0)).rng  # the state continues from the same draws


def test_seeding_from_files_keeps_unmutated_copies_then_mutates_them_in_turn(tmp_path):
    a, b = G.ant(), G.examples()[1]
    G.save(a, tmp_path / "a.json")
    G.save(b, tmp_path / "b.json")
    names = (str(tmp_path / "a.json"), str(tmp_path / "b.json"))
    cfg = cfg_with(seed_genomes=names, seed_unmutated=2, population=7, breeds=2)
    state = E.Evolver(cfg, CAP).init(rng(3))
    assert list(state.population[:4]) == [a, a, b, b]
    assert [e["seed"] for e in state.lineage] == [names[0]] * 2 + [names[1]] * 2 + [names[0], names[1], names[0]]
    assert [e["ops"] for e in state.lineage[:4]] == [["seed"]] * 4
    assert all(g not in (a, b) for g in state.population[4:])
    none = E.Evolver(dataclasses.replace(cfg, seed_unmutated=0, population=6), CAP).init(rng(3))
    assert all(e["ops"][0] == "seed" and len(e["ops"]) > 1 for e in none.lineage)


def test_a_bad_seed_genome_is_one_config_error_naming_the_entry_and_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": G.FORMAT, "body": {"shape": "sphere", "radius": -1.0}, "legs": []}))
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    big = tmp_path / "big.json"
    G.save(G.examples()[-1] if len(G.examples()[-1].legs) > 4 else G.ant(), big)
    for names, cap, message in [
        (("ant", str(tmp_path / "missing.json")), CAP,
         f"evolve.seed_genomes[1]: {tmp_path / 'missing.json'}: cannot read genome file"),
        ((str(bad),), CAP, f"evolve.seed_genomes[0]: {bad}: body.radius: must be > 0, got -1.0"),
        ((str(broken),), CAP, f"evolve.seed_genomes[0]: {broken}: malformed JSON"),
        (("ant",), G.Capacity(max_legs=3, max_segments=4),
         "evolve.seed_genomes[0]: ant: legs: 4 legs exceed the capacity of 3"),
    ]:
        cfg = cfg_with(seed_genomes=names, init_legs=(1, min(5, cap.max_legs)))
        with pytest.raises(errors.ConfigError) as e:
            operators.load_seeds(cfg, cap)
        assert str(e.value).startswith(message) and "\n" not in str(e.value), str(e.value)
        with pytest.raises(errors.ConfigError):
            E.Evolver(cfg, cap).init(rng(0))


def test_a_bad_seed_file_on_the_command_line_is_one_line_exit_2(tmp_path, capsys):
    from evojax_morph.cli import train as cli

    missing = tmp_path / "nope.json"
    assert cli.main(["--run-dir", str(tmp_path / "run"), "--evolve.seed_genomes", str(missing)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: evolve.seed_genomes[0]: {missing}: cannot read"), err
    assert not (tmp_path / "run").exists()  # refused before anything is written


@pytest.mark.parametrize("changes, message", [
    (dict(seed_genomes=("ant",) * 11), r"evolve\.seed_genomes: more seed genomes than the population of 10"),
    (dict(seed_genomes=("ant", "ant"), seed_unmutated=6), r"evolve\.seed_unmutated: 2 seed genomes x this exceed"),
    (dict(seed_unmutated=-1), r"evolve\.seed_unmutated: must be >= 0"),
    (dict(seed_genomes=("ant", " ")), r"evolve\.seed_genomes\[1\]: must be 'ant' or a genome file's path"),
    (dict(selection="best"), r"evolve\.selection: must be 'truncation', 'tournament' or 'aging', got 'best'"),
    (dict(tournament_size=0), r"evolve\.tournament_size: must be >= 1"),
])
def test_config_refuses_bad_seeding_and_selection(changes, message):
    with pytest.raises(errors.ConfigError, match=message):
        cfg_with(**changes)


def test_the_micro_only_preset_is_the_paper_without_macro_mutation():
    """The paper's other arm (micro mutation only): `paper` with evolve.p_macro 0 and nothing
    else changed, and its children then carry no macro operator."""
    micro, paper = C.preset("paper-micro"), C.preset("paper")
    assert (micro.evolve.p_macro, micro.evolve.p_micro, paper.evolve.p_macro) == (0.0, 1.0, 1.0)
    assert dataclasses.replace(micro, evolve=dataclasses.replace(micro.evolve, p_macro=1.0)) == paper
    evolver = E.Evolver(micro.evolve, micro.env.capacity)
    state = evolver.tell(evolver.init(rng(0)), [float(i) for i in range(10)])
    ops = [op for entry in evolver.ask(state)[0].lineage for op in entry["ops"]]
    assert "micro" in ops and not [op for op in ops if "macro" in op], ops


def test_the_seeded_preset_and_the_command_line_forms():
    seeded, paper = C.preset("paper-seeded"), C.preset("paper")
    assert seeded.evolve.seed_genomes == ("ant",) and seeded.evolve.seed_unmutated == 1
    assert dataclasses.replace(seeded, evolve=paper.evolve) == paper  # the paper's run otherwise
    state = E.Evolver(seeded.evolve, seeded.env.capacity).init(rng(0))
    assert state.population[0] == G.ant() and len(state.population) == 10
    one = fields.parse_cli_value("ant", tuple[str, ...], "evolve.seed_genomes")  # one name, no JSON list
    assert C.resolve("smoke", None, {"evolve.seed_genomes": one}).evolve.seed_genomes == ("ant",)
    two = fields.parse_cli_value('["ant", "x.json"]', tuple[str, ...], "evolve.seed_genomes")
    assert C.resolve("smoke", None, {"evolve.seed_genomes": two}).evolve.seed_genomes == ("ant", "x.json")
    commas = fields.parse_cli_value("ant, x.json", tuple[str, ...], "evolve.seed_genomes")  # comma-separated
    assert C.resolve("smoke", None, {"evolve.seed_genomes": commas}).evolve.seed_genomes == ("ant", "x.json")
    for text in ("1,3", "[1, 3]"):  # a pair, either way
        pair = fields.parse_cli_value(text, tuple[int, int], "evolve.init_legs")
        assert C.resolve("smoke", None, {"evolve.init_legs": pair}).evolve.init_legs == (1, 3)


# ---------------------------------------------------------------------------------------
# Selection


def _told(cfg: evolve_config.EvolveConfig, fitness, seed: int = 0, ages=None) -> tuple[E.Evolver, E.EvolutionState]:
    ev = E.Evolver(cfg, CAP)
    state = ev.tell(ev.init(rng(seed)), fitness)
    if ages is not None:
        state = dataclasses.replace(state, ages=tuple(ages))
    return ev, state


def test_truncation_draws_nothing_to_select():
    """The seed's selection is unchanged: deterministic parents, so the Generator's stream
    (and every genome bred from it) is what it was before tournaments existed."""
    r = rng(0)
    before = r.bit_generator.state
    assert evolve_selection.select_pairs(list(range(10)), CFG, r) == [(9, 8)] * 3
    assert r.bit_generator.state == before
    assert evolve_selection.select_leaving(_told(CFG, list(range(10)))[1], CFG) == [0, 1, 2, 3, 4, 5]


def test_a_tournament_is_won_by_the_fittest_of_the_bodies_drawn():
    fitness = [3.0, float("nan"), 9.0, 1.0, 9.0, -np.inf, 2.0]
    assert evolve_selection.tournament(fitness, 7, rng(0)) == 2  # everyone drawn: the fittest, ties to the lower index
    assert evolve_selection.tournament(fitness, 7, rng(0), exclude=(2,)) == 4
    for seed in range(50):  # the winner is the fittest of exactly the bodies the Generator draws
        r, mirror = rng(seed), rng(seed)
        drawn = mirror.choice(np.arange(7), size=3, replace=False)
        key = np.where(np.isnan(fitness), -np.inf, fitness)
        assert evolve_selection.tournament(fitness, 3, r) == min(drawn, key=lambda i: (-key[i], i))
        assert r.bit_generator.state == mirror.bit_generator.state


def test_tournament_selection_picks_parents_by_tournaments():
    """Fitness = index, tournaments of 2 out of 10: the least fit never wins; body i wins
    with probability i / 45; a pair is two bodies; the children replace the least fit."""
    cfg = cfg_with(selection="tournament", tournament_size=2)
    fitness = list(range(10))
    wins = collections.Counter(evolve_selection.tournament(fitness, 2, r) for r in [rng(1)] for _ in range(9000))
    assert 0 not in wins
    for i in range(1, 10):
        assert abs(wins[i] / 9000 - i / 45) < 0.015, (i, wins[i])
    r = rng(2)
    pairs = [p for _ in range(300) for p in evolve_selection.select_pairs(fitness, cfg, r)]
    assert len(pairs) == 900 and all(i != j for i, j in pairs)
    assert len({i for p in pairs for i in p}) == 9  # any body but the least fit may breed
    ev, told = _told(cfg, fitness)
    asked, _ = ev.ask(told)
    mirror = told.generator()
    expected = evolve_selection.select_pairs(fitness, cfg, mirror)  # ask's first draws
    children = [e for e in asked.lineage if e["parents"]]
    assert [e["index"] for e in children] == [0, 1, 2, 3, 4, 5]  # the least fit leave
    assert [tuple(e["parents"]) for e in children[::2]] == expected
    assert [tuple(e["parents"]) for e in children[1::2]] == [(j, i) for i, j in expected]


def test_aging_replaces_the_oldest_ties_broken_by_fitness():
    fit = [5.0, 1.0, 9.0, 3.0, float("nan"), 7.0]
    assert evolve_selection.select_oldest([2, 0, 2, 1, 0, 2], fit, 4) == [0, 5, 2, 3]  # age 2 (least fit first), then age 1
    assert evolve_selection.select_oldest([0, 0, 0, 1, 0, 0], fit, 3) == [3, 4, 1]
    for n in range(7):  # with every age equal: the seed's replacement of the least fit
        assert evolve_selection.select_oldest([3] * 6, fit, n) == evolve_selection.select_replaced(fit, n, CFG)
    cfg = cfg_with(selection="aging")
    ev, told = _told(cfg, list(range(10)), ages=[0, 0, 0, 0, 5, 5, 5, 1, 1, 9])
    asked, _ = ev.ask(told)
    children = sorted(e["index"] for e in asked.lineage if e["parents"])
    assert children == [4, 5, 6, 7, 8, 9]  # the oldest leave first, the fittest (9, age 9) too
    assert asked.ages == (1, 1, 1, 1, 0, 0, 0, 0, 0, 0)  # survivors one generation older, children 0
    assert asked.fitness[:4] == told.fitness[:4]


def test_ages_count_the_generations_each_body_has_lived():
    for selection in evolve_config.SELECTIONS:
        cfg = cfg_with(selection=selection)
        ev, r = E.Evolver(cfg, CAP), rng(7)
        state = ev.init(r)
        for _ in range(6):
            prev = state
            state, _ = ev.ask(ev.tell(state, r.normal(size=cfg.population)))
            for i, e in enumerate(state.lineage):
                assert state.ages[i] == (0 if e["parents"] else prev.ages[i] + 1), selection
        if selection == "aging":  # 6 children of 10 a generation: nobody lives past age 1 at ask
            assert max(state.ages) <= 1
        if selection == "truncation":  # the elite may live for ever
            assert max(state.ages) >= 1


def _evolution(state: E.EvolutionState) -> tuple:
    """What selection and breeding read and write (not the training's fields)."""
    return state.generation, state.population, state.fitness, state.lineage, state.rng, state.ages


def test_selection_resumes_exactly_through_the_checkpoint(tmp_path):
    """ask after a checkpoint round trip at every generation = ask without one (ages, rng)."""
    for selection in evolve_config.SELECTIONS:
        cfg = cfg_with(selection=selection)
        ev = E.Evolver(cfg, CAP)
        straight = resumed = ev.init(rng(11))
        d = tmp_path / selection
        d.mkdir()
        for g in range(5):
            fit = np.random.default_rng(g).normal(size=cfg.population)
            straight, _ = ev.ask(ev.tell(straight, fit))
            checkpoint.save(d, ev.ask(ev.tell(resumed, fit))[0])
            resumed = checkpoint.load(d, CAP)
            assert _evolution(resumed) == _evolution(straight), (selection, g)
    data = json.loads((tmp_path / "aging" / "checkpoint.json").read_text())
    assert data["ages"] == list(straight.ages)
    del data["ages"]  # a checkpoint from before ages: every age 0
    (tmp_path / "aging" / "checkpoint.json").write_text(json.dumps(data))
    assert checkpoint.load(tmp_path / "aging", CAP).ages == (0,) * cfg.population


# ---------------------------------------------------------------------------------------
# Diversity


def _flip(g: G.Genome, leg: int, seg: int) -> G.Genome:
    legs = list(g.legs)
    segs = list(legs[leg].segments)
    segs[seg] = dataclasses.replace(segs[seg], joint="ball", axis=None, range=(0.0, 30.0))
    legs[leg] = dataclasses.replace(legs[leg], segments=tuple(segs))
    return G.validate(G.Genome(g.body, tuple(legs)))


def test_diversity_of_hand_made_populations():
    ant = G.ant()
    same = diversity.diversity([ant, ant, ant])
    assert same == {"distinct_legs": 1, "distinct_joints": 1, "genome_distance": 0.0}
    reordered = G.Genome(ant.body, ant.legs[::-1])  # leg order is how breeding dealt them
    assert diversity.genome_distances([ant, reordered])[0, 1] == 0.0 and diversity.joint_pattern(reordered) == diversity.joint_pattern(ant)
    ball = _flip(ant, 2, 1)  # one ankle a ball joint: another joint pattern, one slot of another kind
    two = diversity.diversity([ant, ball])
    assert two["distinct_legs"] == 1 and two["distinct_joints"] == 2 and two["genome_distance"] == 1.0
    three_legs = G.Genome(ant.body, ant.legs[:3])
    lost = sum(s.length for s in ant.legs[3].segments)
    d = diversity.genome_distances([ant, three_legs, ball])
    assert d[0, 1] == pytest.approx(2 + lost)  # two segment slots of kind "none", and their lengths
    assert np.allclose(d, d.T) and np.all(np.diag(d) == 0)
    assert diversity.diversity([ant, three_legs, ball])["distinct_legs"] == 2
    assert diversity.diversity([ant, three_legs, ball])["genome_distance"] == pytest.approx((d[0, 1] + d[0, 2] + d[1, 2]) / 3)
    capsule = G.Genome(G.Body("capsule", 0.25, 0.5), ant.legs)  # the body: shape 1 + |length| 0.5
    assert diversity.genome_distances([ant, capsule])[0, 1] == pytest.approx(1.5)
    assert diversity.diversity([ant])["genome_distance"] == 0.0


def test_metrics_csv_holds_the_diversity_and_older_files_still_read(tmp_path):
    d = str(tmp_path)
    old = "generation,best_fitness,mean_fitness,ant_fitness,wall_s,env_steps\n0,5.0,2.0,7.0,1.5,600\n"
    (tmp_path / "metrics.csv").write_text(old)
    (row,) = store_metrics.read_metrics(d)
    assert row["best_fitness"] == 5.0 and row["env_steps"] == 600
    assert all(np.isnan(row[f]) for f in diversity.DIVERSITY_FIELDS)
    store_metrics.write_metrics(d, 1, 6.0, 3.0, 7.5, 1.0, 600, diversity.diversity([G.ant(), _flip(G.ant(), 0, 0)]))
    text = (tmp_path / "metrics.csv").read_text().splitlines()
    assert text[0].split(",") == list(store_metrics.METRICS_FIELDS) and text[1].endswith(",nan,nan,nan")
    assert text[2].endswith(",1,2,1.0")
    assert store_metrics.read_metrics(d)[1]["distinct_joints"] == 2


# ---------------------------------------------------------------------------------------
# The loop (training stubbed): diversity in the run's files, aging resumed, inheritance

def _fake_training(monkeypatch, seen):
    """train_cohort stubbed with a TrainState-like state (agent, buffer, key) whose agent
    rows are ``100 * generation + row``; it starts from ``carried`` as train_cohort does
    (td3_rows.merge) and records, per generation, the carried rows and the agents the rows
    start from."""
    import jax
    import jax.numpy as jnp
    from flax import struct

    from evojax_morph.td3 import rows as td3_rows
    from evojax_morph.loop import evolution
    from evojax_morph.loop.cohort import Rows

    @struct.dataclass
    class FakeState:
        agent: dict
        buffer: tuple
        key: jax.Array

    def fake_cohort(trainer, env, cohort, steps, key, progress=None, carried=None, pause=None):
        n, g = len(cohort.trained), len(seen)
        fresh = FakeState(agent={"actor": jnp.full((n, 3), -1.0), "opt": jnp.full((n, 2), -1.0)},
                          buffer=(jnp.full((n, 4), -1.0),), key=jax.random.split(jax.random.key(g), n))
        if callable(carried):
            carried = carried(fresh)
        start = td3_rows.merge(fresh, carried) if carried else fresh
        seen.append({"carried": carried, "start": jax.device_get(start.agent), "buffer": jax.device_get(start.buffer),
                     "rows": list(cohort.trained)})
        end = FakeState(agent={"actor": 100.0 * g + jnp.arange(n)[:, None] * jnp.ones((n, 3)),
                               "opt": 100.0 * g + jnp.arange(n)[:, None] * jnp.ones((n, 2)) + 0.5},
                        buffer=(100.0 * g + jnp.arange(n)[:, None] * jnp.ones((n, 4)),), key=fresh.key)
        fitness = np.asarray(100.0 * g + np.arange(n), np.float64)
        actors = {"actor": np.asarray(end.agent["actor"])}
        return Rows(fitness, fitness[:, None], np.zeros((n, 1)), actors), end

    monkeypatch.setattr(evolution, "train_cohort", fake_cohort)


def _cfg(**run_fields):
    cfg = C.preset("smoke")
    evolve = run_fields.pop("evolve", {})
    return dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, **run_fields),
                               evolve=dataclasses.replace(cfg.evolve, **evolve))


def test_the_run_writes_diversity_per_generation_and_resumes_aging_exactly(tmp_path, monkeypatch):
    from evojax_morph.view import query
    from evojax_morph.view import report
    from evojax_morph.loop import evolution

    _fake_training(monkeypatch, [])
    cfg = _cfg(generations=3, evolve={"selection": "aging", "seed_genomes": ("ant",)})
    a = str(tmp_path / "a")
    assert evolution.run(cfg, a) == 0
    metrics = store_metrics.read_metrics(a)
    for gen, m in enumerate(metrics):
        genomes = generation.load_generation(a, gen).genomes[:cfg.evolve.population]  # the Ant baseline is not one
        assert {f: m[f] for f in diversity.DIVERSITY_FIELDS} == pytest.approx(diversity.diversity(genomes))
    assert generation.load_generation(a, 0).lineage[0]["ops"] == ["seed"]
    rows = query.summary(a)
    assert [r["genome_distance"] for r in rows] == pytest.approx([m["genome_distance"] for m in metrics])
    page = report.build(a, pictures=False)
    table = page[page.index('id="summary-table"'):]
    assert all(c in table[:table.index("</thead>")] for c in diversity.DIVERSITY_FIELDS)
    # the same run resumed after every generation: the same ages, the same generations
    _fake_training(monkeypatch, [])
    b = str(tmp_path / "b")
    for n in (1, 2, 3):
        assert evolution.run(dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, generations=n)), b,
                         resume=n > 1) == 0
    ca, cb = (json.loads(open(os.path.join(d, "checkpoint.json")).read()) for d in (a, b))
    assert ca == cb and ca["ages"] != [0] * cfg.evolve.population
    for g in range(3):
        for name in ("fitness.csv", "lineage.json"):
            assert open(os.path.join(a, f"gen_{g:03d}", name)).read() == open(os.path.join(b, f"gen_{g:03d}", name)).read()
    # an older run's metrics.csv (no diversity columns): the summary still shows the diversity
    path = os.path.join(a, "metrics.csv")
    lines = open(path).read().splitlines()
    open(path, "w").write("\n".join(",".join(line.split(",")[:6]) for line in lines) + "\n")
    assert [r["distinct_legs"] for r in query.summary(a)] == [r["distinct_legs"] for r in rows]
    report.build(a, pictures=False)


@pytest.mark.parametrize("survivors_mode", ["keep", "retrain", "continue"])
def test_a_child_starts_from_its_first_parents_trained_agent(tmp_path, monkeypatch, survivors_mode, capsys):
    """--run.inherit parent: a child's agent at the start of its generation is its body
    parent's at the end of its last training (trained in the generation before, or, kept,
    earlier); its replay buffer starts empty (fresh); the same after a resume (read back
    from inherit_genNNN.npz); --run.inherit none carries nothing to children."""
    from evojax_morph.loop import survivors
    from evojax_morph.loop import evolution

    seen = []
    _fake_training(monkeypatch, seen)
    cfg = _cfg(generations=3, survivors=survivors_mode, inherit="parent", budget="linear")
    d = str(tmp_path / "run")
    assert evolution.run(cfg, d) == 0
    pop = cfg.evolve.population
    trained_in = {}  # (generation, row) -> (generation it last trained in, its position in that batch)
    for g in range(3):
        lineage = generation.load_generation(d, g).lineage
        for pos, i in enumerate(seen[g]["rows"]):
            trained_in[(g, i)] = (g, pos)
        for i in range(pop + 1):
            if (g, i) not in trained_in:  # a kept survivor
                trained_in[(g, i)] = trained_in[(g - 1, i)]
        if g == 0:
            assert seen[0]["carried"] is None
            continue
        children = [e["index"] for e in lineage if e.get("parents")]
        assert len(children) == 2
        for c in children:
            tg, tpos = trained_in[(g - 1, lineage[c]["parents"][0])]
            pos = seen[g]["rows"].index(c)
            np.testing.assert_array_equal(seen[g]["start"]["actor"][pos], 100.0 * tg + tpos)  # the parent's actor
            np.testing.assert_array_equal(seen[g]["start"]["opt"][pos], 100.0 * tg + tpos + 0.5)  # optimiser too
            np.testing.assert_array_equal(seen[g]["buffer"][0][pos], -1.0)  # an empty (fresh) buffer
            assert len(seen[g]["carried"][pos]) == 1  # the agent only (keyed by batch row)
    assert sorted(os.path.basename(p) for p in os.listdir(d) if p.startswith("inherit_")) == ["inherit_gen003.npz"]

    # resumed after every generation: the children start from the same agents
    resumed = []
    _fake_training(monkeypatch, resumed)
    e = str(tmp_path / "resumed")
    for n in (1, 2, 3):
        assert evolution.run(dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, generations=n)), e,
                         resume=n > 1) == 0
    for g in range(3):
        assert resumed[g]["rows"] == seen[g]["rows"]
        for k in ("actor", "opt"):
            np.testing.assert_array_equal(resumed[g]["start"][k], seen[g]["start"][k])

    none = []
    _fake_training(monkeypatch, none)
    assert evolution.run(dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, inherit="none")),
                     str(tmp_path / "none")) == 0
    for g in (1, 2):
        carried = none[g]["carried"] or {}
        assert all(len(parts) == 3 for parts in carried.values())  # continued survivors only
    assert isinstance(survivors.policy(survivors_mode, d, False, inherit="parent"), survivors.Inherit)


def test_a_child_whose_parents_policy_has_another_shape_starts_afresh(capsys):
    """A template that grew between the generations gives another policy shape: the child
    is left out of the carried rows with a note, the others inherit."""
    import jax.numpy as jnp
    from flax import struct

    from evojax_morph.loop import survivors
    from evojax_morph.loop.cohort import Rows

    @struct.dataclass
    class S:
        agent: dict
        buffer: tuple
        key: object = None

    policy = survivors.policy("retrain", "unused", writer=False, inherit="parent")
    policy.say = print
    lineage = ({"index": 0, "parents": [], "ops": ["survivor"]}, {"index": 1, "parents": [0, 2], "ops": ["breed"]},
               {"index": 2, "parents": [2, 0], "ops": ["breed"]})
    told = E.EvolutionState(0, (G.ant(),) * 3, (1.0, 2.0, 3.0), tuple({**e, "ops": ["init"], "parents": []}
                                                                      for e in lineage), {})
    state = E.EvolutionState(1, (G.ant(),) * 3, (1.0, None, None), lineage, {})
    end = S(agent={"w": jnp.arange(3.0)[:, None] * jnp.ones((3, 2))}, buffer=())
    rows = Rows(np.zeros(3), np.zeros((3, 1)), np.zeros((3, 1)), {})
    policy.next(told, state, rows, end)
    carried = policy.carried(S(agent={"w": jnp.zeros((3, 2))}, buffer=()))
    assert sorted(carried) == [1, 2] and carried[1][0]["w"].tolist() == [0.0, 0.0] and carried[2][0]["w"][0] == 2.0
    wider = policy.carried(S(agent={"w": jnp.zeros((3, 5))}, buffer=()))
    assert wider == {}
    out = capsys.readouterr().out
    assert "note: child 1 starts afresh: its parent's policy has another shape" in out


def test_a_grown_template_moves_the_agents_children_start_from(tmp_path):
    """survivors.grow remaps the agents an Inherit policy holds (as it does the kept and the
    carried rows) and saves them again; agents not read yet (resume) are left as they are."""
    import jax.numpy as jnp

    from evojax_morph.loop import survivors

    class Remap:  # a template.Remap's interface: one pytree in, the same tree in the new layout
        def tree(self, tree):
            return {k: np.concatenate([v, np.zeros(2)]) for k, v in tree.items()}

        def actor(self, flat):
            return flat

    policy = survivors.policy("retrain", str(tmp_path), writer=True, inherit="parent")
    policy.agents, policy.children = {0: {"w": np.ones(3)}, 2: {"w": np.full(3, 2.0)}}, {1: 0, 3: 2}
    survivors.grow(policy, Remap(), 4)
    assert [a["w"].tolist() for a in policy.agents.values()] == [[1, 1, 1, 0, 0], [2, 2, 2, 0, 0]]

    class Like:
        agent = {"w": jnp.zeros((4, 5))}

    loaded = survivors.load_agents(str(tmp_path), 4, Like)
    assert sorted(loaded) == [0, 2] and loaded[2]["w"].tolist() == [2, 2, 2, 0, 0]
    survivors.grow(policy, None, 5)  # the same template: nothing moves
    assert not os.path.exists(rundir.inherit_path(str(tmp_path), 5))
