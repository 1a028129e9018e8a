"""Tests of evojax_morph.td3 on CPU with tiny networks and the toy env (tests/toy_env.py)."""

from __future__ import annotations

import functools
import re

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from evojax_morph.td3.fitness import MODES, FitnessRule, no_better_than_t0, of_curves, select, t0_returns
from evojax_morph.td3.config import TD3Config
from evojax_morph.td3.replay import bytes_per_transition, check_memory
from evojax_morph.td3.learner import fitness
from evojax_morph.td3.population import make_population_train
from evojax_morph.td3.losses import td_target, target_action
from evojax_morph.td3 import losses
from evojax_morph.td3 import networks
from evojax_morph.td3.updates import Updates
from evojax_morph.td3 import replay
from evojax_morph.td3 import learner
from evojax_morph.td3 import state
from toy_env import ToyEnv, make_body, stack_bodies

OBS, ACT = 9, 4
MASK = jnp.array([1.0, 1.0, 1.0, 0.0])


def tiny_cfg(**kw) -> TD3Config:
    base = dict(hidden=(64, 64), batch_size=64, buffer_size=4096, warmup_steps=400,
                num_envs=4, eval_every=400, eval_episodes=4,
                actor_lr=1e-3, critic_lr=1e-3, history_length=16)
    base.update(kw)
    return TD3Config(**base)


@functools.lru_cache(maxsize=None)
def toy_train(episode_length: int, cfg: TD3Config):
    """(ToyEnv(episode_length), its PopulationTrain, donate off): one per config, so the tests
    (and test_td3_parallel's) of one config and population share its compiled programs."""
    env = ToyEnv(episode_length=episode_length)
    return env, make_population_train(env, cfg, donate=False)


def tree_equal(a, b) -> bool:
    return all(bool(jnp.array_equal(x, y)) for x, y in
               zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def tree_close(a, b, atol=1e-5) -> bool:
    return all(np.allclose(np.asarray(x, np.float32), np.asarray(y, np.float32), atol=atol)
               for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


@functools.lru_cache(maxsize=None)
def _agent_init(cfg, obs, act):
    nets = networks.make_networks(cfg, act)
    return jax.jit(lambda key: networks.init_agent(key, nets, obs))


def _init_agent(key, obs, act, cfg):
    return _agent_init(cfg, obs, act)(key)


def random_batch(key, n=32, obs=OBS, act=ACT, mask=MASK):
    k = jax.random.split(key, 5)
    return replay.Transition(
        obs=jax.random.normal(k[0], (n, obs)),
        action=jax.random.uniform(k[1], (n, act), minval=-1, maxval=1) * mask,
        reward=jax.random.normal(k[2], (n,)),
        next_obs=jax.random.normal(k[3], (n, obs)),
        terminated=(jax.random.uniform(k[4], (n,)) < 0.3).astype(jnp.float32))


# ---- config ---------------------------------------------------------------------------

def test_config_defaults_are_faithful():
    c = TD3Config()
    assert (c.warmup_steps, c.expl_noise, c.batch_size, c.discount, c.tau) == \
        (25_000, 0.1, 256, 0.99, 0.005)
    assert (c.policy_noise, c.noise_clip, c.policy_delay, c.hidden) == (0.2, 0.5, 2, (256, 256))
    assert (c.actor_lr, c.critic_lr, c.buffer_size, c.updates_per_vector_step) == \
        (3e-4, 3e-4, 1_000_000, 1)
    assert (c.eval_every, c.eval_episodes) == (5_000, 10)
    assert not hasattr(c, "fitness")  # a selection rule: run.fitness
    assert not hasattr(c, "episode_length")  # an evaluation lasts the env's episode
    f = TD3Config.fast()
    assert f.num_envs >= 16 and f.batch_size >= 4096 and f.updates_per_env_step < 1
    assert f.updates_per_vector_step >= 1
    assert TD3Config.fast(num_envs=64).num_envs == 64


@pytest.mark.parametrize("kw, msg", [
    (dict(batch_size=0), "td3.batch_size: must be >= 1, got 0"),
    (dict(policy_delay=0), "td3.policy_delay:"),
    (dict(warmup_steps=-1), "td3.warmup_steps:"),
    (dict(discount=1.5), "td3.discount:"),
    (dict(tau=0.0), "td3.tau:"),
    (dict(actor_lr=-1.0), "td3.actor_lr:"),
    (dict(hidden=()), "td3.hidden:"),
    (dict(storage_dtype="float16"), "td3.storage_dtype:"),
    (dict(num_envs=4, updates_per_env_step=0.1), "td3.updates_per_env_step:"),
    (dict(buffer_size=2, num_envs=4), "td3.buffer_size:"),
    (dict(expl_noise=float("nan")), "td3.expl_noise:"),
    (dict(batch_size=True), "td3.batch_size: must be an integer, got True"),
    (dict(actor_q="max"), "td3.actor_q: must be 'q1', 'min' or 'mean', got 'max'"),
    (dict(weight_decay=-0.1), "td3.weight_decay: must be >= 0"),
    (dict(actor_out_scale=0.0), "td3.actor_out_scale: must be > 0"),
])
def test_config_validation(kw, msg):
    with pytest.raises(ValueError, match=re.escape(msg)):
        TD3Config(**kw)


# ---- losses ---------------------------------------------------------------------------

def test_td_target_matches_hand_computed():
    r = np.array([1.0, -0.5, 2.0, 0.0], np.float32)
    term = np.array([0.0, 1.0, 0.0, 1.0], np.float32)
    q1 = np.array([10.0, 3.0, -1.0, 7.0], np.float32)
    q2 = np.array([8.0, 4.0, -2.0, 9.0], np.float32)
    # by hand: 1 + .99*8 = 8.92; -0.5 (terminal); 2 + .99*(-2) = 0.02; 0 (terminal)
    expect = np.array([8.92, -0.5, 0.02, 0.0], np.float32)
    got = td_target(r, term, q1, q2, 0.99)
    np.testing.assert_allclose(np.asarray(got), expect, rtol=1e-6, atol=1e-6)


def test_critic_loss_matches_numpy_recomputation():
    cfg = tiny_cfg(policy_noise=0.0)
    nets = networks.make_networks(cfg, ACT)
    agent = _init_agent(jax.random.PRNGKey(0), OBS, ACT, cfg)
    # targets differ from online nets, so the test sees which params are used where
    tgt = _init_agent(jax.random.PRNGKey(1), OBS, ACT, cfg)
    b = random_batch(jax.random.PRNGKey(2))
    critic_loss, _ = losses.make_losses(nets, cfg)
    loss_fn = jax.jit(lambda *a: critic_loss(*a)[0])
    loss = loss_fn(agent.critic_params, tgt.actor_params, tgt.critic_params, b,
                   jax.random.PRNGKey(3), MASK)
    actor, critic = jax.jit(nets.actor.apply), jax.jit(nets.critic.apply)
    a2 = np.asarray(actor(tgt.actor_params, b.next_obs, MASK))
    q_next = np.asarray(critic(tgt.critic_params, b.next_obs, a2))
    y = np.asarray(b.reward) + 0.99 * (1 - np.asarray(b.terminated)) * q_next.min(0)
    q = np.asarray(critic(agent.critic_params, b.obs, b.action))
    expect = ((q[0] - y) ** 2).mean() + ((q[1] - y) ** 2).mean()
    np.testing.assert_allclose(float(loss), expect, rtol=1e-5)
    # twin critics are two different networks
    assert not np.allclose(q[0], q[1])


def test_target_policy_noise_is_clipped_and_masked():
    pi = jnp.zeros((4000, ACT))
    a = np.asarray(target_action(pi, jax.random.PRNGKey(0), MASK, 1.0, 0.5))
    assert np.all(np.abs(a[:, :3]) <= 0.5) and np.all(a[:, 3] == 0.0)
    assert np.mean(np.abs(a[:, :3]) == 0.5) > 0.5  # std 1 noise: most samples are clipped
    a = np.asarray(target_action(pi + 0.9 * MASK, jax.random.PRNGKey(1), MASK, 0.2, 0.5))
    assert a.max() == 1.0 and a[:, :3].min() >= 0.4 - 1e-6 and np.all(a[:, 3] == 0.0)


def test_truncation_bootstraps_termination_does_not():
    class Next:  # the env's step output, as the protocol defines it
        reward = jnp.array([1.0, 1.0, 1.0])
        done = jnp.array([1.0, 1.0, 0.0])
        info = {"truncation": jnp.array([1.0, 0.0, 0.0]),
                "final_obs": jnp.arange(3.0)[:, None] * jnp.ones((3, OBS))}
    tr = learner.make_transition(jnp.zeros((3, OBS)), jnp.zeros((3, ACT)), Next)
    np.testing.assert_array_equal(np.asarray(tr.terminated), [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(np.asarray(tr.next_obs), np.asarray(Next.info["final_obs"]))
    y = td_target(tr.reward, tr.terminated, jnp.full(3, 5.0), jnp.full(3, 6.0), 0.9)
    np.testing.assert_allclose(np.asarray(y), [1 + 0.9 * 5, 1.0, 1 + 0.9 * 5])


def test_toy_env_truncation_and_termination_flags():
    env = ToyEnv(episode_length=10, y_limit=0.2)
    body = make_body()
    st = env.reset(body, jax.random.split(jax.random.PRNGKey(0), 2))
    step = jax.jit(lambda s, a: env.step(body, s, a))
    # env 0 idles until the time limit; env 1 pushes sideways and leaves |y| <= 0.2
    a = jnp.array([[0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    flags = []
    for _ in range(10):
        prev = st
        st = step(st, a)
        tr = learner.make_transition(prev.obs, a, st)
        flags.append((np.asarray(st.done), np.asarray(tr.terminated), tr, st))
    done, term, tr, last = flags[-1]
    assert done[0] == 1.0 and term[0] == 0.0  # truncated at the limit: bootstraps
    assert not np.allclose(np.asarray(tr.next_obs[0]), np.asarray(last.obs[0]))  # auto-reset
    ended = [f for f in flags if f[0][1] == 1.0]
    assert ended and ended[0][1][1] == 1.0  # terminated (fell off): no bootstrap
    assert np.all(np.asarray(last.obs[:, -2:]) == 0.0)  # padded obs constant 0


# ---- masking --------------------------------------------------------------------------

def test_actor_masks_padded_actions_and_their_gradients():
    cfg = tiny_cfg()
    nets = networks.make_networks(cfg, ACT)
    agent = _init_agent(jax.random.PRNGKey(0), OBS, ACT, cfg)
    obs = 10 * jax.random.normal(jax.random.PRNGKey(1), (64, OBS))
    a = np.asarray(nets.actor.apply(agent.actor_params, obs, MASK))
    assert np.all(a[:, 3] == 0.0) and np.all(a[:, :3] != 0.0)
    _, actor_loss = losses.make_losses(nets, cfg)
    g = jax.grad(lambda p: actor_loss(p, agent.critic_params, obs, MASK)[0])(
        agent.actor_params)
    out = g["params"]["mlp"]["out"]
    assert np.all(np.asarray(out["kernel"])[:, 3] == 0.0) and float(out["bias"][3]) == 0.0
    assert np.any(np.asarray(out["kernel"])[:, :3] != 0.0)
    # exploration: warm-up random actions and policy noise are masked
    for steps in (0, 10_000):
        act = np.asarray(learner.Learner(ToyEnv(), cfg).explore(agent.actor_params, obs, MASK,
                                                          jax.random.PRNGKey(2), steps))
        assert np.all(act[:, 3] == 0.0) and np.all(np.abs(act) <= 1.0)
        assert np.all(act[:, :3] != 0.0)


# ---- FastTD3's actor and optimiser options (td3.actor_q, weight_decay, actor_out_scale) --------

def _actor_step(cfg, agent, obs):
    """One delayed actor step of the learner's own code -> the new agent."""
    agent = agent.replace(actor_opt_state=networks.make_networks(cfg, ACT).actor_opt.init(agent.actor_params))
    new, m = jax.jit(lambda a: Updates(networks.make_networks(cfg, ACT), cfg).actor(a, obs, MASK, jnp.array(True)))(agent)
    assert float(m["actor_updates"]) == 1.0
    return new


def test_default_actor_step_is_adam_on_q1():
    """Off by default: the actor's step is Fujimoto's, a plain Adam step on -mean(Q1), rebuilt here
    from optax.adam and Q1 alone; the options set to their defaults give the same bits."""
    cfg = tiny_cfg()
    nets = networks.make_networks(cfg, ACT)
    agent = _init_agent(jax.random.PRNGKey(0), OBS, ACT, cfg)
    obs = jax.random.normal(jax.random.PRNGKey(1), (32, OBS))
    g = jax.grad(lambda p: -nets.q1(agent.critic_params, obs, nets.actor.apply(p, obs, MASK)).mean())(
        agent.actor_params)
    opt = optax.adam(cfg.actor_lr)
    upd, _ = opt.update(g, opt.init(agent.actor_params), agent.actor_params)
    new = _actor_step(cfg, agent, obs)
    assert tree_close(new.actor_params, optax.apply_updates(agent.actor_params, upd), atol=1e-7)
    assert jax.tree.structure(new.actor_opt_state) == jax.tree.structure(opt.init(agent.actor_params))
    explicit = cfg.replace(actor_q="q1", weight_decay=0.0, actor_out_scale=None)
    assert tree_equal(_actor_step(explicit, agent, obs), new)
    assert tree_equal(_init_agent(jax.random.PRNGKey(0), OBS, ACT, explicit), agent)


def _q2_below_q1(agent, by=100.0):
    """The critics with Q2's output bias lowered by ``by``: Q2 < Q1 at every (s, a) here."""
    def lower(path, x):
        names = [getattr(k, "key", None) for k in path]
        return x.at[1].add(-by) if names[-2:] == ["out", "bias"] else x
    return jax.tree_util.tree_map_with_path(lower, agent.critic_params)


def test_actor_q_min_ascends_the_lower_critic():
    """actor_q min: where Q2 < Q1 the actor's gradient is Q2's (not Q1's); mean: the average."""
    cfg = tiny_cfg()
    nets = networks.make_networks(cfg, ACT)
    agent = _init_agent(jax.random.PRNGKey(0), OBS, ACT, cfg)
    critic = _q2_below_q1(agent)
    obs = jax.random.normal(jax.random.PRNGKey(1), (32, OBS))
    q = nets.critic.apply(critic, obs, nets.actor.apply(agent.actor_params, obs, MASK))
    assert bool(jnp.all(q[1] < q[0]))

    def grad(actor_q, loss=None):
        _, actor_loss = losses.make_losses(nets, cfg.replace(actor_q=actor_q))
        f = loss or (lambda p: actor_loss(p, critic, obs, MASK)[0])
        return jax.grad(f)(agent.actor_params)

    def of_critic(i):
        return lambda p: -nets.critic.apply(critic, obs, nets.actor.apply(p, obs, MASK))[i].mean()
    g1, g2 = grad("q1", of_critic(0)), grad("q1", of_critic(1))
    assert tree_close(grad("q1"), g1, atol=1e-6)
    assert tree_close(grad("min"), g2, atol=1e-6) and not tree_close(grad("min"), g1, atol=1e-3)
    assert tree_close(grad("mean"), jax.tree.map(lambda a, b: (a + b) / 2, g1, g2), atol=1e-6)
    # c51: of the two critics' expected values
    # FastTD3's init: random twins (td3.c51_peak, the default, starts them equal)
    c51 = cfg.replace(critic="c51", num_atoms=11, actor_q="min", c51_peak=None)
    nets = networks.make_networks(c51, ACT)
    agent = _init_agent(jax.random.PRNGKey(0), OBS, ACT, c51)
    v = nets.value(nets.critic.apply(agent.critic_params, obs, nets.actor.apply(agent.actor_params, obs, MASK)))
    assert not bool(jnp.all(v[0] <= v[1]))  # Q1 is not the lower everywhere: min is not q1 here
    loss, _ = losses.make_losses(nets, c51)[1](agent.actor_params, agent.critic_params, obs, MASK)
    np.testing.assert_allclose(float(loss), -float(jnp.minimum(v[0], v[1]).mean()), rtol=1e-6)
    assert float(loss) > -float(v[0].mean())  # not Q1's loss


def test_weight_decay_shrinks_every_parameter():
    """weight_decay w (AdamW, decoupled): the same step as w = 0 less lr * w * params, for the actor
    and the critics; under a zero gradient the params shrink by exactly that."""
    cfg, obs = tiny_cfg(), jax.random.normal(jax.random.PRNGKey(1), (32, OBS))
    agent = _init_agent(jax.random.PRNGKey(0), OBS, ACT, cfg)
    plain, decayed = _actor_step(cfg, agent, obs), _actor_step(cfg.replace(weight_decay=0.1), agent, obs)
    expect = jax.tree.map(lambda p, o: p - cfg.actor_lr * 0.1 * o, plain.actor_params, agent.actor_params)
    assert tree_close(decayed.actor_params, expect, atol=1e-6)
    assert not tree_close(decayed.actor_params, plain.actor_params, atol=1e-6)
    opt = networks.make_networks(cfg.replace(weight_decay=0.1), ACT).critic_opt
    p = agent.critic_params
    upd, _ = opt.update(jax.tree.map(jnp.zeros_like, p), opt.init(p), p)
    shrunk = optax.apply_updates(p, upd)
    assert tree_close(shrunk, jax.tree.map(lambda x: x * (1 - cfg.critic_lr * 0.1), p), atol=1e-7)
    assert all(bool(jnp.all(jnp.abs(a) <= jnp.abs(b))) for a, b in zip(jax.tree.leaves(shrunk), jax.tree.leaves(p)))
    assert not tree_equal(shrunk, p)


def test_actor_out_scale_makes_the_first_actions_small():
    """actor_out_scale 0.01 (FastTD3's): the last layer is N(0, 0.01^2) with zero biases, so the
    untrained actor's actions are near 0, where the default init's are not; other layers are as ever."""
    cfg = tiny_cfg()
    small_cfg = cfg.replace(actor_out_scale=0.01)
    obs = jax.random.normal(jax.random.PRNGKey(1), (256, OBS))
    nets = networks.make_networks(cfg, ACT)
    agent, small = (_init_agent(jax.random.PRNGKey(0), OBS, ACT, c) for c in (cfg, small_cfg))
    out = small.actor_params["params"]["mlp"]["out"]
    assert np.all(np.asarray(out["bias"]) == 0.0)
    assert 0.007 < float(jnp.std(out["kernel"])) < 0.013
    a0 = np.abs(np.asarray(nets.actor.apply(agent.actor_params, obs, MASK)))[:, :3]
    a1 = np.abs(np.asarray(networks.make_networks(small_cfg, ACT).actor.apply(small.actor_params, obs, MASK)))[:, :3]
    print(f"mean |a| default {a0.mean():.4f}, actor_out_scale 0.01 {a1.mean():.4f}; max {a1.max():.4f}")
    assert a1.max() < 0.1 and a0.mean() > 5 * a1.mean()
    assert tree_equal(small.actor_params["params"]["mlp"]["hidden_0"], agent.actor_params["params"]["mlp"]["hidden_0"])
    assert tree_equal(small.critic_params, agent.critic_params)


# ---- replay ---------------------------------------------------------------------------

def _rows(values, act=2, obs=3):
    v = jnp.asarray(values, jnp.float32)
    return replay.Transition(obs=v[:, None] * jnp.ones((1, obs)),
                             action=v[:, None] * jnp.ones((1, act)), reward=v,
                             next_obs=-v[:, None] * jnp.ones((1, obs)),
                             terminated=jnp.zeros_like(v))


def test_replay_ring_wraparound_and_drop():
    buf = replay.init_buffer(5, 3, 2)
    buf = replay.add(buf, _rows([1, 2]))
    buf = replay.add(buf, _rows([3, jnp.nan, 4]), jnp.array([True, False, True]))
    assert (int(buf.ptr), int(buf.count)) == (4, 4)
    np.testing.assert_array_equal(np.asarray(buf.data.reward), [1, 2, 3, 4, 0])
    buf = replay.add(buf, _rows([5, 6, 7]))  # wraps: slots 4, 0, 1
    assert (int(buf.ptr), int(buf.count)) == (2, 5)
    np.testing.assert_array_equal(np.asarray(buf.data.reward), [6, 7, 3, 4, 5])
    buf = replay.add(buf, _rows([jnp.nan, 8]), jnp.array([False, True]))  # invalid never lands
    np.testing.assert_array_equal(np.asarray(buf.data.reward), [6, 7, 8, 4, 5])
    np.testing.assert_array_equal(np.asarray(buf.data.next_obs[:, 0]), [-6, -7, -8, -4, -5])
    assert np.all(np.isfinite(np.asarray(buf.data.obs)))
    s = replay.sample(buf, jax.random.PRNGKey(0), 256)
    assert s.obs.dtype == jnp.float32 and set(np.asarray(s.reward).tolist()) == {4, 5, 6, 7, 8}


def test_replay_bfloat16_storage_and_partial_fill_sampling():
    buf = replay.init_buffer(100, 3, 2, "bfloat16")
    assert buf.data.obs.dtype == jnp.bfloat16 and buf.data.reward.dtype == jnp.float32
    buf = replay.add(buf, _rows([1.5, 2.5, 3.5]))
    s = replay.sample(buf, jax.random.PRNGKey(0), 500)
    assert s.obs.dtype == jnp.float32
    assert set(np.asarray(s.reward).tolist()) == {1.5, 2.5, 3.5}  # only filled rows
    cfg32, cfg16 = TD3Config(), TD3Config(storage_dtype="bfloat16")
    assert bytes_per_transition(100, 20, cfg32) == 220 * 4 + 5
    assert bytes_per_transition(100, 20, cfg16) == 220 * 2 + 5


def test_memory_check_refuses_before_allocation():
    cfg = TD3Config()
    with pytest.raises(ValueError) as e:
        check_memory(256, 300, 20, cfg, device_bytes=80e9, device="cuda:0")
    msg = str(e.value)
    assert re.search(r"^256 bodies × 1,000,000 transitions × 2,485 B = 636 GB .*"
                     r"> 72 GB usable \(90% of 80 GB on cuda:0\); at most 28 bodies fit; "
                     r"lower td3.buffer_size to ≤ [\d,]+ or use storage bfloat16$", msg), msg
    max_buf = int(re.search(r"≤ ([\d,]+)", msg).group(1).replace(",", ""))
    check_memory(256, 300, 20, cfg.replace(buffer_size=max_buf), device_bytes=80e9)
    check_memory(28, 300, 20, cfg, device_bytes=80e9)
    with pytest.raises(ValueError, match="at most 28 bodies"):
        check_memory(29, 300, 20, cfg, device_bytes=80e9)
    with pytest.raises(ValueError) as e:
        check_memory(256, 300, 20, cfg.replace(storage_dtype="bfloat16"), device_bytes=80e9)
    assert "bfloat16" not in str(e.value)
    # the population trainer checks before compiling or allocating anything
    pt = make_population_train(ToyEnv(), tiny_cfg(buffer_size=10**6), device_bytes=10**6)
    with pytest.raises(ValueError, match="bodies fit"):
        pt.init(jax.random.split(jax.random.PRNGKey(0), 3), None)


# ---- fitness ----------------------------------------------------------------------------

def test_fitness_rules_and_history_ring():
    """run.fitness over an evaluation ring (the device's) and over chronological curves (the
    host's): the same numbers, the step of the evaluation that gave each, ties to the earliest."""
    rule = lambda mode, last=5: FitnessRule(mode, last, warmup_steps=100)  # noqa: E731
    h = state.init_history(3)
    for mode in MODES:
        assert float(fitness(h, rule(mode, 2))) == -np.inf
    for r, step in ((5.0, 0), (1.0, 100), (3.0, 200)):  # t = 0 best; 100 is the warm-up's end
        h = state.record_eval(h, r, step)
    assert float(fitness(h)) == 5.0 == float(fitness(h, rule("max")))  # the default: the seed's rule
    assert float(fitness(h, rule("max-trained"))) == 3.0  # only after more than 100 env steps
    assert float(fitness(h, rule("mean-last", 1))) == 3.0  # td3.fitness "last" was this
    assert float(fitness(h, rule("mean-last", 2))) == 2.0
    assert float(fitness(h, rule("mean-last", 5))) == 3.0  # fewer than 5: all of them
    steps = {m: int(select(jnp, h.returns, h.steps, h.count, rule(m, 2), h.best)[1]) for m in MODES}
    assert steps == {"max": 0, "max-trained": 200, "mean-last": 100}
    h = state.record_eval(state.record_eval(h, 2.0, 300), 0.0, 400)  # ring (3) now holds 3, 2, 0
    assert float(fitness(h, rule("max"))) == 5.0  # the running max is exact
    assert int(select(jnp, h.returns, h.steps, h.count, rule("max"), h.best)[1]) == -1  # its step is gone
    assert float(fitness(h, rule("max-trained"))) == 3.0
    assert float(fitness(h, rule("mean-last", 3))) == pytest.approx(5 / 3)
    h = state.record_eval(h, jnp.nan, 500)
    assert float(fitness(h, rule("mean-last", 1))) == -np.inf
    assert float(fitness(h, rule("max"))) == 5.0
    # the host's curves (NaN: no evaluation) give what the ring gave, for every row at once
    curves = np.array([[5.0, 1.0, 3.0, np.nan], [-2.0, -2.0, -7.0, -2.0], [-np.inf, -np.inf, np.nan, np.nan]])
    at = np.array([[0, 100, 200, np.nan], [0, 100, 200, 300], [0, 100, np.nan, np.nan]])
    f, step = of_curves(curves, at, rule("max"))
    np.testing.assert_array_equal(f, [5.0, -2.0, -np.inf])
    np.testing.assert_array_equal(step, [0, 0, np.nan])  # a tie goes to t = 0: training never beat it
    f, step = of_curves(curves, at, rule("max-trained"))
    np.testing.assert_array_equal(f, [3.0, -2.0, -np.inf])
    np.testing.assert_array_equal(step, [200, 300, np.nan])
    f, step = of_curves(curves, at, rule("mean-last", 2))
    np.testing.assert_allclose(f, [2.0, -4.5, -np.inf])
    np.testing.assert_array_equal(step, [100, 200, np.nan])
    np.testing.assert_array_equal(t0_returns(curves, at), [5.0, -2.0, -np.inf])
    np.testing.assert_array_equal(no_better_than_t0(of_curves(curves, at, rule("max"))[0], t0_returns(curves, at)),
                                  [True, True, False])
    with pytest.raises(ValueError, match="mode must be one of max, max-trained, mean-last"):
        FitnessRule("last")


# ---- delayed updates ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def filled():
    cfg = tiny_cfg()
    agent = _init_agent(jax.random.PRNGKey(0), OBS, ACT, cfg)
    buf = replay.add(replay.init_buffer(256, OBS, ACT),
                     random_batch(jax.random.PRNGKey(1), 256))
    return cfg, agent, buf


def test_delayed_actor_and_target_updates(filled):
    cfg, agent, buf = filled
    updates = Updates(networks.make_networks(cfg, ACT), cfg)
    upd = jax.jit(lambda a, k, i: updates.update(a, buf, k, MASK, i))
    changed = []
    for i in range(6):
        new, m = upd(agent, jax.random.PRNGKey(10 + i), jnp.int32(i))
        changed.append(tuple(not tree_equal(getattr(new, f), getattr(agent, f)) for f in
                             ("critic_params", "actor_params", "target_actor_params",
                              "target_critic_params", "actor_opt_state")))
        assert float(m["critic_updates"]) == 1.0
        assert float(m["actor_updates"]) == float(i % 2 == 1)
        agent = new
    for i, c in enumerate(changed):
        actor_step = (i + 1) % cfg.policy_delay == 0
        assert c == (True, actor_step, actor_step, actor_step, actor_step), (i, c)


@functools.lru_cache(maxsize=None)
def _update_many_fn(cfg):
    updates = Updates(networks.make_networks(cfg, ACT), cfg)
    return jax.jit(lambda a, buf, start: updates.many(a, buf, jax.random.PRNGKey(0), MASK, start))


@pytest.mark.parametrize("num_envs, start, n_actor", [(4, 0, 2), (3, 0, 1), (3, 1, 2)])
def test_update_many_counts_delayed_steps(filled, num_envs, start, n_actor):
    """U = 4 (static block path) and U = 3 (cond path, phase depends on the counter)."""
    cfg, agent, buf = filled
    _, m = _update_many_fn(cfg.replace(num_envs=num_envs))(agent, buf, jnp.int32(start))
    assert float(m["critic_updates"]) == num_envs and float(m["actor_updates"]) == n_actor


# ---- population training on the toy env -------------------------------------------------

CLEAN = [make_body((1, 1, 1, 0), 1.5), make_body((1, 1, 0, 0), 1.0),
         make_body((1, 1, 1, 1), 1.0)]
POISONED = CLEAN[:2] + [make_body((1, 1, 1, 1), 1.0, nan_reward=True)]
NUM_EVALS = 4


@pytest.fixture(scope="module")
def pop():
    cfg = tiny_cfg()
    env, pt = toy_train(50, cfg)
    keys = jax.random.split(jax.random.PRNGKey(42), 3)
    out = {}
    for name, bodies in (("clean", CLEAN), ("poisoned", POISONED)):
        b = stack_bodies(bodies)
        s0 = pt.init(keys, b)
        s, log = s0, []
        for _ in range(NUM_EVALS):
            s, m = pt.step(s, b)
            log.append(jax.tree.map(np.asarray, m))
        out[name] = (s0, s, log, b)
    return env, cfg, pt, keys, out


def _random_policy_returns(env, cfg, bodies, key):
    """(pop,) mean return of masked uniform random actions, eval protocol otherwise."""
    def run(body, key):
        k0, k1 = jax.random.split(key)
        es = env.reset(body, jax.random.split(k0, cfg.eval_episodes))

        def step(c, k):
            es, ret, alive = c
            a = jax.random.uniform(k, (cfg.eval_episodes, env.action_size), minval=-1,
                                   maxval=1) * body.action_mask
            es = env.step(body, es, a)
            return (es, ret + jnp.where(alive, es.reward, 0), alive & (es.done == 0)), None
        c0 = (es, jnp.zeros(cfg.eval_episodes), jnp.ones(cfg.eval_episodes, bool))
        (_, ret, _), _ = jax.lax.scan(step, c0, jax.random.split(k1, learner.episode_length(env)))
        return ret.mean()
    return np.asarray(jax.jit(jax.vmap(run, in_axes=(0, None)))(bodies, key))


def test_population_learns_on_toy_env(pop):
    env, cfg, pt, keys, out = pop
    s0, s, log, bodies = out["clean"]
    ev = np.stack([m["eval_return"] for m in log])  # (evals, pop)
    init_ret = np.asarray(s0.history.returns[:, 0])
    rand = _random_policy_returns(env, cfg, bodies, jax.random.PRNGKey(7))
    print(f"random {rand}, initial {init_ret}, evals {ev.T}")
    # every body clearly beats a random policy and its own initial policy after 1.2k updates
    # (the toy's optimum is ~35 / ~38 / ~73 for these bodies, random ~0)
    assert np.all(ev.max(0) > np.maximum(rand, init_ret) + 15), (ev, rand, init_ret)
    assert np.mean(ev[-1]) > np.mean(rand) + 15
    assert int(s.env_steps) == NUM_EVALS * cfg.vector_steps_per_eval * cfg.num_envs
    expect_updates = (NUM_EVALS * cfg.eval_every - cfg.warmup_steps) // cfg.num_envs * \
        cfg.updates_per_vector_step
    assert int(s.num_updates) == expect_updates
    np.testing.assert_array_equal(log[-1]["critic_updates"], [400, 400, 400])
    np.testing.assert_array_equal(log[-1]["actor_updates"], [200, 200, 200])
    np.testing.assert_array_equal(log[0]["critic_updates"], [0, 0, 0])  # warm-up chunk
    # history and fitness (max over evaluations, t = 0 included)
    assert np.all(np.asarray(s.history.count) == NUM_EVALS + 1)
    np.testing.assert_allclose(np.asarray(pt.fitness(s)),
                               np.maximum(init_ret, ev.max(0)), rtol=1e-6)
    # every rule on the device's history is the host's on the same curves (a run's files)
    curves = np.asarray(s.history.returns)[:, :NUM_EVALS + 1]
    steps = np.asarray(s.history.steps)[:, :NUM_EVALS + 1].astype(float)
    for mode in MODES:
        rule = FitnessRule(mode, 2, cfg.warmup_steps)
        np.testing.assert_allclose(np.asarray(learner.fitness(s.history, rule)), of_curves(curves, steps, rule)[0],
                                   rtol=1e-6)
    trained = steps > cfg.warmup_steps
    np.testing.assert_allclose(np.asarray(learner.fitness(s.history, FitnessRule("max-trained", 5, cfg.warmup_steps))),
                               np.where(trained, curves, -np.inf).max(1), rtol=1e-6)
    # evaluation is deterministic (fixed eval key)
    np.testing.assert_allclose(np.asarray(pt.evaluate(s, bodies)), ev[-1], rtol=1e-5)
    # padded action entries never reach the buffer (warm-up and exploration)
    n = int(s.env_steps)
    assert np.all(np.asarray(s.buffer.count) == n)
    acts = np.asarray(s.buffer.data.action)[:, :n]
    assert np.all(acts[0, :, 3] == 0) and np.all(acts[1, :, 2:] == 0)
    assert np.all(acts[0, :, :3] != 0) and np.all(acts[2] != 0)


def test_critic_options_build_what_they_say_and_learn_on_toy_env(pop):
    """td3.critic_hidden and td3.critic_layer_norm (FastTD3's critic): the critics get those
    widths and a LayerNorm per hidden layer, the actor is untouched (a run's saved actors read
    the same), param_count counts them, and the population still learns the toy env."""
    env, base, _, keys, _ = pop
    cfg = base.replace(critic_hidden=(96, 48), critic_layer_norm=True)
    agent = _init_agent(jax.random.PRNGKey(0), OBS, ACT, cfg)
    critic = agent.critic_params["params"]["ensemble"]["mlp"]
    assert [critic[f"hidden_{i}"]["kernel"].shape for i in range(2)] == [(2, OBS + ACT, 96), (2, 96, 48)]
    assert set(critic["norm_1"]) == {"scale", "bias"}
    assert jax.tree.map(jnp.shape, agent.actor_params) == \
        jax.tree.map(jnp.shape, _init_agent(jax.random.PRNGKey(0), OBS, ACT, base).actor_params)
    n = sum(x.size for x in jax.tree.leaves((agent.actor_params, agent.critic_params)))
    assert networks.param_count(OBS, ACT, cfg) == n
    pt = make_population_train(env, cfg, donate=False)
    b = stack_bodies(CLEAN)
    s, log = pt.train(keys, b, NUM_EVALS)
    ev = np.stack([m["eval_return"] for m in log])
    rand = _random_policy_returns(env, cfg, b, jax.random.PRNGKey(7))
    # it learns (the default critic's bar, +15 for every body, is not this one's: with a LayerNorm
    # critic of 96-48 the first body reached 12.0 against its untrained 4.2 in these 1.2k updates)
    assert np.all(ev.max(0) > np.maximum(rand, np.asarray(s.history.returns[:, 0]))), (ev, rand)
    assert np.mean(ev.max(0)) > np.mean(rand) + 15, (ev, rand)


def test_bfloat16_compute_learns_the_toy_env(pop):
    """td3.compute_dtype bfloat16 (mixed precision): the population learns as with float32."""
    env, base, _, keys, _ = pop
    cfg = base.replace(compute_dtype="bfloat16")
    pt = make_population_train(env, cfg, donate=False)
    b = stack_bodies(CLEAN)
    s, log = pt.train(keys, b, NUM_EVALS)
    ev = np.stack([m["eval_return"] for m in log])
    rand = _random_policy_returns(env, cfg, b, jax.random.PRNGKey(7))
    assert np.all(ev.max(0) > np.maximum(rand, np.asarray(s.history.returns[:, 0])) + 15), (ev, rand)


def test_nan_rewards_do_not_poison_other_bodies(pop):
    env, cfg, pt, keys, out = pop
    _, clean, _, _ = out["clean"]
    s0, bad, log, _ = out["poisoned"]
    # bodies 0 and 1 are exactly as if body 2 were a clean body
    for i in (0, 1):
        sl = lambda t: jax.tree.map(lambda x: x[i], t)  # noqa: E731
        assert tree_close(sl(bad.agent), sl(clean.agent), atol=1e-6)
        assert bool(jnp.all(jnp.isfinite(sl(bad.agent.actor_params)["params"]["mlp"]["out"]
                                         ["kernel"])))
    # body 2: every transition dropped, so no update ever ran; fitness -inf
    assert int(bad.buffer.count[2]) == 0
    assert sum(m["dropped_transitions"][2] for m in log) == NUM_EVALS * cfg.eval_every
    assert tree_equal(jax.tree.map(lambda x: x[2], bad.agent),
                      jax.tree.map(lambda x: x[2], s0.agent))
    assert all(np.isfinite(x).all() for x in jax.tree.leaves(
        jax.tree.map(lambda x: np.asarray(x[2], np.float32), bad.agent)))
    f = np.asarray(pt.fitness(bad))
    assert f[2] == -np.inf and np.all(np.isfinite(f[:2]))


def test_plain_vmap_matches_population_step(pop):
    """vmap(train_chunk) with batched counters (cond -> select) gives the same result as
    the population step with shared counters (real conds)."""
    env, cfg, pt, keys, out = pop
    s0, _, _, bodies = out["clean"]
    s, _ = pt.step(s0, bodies)  # one chunk from t = 0 (warm-up) ...
    s, _ = pt.step(s, bodies)   # ... and one with updates
    n = cfg.vector_steps_per_eval
    bcast = lambda x: jnp.broadcast_to(x, (3,) + x.shape)  # noqa: E731
    naive = s0.replace(env_steps=bcast(s0.env_steps), num_updates=bcast(s0.num_updates))
    one = learner.Learner(env, cfg)
    chunk = jax.jit(jax.vmap(lambda st, b: one.train_chunk(st, b, n)))
    naive, _ = chunk(naive, bodies)
    naive, _ = chunk(naive, bodies)
    assert tree_close(naive.agent, s.agent, atol=1e-5)
    assert tree_close(naive.buffer, s.buffer, atol=1e-5)
    np.testing.assert_array_equal(np.asarray(naive.num_updates), [int(s.num_updates)] * 3)


def test_single_body_with_new_style_keys():
    """The unvmapped API on one body, with typed PRNG keys (protocol: keys (E,))."""
    env = ToyEnv(episode_length=20)
    cfg = tiny_cfg(warmup_steps=8, eval_episodes=2)
    body = make_body((1, 0, 1, 0))
    one = learner.Learner(env, cfg)
    s = jax.jit(lambda k: one.init(k, body))(jax.random.key(0))
    assert s.env_state.obs.shape == (cfg.num_envs, env.observation_size)
    s, m = jax.jit(lambda s: one.train_chunk(s, body, 5))(s)
    assert int(s.env_steps) == 20 and int(s.num_updates) == 3 * cfg.num_envs
    assert float(m["critic_updates"]) == 12 and float(m["actor_updates"]) == 6
    acts = np.asarray(s.buffer.data.action[:20])
    assert np.all(acts[:, [1, 3]] == 0) and np.all(acts[:, [0, 2]] != 0)
    s, ret = jax.jit(lambda s: one.evaluate_and_record(s, body))(s)
    assert np.isfinite(float(ret)) and int(s.history.count) == 1


@pytest.mark.parametrize("eval_every", [400, 80])  # one evaluation in flight at a time; three at once
def test_evaluation_lanes_give_the_sequential_evaluations(eval_every):
    """Issue 32: an evaluation that rides along training (td3.eval_lanes) scores the actor as it
    was when the evaluation started, from the same eval key, over the same episodes, as the
    sequential evaluation of that actor: each recorded return equals ``evaluate`` of the state
    the chunk began from (t = 0 and the last included), at the same env steps. With an evaluation
    every 80 env steps (20 vector steps) three 50-step evaluations are in flight at once, and the
    toy's terminations end some of them early, out of order. The training envs' own steps are
    the sequential run's until the first update: the lanes are extra envs, not shared ones.
    (Past that the two programs round differently, by 1e-6, and training is chaotic.)"""
    bodies = stack_bodies(CLEAN)
    keys = jax.random.split(jax.random.PRNGKey(3), 3)
    chunks = 1200 // eval_every
    cfg = tiny_cfg(eval_every=eval_every)  # at 400: the sequential run is the pop fixture's programs
    env, sequential = toy_train(50, cfg)
    seq, _ = sequential.train(keys, bodies, chunks)
    pt = toy_train(50, cfg.replace(eval_lanes=True))[1]
    assert learner.Learner(env, pt.cfg).lane_slots() == (1 if eval_every == 400 else 3)
    s, expected, steps = pt.init(keys, bodies), [], []
    for _ in range(chunks):  # what each evaluation should score: the actor the chunk starts from
        expected.append(np.asarray(pt.evaluate(s, bodies)))
        steps.append(np.broadcast_to(np.asarray(s.env_steps), (3,)))
        s, m = pt.step(s, bodies)
    expected.append(np.asarray(pt.evaluate(s, bodies)))
    steps.append(np.broadcast_to(np.asarray(s.env_steps), (3,)))
    s = pt.finish(s, bodies)
    n = chunks + 1
    np.testing.assert_array_equal(np.asarray(s.history.count), [n] * 3)
    np.testing.assert_array_equal(np.asarray(s.history.steps)[:, :n], np.stack(steps, 1))
    np.testing.assert_array_equal(np.asarray(s.history.steps), np.asarray(seq.history.steps))
    np.testing.assert_allclose(np.asarray(s.history.returns)[:, :n], np.stack(expected, 1), rtol=1e-5, atol=1e-5)
    # the actor changes once updates start (warmup): from then on every score differs
    assert len({tuple(np.round(r, 3)) for r in expected}) == n - cfg.warmup_steps // eval_every
    if eval_every == 400:  # an evaluation ends within its chunk: the chunk's metrics report it
        np.testing.assert_allclose(np.asarray(m["eval_return"]), expected[-2], rtol=1e-5, atol=1e-5)
    before_updates = cfg.warmup_steps // cfg.num_envs * cfg.num_envs
    # the same transitions, to float32 rounding: the lanes widen the env batch, which XLA may
    # vectorise differently (3e-8 apart on one CPU here)
    np.testing.assert_allclose(np.asarray(s.buffer.data.obs)[:, :before_updates],
                               np.asarray(seq.buffer.data.obs)[:, :before_updates], rtol=1e-5, atol=1e-6)
    assert np.all(np.asarray(s.lanes.ordinal) == -1)  # nothing left in flight


def test_a_padded_body_starts_as_its_own_inputs_give():
    """td3.init_fan_in body: the first layers' bound is 1/sqrt(the body's real inputs), the
    Ant's 27 observations (35 with its 8 actions) in the paper cohort's 191 x 20, not 1/sqrt(191);
    later layers and a body that uses every entry are as drawn; template keeps PyTorch's."""
    cfg = tiny_cfg()
    nets = networks.make_networks(cfg, 20)
    key = jax.random.PRNGKey(0)
    drawn = networks.init_agent(key, nets, 191)
    ant = networks.init_agent(key, nets, 191, (jnp.float32(27), jnp.float32(8)))
    full = networks.init_agent(key, nets, 191, (jnp.float32(191), jnp.float32(20)))
    actor, critic = ant.actor_params["params"]["mlp"], ant.critic_params["params"]["ensemble"]["mlp"]
    for layer, fan_in in ((actor["hidden_0"], 27), (critic["hidden_0"], 35)):
        for leaf in (layer["kernel"], layer["bias"]):
            assert abs(float(jnp.abs(leaf).max()) * np.sqrt(fan_in) - 1) < 0.03, fan_in
    assert jnp.array_equal(actor["hidden_1"]["kernel"], drawn.actor_params["params"]["mlp"]["hidden_1"]["kernel"])
    assert tree_equal(full, drawn)
    assert tree_equal(ant.target_critic_params, ant.critic_params)  # the targets start as the online nets

    class Body:  # what real_inputs reads of a padded body
        obs_mask = jnp.zeros(191).at[:27].set(1.0)
        action_mask = jnp.zeros(20).at[:8].set(1.0)
    env = ToyEnv()
    assert [float(x) for x in learner.Learner(env, cfg).real_inputs(Body)] == [27.0, 8.0]
    assert learner.Learner(env, tiny_cfg(init_fan_in="template")).real_inputs(Body) is None
    assert learner.Learner(env, cfg).real_inputs(make_body()) is None  # a toy body: every entry counts
