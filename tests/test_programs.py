"""run.programs: a generation's trained bodies in K groups, each in its own fitted template."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

from evojax_morph import config as C
from evojax_morph import errors
from evojax_morph.body import genome as G
from evojax_morph.body import template as T
from evojax_morph.store import generation


def _cfg(**run_fields):
    cfg = C.preset("smoke")
    return dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, **{"generations": 1, **run_fields}))


def _bodies():
    """Two Ant-like hinge bodies and two one-legged ball bodies: two groups of different templates."""
    ant = G.ant()
    ball = dataclasses.replace(ant, legs=(dataclasses.replace(
        ant.legs[0], segments=tuple(dataclasses.replace(s, joint="ball", range=(0.0, 30.0), axis=None) for s in ant.legs[0].segments)),))
    return [ant, ball, ant, ball]


def test_partition_groups_alike_bodies_deterministically():
    genomes = _bodies()
    groups = T.partition(genomes, 2, G.Capacity(4, 3))
    assert groups == [[0, 2], [1, 3]] == T.partition(genomes, 2, G.Capacity(4, 3))
    assert T.partition(genomes, 1, G.Capacity(4, 3)) == [[0, 1, 2, 3]]
    specs = [T.fit([genomes[i] for i in g], G.Capacity(4, 3)) for g in groups]
    assert specs[0] != specs[1]
    # one program for everyone costs more (by the proxy) than two fitted ones
    cost = lambda gs: sum(len(g) * T.step_proxy(T.fit([genomes[i] for i in g], G.Capacity(4, 3))) for g in gs)
    assert cost(groups) < cost([[0, 1, 2, 3]])


@pytest.mark.parametrize("change", [{"survivors": "continue"}, {"inherit": "parent"}])
def test_programs_refuse_carried_agents(change):
    cfg = _cfg()
    with pytest.raises(errors.ConfigError, match="run.programs"):
        dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, programs=2, **change))
    dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, programs=1, **change))  # K = 1: as before


def _fake(monkeypatch, seen):
    """train_cohort recorded and faked: fitness from the group's key and each body's leg count."""
    import jax

    from evojax_morph.loop import evolution
    from evojax_morph.loop.cohort import Rows

    def fake(trainer, env, cohort, steps, key, progress=None, carried=None, pause=None):
        n = len(cohort.trained)
        salt = float(jax.random.uniform(key))
        seen.append({"spec": cohort.layout.spec, "genomes": [cohort.genomes[i] for i in cohort.trained],
                     "pause": pause, "salt": salt, "obs": env.observation_size})
        fit = np.array([10.0 * len(cohort.genomes[i].legs) + salt for i in cohort.trained])
        actors = {"obs_stats/std": np.ones((n, env.observation_size), np.float32)}
        return Rows(fit, fit[:, None], np.zeros((n, 1)), actors), None

    monkeypatch.setattr(evolution, "train_cohort", fake)


def _run(tmp_path, monkeypatch, name, programs, seed=0):
    from evojax_morph.evolve import evolver
    from evojax_morph.loop import evolution

    real = evolver.Evolver.init
    monkeypatch.setattr(evolver.Evolver, "init", lambda self, rng: dataclasses.replace(
        real(self, rng), population=tuple(_bodies())))
    seen = []
    _fake(monkeypatch, seen)
    cfg = _cfg(programs=programs, seed=seed)
    run_dir = str(tmp_path / name)
    assert evolution.run(cfg, run_dir) == 0
    record = generation.load_generation(run_dir, 0)
    stds = np.stack([generation.load_actor_arrays(run_dir, 0, i)["obs_stats/std"] for i in range(len(record.genomes))])
    return seen, dataclasses.replace(record, actors={"obs_stats/std": stds})


def test_two_programs_train_each_group_in_its_template_and_merge_in_row_order(tmp_path, monkeypatch):
    seen, record = _run(tmp_path, monkeypatch, "k2", 2)
    assert len(seen) == 2 and seen[0]["spec"] != seen[1]["spec"] and seen[0]["salt"] != seen[1]["salt"]
    assert all(s["pause"] is None for s in seen)  # no pause state with K > 1
    for s in seen:
        assert s["spec"] == T.fit(s["genomes"], C.preset("smoke").env.capacity)
    # every row (4 evolved, then the Ant) its fitness from its own group, in the original order
    by_group = {G.dumps(g): 10.0 * len(g.legs) + s["salt"] for s in seen for g in s["genomes"]}
    assert list(record.fitness) == pytest.approx([by_group[G.dumps(g)] for g in record.genomes])
    assert np.isfinite(record.fitness).all()
    # the actors are written in the generation's template, each group's moved into it
    assert record.actors["obs_stats/std"].shape[1] > max(s["obs"] for s in seen)
    assert (record.actors["obs_stats/std"] == 1).all()
    again, record2 = _run(tmp_path, monkeypatch, "k2b", 2)
    assert [s["salt"] for s in again] == [s["salt"] for s in seen]
    assert list(record2.fitness) == list(record.fitness)
    other, _ = _run(tmp_path, monkeypatch, "k2c", 2, seed=1)
    assert [s["salt"] for s in other] != [s["salt"] for s in seen]


def test_one_program_trains_the_cohort_at_once(tmp_path, monkeypatch):
    seen, record = _run(tmp_path, monkeypatch, "k1", 1)
    assert len(seen) == 1 and seen[0]["spec"] == record.template and len(seen[0]["genomes"]) == 5


def test_kept_survivors_cross_generations_with_two_programs(tmp_path, monkeypatch):
    """run.survivors keep: a kept body is not trained again; its row (fitness, actor in the
    generation's template) comes through; only the trained rows are split into groups."""
    from evojax_morph.evolve import evolver
    from evojax_morph.loop import evolution

    real = evolver.Evolver.init
    monkeypatch.setattr(evolver.Evolver, "init", lambda self, rng: dataclasses.replace(
        real(self, rng), population=tuple(_bodies())))
    seen = []
    _fake(monkeypatch, seen)
    run_dir = str(tmp_path / "keep")
    assert evolution.run(_cfg(programs=2, generations=2, survivors="keep"), run_dir) == 0
    second = generation.load_generation(run_dir, 1)
    kept = [i for i, e in enumerate(second.lineage) if e["ops"] == ["survivor"]]
    assert kept and len(seen) > 2
    trained_later = sum(len(s["genomes"]) for s in seen[2:])
    assert trained_later == len(second.genomes) - len(kept)
    assert np.isfinite(second.fitness[kept]).all()


@pytest.mark.skipif(not os.environ.get("EVOJAX_PROGRAMS_WALK"),
                    reason="compiles two templates' MJX TD3: ~6 min cold on 2 CPU cores (60 s with the XLA "
                           "cache); set EVOJAX_PROGRAMS_WALK=1 to run")
def test_two_programs_train_a_generation_end_to_end_reproducibly(tmp_path, monkeypatch, capsys):
    """Real training (tiny: minutes of XLA compiling on a CPU, then the persistent cache):
    4 bodies and the Ant in two programs of different templates, every body a finite fitness,
    the same seed the same fitness and actors."""
    import re

    from evojax_morph.evolve import evolver
    from evojax_morph.loop import evolution

    real = evolver.Evolver.init
    monkeypatch.setattr(evolver.Evolver, "init", lambda self, rng: dataclasses.replace(
        real(self, rng), population=tuple(_bodies())))
    cfg = _cfg(programs=2, steps_per_generation=200)
    cfg = dataclasses.replace(cfg, td3=dataclasses.replace(cfg.td3, warmup_steps=100, eval_every=100, hidden=(16, 16),
                                                           num_envs=1, eval_episodes=1, batch_size=16))
    records = []
    for name in ("a", "b"):
        assert evolution.run(cfg, str(tmp_path / name)) == 0
        records.append(generation.load_generation(str(tmp_path / name), 0))
        actors = [generation.load_actor_arrays(str(tmp_path / name), 0, i) for i in range(5)]
        records[-1] = (records[-1], actors)
    templates = re.findall(r"program \d: \d bodies in template (.*) \(nv", capsys.readouterr().out)
    assert len(templates) == 4 and templates[0] != templates[1] and templates[:2] == templates[2:]
    (a, actors_a), (b, actors_b) = records
    assert np.isfinite(a.fitness).all() and len(a.fitness) == 5
    assert list(a.fitness) == list(b.fitness)
    for x, y in zip(actors_a, actors_b):
        assert x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
