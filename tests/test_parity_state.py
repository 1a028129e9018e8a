"""benchmarks/parity.py's saved training state reads back leaf for leaf, whatever the dtype:
the fast recipe stores its replay in bfloat16, which .npz keeps as raw 2-byte void."""

import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))
import parity  # noqa: E402


@struct.dataclass
class _Buffer:
    data: dict
    count: jax.Array


@struct.dataclass
class _State:
    buffer: _Buffer
    weights: jax.Array
    key: jax.Array


def _state(seed: int, filled: int) -> _State:
    rng = np.random.default_rng(seed)
    obs = jnp.asarray(rng.normal(size=(2, 8, 3)), jnp.bfloat16)  # (P, N, obs)
    reward = jnp.asarray(rng.normal(size=(2, 8)), jnp.float32)
    return _State(_Buffer({"obs": obs, "reward": reward}, jnp.asarray([filled, filled - 1], jnp.int32)),
                  jnp.asarray(rng.normal(size=(2, 4)), jnp.float32),
                  jax.random.split(jax.random.key(seed), 2))


def test_a_bfloat16_replay_and_keys_round_trip(tmp_path):
    saved = _state(0, filled=5)
    path = str(tmp_path / "state.npz")
    parity.save_state(path, saved, {"evals": 3})
    fresh = _state(1, filled=0)  # same shapes and dtypes, other values
    back, meta = parity.load_state(path, fresh)
    assert meta == {"evals": 3}
    assert back.buffer.data["obs"].dtype == jnp.bfloat16
    np.testing.assert_array_equal(np.asarray(back.buffer.data["obs"][:, :5], np.float32),
                                  np.asarray(saved.buffer.data["obs"][:, :5], np.float32))
    # rows past every body's count are not saved: they keep the fresh state's
    np.testing.assert_array_equal(np.asarray(back.buffer.data["obs"][:, 5:], np.float32),
                                  np.asarray(fresh.buffer.data["obs"][:, 5:], np.float32))
    np.testing.assert_array_equal(back.weights, saved.weights)
    np.testing.assert_array_equal(jax.random.key_data(back.key), jax.random.key_data(saved.key))
