"""TD3 training for ONE body (:class:`Learner`: its networks and gradient steps (``updates.py``) built
once, every part of training a method over them), and its jitted population version
(:func:`make_population_train`: vmap over bodies, one device or a mesh).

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

import dataclasses
import functools
from typing import Any, Callable, Optional

import jax
import jax.numpy as jnp

from evojax_morph.sim.env import POPULATION
from evojax_morph.tasks.base import FITNESS
from evojax_morph.td3 import nstep, obsnorm, replay, sharding
from evojax_morph.td3.config import TD3Config
from evojax_morph.td3.fitness import Rule as FitnessRule
from evojax_morph.td3.fitness import select
from evojax_morph.td3.networks import init_agent, make_networks
from evojax_morph.td3.replay import Transition
from evojax_morph.td3.updates import Updates, zero_metrics
from evojax_morph.td3.state import (EvalHistory, EvalLanes, TrainState, init_history, record_eval, record_lanes,
                                    state_axes)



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
    """Fitness from an eval history under ``rule`` (``td3.fitness.Rule``, the evolution's
    ``run.fitness``; default: the maximum over the history, t = 0 included); works on any
    leading axes (e.g. (pop,)). -inf before any evaluation counts or if the chosen
    evaluations were non-finite."""
    return select(jnp, history.returns, history.steps, history.count, rule or FitnessRule(),
                  best=history.best)[0]


class Learner:
    """TD3 for ONE body of ``env`` under ``cfg``: its networks (``nets``), losses and gradient
    steps (``updates``) built once here, and every part of training a method closing over
    them. A population is ``jax.vmap`` of these methods (:func:`make_population_train`)."""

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
        agent = init_agent(k_agent, self.nets, env.observation_size)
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

        def cond(c):
            t, _, _, alive = c
            return (t < max_steps) & jnp.any(alive)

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
            env_state=jax.tree.map(lambda all_, new: all_.at[rows].set(new), lanes.env_state, fresh),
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
        both = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), state.env_state, state.lanes.env_state)
        actions = jnp.concatenate([action, self.lane_actions(state.lanes, body.action_mask)])
        nxt = self.env.step(body, both, actions)
        e = self.cfg.num_envs
        return jax.tree.map(lambda x: x[:e], nxt), jax.tree.map(lambda x: x[e:], nxt)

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

        return jax.lax.while_loop(lambda s: jnp.any(s.lanes.ordinal >= 0), step, state)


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


# ---- population ------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class PopulationTrain:
    """Jitted population functions from :func:`make_population_train` (P = pop size).

    init(keys (P,) or (P, 2), bodies) -> state        fresh agents + the t = 0 evaluation
    step(state, bodies) -> (state, metrics)            cfg.eval_every env steps + one eval
    finish(state, bodies) -> state                     eval_lanes: the evaluations in flight ended
    evaluate(state, bodies) -> (P,)                    mean eval (training) return per body (not recorded)
    evaluate_both(state, bodies) -> ((P,), (P,))       its training and fitness returns (not recorded)
    fitness(state) -> (P,)                             under the fitness rule (``fitness``)
    train(keys, bodies, num_evals, callback=None)      host loop: init, then num_evals steps

    With a ``mesh`` (a 1-D device mesh over axis "pop", see :mod:`evojax_morph.td3.sharding`) the
    state and bodies are split over its devices, inputs are placed there if they are not
    already, and metrics / evaluations / fitness come back replicated (readable with
    ``np.asarray`` on every host); P must then be a multiple of the device count.
    """

    cfg: TD3Config
    rule: FitnessRule
    init_fn: Callable
    step_fn: Callable
    evaluate_fn: Callable
    fitness_fn: Callable
    finish_fn: Callable
    memory_check: bool
    device_bytes: Optional[int]
    obs_size: int
    action_size: int
    mesh: Any = None

    @property
    def vector_steps_per_eval(self) -> int:
        return self.cfg.vector_steps_per_eval

    @property
    def num_devices(self) -> int:
        return 1 if self.mesh is None else int(self.mesh.size)

    def place(self, tree, what: str = "bodies"):
        """``tree`` (leading pop axis) split over the mesh; unchanged without one. Place the
        bodies once per generation, or every ``step`` re-checks them."""
        if self.mesh is None:
            return tree
        return sharding.place(tree, self.mesh, what)

    def init(self, keys, bodies) -> TrainState:
        pop = keys.shape[0]
        if self.memory_check:  # each device holds P / D bodies
            device = None if self.mesh is None else self.mesh.local_devices[0]
            replay.check_memory(pop // self.num_devices, self.obs_size, self.action_size, self.cfg,
                                self.device_bytes, device=device)
        bodies = self.place(bodies)
        state = self.init_fn(self.place(keys, "keys"), bodies)
        # with lanes the t = 0 evaluation starts with the first chunk (of the state it is given)
        return state if self.cfg.eval_lanes else self._evaluated(state, bodies)[0]

    def step(self, state, bodies):
        bodies = self.place(bodies)
        state, m = self.step_fn(state, bodies)
        if self.cfg.eval_lanes:  # m holds the latest evaluation that ended (one in flight is not yet)
            return state, m
        state, m_eval = self._evaluated(state, bodies)
        return state, {**m, **m_eval}

    def finish(self, state, bodies):
        """After the last ``step``: with ``eval_lanes``, the last evaluation run and every one in
        flight ended, so the history holds all of them (a no-op for sequential evaluations)."""
        return self.finish_fn(state, self.place(bodies)) if self.cfg.eval_lanes else state

    def evaluate(self, state, bodies):
        """(P,) each body's training return of one evaluation, not recorded (:meth:`evaluate_both`)."""
        return self.evaluate_both(state, bodies)[0]

    def evaluate_both(self, state, bodies):
        """((P,) training returns, (P,) fitness returns) of one evaluation, not recorded."""
        m = self.evaluate_fn(state, self.place(bodies))[1]
        return m["eval_return"], m["fitness_return"]

    def _evaluated(self, state, bodies):
        """One evaluation recorded in the state's history -> (state, {eval_return (training),
        fitness_return, fitness (the rule's), env_steps}: (P,) each)."""
        history, m = self.evaluate_fn(state, bodies)
        return state.replace(history=history), m

    def fitness(self, state):
        return self.fitness_fn(state)

    def train(self, keys, bodies, num_evals: int, callback: Optional[Callable] = None):
        """init + num_evals chunks; callback(i, state, metrics) after each (host side).
        -> (state, list of per-chunk metrics dicts of (P,) arrays)."""
        state = self.init(keys, bodies)
        log = []
        for i in range(num_evals):
            state, m = self.step(state, bodies)
            log.append(m)
            if callback is not None:
                callback(i, state, m)
        return self.finish(state, bodies), log


def make_population_train(env, cfg: TD3Config, *, mesh=None, donate: Optional[bool] = None,
                          memory_check: bool = True, device_bytes: Optional[int] = None,
                          fitness_rule: Optional[FitnessRule] = None) -> PopulationTrain:
    """Jitted, vmapped-over-bodies TD3 for a population, on one device or split over ``mesh``.

    One ``step`` call runs cfg.vector_steps_per_eval vector steps (E = cfg.num_envs envs
    per body) in one program, then an evaluation in another (the one ``init`` runs for
    t = 0); the host regains control only at evaluation boundaries. With a mesh each device runs the same vmapped program on its
    slice of the population (``shard_map``; no cross-device traffic but the final gather of
    the (P,) metrics). ``donate`` (default: on unless the backend is CPU) donates the state
    to ``step`` so buffers are updated in place. ``init`` runs :func:`check_memory` first
    (on one device's share) unless ``memory_check=False``. ``fitness_rule``: how the
    per-chunk ``metrics["fitness"]`` and ``fitness(state)`` read the evaluations
    (``evojax_morph.td3.fitness.Rule``; default: the maximum, t = 0 included).
    """
    rule = fitness_rule or FitnessRule(warmup_steps=cfg.warmup_steps)
    if rule.warmup_steps != cfg.warmup_steps:
        raise ValueError(f"fitness rule: warmup_steps {rule.warmup_steps} is not td3.warmup_steps {cfg.warmup_steps}")
    if donate is None:
        donate = jax.default_backend() != "cpu"
    axes = state_axes()
    steps = cfg.vector_steps_per_eval

    learner = Learner(env, cfg)  # its networks, losses and updates: built once, for every program

    # Three programs, each compiling the env's step at most once: a fresh state, a training
    # chunk, an evaluation (recorded in the history). The t = 0 evaluation and every chunk's
    # share the evaluation program, instead of init and step each compiling one of their own.
    def _init(key, body):
        return learner.init(key, body)

    def _step(state, body):
        state, m = learner.train_chunk(state, body, steps)
        return state, ({**m, **_read(state)} if cfg.eval_lanes else m)

    def _evaluate(state, body):  # -> (the history with this evaluation, what the host reads)
        state, _ = learner.evaluate_and_record(state, body)
        return state.history, _read(state)

    def _read(state):  # the latest evaluation that has ended (lanes: one may be in flight)
        h = state.history
        latest = lambda x: jnp.where(h.count > 0, x[(h.count - 1) % x.shape[0]], jnp.nan)  # noqa: E731
        return {"eval_return": latest(h.train_returns), "fitness_return": latest(h.returns),
                "fitness": fitness(h, rule), "env_steps": state.env_steps}

    def _finish(state, body):
        return learner.finish_evals(state, body)

    # named, so the env may skip work no body needs (env.any_in_population: resets); traced
    # under td3.matmul_precision, so every matmul of the programs (networks and physics) has it
    at = functools.partial(_at_precision, cfg.matmul_precision)
    fns = (at(jax.vmap(_init, in_axes=(0, 0), out_axes=axes, axis_name=POPULATION)),
           at(jax.vmap(_step, in_axes=(axes, 0), out_axes=(axes, 0), axis_name=POPULATION)),
           at(jax.vmap(_evaluate, in_axes=(axes, 0), axis_name=POPULATION)),
           lambda s: fitness(s.history, rule),
           at(jax.vmap(_finish, in_axes=(axes, 0), out_axes=axes, axis_name=POPULATION)))
    if mesh is None:
        v_init, v_step, v_eval, v_fit, v_finish = fns
        donated = (0,) if donate else ()
        jitted = (jax.jit(v_init), jax.jit(v_step, donate_argnums=donated),
                  jax.jit(v_eval), jax.jit(v_fit), jax.jit(v_finish, donate_argnums=donated))
    else:
        jitted = sharding.jit_over_mesh(*fns, mesh=mesh, donate=donate)
    init_fn, step_fn, evaluate_fn, fitness_fn, finish_fn = jitted
    return PopulationTrain(cfg=cfg, rule=rule, init_fn=init_fn, step_fn=step_fn, evaluate_fn=evaluate_fn,
                           fitness_fn=fitness_fn, finish_fn=finish_fn, memory_check=memory_check,
                           device_bytes=device_bytes, obs_size=env.observation_size,
                           action_size=env.action_size, mesh=mesh)


def _at_precision(precision: str, fn: Callable) -> Callable:
    """``fn`` traced under ``jax.default_matmul_precision(precision)`` ("default": as it is)."""
    if precision == "default":
        return fn

    @functools.wraps(fn)
    def traced(*args):
        with jax.default_matmul_precision(precision):
            return fn(*args)
    return traced


def make_trainer(env, cfg: TD3Config, devices: Optional[int] = None, **kw):
    """The trainer the train command uses: ``devices`` None/0 = every visible device. One
    device gives a PopulationTrain without a mesh; more, one split over them."""
    devs = sharding.make_mesh(devices)
    return make_population_train(env, cfg, mesh=None if devs.size == 1 else devs, **kw)
