"""env.physics.impl "warp" (MJX's Warp implementation) steps a padded batch as the JAX impl does.

Skipped where warp-lang is not importable (the default install). On CPU, Warp builds its
kernels on first use (about 80 s, cached after in ~/.cache/warp)."""

import dataclasses

import jax
import numpy as np
import pytest

pytest.importorskip("warp")

from evojax_morph.body import genome as G  # noqa: E402
from evojax_morph.body import mjx_warp, template  # noqa: E402
from evojax_morph.sim.env import MorphEnv  # noqa: E402
from evojax_morph.tasks.config import EnvConfig  # noqa: E402

if not mjx_warp.available():
    pytest.skip("mujoco.mjx cannot use warp here", allow_module_level=True)

POP, ENVS, STEPS, LATER = 2, 2, 3, 12


def _run(impl: str, genomes, spec):
    """(qpos, qvel, cfrc_ext) after STEPS and after LATER control steps, (pop, envs, ...)."""
    cfg = EnvConfig(episode_length=50)
    env = MorphEnv(dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, impl=impl)), spec)
    bodies = env.bodies(genomes)
    keys = jax.random.split(jax.random.key(0), POP * ENVS).reshape(POP, ENVS)
    state = jax.jit(env.vmap_reset)(bodies, keys)
    step = jax.jit(env.vmap_step)
    out = []
    for t in range(LATER):
        a = jax.random.uniform(jax.random.key(t), (POP, ENVS, env.action_size), minval=-1, maxval=1)
        state = step(bodies, state, a)
        if t + 1 in (STEPS, LATER):
            d = state.pipeline_state
            out.append(tuple(np.asarray(x) for x in (d.qpos, d.qvel, d._impl.cfrc_ext)))
    return out


def test_warp_padded_batch_matches_jax():
    # two different bodies, two envs each with different actions: a world that read another
    # body's model (Warp's world-to-model mapping under nested vmaps) would be off by metres
    genomes = [G.examples()[0], G.ant()]
    spec = template.fit(genomes, G.Capacity(max_legs=4, max_segments=3))
    (q_jax, v_jax, f_jax), (q_jax2, _, _) = _run("jax", genomes, spec)
    (q_warp, v_warp, f_warp), (q_warp2, _, _) = _run("warp", genomes, spec)
    print("max |dq| %.2e |dv| %.2e |df| %.2e (max |f| %.2e); later |dq| %.2e" % (
        np.abs(q_warp - q_jax).max(), np.abs(v_warp - v_jax).max(), np.abs(f_warp - f_jax).max(),
        np.abs(f_jax).max(), np.abs(q_warp2 - q_jax2).max()))
    assert np.all(np.isfinite(q_warp2))
    # measured on CPU (Euler, Newton 4/8): qpos 4e-5, qvel 8e-3 after 15 physics steps; the
    # solver's 4 iterations leave each implementation's own unconverged answer
    np.testing.assert_allclose(q_warp, q_jax, atol=1e-4)
    np.testing.assert_allclose(v_warp, v_jax, atol=2e-2)
    # the contact forces come out of Warp's step (run_rne_postconstraint), where there is contact
    assert np.abs(f_jax).max() > 1.0
    np.testing.assert_allclose(f_warp, f_jax, atol=0.05 * np.abs(f_jax).max())


def _ants(impl: str, lanes: bool):
    """(trainer, bodies, keys) of benchmarks/common.build: 2 Ants (seeds 0, 1) in their own
    template under the parallel recipe at toy sizes, 8-step episodes, one chunk of 8 vector steps."""
    import os
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
    from common import build

    knobs = {"td3.num_envs": 4, "td3.batch_size": 32, "td3.hidden": (16, 16), "td3.critic_hidden": (16, 16),
             "td3.buffer_size": 400, "td3.warmup_steps": 16, "td3.eval_every": 32, "td3.eval_lanes": lanes,
             "env.episode_length": 8, "env.physics.impl": impl}
    _, trainer, bodies, keys, _ = build("walk-ant-v4", "parallel", "fit", [0, 1], knobs)
    return trainer, bodies, keys


def test_a_training_chunk_with_evaluation_lanes_runs_under_warp_and_starts_where_jax_does():
    # the lanes join, split and scatter env states: Warp's contact pool (no env axis) must stay
    # out of it, and their while_loop must not give it a body axis (both failed before)
    trainer, bodies, keys = _ants("warp", lanes=True)
    state = trainer.init(keys, bodies)
    state, _ = trainer.step(state, bodies)
    h = jax.device_get(trainer.finish(state, bodies).history)
    assert list(h.count) == [2, 2]  # the t = 0 evaluation and the one after the chunk
    warp0 = h.train_returns[:, 0]
    assert np.all(np.isfinite(h.train_returns[:, :2])) and np.all(warp0 != 0)
    trainer, bodies, keys = _ants("jax", lanes=False)
    jax0 = jax.device_get(trainer.init(keys, bodies).history).train_returns[:, 0]
    print("first evaluation: warp", warp0, "jax", jax0)
    # measured on CPU: 5.8872 / 7.1388 (warp) against 5.8837 / 7.1422 (jax)
    np.testing.assert_allclose(warp0, jax0, rtol=5e-3)


def test_a_nonfinite_env_stays_isolated_under_warp():
    # Warp's worlds share one contact pool and one kernel launch: a NaN in one world's state
    # must end that env's episode and leave every other world's step exactly as without it
    # (test_env's test_nonfinite_body_is_isolated, under the Warp impl)
    cap = G.Capacity(max_legs=4, max_segments=3)
    cfg = EnvConfig(episode_length=6, capacity=cap)
    env = MorphEnv(dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, impl="warp")))
    pop = len(G.examples())
    bodies = env.bodies(G.examples())
    keys = jax.random.split(jax.random.key(0), pop * ENVS).reshape(pop, ENVS)
    state = jax.jit(env.vmap_reset)(bodies, keys)
    step = jax.jit(env.vmap_step)
    a = jax.random.uniform(jax.random.key(4), (pop, ENVS, env.action_size), minval=-1, maxval=1)
    a = a * bodies.action_mask[:, None, :]
    clean = step(bodies, state, a)
    d = state.pipeline_state
    poisoned = state.replace(pipeline_state=d.replace(qvel=d.qvel.at[2, 0, 0].set(np.nan)))
    out = step(bodies, poisoned, a)
    assert out.metrics["nonfinite"][2, 0] == 1 and out.done[2, 0] == 1
    assert clean.metrics["nonfinite"].max() == 0
    assert np.all(np.isfinite(out.obs)) and np.all(np.isfinite(out.reward))
    assert np.all(np.isfinite(out.pipeline_state.qpos))
    others = np.array([i for i in range(pop) if i != 2])
    np.testing.assert_array_equal(out.pipeline_state.qpos[others], clean.pipeline_state.qpos[others])
    np.testing.assert_array_equal(out.reward[others], clean.reward[others])
    np.testing.assert_array_equal(out.pipeline_state.qpos[2, 1], clean.pipeline_state.qpos[2, 1])


def test_a_generation_stopped_under_warp_continues_where_it_stopped(tmp_path):
    # paused.npz holds the env states, Warp's contact pool (no env or body axis) among them:
    # it must load back into a fresh state's shapes and continue bit-equal (test_paused, under Warp)
    from evojax_morph import config as C
    from evojax_morph.body import template as T
    from evojax_morph.loop import evolution
    from evojax_morph.loop.cohort import Cohort
    from evojax_morph.sim.env import make_env
    from evojax_morph.stop import Interrupted
    from evojax_morph.td3 import population

    cfg = C.preset("smoke")
    genomes = [G.ant(), G.ant()]
    env_cfg = dataclasses.replace(cfg.env, physics=dataclasses.replace(cfg.env.physics, impl="warp"))
    env = make_env(env_cfg, T.grow(None, genomes, cfg.env.capacity, "fit"))
    trainer = population.make_trainer(env, cfg.td3, 1)
    cohort = Cohort(genomes, ["evolved", "evolved"], {}, env.layout)
    steps, key = 3 * cfg.td3.eval_every, jax.random.key(3)

    def train(progress=None, pause=None):
        return evolution.train_cohort(trainer, env, cohort, steps, key, progress, pause=pause)[0]

    def stop_after_1(evals, *a, **k):
        if evals == 1:
            raise Interrupted

    whole = train()
    pause = evolution.Pause(str(tmp_path / "paused.npz"), "digest", lambda line: None)
    with pytest.raises(Interrupted):
        train(stop_after_1, pause)
    assert (tmp_path / "paused.npz").is_file()
    seen = []
    resumed = train(lambda evals, *a, **k: seen.append(evals), pause)
    assert seen == [2, 3]  # continued after the saved chunk, not trained again from the start
    np.testing.assert_array_equal(resumed.fitness, whole.fitness)
    np.testing.assert_array_equal(resumed.curves, whole.curves)
    assert whole.curves.shape[1] >= 3 and np.isfinite(whole.curves).all()
