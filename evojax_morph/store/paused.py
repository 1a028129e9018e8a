"""A whole training state on disk: what a generation stopped between its evaluation chunks
(``--max-wall``, Ctrl-C) keeps in ``gen_GGG/paused.npz``, so that ``--resume`` continues it
from the chunk it stopped after instead of training it again from the start; and what
``benchmarks/parity.py`` saves between GPU calls.

Everything of the state is kept: the agents and optimisers, the filled part of the replay (a
buffer of 1e6 rows holding 200k transitions saves 200k), the env states, the evaluation lanes
and history, and the PRNG keys as their raw data. So the curve of a resumed generation is the
one an uninterrupted one would have written. The file can be large (the replay: GBs for the
``paper`` preset on a GPU) and is written to a temporary name first and renamed, so a stop
while it is written leaves the old file or none, never a part of one.
"""

from __future__ import annotations

import json
import os

import numpy as np

META = "__meta__"
KEY_SUFFIX = "#key"  # PRNG keys are saved as their key data
REPLAY_ROWS = ".buffer.data"  # leaves (bodies, capacity, ...): rows past every body's count are unused


def named_leaves(state) -> tuple[list[str], list]:
    """(jax.tree_util.keystr of every leaf's path, the leaves): the names a saved state's arrays have."""
    import jax

    flat, _ = jax.tree_util.tree_flatten_with_path(state)
    return [jax.tree_util.keystr(p) for p, _ in flat], [x for _, x in flat]


def save(path: str, state, meta: dict) -> int:
    """``state`` (a TrainState) and ``meta`` (JSON) to ``path``, atomically. -> bytes written."""
    import jax

    names, leaves = named_leaves(jax.device_get(state))
    filled = int(np.max(np.asarray(state.buffer.count)))
    arrays = {}
    for name, x in zip(names, leaves):
        if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key):
            name, x = name + KEY_SUFFIX, jax.random.key_data(x)
        elif name.startswith(REPLAY_ROWS):
            x = x[:, :filled]
        arrays[name] = np.asarray(x)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp.npz"  # numpy.savez adds .npz to a name without it
    np.savez(tmp, **{META: np.array(json.dumps(meta))}, **arrays)
    os.replace(tmp, path)
    return os.path.getsize(path)


def read_meta(path: str) -> dict:
    """The meta :func:`save` stored, without reading the arrays."""
    with np.load(path) as z:
        return json.loads(str(z[META]))


def load(path: str, fresh, renamed: dict | None = None):
    """(state, meta): ``fresh`` (a TrainState of the same config, from ``init``) with every leaf
    replaced by the saved one, placed as ``fresh``'s leaves are (its devices and sharding).
    ``renamed``: {leaf name now: its name in older files}."""
    import jax
    import jax.numpy as jnp

    renamed = renamed or {}

    def saved_as(a: np.ndarray, like) -> jax.Array:
        # npz keeps bfloat16 (the parallel recipes' replay) as raw 2-byte void: read it back as bfloat16
        return jnp.asarray(a.view(like.dtype) if a.dtype.kind == "V" else a, dtype=like.dtype)

    with np.load(path) as z:
        meta = json.loads(str(z[META]))
        names, leaves = named_leaves(fresh)
        out = []
        for name, x in zip(names, leaves):
            if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key):
                out.append(jax.random.wrap_key_data(jnp.asarray(z[name + KEY_SUFFIX]), impl=jax.random.key_impl(x)))
            elif name.startswith(REPLAY_ROWS):
                saved = saved_as(z[name], x)
                out.append(x.at[:, : saved.shape[1]].set(saved))
            else:
                name = name if name in z or name not in renamed else renamed[name]
                out.append(saved_as(z[name], x).reshape(x.shape))
    # placed as jit's outputs are: an argument placed otherwise is another cache entry (in
    # memory and on disk), so the first chunk after a resume would compile again. Over a mesh
    # they are committed to their shardings; on one device they are not, and a committed copy
    # (device_put to the same device) is such another entry.
    placed = [jax.device_put(y, x.sharding) if x.committed else y for y, x in zip(out, leaves)]
    return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(fresh), placed), meta
