"""continuation.py: survivors' rows taken from a population state, merged into a fresh
one, and saved / loaded without pickle, exactly."""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from evojax_morph import continuation


@struct.dataclass
class _State:  # the fields of td3.TrainState that continuation touches
    agent: dict
    buffer: tuple
    key: jax.Array
    history: object = None


def _state(seed: int, pop: int = 4) -> _State:
    k = jax.random.key(seed)
    a, b = jax.random.split(k)
    return _State(agent={"w": jax.random.normal(a, (pop, 3, 2)), "step": jnp.arange(pop) + seed},
                  buffer=(jax.random.normal(b, (pop, 5)), jnp.full((pop,), seed, jnp.int32)),
                  key=jax.random.split(k, pop))


def test_take_merge_save_load_round_trip(tmp_path):
    old, fresh = _state(1), _state(2)
    carried = continuation.take(old, [3, 1])
    merged = continuation.merge(fresh, carried)
    for leaf_m, leaf_o, leaf_f in zip(jax.tree.leaves(continuation._parts(merged)),
                                      jax.tree.leaves(continuation._parts(old)),
                                      jax.tree.leaves(continuation._parts(fresh))):
        np.testing.assert_array_equal(np.asarray(leaf_m)[[1, 3]], np.asarray(leaf_o)[[1, 3]])
        np.testing.assert_array_equal(np.asarray(leaf_m)[[0, 2]], np.asarray(leaf_f)[[0, 2]])
    # the carried keys draw the same numbers as the old ones
    assert np.array_equal(jax.random.uniform(merged.key[3]), jax.random.uniform(old.key[3]))

    continuation.save(str(tmp_path), 5, carried)
    loaded = continuation.load(str(tmp_path), 5, fresh)
    assert sorted(loaded) == [1, 3]
    for i in (1, 3):
        for x, y in zip(jax.tree.leaves(loaded[i]), jax.tree.leaves(carried[i])):
            np.testing.assert_array_equal(x, y)
    with np.load(continuation.path(str(tmp_path), 5), allow_pickle=False) as z:
        assert len(z.files) == 2 * 5  # per body: w, step, two buffer arrays, key data
    continuation.save(str(tmp_path), 6, carried)
    continuation.remove_older(str(tmp_path), 6)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["survivors_gen006.npz"]
