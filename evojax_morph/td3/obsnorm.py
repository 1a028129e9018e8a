"""Observation normalisation (``td3.obs_norm``) for ONE body: running mean and variance of its
training observations (Brax's ``running_statistics``, Welford's batched update), kept in the
agent (``AgentState.obs_stats``) so that it travels with the actor it was trained with (a
survivor's row, an inheriting child, a checkpoint).

Shapes: stats leaves (obs,) (a population adds (pop,)); observations (..., obs).

Padded observation entries are exactly 0 in every observation, so their mean and variance stay
exactly 0, their std is Brax's floor (1e-6) and (0 - 0) / 1e-6 is exactly 0 again: padding
stays padding after normalisation.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.training.acme import running_statistics as rs

Stats = rs.RunningStatisticsState
MeanStd = rs.NestedMeanStd


def init(obs_size: int) -> Stats:
    """No observation seen: mean 0, std 1 (normalising is the identity until the first update).
    Every leaf an array (Brax keeps ``std_eps`` a Python float, which vmap would leave without
    the population's axis)."""
    stats = rs.init_state(jnp.zeros((obs_size,), jnp.float32))
    return stats.replace(std_eps=jnp.zeros((), jnp.float32))


def update(stats: Stats, obs, valid) -> Stats:
    """``stats`` after the rows of ``obs`` (E, obs) where ``valid`` (E,) is true. Invalid rows
    (non-finite) weigh 0 and are zeroed first (0 x NaN is NaN); with no valid row at all the
    statistics are kept (Brax's update would divide by a zero count on the first step)."""
    w = valid.astype(jnp.float32)
    new = rs.update(stats, jnp.where(valid[:, None], obs, 0.0), weights=w)
    return jax.tree.map(lambda n, o: jnp.where(jnp.any(valid), n, o), new, stats)


def mean_std(stats: Stats) -> MeanStd:
    """What normalising needs of the statistics: their mean and std (a frozen copy's)."""
    return MeanStd(mean=stats.mean, std=stats.std)


def normalize(stats, obs):
    """(..., obs) -> (obs - mean) / std; ``stats`` a :data:`Stats` or :data:`MeanStd`."""
    return (obs - stats.mean) / stats.std


def finite_rows(obs) -> jax.Array:
    """(E, obs) -> (E,) bool: the rows that may enter the statistics."""
    return jnp.all(jnp.isfinite(obs), axis=-1)
