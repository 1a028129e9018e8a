"""TD3 training for ONE body (:class:`Learner`: its networks and gradient steps (``updates.py``) built
once, every part of training a method over them); ``population.py`` vmaps and jits it over a
population (:func:`population.make_population_train`).

Per vector step (all under ``lax.scan``; E = cfg.num_envs, U = cfg.updates_per_vector_step):
  1. collect: a = uniform(-1, 1) * mask while env_steps < warmup_steps, else
     clip(pi(s) + N(0, expl_noise) * mask, -1, 1); env.step; the transition
     (s, a, r, final_obs, done * (1 - truncation)) is stored unless non-finite.
  2. once more than warmup_steps transitions were collected: U updates, each a critic
     update; the actor and both targets are updated on every policy_delay-th update
     (counting all updates since the start, 1-based), on the same batch, after the critic.

The parallel recipe's options (each off by default; docs/td3.md): td3.obs_norm (the agent's
observation statistics take each step's observations, the actor acts through them, every batch
is normalised by them), td3.n_step (the replay gets each env's n-step transitions,
``nstep.py``), td3.expl_noise_range (a per-env std for each episode in place of expl_noise),
td3.matmul_precision (the programs traced under it).

Shapes: one body's state holds buffers (N, ...), env state (E, ...), scalars ();
the population version adds a leading (pop,) axis to everything except the two step
counters ``env_steps`` and ``num_updates``, which are shared by all bodies (they depend
only on the schedule). Keeping them unbatched lets the warm-up gate and the delayed actor
update stay real ``lax.cond``s under vmap instead of computing both branches.

Non-finite safety: nothing reduces across bodies; non-finite transitions are dropped
before the buffer; an update whose loss or gradient is non-finite is skipped (params and
optimiser state kept) and counted in ``metrics["skipped_updates"]``.
"""

from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp

from evojax_morph.sim.env import any_in_population
from evojax_morph.tasks.base import FITNESS
from evojax_morph.td3 import nstep, obsnorm, replay
from evojax_morph.td3.config import TD3Config
from evojax_morph.td3.fitness import FitnessRule
from evojax_morph.td3.fitness import select
from evojax_morph.td3.networks import init_agent, make_networks
from evojax_morph.td3.replay import Transition
from evojax_morph.td3.updates import Updates, zero_metrics
from evojax_morph.td3.state import EvalHistory, EvalLanes, TrainState, init_history, record_eval, record_lanes



def make_transition(obs, action, next_state) -> Transition:
    """Transition from the env's step output: next_obs = info["final_obs"] (before the
    auto-reset); terminated = done * (1 - truncation), so time limits bootstrap."""
    done = next_state.done.astype(jnp.float32)
    trunc = next_state.info["truncation"].astype(jnp.float32)
    return Transition(obs=obs, action=action, reward=next_state.reward.astype(jnp.float32),
                      next_obs=next_state.info["final_obs"],
                      terminated=done * (1.0 - trunc))


def fitness_reward(env_state):
    """(E,) the step's fitness reward of an env state (``info["fitness"]``, ``env.fitness``):
    its reward where the env gives none (an env of its own, e.g. a test's toy)."""
    info = getattr(env_state, "info", None)
    return info[FITNESS] if isinstance(info, dict) and FITNESS in info else env_state.reward


def episode_length(env) -> int:
    """The longest episode of ``env``: its config's (MorphEnv) or its own (an env without one)."""
    cfg = getattr(env, "cfg", None)
    return int(cfg.episode_length if cfg is not None else env.episode_length)


def fitness(history: EvalHistory, rule: Optional[FitnessRule] = None):
    """Fitness from an eval history under ``rule`` (``td3.fitness.FitnessRule``, the evolution's
    ``run.fitness``; default: the maximum over the history, t = 0 included); works on any
    leading axes (e.g. (pop,)). -inf before any evaluation counts or if the chosen
    evaluations were non-finite."""
    return select(jnp, history.returns, history.steps, history.count, rule or FitnessRule(),
                  best=history.best)[0]


class Learner:
    """TD3 for ONE body of ``env`` under ``cfg``: its networks (``nets``), losses and gradient
    steps (``updates``) built once here, and every part of training a method closing over
    them. A population is ``jax.vmap`` of these methods (:func:`population.make_population_train`)."""

    def __init__(self, env, cfg: TD3Config):
        self.env, self.cfg = env, cfg
        self.nets = make_networks(cfg, env.action_size)
        self.updates = Updates(self.nets, cfg)

    def init(self, key: jax.Array, body) -> TrainState:
        """Fresh state for one body: new agent, empty buffer, reset envs (E = cfg.num_envs)."""
        env, cfg = self.env, self.cfg
        k_agent, k_env, k_eval, k_state = jax.random.split(key, 4)
        if cfg.eval_seed is not None:  # same style (typed / raw) as the given key
            typed = jnp.issubdtype(key.dtype, jax.dtypes.prng_key)
            k_eval = (jax.random.key if typed else jax.random.PRNGKey)(cfg.eval_seed)
        agent = init_agent(k_agent, self.nets, env.observation_size, self.real_inputs(body))
        if cfg.obs_norm:
            agent = agent.replace(obs_stats=obsnorm.init(env.observation_size))
        if cfg.expl_noise_range is not None:  # the first episodes' stds, from a key of their own
            k_state, k_std = jax.random.split(k_state)
        return TrainState(
            agent=agent,
            buffer=replay.init_buffer(cfg.buffer_size, env.observation_size, env.action_size,
                                      cfg.storage_dtype, cfg.n_step),
            env_state=env.reset(body, jax.random.split(k_env, cfg.num_envs)),
            ep_return=jnp.zeros((cfg.num_envs,), jnp.float32),
            key=k_state,
            eval_key=k_eval,
            history=init_history(cfg.history_length),
            env_steps=jnp.zeros((), jnp.int32),
            num_updates=jnp.zeros((), jnp.int32),
            lanes=self.init_lanes(body, k_eval, agent) if cfg.eval_lanes else None,
            nstep=(nstep.init_window(cfg.n_step, cfg.num_envs, env.observation_size, env.action_size)
                   if cfg.n_step > 1 else None),
            expl_std=None if cfg.expl_noise_range is None else self.draw_expl_std(k_std),
        )

    # -- acting ----------------------------------------------------------------------------

    def act(self, actor_params, norm, obs, mask):
        """The deterministic actor on raw observations (..., obs) -> (..., act): through the
        observation statistics ``norm`` (td3.obs_norm; ``obsnorm.Stats`` or ``MeanStd``) first,
        as it was trained; ``norm`` None: the raw observations."""
        return self.nets.actor.apply(actor_params, obs if norm is None else obsnorm.normalize(norm, obs), mask)

    def draw_expl_std(self, key):
        """(E,) exploration stds uniform in td3.expl_noise_range (one per env, for its episode)."""
        lo, hi = self.cfg.expl_noise_range
        return jax.random.uniform(key, (self.cfg.num_envs,), minval=lo, maxval=hi)

    # -- collection ----------------------------------------------------------------------

    def explore(self, actor_params, obs, mask, key, env_steps, norm=None, std=None):
        """(E, obs) -> (E, act): masked uniform random during warm-up, else the masked policy
        (through ``norm``, see :meth:`act`) plus masked Gaussian noise of std ``std`` ((E,), per
        env; default td3.expl_noise), clipped to [-1, 1]. Non-finite entries become 0."""
        cfg = self.cfg
        k_rand, k_noise = jax.random.split(key)
        pi = self.act(actor_params, norm, obs, mask)
        std = cfg.expl_noise if std is None else std[:, None]
        noisy = jnp.clip(pi + std * jax.random.normal(k_noise, pi.shape) * mask, -1.0, 1.0)
        rand = jax.random.uniform(k_rand, pi.shape, minval=-1.0, maxval=1.0) * mask
        a = jnp.where(env_steps < cfg.warmup_steps, rand, noisy)
        return jnp.where(jnp.isfinite(a), a, 0.0)

    def collect(self, state: TrainState, body):
        """One vector step of E envs; stores the finite transitions (td3.n_step > 1: the n-step
        transitions the step completes, ``nstep.py``); td3.obs_norm: the statistics take the
        step's finite observations first, then the actor acts through them. -> (state, metrics)."""
        env, cfg = self.env, self.cfg
        key, k_act = jax.random.split(state.key)
        obs = state.env_state.obs
        agent = state.agent
        if cfg.obs_norm:
            agent = agent.replace(obs_stats=obsnorm.update(agent.obs_stats, obs, obsnorm.finite_rows(obs)))
            state = state.replace(agent=agent)
        action = self.explore(agent.actor_params, obs, body.action_mask, k_act, state.env_steps,
                              agent.obs_stats, state.expl_std)
        if state.lanes is None:
            nxt = env.step(body, state.env_state, action)
        else:  # one env step for the training envs and the evaluations in flight
            nxt, lane_nxt = self.step_with_lanes(body, state, action)
            state = self.advance_lanes(state, lane_nxt)
        tr = make_transition(obs, action, nxt)
        done = nxt.done > 0
        filled = jnp.ones_like(done)
        if state.nstep is not None:  # store the n-step transition of each env's oldest step instead
            window = nstep.push(state.nstep, tr, done)
            tr, filled = nstep.oldest(window, cfg.discount)
            state = state.replace(nstep=window)
        valid = filled & replay.is_finite(tr)
        buffer = replay.add(state.buffer, tr, valid)

        if state.expl_std is not None:  # an episode that ended: the next one draws its own std
            key, k_std = jax.random.split(key)
            state = state.replace(expl_std=jnp.where(done, self.draw_expl_std(k_std), state.expl_std))
        ep_ret = state.ep_return + nxt.reward
        metrics = {
            "dropped_transitions": jnp.sum(filled & ~valid).astype(jnp.float32),
            "episodes": jnp.sum(done).astype(jnp.float32),
            "episode_return_sum": jnp.sum(jnp.where(done, ep_ret, 0.0)),
            "reward": jnp.mean(nxt.reward),
        }
        state = state.replace(buffer=buffer, env_state=nxt, key=key,
                              ep_return=jnp.where(done, 0.0, ep_ret),
                              env_steps=state.env_steps + cfg.num_envs)
        return state, metrics

    # -- training ------------------------------------------------------------------------

    def vector_step(self, state: TrainState, body):
        """Collect one vector step, then (after warm-up) U updates. -> (state, metrics)."""
        cfg = self.cfg
        state, m_col = self.collect(state, body)
        key, k_upd = jax.random.split(state.key)
        learn = state.env_steps > cfg.warmup_steps  # more than warmup transitions collected
        agent, m_upd = jax.lax.cond(
            learn,
            lambda a: self.updates.many(a, state.buffer, k_upd, body.action_mask, state.num_updates),
            lambda a: (a, zero_metrics()),
            state.agent)
        u = jnp.where(learn, cfg.updates_per_vector_step, 0).astype(jnp.int32)
        state = state.replace(agent=agent, key=key, num_updates=state.num_updates + u)
        return state, {**m_col, **m_upd}

    def train_chunk(self, state: TrainState, body, num_vector_steps: int):
        """``num_vector_steps`` (static) vector steps under lax.scan -> (state, metrics).

        metrics (scalars): critic_loss, q1, actor_loss (means over the chunk's updates, NaN if
        none), critic_updates, actor_updates, skipped_updates, dropped_transitions, episodes,
        train_return (mean return of training episodes that ended in the chunk), reward.
        """
        def step(s, _):
            return self.vector_step(s, body)
        if state.lanes is not None:  # the evaluation of the policy as it is now rides along
            state = self.start_eval(state, body)
        state, ms = jax.lax.scan(step, state, None, length=num_vector_steps)
        return state, _summarise(ms)

    # -- evaluation ----------------------------------------------------------------------

    def evaluate(self, state: TrainState, body, key=None, max_steps: Optional[int] = None):
        """Mean returns of cfg.eval_episodes deterministic (noise-free) episodes run as one
        batch of envs, each summed until its first done, at most ``max_steps`` steps (default:
        the env's episode length, where the env ends an episode anyway). ``key`` defaults to
        the state's fixed eval key. -> (training return, fitness return of the same episodes
        (:func:`fitness_reward`)), () float32 each (NaN if non-finite)."""
        env = self.env
        max_steps = episode_length(env) if max_steps is None else max_steps
        key = state.eval_key if key is None else key
        n = self.cfg.eval_episodes
        params, norm, mask = state.agent.actor_params, self.frozen_norm(state.agent), body.action_mask
        es = env.reset(body, jax.random.split(key, n))

        def cond(c):  # one flag for the population (see finish_evals)
            t, _, _, alive = c
            return any_in_population((t < max_steps) & jnp.any(alive))

        def step(c):
            t, es, ret, alive = c
            a = self.act(params, norm, es.obs, mask)
            es = env.step(body, es, jnp.where(jnp.isfinite(a), a, 0.0), auto_reset=False)
            ret = ret + jnp.where(alive, jnp.stack([es.reward, fitness_reward(es)]), 0.0)
            return t + 1, es, ret, alive & (es.done == 0)

        c = (jnp.zeros((), jnp.int32), es, jnp.zeros((2, n), jnp.float32), jnp.ones((n,), bool))
        _, _, ret, _ = jax.lax.while_loop(cond, step, c)
        train, fit = jnp.mean(ret, axis=-1)
        return train, fit

    def evaluate_and_record(self, state: TrainState, body):
        """Evaluate with the fixed eval key and append both returns to the history. ->
        (state, training return); the history ranks by the fitness return."""
        train, fit = self.evaluate(state, body)
        return state.replace(history=record_eval(state.history, fit, state.env_steps, train)), train

    # -- evaluation lanes (cfg.eval_lanes) -----------------------------------------------
    # Where the device is latency-bound (a GPU at these sizes), an env step of more envs costs
    # about what one of fewer does: an evaluation's episodes then run as extra envs of the
    # training chunks' env steps instead of an episode's worth of steps of their own.

    def lane_slots(self) -> int:
        """K: evaluations in flight at once. One starts every chunk and lasts at most an episode."""
        return max(1, -(-episode_length(self.env) // self.cfg.vector_steps_per_eval))

    def frozen_norm(self, agent):
        """What acting needs of the agent's observation statistics (a copy's mean and std), or None."""
        return None if agent.obs_stats is None else obsnorm.mean_std(agent.obs_stats)

    def real_inputs(self, body):
        """(observations, actions) that ``body`` really has, its masks' sums, by which
        ``td3.init_fan_in`` body draws the first layers; None where every entry counts (the
        option's other value, or a body without an observation mask: the toy envs')."""
        if self.cfg.init_fan_in != "body" or getattr(body, "obs_mask", None) is None:
            return None
        return body.obs_mask.sum(), body.action_mask.sum()

    def init_lanes(self, body, eval_key, agent) -> EvalLanes:
        """K free slots (their envs a valid state to step, their actor copies placeholders)."""
        k, n = self.lane_slots(), self.cfg.eval_episodes
        stack = lambda tree: jax.tree.map(lambda x: jnp.stack([x] * k), tree)  # noqa: E731
        return EvalLanes(params=stack(agent.actor_params), obs_norm=stack(self.frozen_norm(agent)),
                         env_state=self.env.reset(body, jax.random.split(eval_key, k * n)),
                         ret=jnp.zeros((k * n,), jnp.float32), alive=jnp.zeros((k * n,), bool),
                         ordinal=jnp.full((k,), -1, jnp.int32), step=jnp.full((k,), -1, jnp.int32),
                         started=jnp.zeros((), jnp.int32), fitness_ret=jnp.zeros((k * n,), jnp.float32))

    def start_eval(self, state: TrainState, body) -> TrainState:
        """Evaluation number ``lanes.started`` of the actor as it is now: its copy and its N
        episodes, reset from the fixed eval key exactly as :meth:`evaluate` resets them, put into
        slot started % K (free by then: K chunks last at least an episode)."""
        lanes, n = state.lanes, self.cfg.eval_episodes
        slot = lanes.started % lanes.ordinal.shape[0]
        rows = slot * n + jnp.arange(n)
        fresh = self.env.reset(body, jax.random.split(state.eval_key, n))
        return state.replace(lanes=lanes.replace(
            params=jax.tree.map(lambda all_, p: all_.at[slot].set(p), lanes.params, state.agent.actor_params),
            obs_norm=jax.tree.map(lambda all_, p: all_.at[slot].set(p), lanes.obs_norm,
                                  self.frozen_norm(state.agent)),
            env_state=map_envs(self.env, lambda all_, new: all_.at[rows].set(new), lanes.ret.shape[0],
                               lanes.env_state, fresh),
            ret=lanes.ret.at[rows].set(0.0), fitness_ret=lanes.fitness_ret.at[rows].set(0.0),
            alive=lanes.alive.at[rows].set(True),
            ordinal=lanes.ordinal.at[slot].set(lanes.started), step=lanes.step.at[slot].set(state.env_steps),
            started=lanes.started + 1))

    def lane_actions(self, lanes: EvalLanes, mask):
        """(K * N, act): each slot's deterministic actions from its own actor copy."""
        k = lanes.ordinal.shape[0]
        obs = lanes.env_state.obs.reshape(k, -1, lanes.env_state.obs.shape[-1])
        a = jax.vmap(self.act, in_axes=(0, 0, 0, None))(lanes.params, lanes.obs_norm, obs, mask)
        a = a.reshape(lanes.env_state.obs.shape[0], -1)
        return jnp.where(jnp.isfinite(a), a, 0.0)

    def step_with_lanes(self, body, state: TrainState, action):
        """One env step of the E training envs and the K * N lane envs together -> (training
        part, lane part). A lane env whose episode ended is auto-reset like the others; its
        steps no longer count (``alive``)."""
        e, lanes = self.cfg.num_envs, state.lanes.ret.shape[0]
        both = map_envs(self.env, lambda a, b: jnp.concatenate([a, b]), e + lanes, state.env_state, state.lanes.env_state)
        actions = jnp.concatenate([action, self.lane_actions(state.lanes, body.action_mask)])
        nxt = self.env.step(body, both, actions)
        return map_envs(self.env, lambda x: x[:e], e, nxt), map_envs(self.env, lambda x: x[e:], lanes, nxt)

    def advance_lanes(self, state: TrainState, lane_nxt) -> TrainState:
        """The lanes after their env step ``lane_nxt``: both returns summed while alive (as in
        :meth:`evaluate`, the step that ends an episode counted), ended evaluations recorded."""
        lanes = state.lanes
        k = lanes.ordinal.shape[0]
        ret = lanes.ret + jnp.where(lanes.alive, lane_nxt.reward, 0.0)
        fit = lanes.fitness_ret + jnp.where(lanes.alive, fitness_reward(lane_nxt), 0.0)
        alive = lanes.alive & (lane_nxt.done == 0)
        ended = (lanes.ordinal >= 0) & ~jnp.any(alive.reshape(k, -1), axis=1)
        mean = lambda x: x.reshape(k, -1).mean(axis=1)  # noqa: E731  (K,): each slot's evaluation
        history = record_lanes(state.history, lanes.ordinal, mean(fit), lanes.step, ended, lanes.started, mean(ret))
        lanes = lanes.replace(env_state=lane_nxt, ret=ret, fitness_ret=fit, alive=alive,
                              ordinal=jnp.where(ended, -1, lanes.ordinal))
        return state.replace(lanes=lanes, history=history)

    def finish_evals(self, state: TrainState, body) -> TrainState:
        """The evaluation after the last chunk started, then the lanes stepped alone until every
        evaluation in flight has ended: the one episode's worth of steps that cannot ride along."""
        state = self.start_eval(state, body)

        def step(s):
            a = self.lane_actions(s.lanes, body.action_mask)
            return self.advance_lanes(s, self.env.step(body, s.lanes.env_state, a, auto_reset=False))

        # The flag is or-ed over the population: a per-body flag would make vmap select every
        # carried leaf per body, the Warp impl's contact pool (no body axis) included. A body
        # whose evaluations ended steps on with nothing alive: its numbers do not change.
        return jax.lax.while_loop(lambda s: any_in_population(jnp.any(s.lanes.ordinal >= 0)), step, state)


def map_envs(env, f, envs: int, *states):
    """``env.map_envs`` where the env has one (MorphEnv: Warp's contact pool is no env axis),
    else ``f`` over every leaf: joins, splits and scatters of env states of ``envs`` envs."""
    m = getattr(env, "map_envs", None)
    return m(f, envs, *states) if m is not None else jax.tree.map(f, *states)


def _summarise(ms: dict) -> dict:
    """Sums over a chunk's steps -> chunk metrics (all scalars, per body)."""
    s = {k: v.sum(0) for k, v in ms.items()}
    safe = lambda a, b: jnp.where(b > 0, a / jnp.maximum(b, 1.0), jnp.nan)  # noqa: E731
    return {
        "critic_loss": safe(s["critic_loss"], s["critic_updates"]),
        "q1": safe(s["q1"], s["critic_updates"]),
        "actor_loss": safe(s["actor_loss"], s["actor_updates"]),
        "critic_updates": s["critic_updates"],
        "actor_updates": s["actor_updates"],
        "skipped_updates": s["skipped_updates"],
        "dropped_transitions": s["dropped_transitions"],
        "episodes": s["episodes"],
        "train_return": safe(s["episode_return_sum"], s["episodes"]),
        "reward": s["reward"] / ms["reward"].shape[0],
    }
