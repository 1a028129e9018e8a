"""Rows of a population TrainState moved between generations: the surgery the survivor
policies need (``loop/survivors.py``), kept beside the state it edits.

:func:`take` copies rows (agent, replay buffer, key) to the host, :func:`merge` writes them
over rows of a fresh state (a continued survivor: all three; an inheriting child: the
agent only), :func:`redo_first_eval` replaces the t = 0 evaluation the fresh agents got
with the carried agents' own; :func:`take_agents` copies agents alone. A state sharded
over devices stays laid out as the compiled step expects.
"""

from __future__ import annotations

from typing import Dict

import jax
import numpy as np

# Carried rows of --run.survivors continue: {row index: (agent, buffer, key data) of that body}
# (an inheriting child's: (agent,))
Carried = Dict[int, tuple]


def parts(state):
    """What a carried row holds of a population TrainState: (agent, buffer, key data)."""
    return (state.agent, state.buffer, jax.random.key_data(state.key))


def take(state, indices) -> Carried:
    """Rows ``indices`` of a population TrainState (leading pop axis) -> host numpy."""
    idx = np.array(sorted(indices), dtype=np.int32)
    rows = jax.device_get(jax.tree.map(lambda x: x[idx], parts(state)))  # only these rows leave the device
    return {int(i): jax.tree.map(lambda x: np.asarray(x[k]), rows) for k, i in enumerate(idx)}


def merge(state, carried: Carried):
    """``state`` with the carried rows written over rows ``carried.keys()``: a row of
    ``(agent, buffer, key data)`` (a continued survivor) replaces all three, a row of
    ``(agent,)`` (an inheriting child, ``survivors.Inherit``) the agent only."""
    if not carried:
        return state
    full = {i: row for i, row in carried.items() if len(row) == 3}
    if full:
        idx = np.array(sorted(full))
        rows = [full[i] for i in idx]
        agent, buffer, key_data = jax.tree.map(lambda x, *r: _keep_sharding(x.at[idx].set(np.stack(r)), x),
                                               parts(state), *rows)
        key = _keep_sharding(jax.random.wrap_key_data(key_data, impl=jax.random.key_impl(state.key)), state.key)
        state = state.replace(agent=agent, buffer=buffer, key=key)
    agents = {i: row[0] for i, row in carried.items() if len(row) == 1}
    if agents:
        idx = np.array(sorted(agents))
        agent = jax.tree.map(lambda x, *r: _keep_sharding(x.at[idx].set(np.stack(r)), x), state.agent,
                             *[agents[i] for i in idx])
        state = state.replace(agent=agent)
    return state


def _keep_sharding(new, old):
    """``new`` laid out as ``old`` (a population sharded over devices stays as the compiled
    step expects it)."""
    return jax.device_put(new, old.sharding)


def redo_first_eval(state, indices, returns, train_returns=None):
    """Overwrite the t = 0 evaluation of rows ``indices`` (made by init with the fresh agent)
    with the evaluation of the carried agent: ``returns`` (P,) its fitness returns,
    ``train_returns`` (P,) its training returns (None: the same)."""
    if len(indices) == 0:
        return state
    idx = np.array(sorted(indices))
    finite = lambda x: jax.numpy.where(jax.numpy.isfinite(x[idx]), x[idx], -jax.numpy.inf)  # noqa: E731
    r = finite(returns)
    t = r if train_returns is None else finite(train_returns)
    h = state.history
    return state.replace(history=h.replace(returns=_keep_sharding(h.returns.at[idx, 0].set(r), h.returns),
                                           best=_keep_sharding(h.best.at[idx].set(r), h.best),
                                           train_returns=_keep_sharding(h.train_returns.at[idx, 0].set(t),
                                                                        h.train_returns)))


def take_agents(state, indices) -> dict:
    """The agents of rows ``indices`` of a population TrainState -> {row: agent} on the host
    (numpy; the buffers stay on the device)."""
    idx = np.array(sorted(indices), dtype=np.int32)
    if len(idx) == 0:
        return {}
    rows = jax.device_get(jax.tree.map(lambda x: x[idx], state.agent))
    return {int(i): jax.tree.map(lambda x: np.asarray(x[k]), rows) for k, i in enumerate(idx)}
