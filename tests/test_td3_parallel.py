"""The massively-parallel recipe's options of the learner (issue 39), each on CPU: observation
normalisation (td3.obs_norm), n-step returns (td3.n_step), per-env exploration noise
(td3.expl_noise_range), matmul precision (td3.matmul_precision), the distributional critic
(td3.critic c51), FastTD3's actor_q / weight_decay / actor_out_scale together, and the recipe
``TD3Config.parallel()``."""

from __future__ import annotations

import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evojax_morph.store import paused
from evojax_morph.td3 import learner, networks, nstep, obsnorm, replay
from evojax_morph.td3.config import TD3Config
from evojax_morph.td3.learner import Learner
from evojax_morph.td3.population import make_population_train
from evojax_morph.td3.remap import Remap
from toy_env import ToyEnv, make_body, stack_bodies

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))

BODIES = [make_body(), make_body(mask=(1, 1, 0, 0), mass=2.0)]


def small_cfg(**kw) -> TD3Config:
    base = dict(hidden=(32, 32), batch_size=32, buffer_size=2048, warmup_steps=40, num_envs=4, eval_every=80,
                eval_episodes=2, history_length=8)
    base.update(kw)
    return TD3Config(**base)


# ---- td3.obs_norm ------------------------------------------------------------------------

def test_statistics_are_the_finite_rows_mean_and_std_and_padding_stays_zero():
    rng = np.random.default_rng(0)
    rows = [rng.normal(2.0, 3.0, size=(5, 4)).astype(np.float32) for _ in range(3)]
    for r in rows:
        r[:, 3] = 0.0  # a padded entry
    rows[1][2, 0] = np.nan  # a non-finite row: left out
    stats = obsnorm.init(4)
    for r in rows:
        stats = obsnorm.update(stats, jnp.asarray(r), obsnorm.finite_rows(jnp.asarray(r)))
    seen = np.concatenate(rows)
    seen = seen[np.all(np.isfinite(seen), axis=1)]
    np.testing.assert_allclose(np.asarray(stats.mean), seen.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(np.asarray(stats.std)[:3], seen.std(0)[:3], rtol=1e-4)
    x = obsnorm.normalize(stats, jnp.asarray(seen))
    assert np.all(np.asarray(x)[:, 3] == 0.0)  # exactly: padding stays padding
    np.testing.assert_allclose(np.asarray(x)[:, :3].mean(0), 0.0, atol=1e-5)
    # no valid row at all keeps the statistics (Brax's update alone would divide 0 by 0 first)
    kept = obsnorm.update(obsnorm.init(4), jnp.full((2, 4), jnp.nan), jnp.zeros((2,), bool))
    np.testing.assert_array_equal(np.asarray(kept.mean), 0.0)
    np.testing.assert_array_equal(np.asarray(kept.std), 1.0)


@pytest.fixture(scope="module")
def trained():
    """Two bodies, every option of the recipe on (evaluations in lanes), 3 chunks of 80 env steps."""
    env = ToyEnv(episode_length=20)
    cfg = small_cfg(obs_norm=True, n_step=3, expl_noise_range=(0.05, 0.4), eval_lanes=True)
    pt = make_population_train(env, cfg, donate=False)
    bodies = stack_bodies(BODIES)
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    s0 = pt.init(keys, bodies)
    expected, s = [], s0
    for _ in range(3):
        expected.append(np.asarray(pt.evaluate(s, bodies)))
        s, _ = pt.step(s, bodies)
    expected.append(np.asarray(pt.evaluate(s, bodies)))
    return env, cfg, pt, bodies, keys, s0, pt.finish(s, bodies), expected


def test_obs_norm_reads_every_training_observation_and_acting_uses_it(trained):
    env, cfg, pt, bodies, keys, s0, s, expected = trained
    stats = s.agent.obs_stats
    n = int(s.env_steps)
    # the statistics saw each vector step's observations: the n-step transitions' first ones
    # (in the replay) and the last n - 1 steps' (still in the windows)
    obs = np.concatenate([np.asarray(s.buffer.data.obs)[:, :int(s.buffer.count[0])],
                          np.asarray(s.nstep.step.obs)[:, :, 1:].reshape(2, -1, env.observation_size)], axis=1)
    assert obs.shape[1] == n and int(stats.count.lo[0]) == n
    np.testing.assert_allclose(np.asarray(stats.mean), obs.mean(1), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(np.asarray(stats.std), np.maximum(obs.std(1), 1e-6), rtol=1e-3, atol=1e-6)
    # padded entries (the toy's 2 pads, body 1's masked motors) stay exactly 0 after normalising
    normed = np.asarray(jax.vmap(obsnorm.normalize)(stats, jnp.asarray(obs)))
    assert np.all(normed[:, :, -2:] == 0.0) and np.all(normed[1, :, 5:7] == 0.0)
    # acting goes through them: the policy differs from the one on raw observations
    lrn = Learner(env, cfg)
    one = jax.tree.map(lambda x: x[0], s.agent)
    raw = lrn.act(one.actor_params, None, jnp.asarray(obs[0]), bodies.action_mask[0])
    through = lrn.act(one.actor_params, one.obs_stats, jnp.asarray(obs[0]), bodies.action_mask[0])
    direct = lrn.nets.actor.apply(one.actor_params, jnp.asarray(normed[0]), bodies.action_mask[0])
    np.testing.assert_allclose(np.asarray(through), np.asarray(direct), rtol=1e-6, atol=1e-6)
    assert not np.allclose(np.asarray(raw), np.asarray(through), atol=1e-3)
    # evaluations in lanes froze the statistics with the actor: they score what evaluate scores
    np.testing.assert_allclose(np.asarray(s.history.returns)[:, :4], np.stack(expected, 1), rtol=1e-5, atol=1e-5)
    assert len({tuple(np.round(r, 4)) for r in expected}) == 4  # the actor and its statistics changed


def test_obs_norm_batches_go_through_the_current_statistics(trained):
    """An update normalises both observations of its sampled batch with the agent's statistics."""
    env, cfg, pt, bodies, keys, s0, s, expected = trained
    lrn = Learner(env, cfg)
    one = s.replace(**{part: jax.tree.map(lambda x: x[0], getattr(s, part)) for part in ("agent", "buffer")})
    seen = {}

    def spy(critic_params, target_actor_params, target_critic_params, batch, key, mask):
        seen["batch"] = batch
        return jnp.zeros(()), {"q1": jnp.zeros(())}
    lrn.updates.critic_loss = spy
    lrn.updates.update(one.agent, one.buffer, jax.random.PRNGKey(1), bodies.action_mask[0], 0, actor_due=False)
    raw = replay.sample(one.buffer, jax.random.split(jax.random.PRNGKey(1))[0], cfg.batch_size)
    np.testing.assert_allclose(np.asarray(seen["batch"].obs), np.asarray(obsnorm.normalize(one.agent.obs_stats, raw.obs)),
                               rtol=1e-6)
    np.testing.assert_allclose(np.asarray(seen["batch"].next_obs),
                               np.asarray(obsnorm.normalize(one.agent.obs_stats, raw.next_obs)), rtol=1e-6)


def test_the_options_survive_a_saved_and_resumed_state(trained, tmp_path):
    env, cfg, pt, bodies, keys, s0, s, expected = trained
    path = str(tmp_path / "state.npz")
    paused.save(path, s, {})
    back, _ = paused.load(path, pt.init(jax.random.split(jax.random.PRNGKey(5), 2), bodies))
    for part in ("agent", "nstep", "expl_std", "buffer"):
        a, b = jax.tree.leaves(getattr(s, part)), jax.tree.leaves(getattr(back, part))
        assert len(a) == len(b) > 0
        for x, y in zip(a, b):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert back.agent.obs_stats is not None and back.buffer.data.discount is not None


def test_remap_moves_the_statistics_into_a_grown_layout(trained):
    """A grown template scatters the old observation entries to new positions: the statistics
    move with them, and the new entries (0 in every observation of the old body) normalise to 0."""
    env, cfg, pt, bodies, keys, s0, s, expected = trained
    agent = jax.tree.map(lambda x: np.asarray(x[0]), s.agent)
    o = env.observation_size
    new_pos = np.array([0, 2, 3, 5, 6, 7, 8, 10, 11])[:o]
    rm = Remap(old=None, new=None, obs=new_pos, obs_size=12, act=np.arange(4), act_size=4)
    moved = rm.tree(agent)
    x = np.random.default_rng(1).normal(size=(6, o)).astype(np.float32)
    want = rm.obs_array(np.asarray(obsnorm.normalize(agent.obs_stats, x)))
    got = np.asarray(obsnorm.normalize(moved.obs_stats, rm.obs_array(x)))
    np.testing.assert_allclose(got, want, rtol=1e-6)
    assert np.all(got[:, [1, 4, 9]] == 0.0)


# ---- td3.n_step ------------------------------------------------------------------------

def _step(r, term=0.0, trunc=False, t=0):
    one = lambda v: jnp.asarray([v], jnp.float32)  # noqa: E731
    tr = replay.Transition(obs=one(10.0 + t)[:, None], action=one(t)[:, None], reward=one(r),
                           next_obs=one(11.0 + t)[:, None], terminated=one(term))
    return tr, jnp.asarray([bool(term) or trunc])


def test_n_step_transitions_against_a_hand_computed_sequence():
    """One env, n = 3, discount 0.5: rewards 1..7; step 1 terminates, step 4 is truncated (a time
    limit). Hand-computed: step 0 sums r0 + .5 r1 and stops at the termination (no bootstrap);
    step 2 sums r2 + .5 r3 + .25 r4 and bootstraps from the truncated step's final observation."""
    g = 0.5
    seq = [_step(1, t=0), _step(2, term=1.0, t=1), _step(3, t=2), _step(4, t=3), _step(5, trunc=True, t=4),
           _step(6, t=5), _step(7, t=6)]
    w = nstep.init_window(3, 1, 1, 1)
    out = []
    for tr, ended in seq:
        w = nstep.push(w, tr, ended)
        got, filled = nstep.oldest(w, g)
        if bool(filled[0]):
            out.append(jax.tree.map(lambda x: float(np.asarray(x).reshape(-1)[0]), got))
    # (start step, R, next_obs = 11 + last step, terminated, bootstrap discount)
    want = [(0, 1 + g * 2, 12.0, 1.0, g ** 2), (1, 2, 12.0, 1.0, g), (2, 3 + g * 4 + g * g * 5, 15.0, 0.0, g ** 3),
            (3, 4 + g * 5, 15.0, 0.0, g ** 2), (4, 5, 15.0, 0.0, g)]
    assert len(out) == len(seq) - 2
    for tr, (t, r, nxt, term, disc) in zip(out, want):
        assert (tr.obs, tr.action, tr.next_obs, tr.terminated) == (10.0 + t, t, nxt, term), (t, tr)
        assert tr.reward == pytest.approx(r) and tr.discount == pytest.approx(disc), (t, tr)
    # a non-finite reward inside the summed part makes the transition non-finite (the replay drops it)
    w = nstep.init_window(3, 1, 1, 1)
    for tr, ended in (_step(1), _step(float("nan")), _step(1)):
        w = nstep.push(w, tr, ended)
    assert not bool(replay.is_finite(nstep.oldest(w, g)[0])[0])


def test_n_step_targets_use_the_transition_s_own_discount():
    from evojax_morph.td3.losses import bootstrap_discount, td_target
    cfg = small_cfg(n_step=3)
    batch = replay.Transition(obs=jnp.zeros((2, 1)), action=jnp.zeros((2, 1)), reward=jnp.array([1.0, 1.0]),
                              next_obs=jnp.zeros((2, 1)), terminated=jnp.array([0.0, 0.0]),
                              discount=jnp.array([0.25, 0.125]))
    y = td_target(batch.reward, batch.terminated, jnp.array([4.0, 8.0]), jnp.array([5.0, 9.0]),
                  bootstrap_discount(batch, cfg))
    np.testing.assert_allclose(np.asarray(y), [2.0, 2.0])
    assert bootstrap_discount(batch.replace(discount=None), cfg) == cfg.discount
    buf = replay.init_buffer(8, 3, 2, n_step=3)
    assert buf.data.discount.shape == (8,) and replay.init_buffer(8, 3, 2).data.discount is None
    assert replay.bytes_per_transition(3, 2, cfg) == replay.bytes_per_transition(3, 2, small_cfg()) + 4


def test_the_replay_holds_each_env_s_n_step_transitions(trained):
    env, cfg, pt, bodies, keys, s0, s, expected = trained
    n = int(s.env_steps)
    # every env step's transition but the last n - 1 vector steps' (still in the windows)
    np.testing.assert_array_equal(np.asarray(s.buffer.count), n - (cfg.n_step - 1) * cfg.num_envs)
    d = np.asarray(s.buffer.data.discount)[:, :int(s.buffer.count[0])]
    assert {round(float(v), 6) for v in np.unique(d)} <= {round(cfg.discount ** k, 6) for k in (1, 2, 3)}
    assert np.mean(d == np.float32(cfg.discount ** 3)) > 0.5  # most windows hold no episode's end


# ---- td3.expl_noise_range ----------------------------------------------------------------

def test_per_env_noise_is_drawn_in_range_and_redrawn_at_each_episode_start():
    env = ToyEnv(episode_length=5)
    cfg = small_cfg(expl_noise_range=(0.1, 0.3), warmup_steps=0)
    lrn = Learner(env, cfg)
    body = BODIES[0]
    s = jax.jit(lrn.init)(jax.random.PRNGKey(0), body)
    collect = jax.jit(lrn.collect)
    changed_when_done = []
    for _ in range(12):
        before = np.asarray(s.expl_std)
        s, _ = collect(s, body)
        after, done = np.asarray(s.expl_std), np.asarray(s.env_state.done) > 0
        assert np.all((after >= 0.1) & (after <= 0.3))
        np.testing.assert_array_equal(after[~done], before[~done])
        changed_when_done.extend(after[done] != before[done])
    assert len(changed_when_done) >= 8 and all(changed_when_done)
    # the noise of each env has its own std: an env at std 0 acts as the policy does
    agent = s.agent
    obs = s.env_state.obs
    a = lrn.explore(agent.actor_params, obs, body.action_mask, jax.random.PRNGKey(3), jnp.asarray(10**6),
                    std=jnp.array([0.0, 0.3, 0.0, 0.3]))
    pi = lrn.act(agent.actor_params, None, obs, body.action_mask)
    np.testing.assert_array_equal(np.asarray(a)[[0, 2]], np.asarray(pi)[[0, 2]])
    assert np.all(np.asarray(a)[[1, 3], :3] != np.asarray(pi)[[1, 3], :3])


def test_noise_range_is_checked():
    from evojax_morph.errors import ConfigError
    with pytest.raises(ConfigError, match="td3.expl_noise_range"):
        small_cfg(expl_noise_range=(0.4, 0.1))


# ---- td3.matmul_precision ----------------------------------------------------------------

def training_dots(cfg: TD3Config):
    """(the TrainState's shapes, the dot_general lines of the lowered training step) on the toy env."""
    env, bodies = ToyEnv(episode_length=20), stack_bodies(BODIES)
    pt = make_population_train(env, cfg, donate=False)
    state = jax.eval_shape(pt.init_fn, jax.random.split(jax.random.PRNGKey(0), 2), bodies)
    return state, [line for line in pt.step_fn.lower(state, bodies).as_text().splitlines() if "dot_general" in line]


def test_matmul_precision_reaches_every_dot_of_the_training_program():
    texts = {p: training_dots(small_cfg(matmul_precision=p))[1] for p in ("default", "highest")}
    assert texts["highest"] and all("HIGHEST" in line for line in texts["highest"])
    assert not any("HIGHEST" in line for line in texts["default"])


# ---- td3.compute_dtype ---------------------------------------------------------------------

def test_bfloat16_compute_runs_every_network_dot_in_bfloat16_and_keeps_float32_parameters():
    dots = {}
    for dtype in ("float32", "bfloat16"):
        state, dots[dtype] = training_dots(small_cfg(compute_dtype=dtype))
        params = (state.agent.actor_params, state.agent.critic_params, state.agent.critic_opt_state)
        floats = {x.dtype for x in jax.tree.leaves(params) if jnp.issubdtype(x.dtype, jnp.floating)}
        assert floats == {jnp.dtype("float32")}, dtype
    assert dots["float32"] and not any("bf16" in line for line in dots["float32"])
    # the networks' dots hold the hidden width or the batch (both 32); the toy env's own are 4 x 4
    nets = [line for line in dots["bfloat16"] if "x32x" in line]
    assert len(nets) >= 20 and all("bf16" in line for line in nets)


def test_bfloat16_networks_give_the_float32_values_to_bfloat16_precision():
    """The same parameters through both dtypes: actions and Q values agree to bfloat16's ~3 digits,
    and come out float32 (the losses and TD targets are float32)."""
    cfg32, cfg16 = small_cfg(), small_cfg(compute_dtype="bfloat16")
    n32, n16 = networks.make_networks(cfg32, 3), networks.make_networks(cfg16, 3)
    agent = networks.init_agent(jax.random.PRNGKey(1), n32, 5)
    obs = jax.random.normal(jax.random.PRNGKey(2), (64, 5))
    mask = jnp.ones(3)
    a32, a16 = (n.actor.apply(agent.actor_params, obs, mask) for n in (n32, n16))
    q32, q16 = (n.values(agent.critic_params, obs, a32) for n in (n32, n16))
    assert a16.dtype == q16.dtype == jnp.float32
    np.testing.assert_allclose(a16, a32, atol=0.03)
    np.testing.assert_allclose(q16, q32, atol=0.03 * float(jnp.abs(q32).max()))
    assert not np.array_equal(np.asarray(q16), np.asarray(q32))  # it did compute in bfloat16


# ---- the recipe ------------------------------------------------------------------------------

def test_the_parallel_recipe_fits_eight_ants_on_an_80_gb_card():
    cfg = TD3Config.parallel()
    assert cfg.obs_norm and cfg.n_step == 3 and cfg.expl_noise_range == (0.001, 0.4) and cfg.tau == 0.1
    assert cfg.num_envs >= 512 and cfg.batch_size >= 8192 and cfg.updates_per_vector_step >= 1
    assert cfg.buffer_size % cfg.num_envs == 0
    assert TD3Config().obs_norm is False and TD3Config().n_step == 1 and TD3Config().expl_noise_range is None
    obs, act = 27, 8  # the Ant in its fitted template (walk-ant-v4: Gymnasium's 27-wide observation)
    need = replay.check_memory(8, obs, act, cfg, device_bytes=80 * 10**9)
    assert need < 0.9 * 80e9
    with pytest.raises(ValueError, match="td3.buffer_size"):
        replay.check_memory(8, obs, act, cfg.replace(buffer_size=8 * cfg.buffer_size), device_bytes=80 * 10**9)


# ---- td3.critic c51 ------------------------------------------------------------------------

def test_c51_projection_against_a_hand_computed_case():
    """Support [-1, 0, 1, 2] (spacing 1), p = [.1, .2, .3, .4], r = 0.5, bootstrap 0.5: the atoms
    move to [0, .5, 1, 1.5]; 0 and 1 land on atoms 1 and 2, 0.5 and 1.5 split half and half:
    atom 1 gets .1 + .1, atom 2 .1 + .3 + .2, atom 3 .2. A terminal (bootstrap 0) with r = 5
    puts everything on the top atom (clipped); the mean moves as r + bootstrap * mean."""
    from evojax_morph.td3.losses import project
    support = jnp.array([-1.0, 0.0, 1.0, 2.0])
    p = jnp.array([[0.1, 0.2, 0.3, 0.4], [0.1, 0.2, 0.3, 0.4]])
    out = np.asarray(project(p, jnp.array([0.5, 5.0]), jnp.array([0.5, 0.0]), support))
    np.testing.assert_allclose(out, [[0.0, 0.2, 0.6, 0.2], [0.0, 0.0, 0.0, 1.0]], atol=1e-6)
    assert np.asarray(support) @ out[0] == pytest.approx(0.5 + 0.5 * float(support @ p[0]))


def test_c51_projection_is_the_categorical_formula_on_random_cases():
    """Against C51's closed form (Bellemare et al. 2017, eq. 7): target atom j gets
    sum_i p_i clip(1 - |clip(r + b z_i, v_min, v_max) - z_j| / dz, 0, 1), over random
    distributions, rewards that push atoms past both ends and terminals (b = 0)."""
    from evojax_morph.td3.losses import project
    rng = np.random.default_rng(3)
    support = np.linspace(-10.0, 30.0, 41)
    p = rng.dirichlet(np.ones(41), size=64)
    r = rng.uniform(-15, 35, size=64)
    boot = np.where(rng.random(64) < 0.25, 0.0, rng.uniform(0.5, 1.0, size=64))
    tz = np.clip(r[:, None] + boot[:, None] * support[None], support[0], support[-1])
    w = np.clip(1 - np.abs(tz[:, :, None] - support[None, None, :]) / (support[1] - support[0]), 0, 1)
    want = np.einsum("bi,bij->bj", p, w)
    got = np.asarray(project(*(jnp.asarray(x, jnp.float32) for x in (p, r, boot, support))))
    np.testing.assert_allclose(got, want, atol=2e-5)
    np.testing.assert_allclose(got.sum(1), 1.0, atol=1e-5)


def test_c51_target_is_the_lower_valued_projected_distribution():
    from evojax_morph.td3.losses import c51_target, project
    cfg = small_cfg(critic="c51", v_min=-1.0, v_max=2.0, num_atoms=4)
    nets = networks.make_networks(cfg, 4)
    logits = jnp.log(jnp.array([[[0.7, 0.1, 0.1, 0.1], [0.1, 0.1, 0.1, 0.7]],     # critic 1: low, high
                                [[0.1, 0.1, 0.1, 0.7], [0.7, 0.1, 0.1, 0.1]]]))   # critic 2: high, low
    r, boot = jnp.array([0.0, 0.0]), jnp.array([0.9, 0.9])
    got = np.asarray(c51_target(nets, logits, r, boot))
    p = jax.nn.softmax(logits, axis=-1)
    np.testing.assert_allclose(got[0], np.asarray(project(p[0], r, boot, nets.support))[0], atol=1e-6)
    np.testing.assert_allclose(got[1], np.asarray(project(p[1], r, boot, nets.support))[1], atol=1e-6)


@pytest.mark.parametrize("critic", ["mse", "c51"])
def test_critics_regress_to_the_bellman_fixed_point_of_each_row(critic):
    """A fixed batch of self-loops (s' = s, a = the target actor's pi(s), no smoothing), the
    target copied from the online critic every 20 steps: Q1 goes to each row's fixed point,
    r / (1 - bootstrap): r 1 at the config's discount 0.8 -> 5; r 2 terminated -> 2 (no
    bootstrap); r 1 at its own n-step discount 0.5 -> 2 (batch.discount replaces the config's)."""
    from evojax_morph.td3.updates import Updates
    obs_n, act_n, b = 6, 3, 48
    cfg = small_cfg(hidden=(64, 64), batch_size=b, buffer_size=b, num_envs=1, discount=0.8, policy_noise=0.0,
                    critic_lr=3e-3, critic=critic, v_min=-2.0, v_max=12.0, num_atoms=57)
    nets = networks.make_networks(cfg, act_n)
    agent = networks.init_agent(jax.random.PRNGKey(0), nets, obs_n)
    mask = jnp.ones(act_n)
    obs = jax.random.normal(jax.random.PRNGKey(1), (b, obs_n))
    act = nets.actor.apply(agent.target_actor_params, obs, mask)
    kind = np.arange(b) % 3
    batch = replay.Transition(obs=obs, action=act, reward=jnp.where(kind == 1, 2.0, 1.0), next_obs=obs,
                              terminated=jnp.asarray(kind == 1, jnp.float32),
                              discount=jnp.where(kind == 2, 0.5, 0.8))
    up = Updates(nets, cfg)

    def step(a, i):
        a, _ = up.critic(a, batch, jax.random.PRNGKey(0), mask, jnp.array(True))
        return jax.lax.cond(i % 20 == 19, lambda a: a.replace(target_critic_params=a.critic_params),
                            lambda a: a, a), None
    agent = jax.jit(lambda a: jax.lax.scan(step, a, jnp.arange(2000))[0])(agent)
    q = np.asarray(nets.q1(agent.critic_params, obs, act))
    got = [q[kind == k].mean() for k in range(3)]
    np.testing.assert_allclose(got, [5.0, 2.0, 2.0], rtol=0.03)


@pytest.mark.parametrize("critic", ["mse", "c51"])
def test_critics_learn_the_true_value_at_the_ant_s_scale_through_n_step_time_limits(critic):
    """Policy evaluation through the whole learner (3-step windows, replay, updates) where the
    true Q is known: a healthy reward of 2 a step and nothing else (no actuator moves y, so no
    episode terminates), 20-step episodes cut by the time limit, discount 0.99: Q = 2 / (1 - 0.99)
    = 200 everywhere, a scale like the Ant's (walk-ant-v4 stands at ~1 a step). c51 over the
    failed GPU run's support [-250, 750] converges to it as mse does, within 3% (seen: 199.6 and
    200.0). Seen with the time limit taken as a termination: 23.7 (mse) and 22.3 (c51); with
    discount^n also where the time limit cut a window short (m < n): 173 and 164."""
    env = ToyEnv(episode_length=20, healthy_reward=2.0, forward_weight=0.0, ctrl_cost=0.0)
    cfg = TD3Config(hidden=(32, 32), batch_size=128, buffer_size=4096, warmup_steps=64, num_envs=8,
                    updates_per_env_step=0.5, policy_delay=1, tau=0.5, critic_lr=3e-3, actor_lr=1e-9,
                    n_step=3, eval_every=3200, eval_episodes=1, history_length=4, critic=critic,
                    v_min=-250.0, v_max=750.0)
    pt = make_population_train(env, cfg, donate=False)
    s, _ = pt.train(jax.random.split(jax.random.PRNGKey(0), 1), stack_bodies([make_body((1, 0, 1, 0))]), 1)
    agent, data = jax.tree.map(lambda x: x[0], s.agent), jax.tree.map(lambda x: x[0, :1024], s.buffer.data)
    assert np.all(np.asarray(data.terminated) == 0)
    assert np.any(np.asarray(data.discount) > 0.99 ** 3 + 1e-6)  # windows cut short by the time limit
    q = networks.make_networks(cfg, env.action_size).q1(agent.critic_params, data.obs.astype(jnp.float32),
                                                         data.action.astype(jnp.float32))
    assert float(jnp.mean(q)) == pytest.approx(200.0, rel=0.03)


def _learns_the_toy_env(cfg):
    """Train test_td3's clean bodies on its toy env of 50-step episodes: each body's best
    evaluation ends 15 above both its untrained policy and a random one. -> the chunks' metrics."""
    import test_td3 as T

    env, pt = T.toy_train(50, cfg)
    b = stack_bodies(T.CLEAN)
    s, log = pt.train(jax.random.split(jax.random.PRNGKey(42), 3), b, T.NUM_EVALS)
    ev = np.stack([m["eval_return"] for m in log])
    rand = T._random_policy_returns(env, cfg, b, jax.random.PRNGKey(7))
    init = np.asarray(s.history.returns[:, 0])
    print(f"random {rand}, initial {init}, evals {ev.T}")
    assert np.all(ev.max(0) > np.maximum(rand, init) + 15), (ev, rand, init)
    return log


def test_c51_critic_learns_the_toy_env():
    """c51 critics over a support symmetric about 0 ([-100, 100]: an untrained critic's value
    is 0, as a scalar one's), 3-step returns: every body ends above its untrained policy and a
    random one, by the scalar critics' margin. (Seen: 34 / 38 / 73 at the best evaluation, the
    scalar critics 30 / 37 / 43 with 3-step returns; over [-20, 80] every value started at the
    support's middle, 30, and the first body reached only 12: all under FastTD3's init, before
    td3.c51_peak; with its default 1: 34 / 37 / 52.)"""
    import test_td3 as T  # the scalar critics' learning test's bodies, sizes and random baseline
    cfg = T.tiny_cfg(critic="c51", v_min=-100.0, v_max=100.0, num_atoms=101, n_step=3)
    agent = T._init_agent(jax.random.PRNGKey(0), T.OBS, T.ACT, cfg)
    assert agent.critic_params["params"]["ensemble"]["mlp"]["out"]["kernel"].shape == (2, 64, 101)
    assert networks.param_count(T.OBS, T.ACT, cfg) == sum(
        x.size for x in jax.tree.leaves((agent.actor_params, agent.critic_params)))
    log = _learns_the_toy_env(cfg)
    assert np.all(np.isfinite(np.stack([m["critic_loss"] for m in log[1:]])))


def _learned_action_penalty(**kw) -> float:
    """Both critics alone (no actor step) for 1000 updates of batch 256 on a fixed replay: obs
    N(0, 1), uniform actions, reward 1 - 0.5 |a|^2 (the Ant's ctrl cost over 4 actuators),
    independent next obs, bootstrap 0.97, targets Polyak 0.1. -> mean Q1(s, 0) - Q1(s, a random
    corner) over the obs: 2 is the truth (the corner's ctrl cost), later rewards not depending on a."""
    from evojax_morph.td3.updates import Updates
    obs_n, act_n, n, b = 8, 4, 4096, 256
    cfg = TD3Config(hidden=(64, 64), batch_size=b, buffer_size=b, policy_noise=0.0, tau=0.1, **kw)
    nets = networks.make_networks(cfg, act_n)
    up, mask = Updates(nets, cfg), jnp.ones(act_n)
    k = jax.random.split(jax.random.PRNGKey(1), 4)
    obs, nxt = jax.random.normal(k[0], (n, obs_n)), jax.random.normal(k[1], (n, obs_n))
    act = jax.random.uniform(k[2], (n, act_n), minval=-1, maxval=1)
    rew = 1.0 - 0.5 * jnp.sum(act ** 2, -1)

    def step(a, i):
        j = jax.random.randint(jax.random.PRNGKey(i), (b,), 0, n)
        batch = replay.Transition(obs=obs[j], action=act[j], reward=rew[j], next_obs=nxt[j],
                                  terminated=jnp.zeros(b), discount=jnp.full((b,), 0.97))
        a, _ = up.critic(a, batch, jax.random.PRNGKey(0), mask, jnp.array(True))
        return a.replace(target_critic_params=networks.polyak(a.target_critic_params, a.critic_params, cfg.tau)), None
    agent = networks.init_agent(jax.random.PRNGKey(0), nets, obs_n)
    agent = jax.jit(lambda a: jax.lax.scan(step, a, jnp.arange(1000))[0])(agent)
    corner = jnp.sign(jax.random.normal(k[3], act.shape))
    q = lambda a: nets.q1(agent.critic_params, obs, a)  # noqa: E731
    return float(jnp.mean(q(jnp.zeros_like(act)) - q(corner)))


def test_c51_critic_learns_an_action_s_reward_as_the_scalar_one_does():
    """The c51 collapse of the parallel recipe on the Ant (2026-12-25): under FastTD3's init
    (PyTorch's default, td3.c51_peak null) each untrained distribution is near uniform over
    [-750, 750] and the bootstrapped targets stay that wide, so the value learns the ctrl cost's
    action slope hardly at all (seen: -0.15 / -0.05 / 0.15 of 2, this seed and two more; scalar critics
    0.96 / 0.82 / 1.14) while the actor follows the init's random slope into saturated actions.
    The default (c51_peak 1, a narrow start about 0) learns it as the scalar critic does (seen:
    1.09 / 0.97 / 1.09)."""
    mse = _learned_action_penalty(critic="mse")
    c51 = _learned_action_penalty(critic="c51", v_min=-750.0, v_max=750.0)
    print(f"learned penalty of a corner (truth 2): mse {mse:.2f}, c51 {c51:.2f}")
    assert mse > 0.5 and c51 > 0.5 and c51 > 0.5 * mse, (mse, c51)


def test_c51_peak_starts_every_critic_narrow_about_0_and_flat():
    """td3.c51_peak 1: zero output weights, logits -|z| / dz: the value is ~0 on any support
    (its middle 250 here), the same for every input, and the mass sits within a few atoms of 0;
    null gives PyTorch's init back (a value that varies with the input)."""
    obs = jax.random.normal(jax.random.PRNGKey(1), (16, 5))
    act = jax.random.uniform(jax.random.PRNGKey(2), (16, 3), minval=-1, maxval=1)
    for peak in (1.0, None):
        cfg = small_cfg(critic="c51", v_min=-250.0, v_max=750.0, num_atoms=101, c51_peak=peak)
        nets = networks.make_networks(cfg, 3)
        agent = networks.init_agent(jax.random.PRNGKey(0), nets, 5)
        v = np.asarray(nets.values(agent.critic_params, obs, act))
        p = np.asarray(jax.nn.softmax(nets.critic.apply(agent.critic_params, obs, act), axis=-1))
        if peak is None:
            assert np.std(v) > 0.1, v
            continue
        np.testing.assert_allclose(v, 0.0, atol=1e-3)
        assert p[..., 22:29].sum(-1).min() > 0.95  # atoms -30 .. 30 (atom 25 is 0)


def test_c51_support_follows_the_return_scale_and_is_checked():
    """Unset, the support is ±reward_bound / (1 - discount): the parallel recipe's covers an
    Ant's values (~500 at ~5 a step, walk-ant-v4) symmetric about 0; either end can be set alone."""
    from evojax_morph.errors import ConfigError
    cfg = TD3Config.parallel(critic="c51")
    lo, hi = cfg.support_range
    assert lo == -hi and -100 > lo and hi > 700 and hi == pytest.approx(cfg.reward_bound / (1 - cfg.discount))
    support = np.asarray(networks.make_networks(cfg, 8).support)
    assert support.shape == (cfg.num_atoms,) and support[0] == pytest.approx(lo) and support[-1] == pytest.approx(hi)
    assert TD3Config(critic="c51", discount=0.9, reward_bound=2.0, v_min=-5.0).support_range == pytest.approx((-5, 20))
    with pytest.raises(ConfigError, match="td3.v_max"):
        TD3Config(critic="c51", v_min=5.0, v_max=1.0)
    with pytest.raises(ConfigError, match="td3.v_max"):
        TD3Config(critic="c51", discount=1.0)
    assert TD3Config(discount=1.0).critic == "mse"  # a scalar critic needs no support
    from common import parse_sets  # parity.py --set td3.critic=c51 (a bare string)
    assert parse_sets(None, ["td3.critic=c51", "td3.v_max=800"]) == {"td3.critic": "c51", "td3.v_max": 800}


def test_a_c51_agent_with_its_statistics_survives_saving_and_carrying(tmp_path):
    """A c51 agent with td3.obs_norm: parity.py's saved state resumes to the same next chunk,
    and a survivor's row written to and read from its .npz (``store/carried.py``) merges back
    with its atoms' critic and its observation statistics whole."""
    from evojax_morph.store import carried
    from evojax_morph.td3 import rows
    env = ToyEnv(episode_length=20)
    cfg = small_cfg(critic="c51", num_atoms=21, obs_norm=True, n_step=3)
    pt = make_population_train(env, cfg, donate=False)
    bodies = stack_bodies(BODIES)
    s = pt.init(jax.random.split(jax.random.PRNGKey(0), 2), bodies)
    for _ in range(2):
        s, _ = pt.step(s, bodies)
    fresh = pt.init(jax.random.split(jax.random.PRNGKey(5), 2), bodies)
    assert s.agent.critic_params["params"]["ensemble"]["mlp"]["out"]["kernel"].shape[-1] == 21
    assert int(s.agent.obs_stats.count.lo[0]) == int(s.env_steps) > 0
    path = str(tmp_path / "state.npz")
    paused.save(path, s, {})
    back, _ = paused.load(path, fresh)
    a, b = jax.tree.leaves(s), jax.tree.leaves(back)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    (s1, m1), (s2, m2) = pt.step(s, bodies), pt.step(back, bodies)
    for x, y in zip(jax.tree.leaves((s1.agent, m1)), jax.tree.leaves((s2.agent, m2))):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    rows_path = str(tmp_path / "survivors.npz")
    taken = rows.take(s, [1])
    carried.write_rows(rows_path, taken)
    merged = rows.merge(fresh, carried.read_rows(rows_path, jax.tree.structure(taken[1])))
    for k, want in ((0, fresh.agent), (1, s.agent)):  # row 1 the carried agent's, row 0 untouched
        for x, y in zip(jax.tree.leaves(jax.tree.map(lambda x: x[k], want)),
                        jax.tree.leaves(jax.tree.map(lambda x: x[k], merged.agent))):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


# ---- FastTD3's actor and optimiser options (td3.actor_q, weight_decay, actor_out_scale) ----

FASTTD3 = dict(actor_q="min", weight_decay=0.1, actor_out_scale=0.01)


def test_fasttd3_options_survive_a_saved_and_resumed_state(tmp_path):
    """AdamW's optimiser state (a chain of its own, not Adam's) goes through parity.py's saved
    state whole and resumes to the same next chunk. The learning test's config and bodies, so
    the two tests share their compiled programs."""
    import test_td3 as T
    _, pt = T.toy_train(50, T.tiny_cfg(n_step=3, **FASTTD3))
    bodies = stack_bodies(T.CLEAN)
    s = pt.init(jax.random.split(jax.random.PRNGKey(0), 3), bodies)
    for _ in range(2):  # the first chunk is the warm-up's, the second updates
        s, _ = pt.step(s, bodies)
    assert float(jnp.abs(s.agent.actor_params["params"]["mlp"]["out"]["bias"]).max()) > 0  # trained
    path = str(tmp_path / "state.npz")
    paused.save(path, s, {})
    back, _ = paused.load(path, pt.init(jax.random.split(jax.random.PRNGKey(5), 3), bodies))
    (s1, m1), (s2, m2) = pt.step(s, bodies), pt.step(back, bodies)
    for x, y in zip(jax.tree.leaves((s1.agent, m1)), jax.tree.leaves((s2.agent, m2))):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_fasttd3_options_learn_the_toy_env():
    """All three on (FastTD3's actor on min(Q1, Q2), AdamW 0.1, actor init 0.01) with 3-step
    returns: every body ends above its untrained policy and a random one."""
    import test_td3 as T  # the scalar critics' learning test's bodies, sizes and random baseline
    _learns_the_toy_env(T.tiny_cfg(n_step=3, **FASTTD3))
