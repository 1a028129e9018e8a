"""Survivors that continue training (``--run.survivors continue``).

A survivor keeps what it learned: its actor, critics, target networks, optimiser states,
replay buffer and PRNG key are carried from its row of one generation's TrainState into
its row of the next. Its evaluation history starts afresh (fitness comes from the new
generation's evaluations) and its envs are reset, as every body's are.

Between generations the carried rows live on the host as numpy arrays, and are saved next
to the checkpoint (``survivors_gen{G}.npz``, plain arrays, loaded without pickle) so a
resumed run continues them exactly.
"""

from __future__ import annotations

import os
from typing import Dict

import jax
import numpy as np

# Carried rows: {individual index: (agent, buffer, key data) of that body, numpy leaves}
Carried = Dict[int, tuple]


def _parts(state):
    return (state.agent, state.buffer, jax.random.key_data(state.key))


def take(state, indices) -> Carried:
    """Rows ``indices`` of a population TrainState (leading pop axis) -> host numpy."""
    idx = np.array(sorted(indices), dtype=np.int32)
    rows = jax.device_get(jax.tree.map(lambda x: x[idx], _parts(state)))  # only these rows leave the device
    return {int(i): jax.tree.map(lambda x: np.asarray(x[k]), rows) for k, i in enumerate(idx)}


def merge(state, carried: Carried):
    """``state`` with the carried rows written over rows ``carried.keys()``."""
    if not carried:
        return state
    idx = np.array(sorted(carried))
    rows = [carried[i] for i in idx]
    agent, buffer, key_data = jax.tree.map(lambda x, *r: _keep_sharding(x.at[idx].set(np.stack(r)), x),
                                           _parts(state), *rows)
    key = _keep_sharding(jax.random.wrap_key_data(key_data, impl=jax.random.key_impl(state.key)), state.key)
    return state.replace(agent=agent, buffer=buffer, key=key)


def _keep_sharding(new, old):
    # a population sharded over devices stays laid out as the compiled step expects
    return jax.device_put(new, old.sharding)


def redo_first_eval(state, indices, returns):
    """Overwrite the t = 0 evaluation of rows ``indices`` (made by init with the fresh agent)
    with ``returns`` (P,), the evaluation of the carried agent."""
    if len(indices) == 0:
        return state
    idx = np.array(sorted(indices))
    r = jax.numpy.where(jax.numpy.isfinite(returns[idx]), returns[idx], -jax.numpy.inf)
    h = state.history
    returns = _keep_sharding(h.returns.at[idx, 0].set(r), h.returns)
    return state.replace(history=h.replace(returns=returns, best=_keep_sharding(h.best.at[idx].set(r), h.best)))


def path(run_dir: str, generation: int) -> str:
    return os.path.join(run_dir, f"survivors_gen{generation:03d}.npz")


def save(run_dir: str, generation: int, carried: Carried) -> None:
    """Write the rows that generation ``generation`` continues from (atomically)."""
    arrays = {}
    for i, parts in carried.items():
        for k, leaf in enumerate(jax.tree.leaves(parts)):
            arrays[f"{i}/{k}"] = leaf
    target = path(run_dir, generation)
    tmp = f"{target}.tmp{os.getpid()}.npz"
    np.savez(tmp, **arrays)
    os.replace(tmp, target)


def load(run_dir: str, generation: int, like_state) -> Carried:
    """Read what :func:`save` wrote; ``like_state`` (a population TrainState of the same
    config) gives the tree structure."""
    treedef = jax.tree.structure(_parts(like_state))
    with np.load(path(run_dir, generation), allow_pickle=False) as z:
        index = sorted({int(name.split("/")[0]) for name in z.files})
        n = treedef.num_leaves
        return {i: jax.tree.unflatten(treedef, [z[f"{i}/{k}"] for k in range(n)]) for i in index}


def remove_older(run_dir: str, generation: int) -> None:
    """Delete the carried rows of generations before ``generation`` (the checkpoint has moved on)."""
    for name in os.listdir(run_dir):
        if name.startswith("survivors_gen") and name.endswith(".npz") and name[13:16].isdigit():
            if int(name[13:16]) < generation:
                os.remove(os.path.join(run_dir, name))
