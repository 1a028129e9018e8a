"""A generation stopped between its evaluation chunks keeps its whole training state
(``gen_GGG/paused.npz``, store/paused.py) and a later process continues it: the generation it
then writes is the one an uninterrupted process writes. Real training (the smoke preset's
learner, two Ants, 3 chunks), on one trainer so its programs compile once."""

import numpy as np
import pytest

from evojax_morph import config as C
from evojax_morph.body import genome as G
from evojax_morph.body import template as T
from evojax_morph.loop import evolution
from evojax_morph.loop.cohort import Cohort
from evojax_morph.sim.env import make_env
from evojax_morph.stop import Interrupted
from evojax_morph.td3 import population


@pytest.fixture(scope="module")
def setup():
    cfg = C.preset("smoke")
    genomes = [G.ant(), G.ant()]
    env = make_env(cfg.env, T.grow(None, genomes, cfg.env.capacity, "fit"))
    trainer = population.make_trainer(env, cfg.td3, 1)
    cohort = Cohort(genomes, ["evolved", "evolved"], {}, env.layout)
    steps = 3 * cfg.td3.eval_every  # three evaluation chunks
    return trainer, env, cohort, steps


def _train(setup, key, progress=None, pause=None):
    trainer, env, cohort, steps = setup
    return evolution.train_cohort(trainer, env, cohort, steps, key, progress, pause=pause)[0]


def _stop_after(chunk):
    def progress(evals, env_steps, fitness, ended=None):
        if evals == chunk:
            raise Interrupted
    return progress


def _same(a, b):
    np.testing.assert_array_equal(a.fitness, b.fitness)
    np.testing.assert_array_equal(a.curves, b.curves)
    np.testing.assert_array_equal(a.train_curves, b.train_curves)
    for k in a.actors:
        np.testing.assert_array_equal(a.actors[k], b.actors[k])


def test_a_stopped_generation_continues_where_it_stopped(setup, tmp_path):
    import jax

    key = jax.random.key(3)
    whole = _train(setup, key)
    programs = [f._cache_size() for f in (setup[0].init_fn, setup[0].step_fn, setup[0].evaluate_fn)]
    said = []
    pause = evolution.Pause(str(tmp_path / "paused.npz"), "digest", said.append)
    with pytest.raises(Interrupted):
        _train(setup, key, _stop_after(1), pause)
    assert (tmp_path / "paused.npz").is_file() and "after chunk 1" in said[0]
    seen = []
    resumed = _train(setup, key, lambda evals, *a, **k: seen.append(evals), pause)
    assert seen == [2, 3]  # the chunks after the saved one, numbered as in one process
    assert "continuing the generation after its chunk 1" in said[-1]
    _same(resumed, whole)
    # the continued state is placed as jit's outputs are: its chunks reuse the programs compiled
    # already (a committed copy of it would be another cache entry, in memory and on disk)
    assert [f._cache_size() for f in (setup[0].init_fn, setup[0].step_fn, setup[0].evaluate_fn)] == programs
    assert whole.curves.shape[1] >= 3 and np.isfinite(whole.curves).all()


def test_a_state_saved_under_other_settings_is_not_continued(setup, tmp_path):
    import jax

    key = jax.random.key(4)
    path = str(tmp_path / "paused.npz")
    with pytest.raises(Interrupted):
        _train(setup, key, _stop_after(2), evolution.Pause(path, "old settings", print))
    said = []
    again = _train(setup, key, None, evolution.Pause(path, "new settings", said.append))
    assert "starts over" in said[0]
    _same(again, _train(setup, key))
