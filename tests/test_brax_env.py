"""One body as a Brax environment: its interface, and Brax's own PPO training it unchanged."""

from __future__ import annotations

import functools

import jax
import numpy as np
import pytest

from evojax_morph import tasks
from evojax_morph.sim import brax_env
from evojax_morph.body import genome as G
from evojax_morph.sim.cpu import CpuEnv


@pytest.mark.parametrize("task", tasks.names())
def test_the_interface_is_the_body_s_own(task):
    """One action per segment; the observation is the padded one without its absent
    entries (exactly the structural zeros of the CPU twin's, whatever the state). No
    physics compiled."""
    rng = np.random.default_rng(0)
    for genome in G.examples() + [G.ant()]:
        env = brax_env.make(genome, task=task)
        assert env.action_size == sum(len(leg.segments) for leg in genome.legs) == env.mj_model.nu
        assert env.backend == "mjx" and env.dt == pytest.approx(0.05)
        twin = CpuEnv(genome, env.cfg)  # the same model and tight capacity
        assert twin.model.nq == env.mj_model.nq and twin.task.observation_size(env.cfg) == env.obs_mask.size
        if env.cfg.healthy_z_mode == "relative":  # walk-ant-v5/v4: the body's own healthy range, the twin's (and the batch's: test_tasks)
            np.testing.assert_array_equal(np.asarray(env.healthy_z), np.float32(twin.healthy_z))
        else:
            assert env.healthy_z is None and twin.healthy_z is None
        dropped = np.setdiff1d(np.arange(env.obs_mask.size), env.obs_index)
        assert env.observation_size == env.obs_mask.size - dropped.size
        twin.reset(rng)
        for _ in range(3):
            obs = twin.step(rng.uniform(-1, 1, env.cfg.capacity.slots))[0]
            assert not np.any(obs[dropped])
        if tasks.get(task).extra_size:  # the task's extra is kept, last
            assert env.obs_index[-tasks.get(task).extra_size] == env.obs_mask.size - tasks.get(task).extra_size


def test_a_step_is_the_cpu_twin_s_step():
    """Reset without noise and one control step under the same actions: the observation and
    reward of CPU MuJoCo on the same MJCF (MJX in float32). One small program each."""
    genome = G.examples()[1]
    env = brax_env.make(genome, task="walk", reset_noise=0.0)
    twin = CpuEnv(genome, env.cfg)
    state = jax.jit(env.reset)(jax.random.key(0))
    np.testing.assert_allclose(np.asarray(state.obs), twin.reset(None)[env.obs_index], atol=1e-6)
    action = np.random.default_rng(0).uniform(-1, 1, env.action_size)
    state = jax.jit(env.step)(state, action)
    per_slot = np.zeros(env.cfg.capacity.slots)
    per_slot[env.action_slots] = action
    obs, reward, terminated, _ = twin.step(per_slot)
    np.testing.assert_allclose(np.asarray(state.obs), obs[env.obs_index], atol=1e-4)
    assert float(state.reward) == pytest.approx(reward, abs=1e-4) and float(state.done) == terminated == 0
    assert set(state.metrics) == set(env.task.metrics)


def test_brax_ppo_trains_an_evolved_body():
    """brax.training.agents.ppo.train on an example body with a ball joint, on the goal task
    (per-episode draws, an extra observation), with Brax's own training wrappers (episodes,
    auto-reset, vmap): a few hundred env steps whose finished episodes have finite returns,
    the task's reward terms among Brax's episode metrics, and a policy of the body's action
    size. Brax's separate evaluator is left out (run_evals=False): a second program with the
    physics in it, most of the test's compile time, for the same returns and metrics."""
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo

    genome = G.examples()[1]  # a capsule body, hinge and ball joints
    env = brax_env.make(genome, task="goal")
    reports = []
    make_policy, params, _ = ppo.train(
        env, num_timesteps=320, episode_length=20, num_envs=4, batch_size=4, num_minibatches=2, unroll_length=5,
        num_updates_per_batch=1, num_evals=2, run_evals=False, log_training_metrics=True, seed=0,
        network_factory=functools.partial(ppo_networks.make_ppo_networks, policy_hidden_layer_sizes=(8,),
                                          value_hidden_layer_sizes=(8,)),
        progress_fn=lambda step, metrics: reports.append((step, metrics)))
    episodes = [(step, m) for step, m in reports if "episode/sum_reward" in m]  # once episodes have ended
    assert episodes and max(step for step, _ in reports) == 320
    for _, m in episodes:
        assert np.isfinite(float(m["episode/sum_reward"])) and 0 < float(m["episode/length"]) <= 20
        assert np.isfinite(float(m["episode/progress_reward"]))  # the task's terms reach Brax's metrics
    policy = make_policy(params, deterministic=True)
    action, _ = policy(np.zeros((1, env.observation_size), np.float32), jax.random.key(0))
    assert action.shape == (1, env.action_size) and np.all(np.abs(np.asarray(action)) <= 1)
