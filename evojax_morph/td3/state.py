"""What one body's training carries, as pytrees: :class:`TrainState` (agent, replay buffer,
env state, keys, counters) and its evaluation ring :class:`EvalHistory`; a population's
TrainState has a leading (pop,) axis everywhere but the two shared step counters
(:func:`state_axes`). The learner (``learner.py``) steps it, the device mesh (``sharding.py``)
splits it, ``rows.py`` moves rows of it between generations."""

from __future__ import annotations

from typing import Any, Optional

import jax
import jax.numpy as jnp
from flax import struct

from evojax_morph.td3.networks import AgentState
from evojax_morph.td3.replay import ReplayBuffer


@struct.dataclass
class EvalHistory:
    """Evaluation record of one body (H = cfg.history_length, a ring).

    returns (H,) f32 mean fitness return of each evaluation's episodes (``env.fitness``'s
    weights: what ``run.fitness`` ranks; -inf if it was non-finite; NaN = unused slot);
    train_returns (H,) f32 their mean training return (the reward TD3 learns from; the same
    numbers where the fitness weights are the training's); steps (H,) int32 env steps at the
    evaluation (-1 = unused); count () int32 number of evaluations so far (may exceed H);
    best () f32 running max of the fitness returns over all of them.
    """

    returns: jax.Array
    steps: jax.Array
    count: jax.Array
    best: jax.Array
    train_returns: jax.Array


def init_history(length: int) -> EvalHistory:
    return EvalHistory(returns=jnp.full((length,), jnp.nan, jnp.float32),
                       steps=jnp.full((length,), -1, jnp.int32),
                       count=jnp.zeros((), jnp.int32),
                       best=jnp.full((), -jnp.inf, jnp.float32),
                       train_returns=jnp.full((length,), jnp.nan, jnp.float32))


def _finite_or_minus_inf(ret):
    return jnp.where(jnp.isfinite(ret), ret, -jnp.inf).astype(jnp.float32)


def record_eval(history: EvalHistory, ret, env_steps, train_ret=None) -> EvalHistory:
    """Append one evaluation: its fitness return ``ret`` and its training return ``train_ret``
    (None: the same; non-finite returns are recorded as -inf)."""
    ret = _finite_or_minus_inf(ret)
    train_ret = ret if train_ret is None else _finite_or_minus_inf(train_ret)
    i = history.count % history.returns.shape[-1]
    return EvalHistory(returns=history.returns.at[i].set(ret),
                       steps=history.steps.at[i].set(jnp.asarray(env_steps, jnp.int32)),
                       count=history.count + 1,
                       best=jnp.maximum(history.best, ret),
                       train_returns=history.train_returns.at[i].set(train_ret))


def record_lanes(history: EvalHistory, ordinal, ret, steps, ended, started, train_ret=None) -> EvalHistory:
    """Write the evaluations of the lane slots that ``ended`` (K,) — evaluation number
    ``ordinal`` (K,), mean fitness return ``ret`` and training return ``train_ret`` (None: the
    same), taken at env step ``steps`` — into the ring at ``ordinal % H``, as
    :func:`record_eval` would have in order. ``count`` becomes the number of evaluations
    before the oldest still running (``started`` when none runs), so the history reads
    chronologically at any time (one that ended early waits, unheld, for its elders)."""
    H = history.returns.shape[-1]
    ret = _finite_or_minus_inf(ret)
    train_ret = ret if train_ret is None else _finite_or_minus_inf(train_ret)
    i = jnp.where(ended, ordinal % H, H)  # H is out of range: dropped
    running = (ordinal >= 0) & ~ended
    count = jnp.where(jnp.any(running), jnp.min(jnp.where(running, ordinal, started)), started)
    return EvalHistory(returns=history.returns.at[i].set(ret, mode="drop"),
                       steps=history.steps.at[i].set(jnp.asarray(steps, jnp.int32), mode="drop"),
                       count=count.astype(jnp.int32),
                       best=jnp.maximum(history.best, jnp.max(jnp.where(ended, ret, -jnp.inf))),
                       train_returns=history.train_returns.at[i].set(train_ret, mode="drop"))


@struct.dataclass
class EvalLanes:
    """Evaluations that ride along training (``td3.eval_lanes``): K slots of N =
    ``eval_episodes`` envs each, stepped in the same env step as the training envs. A slot holds
    a frozen copy of the actor taken when its evaluation started (at the start of a training
    chunk: where the sequential evaluation would have run); its envs run that copy's
    deterministic episodes from the fixed eval key; once all of them ended, their mean return is
    recorded as evaluation ``ordinal`` (:func:`record_lanes`) and the slot is free again.

    params: actor params, leaves (K, ...); env_state: the env's State, leaves (K * N, ...);
    ret (K * N,) f32 training returns so far; fitness_ret (K * N,) f32 the fitness returns so
    far (``env.fitness``) of the same episodes; alive (K * N,) bool episodes still running;
    ordinal (K,) int32 which evaluation a slot runs (-1: free); step (K,) int32 the env step its
    actor copy was taken at; started () int32 evaluations started so far."""

    params: Any
    env_state: Any
    ret: jax.Array
    fitness_ret: jax.Array
    alive: jax.Array
    ordinal: jax.Array
    step: jax.Array
    started: jax.Array
    obs_norm: Optional[Any] = None  # td3.obs_norm: each slot's frozen copy of the statistics (mean,
    #   std), leaves (K, obs), taken with its actor; None: raw observations


@struct.dataclass
class TrainState:
    """Everything one body's training carries (a pytree; vmap adds a (pop,) axis)."""

    agent: AgentState
    buffer: ReplayBuffer
    env_state: Any          # the env's State, leaves (E, ...)
    ep_return: jax.Array    # (E,) return of the running training episodes
    key: jax.Array          # PRNG key
    eval_key: jax.Array     # fixed PRNG key (cfg.eval_seed): every evaluation starts alike
    history: EvalHistory
    env_steps: jax.Array    # () int32 transitions collected per env-batch so far (E per step)
    num_updates: jax.Array  # () int32 critic updates done so far
    lanes: Optional[EvalLanes] = None  # td3.eval_lanes: the evaluations in flight; None: sequential
    nstep: Optional[Any] = None        # td3.n_step > 1: every env's last n steps (``nstep.Window``)
    expl_std: Optional[jax.Array] = None  # td3.expl_noise_range: (E,) each env's exploration std
    #   this episode; None: td3.expl_noise for all


def state_axes() -> TrainState:
    """vmap axes of a population TrainState: 0 everywhere but the shared counters."""
    return TrainState(agent=0, buffer=0, env_state=0, ep_return=0, key=0, eval_key=0,
                      history=0, env_steps=None, num_updates=None, lanes=0, nstep=0, expl_std=0)
