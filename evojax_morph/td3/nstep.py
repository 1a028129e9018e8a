"""n-step transitions (``td3.n_step`` = n > 1) for ONE body, built while collecting: every env
keeps a window of its last n one-step transitions, and each vector step emits, per env, the
n-step transition of the window's oldest step t into the replay:

    R = sum_{k <= m} discount^k r_{t+k},   next_obs = s'_{t+m},
    terminated = terminated_{t+m},          bootstrap discount = discount^(m + 1),

where m < n is the last step of the window before (and including) the first that ended an
episode. A termination stops the sum and does not bootstrap; a time-limit truncation stops it
and still bootstraps from that step's true final observation (its ``terminated`` is 0). Every
transition is emitted exactly once, n - 1 vector steps late; an episode's ending needs no flush,
since the next episode's steps push the old ones out. A window whose summed part holds a
non-finite entry emits a non-finite transition, which the replay drops.

Shapes (E = envs, n = cfg.n_step): window leaves (E, n, ...), slot n - 1 the newest.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from evojax_morph.td3.replay import Transition


@struct.dataclass
class Window:
    """The last n one-step transitions of every env: ``step`` (a Transition, leaves (E, n, ...)),
    ``ended`` (E, n) bool the episode ended at that step (terminated or truncated), ``filled``
    (E, n) bool the slot holds a transition (false until n vector steps were collected)."""

    step: Transition
    ended: jax.Array
    filled: jax.Array


def init_window(n: int, num_envs: int, obs_size: int, action_size: int) -> Window:
    z = lambda *shape: jnp.zeros((num_envs, n, *shape), jnp.float32)  # noqa: E731
    return Window(step=Transition(obs=z(obs_size), action=z(action_size), reward=z(), next_obs=z(obs_size),
                                  terminated=z()),
                  ended=jnp.zeros((num_envs, n), bool), filled=jnp.zeros((num_envs, n), bool))


def push(window: Window, tr: Transition, ended) -> Window:
    """The window after one vector step: ``tr`` (leaves (E, ...)), ``ended`` (E,) in the newest slot."""
    roll = lambda w, x: jnp.concatenate([w[:, 1:], x[:, None].astype(w.dtype)], axis=1)  # noqa: E731
    return Window(step=jax.tree.map(roll, window.step, tr), ended=roll(window.ended, ended),
                  filled=roll(window.filled, jnp.ones_like(ended, bool)))


def oldest(window: Window, discount: float) -> tuple[Transition, jax.Array]:
    """The n-step transition of every env's oldest step (leaves (E, ...), ``discount`` set: the
    bootstrap factor discount^(m + 1)) and (E,) whether that slot holds one."""
    s, n = window.step, window.ended.shape[1]
    ended_before = jnp.cumsum(window.ended, axis=1) - window.ended  # episode ends strictly before k
    summed = ended_before == 0                                       # (E, n): a prefix of the window
    powers = discount ** jnp.arange(n, dtype=jnp.float32)
    ret = jnp.sum(jnp.where(summed, powers * s.reward, 0.0), axis=1)  # where: a NaN past the end stays out
    last = jnp.sum(summed, axis=1) - 1                               # m
    at_last = lambda x: jnp.take_along_axis(x, last.reshape((-1, 1) + (1,) * (x.ndim - 2)), axis=1)[:, 0]  # noqa: E731
    tr = Transition(obs=s.obs[:, 0], action=s.action[:, 0], reward=ret, next_obs=at_last(s.next_obs),
                    terminated=at_last(s.terminated), discount=discount ** (last + 1).astype(jnp.float32))
    return tr, window.filled[:, 0]
