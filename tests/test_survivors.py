"""survivors.py and cohort.py: survivors' rows taken from a population state, merged into
a fresh one and saved / loaded without pickle, exactly; the keep policy's rows and
lineage; a cohort compiles each genome once and puts results back in row order; and a whole
continue-mode smoke run on the command line."""

import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

from evojax_morph.body import padded
from evojax_morph.body import mjcf
from evojax_morph.store import rundir
from evojax_morph.store import generation as store_generation
from evojax_morph.loop import survivors
from evojax_morph.td3 import rows as td3_rows
from evojax_morph.body import genome as G
from evojax_morph.loop.cohort import Cohort, Row, Rows
from evojax_morph.evolve.evolver import EvolutionState

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@struct.dataclass
class _State:  # the fields of td3.TrainState that the continue policy touches
    agent: dict
    buffer: tuple
    key: jax.Array
    history: object = None


def _state(seed: int, pop: int = 4) -> _State:
    k = jax.random.key(seed)
    a, b = jax.random.split(k)
    return _State(agent={"w": jax.random.normal(a, (pop, 3, 2)), "step": jnp.arange(pop) + seed},
                  buffer=(jax.random.normal(b, (pop, 5)), jnp.full((pop,), seed, jnp.int32)),
                  key=jax.random.split(k, pop))


def test_take_merge_save_load_round_trip(tmp_path):
    old, fresh = _state(1), _state(2)
    carried = td3_rows.take(old, [3, 1])
    merged = td3_rows.merge(fresh, carried)
    for leaf_m, leaf_o, leaf_f in zip(jax.tree.leaves(td3_rows.parts(merged)),
                                      jax.tree.leaves(td3_rows.parts(old)),
                                      jax.tree.leaves(td3_rows.parts(fresh))):
        np.testing.assert_array_equal(np.asarray(leaf_m)[[1, 3]], np.asarray(leaf_o)[[1, 3]])
        np.testing.assert_array_equal(np.asarray(leaf_m)[[0, 2]], np.asarray(leaf_f)[[0, 2]])
    # the carried keys draw the same numbers as the old ones
    assert np.array_equal(jax.random.uniform(merged.key[3]), jax.random.uniform(old.key[3]))

    survivors.save(str(tmp_path), 5, carried)
    loaded = survivors.load(str(tmp_path), 5, fresh)
    assert sorted(loaded) == [1, 3]
    for i in (1, 3):
        for x, y in zip(jax.tree.leaves(loaded[i]), jax.tree.leaves(carried[i])):
            np.testing.assert_array_equal(x, y)
    with np.load(rundir.survivors_path(str(tmp_path), 5), allow_pickle=False) as z:
        assert len(z.files) == 2 * 5  # per body: w, step, two buffer arrays, key data
    survivors.save(str(tmp_path), 6, carried)
    rundir.remove_survivors_before(str(tmp_path), 6)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["survivors_gen006.npz"]


def _rows(n: int, base: float) -> Rows:
    curves = base + np.arange(n)[:, None] + np.array([[0.0, 0.5]])
    return Rows(curves.max(axis=1), curves, np.tile([0.0, 100.0], (n, 1)), {"w": base + np.arange(n)[:, None] * np.ones((n, 3))})


def _asked(generation: int, ops: list) -> EvolutionState:
    lineage = tuple({"index": i, "parents": [] if o == "survivor" else [0, 1], "ops": [o]} for i, o in enumerate(ops))
    return EvolutionState(generation, (G.ant(),) * len(ops), (None,) * len(ops), lineage, {})


def test_keep_policy_keeps_the_row_that_earned_the_fitness():
    """A survivor's row is its row of the generation it trained in, for as long as it
    survives; its lineage names that generation."""
    policy = survivors.policy("keep", "unused", writer=False)
    told0 = _asked(0, ["init"] * 3)
    rows0 = _rows(4, 10.0)  # 3 bodies + the Ant
    state1 = policy.next(told0, _asked(1, ["survivor", "breed", "survivor"]), rows0, None)
    assert sorted(policy.kept) == [0, 2] and [e.get("trained_in") for e in state1.lineage] == [0, None, 0]
    assert policy.kept[2].fitness == rows0.fitness[2]
    np.testing.assert_array_equal(policy.kept[2].actor["w"], rows0.actors["w"][2])
    rows1 = _rows(4, 20.0)
    state2 = policy.next(state1, _asked(2, ["breed", "survivor", "survivor"]), rows1, None)
    assert [e.get("trained_in") for e in state2.lineage] == [None, 1, 0]  # 2 was kept in generation 1 too
    assert policy.kept[2].fitness == rows0.fitness[2] and policy.kept[1].fitness == rows1.fitness[1]


TEMPLATE = padded.layout(G.Capacity(max_legs=4, max_segments=2), mjcf.Physics())


def test_cohort_compiles_each_trained_genome_once(monkeypatch):
    """Kept rows are not compiled; the padding copies (3 trained rows on 2 devices) reuse the
    first row's model; building the batch compiles nothing more; a genome MuJoCo rejects
    trains as a stand-in and gets -inf."""
    bad = G.Genome(G.Body("sphere", 0.2), (G.Leg((0.3, 0, 0), (G.Segment(0.2, 0.05, "hinge", (0, 0, 1)),)),))
    calls, real = [], padded.compile_padded

    def compile_padded(genome, tmpl):
        calls.append(genome)
        if genome is bad:
            raise G.GenomeError("rejected")
        return real(genome, tmpl)

    monkeypatch.setattr(padded, "compile_padded", compile_padded)
    kept = {1: Row(5.0, np.array([1.0, 5.0]), np.array([0.0, 100.0]), {"w": np.full(3, 7.0)})}
    cohort = Cohort([G.ant(), G.ant(), bad, G.ant()], ["evolved"] * 3 + ["baseline:ant"], kept, TEMPLATE, devices=2)
    assert cohort.trained == [0, 2, 3] and list(cohort.order) == [0, 1, 2, 0]
    bodies = cohort.bodies(lambda hinge, ball: np.ones(2 * hinge.size, np.float32))
    assert [g is bad for g in calls] == [False, True, False]  # once each; kept row 1 never
    assert bodies.action_mask.shape[0] == 4
    trained = Rows(np.array([1.0, 2.0, 3.0]), np.array([[1.0], [2.0], [3.0]]), np.zeros((3, 1)),
                   {"w": np.ones((3, 3))})
    rows = cohort.rows(trained)
    np.testing.assert_array_equal(rows.fitness, [1.0, 5.0, -np.inf, 3.0])
    np.testing.assert_array_equal(rows.curves[1], [1.0, 5.0])
    np.testing.assert_array_equal(rows.actors["w"][1], 7.0)
    assert np.isnan(rows.curves[0, 1])  # a shorter history is padded with NaN


def test_keys_do_not_depend_on_the_device_count():
    key = jax.random.key(3)
    one = Cohort([G.ant()] * 3, ["evolved"] * 3, {}, TEMPLATE, devices=1).keys(key)
    four = Cohort([G.ant()] * 3, ["evolved"] * 3, {}, TEMPLATE, devices=4).keys(key)
    assert four.shape == (4,) and np.array_equal(jax.random.key_data(four[:3]), jax.random.key_data(one))


def test_a_batch_padded_to_a_size_keeps_the_rows_keys_and_results():
    """Cohort(at_least=N) (--run.batch first): the trained rows, then copies of the first up
    to N rows (a multiple of the devices); the trained rows' keys and results as unpadded."""
    key = jax.random.key(3)
    kept = {0: Row(5.0, np.array([5.0]), np.array([0.0]), {"w": np.full(3, 7.0)})}
    exact = Cohort([G.ant()] * 4, ["evolved"] * 4, kept, TEMPLATE)
    five = Cohort([G.ant()] * 4, ["evolved"] * 4, kept, TEMPLATE, at_least=4)
    six = Cohort([G.ant()] * 4, ["evolved"] * 4, kept, TEMPLATE, devices=3, at_least=4)
    assert list(exact.order) == [0, 1, 2] and list(five.order) == [0, 1, 2, 0] and list(six.order) == [0, 1, 2, 0, 0, 0]
    assert np.array_equal(jax.random.key_data(five.keys(key)[:3]), jax.random.key_data(exact.keys(key)))
    trained = Rows(np.array([1.0, 2.0, 3.0]), np.ones((3, 1)), np.zeros((3, 1)), {"w": np.ones((3, 3))})
    np.testing.assert_array_equal(five.rows(trained).fitness, exact.rows(trained).fitness)


@pytest.mark.parametrize("mode, cls", [("keep", survivors.Keep), ("retrain", survivors.Policy),
                                       ("continue", survivors.Continue)])
def test_policy_per_mode(mode, cls):
    p = survivors.policy(mode, "unused", writer=False)
    assert type(p) is cls and p.kept == {} and p.carried is None
    state = _asked(1, ["survivor", "breed"])
    if mode == "retrain":
        assert p.next(state, state, _rows(2, 0.0), None) is state


def test_a_row_drops_missing_evaluations():
    rows = Rows(np.array([2.0]), np.array([[1.0, np.nan]]), np.array([[0.0, np.nan]]), {"w": np.ones((1, 2))})
    r = rows.row(0)
    assert r.fitness == 2.0 and list(r.curve) == [1.0] and list(r.steps) == [0.0]


def test_survivors_continue_training(smoke_run, tmp_path):
    """--run.survivors continue, a whole smoke run on the command line: a survivor's first
    evaluation of generation 1 is its carried agent's (equal to its last of generation 0);
    children start afresh. In the capacity's template (``run.template full``: the smoke
    cohort's fitted one grows its slot pattern from generation 0 to 1, and a grown slot's
    held joint moves a body by a fraction of a millimetre, enough to change a return)."""
    run_dir = str(tmp_path / "continue")
    # 200 steps (one evaluation chunk after the t = 0 one) instead of 600
    out = subprocess.run([sys.executable, "-m", "evojax_morph.train", "--preset", "smoke", "--run-dir", run_dir,
                          "--run.survivors", "continue", "--run.steps_per_generation", "200",
                          "--run.template", "full"],
                         cwd=ROOT, env={**os.environ, "PYTHONUNBUFFERED": "1"}, capture_output=True, text=True,
                         timeout=1500)
    assert out.returncode == 0, out.stderr[-3000:]
    g0, g1 = store_generation.load_generation(run_dir, 0), store_generation.load_generation(run_dir, 1)
    last0 = np.array([row[np.isfinite(row)][-1] for row in g0.curves])
    kept = [e["index"] for e in g1.lineage if not e["parents"]]  # the Ant included
    children = [e["index"] for e in g1.lineage if e["parents"]]
    assert kept and children
    np.testing.assert_allclose(g1.curves[kept, 0], last0[kept], rtol=1e-4, atol=1e-3)
    # a survivor's fitness is from this generation's evaluations, not copied over
    assert all(g1.fitness[i] == np.nanmax(g1.curves[i]) for i in kept)
    # only the rows the next generation (2) would continue from are kept on disk
    assert sorted(f for f in os.listdir(run_dir) if f.startswith("survivors_")) == ["survivors_gen002.npz"]
