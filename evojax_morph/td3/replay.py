"""Device ring-buffer replay for ONE body (vmap it for a population), and memory checks.

Layout (N = buffer_size, storage dtype S = cfg.storage_dtype):
  obs (N, obs) S, action (N, act) S, reward (N,) f32, next_obs (N, obs) S,
  terminated (N,) bool, plus ptr () int32 (next write slot) and count () int32;
  with td3.n_step > 1 also discount (N,) f32, each n-step transition's bootstrap factor.

``add`` writes the E transitions of one vector step; rows flagged invalid (non-finite
obs/reward/action from the env) are dropped without touching the buffer, the valid ones
are packed contiguously at ``ptr`` (wrapping around). ``sample`` draws uniformly with
replacement from the ``count`` filled rows and returns float32.
"""

from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp
from flax import struct

from evojax_morph.td3.config import TD3Config
from evojax_morph.td3.networks import param_count

_DTYPES = {"float32": jnp.float32, "bfloat16": jnp.bfloat16}
_ITEMSIZE = {"float32": 4, "bfloat16": 2}


@struct.dataclass
class Transition:
    """A batch of transitions; leading axis B (or N in the buffer)."""

    obs: jax.Array          # (B, obs)
    action: jax.Array       # (B, act)
    reward: jax.Array       # (B,)
    next_obs: jax.Array     # (B, obs) true next observation (before any auto-reset)
    terminated: jax.Array   # (B,) 1 = true terminal (no bootstrap); truncation is 0
    discount: Optional[jax.Array] = None  # (B,) f32 bootstrap factor of an n-step transition
    #   (discount^steps, ``td3/nstep.py``); None: one step, the config's discount


@struct.dataclass
class ReplayBuffer:
    data: Transition        # arrays of length N
    ptr: jax.Array          # () int32, next write position
    count: jax.Array        # () int32, filled rows (<= N)

    @property
    def capacity(self) -> int:
        return self.data.reward.shape[-1]


def init_buffer(capacity: int, obs_size: int, action_size: int,
                storage_dtype: str = "float32", n_step: int = 1) -> ReplayBuffer:
    """An empty buffer of ``capacity`` rows (n_step > 1: with the discount column)."""
    dt = _DTYPES[storage_dtype]
    data = Transition(
        obs=jnp.zeros((capacity, obs_size), dt),
        action=jnp.zeros((capacity, action_size), dt),
        reward=jnp.zeros((capacity,), jnp.float32),
        next_obs=jnp.zeros((capacity, obs_size), dt),
        terminated=jnp.zeros((capacity,), jnp.bool_),
        discount=jnp.zeros((capacity,), jnp.float32) if n_step > 1 else None,
    )
    return ReplayBuffer(data, jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def is_finite(tr: Transition) -> jax.Array:
    """(E,) bool: every field of the row is finite."""
    ok = jnp.isfinite(tr.reward) & jnp.isfinite(tr.terminated.astype(jnp.float32))
    if tr.discount is not None:
        ok = ok & jnp.isfinite(tr.discount)
    for x in (tr.obs, tr.action, tr.next_obs):
        ok = ok & jnp.all(jnp.isfinite(x), axis=-1)
    return ok


def add(buffer: ReplayBuffer, batch: Transition, valid: Optional[jax.Array] = None) -> ReplayBuffer:
    """Append the E rows of ``batch`` where ``valid`` (E,) is true; drop the rest.

    Valid rows go to slots ``(ptr + rank) % N`` (rank among valid rows); invalid rows are
    scattered out of bounds and discarded, so they never overwrite stored data.
    """
    cap = buffer.capacity
    e = batch.reward.shape[0]
    valid = jnp.ones((e,), jnp.bool_) if valid is None else valid.astype(jnp.bool_)
    rank = jnp.cumsum(valid.astype(jnp.int32)) - 1
    idx = jnp.where(valid, (buffer.ptr + rank) % cap, cap)  # cap = out of bounds -> dropped
    n = jnp.sum(valid.astype(jnp.int32))
    data = jax.tree.map(lambda d, x: d.at[idx].set(x.astype(d.dtype), mode="drop"),
                        buffer.data, batch)
    return ReplayBuffer(data=data, ptr=(buffer.ptr + n) % cap,
                        count=jnp.minimum(buffer.count + n, cap))


def sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> Transition:
    """Uniform sample with replacement from the filled rows, cast to float32 -> (B, ...).

    With an empty buffer this returns row 0 (zeros); callers must not learn from it
    (the learner skips updates while ``count == 0``).
    """
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.count, 1))
    return jax.tree.map(lambda d: jnp.take(d, idx, axis=0).astype(jnp.float32), buffer.data)


# ---- memory accounting ---------------------------------------------------------------

def bytes_per_transition(obs_size: int, action_size: int, cfg: TD3Config) -> int:
    """Bytes one stored transition takes: 2 obs + action in storage dtype, f32 reward,
    bool terminal flag (n_step > 1: and an f32 discount)."""
    s = _ITEMSIZE[cfg.storage_dtype]
    return (2 * obs_size + action_size) * s + 4 + 1 + (4 if cfg.n_step > 1 else 0)


def agent_bytes(obs_size: int, action_size: int, cfg: TD3Config) -> int:
    """Bytes of one body's agent: online + target params and two Adam moments (f32)."""
    return 4 * 4 * param_count(obs_size, action_size, cfg)


def _fmt_gb(b: float) -> str:
    gb = b / 1e9
    return f"{gb:.3g} GB" if gb < 100 else f"{gb:,.0f} GB"


def device_memory(device=None) -> tuple[int, str]:
    """(bytes usable by JAX on ``device``, its name). GPU: the allocator's bytes_limit;
    CPU (no memory_stats): physical RAM."""
    import os
    device = device or jax.devices()[0]
    stats = None
    try:
        stats = device.memory_stats()
    except Exception:  # noqa: BLE001 - some backends do not implement it
        stats = None
    if stats and "bytes_limit" in stats:
        return int(stats["bytes_limit"]), str(device)
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")), str(device)


def check_memory(num_bodies: int, obs_size: int, action_size: int, cfg: TD3Config,
                 device_bytes: Optional[int] = None, *, device=None,
                 fraction: float = 0.9) -> int:
    """Raise ValueError before allocation if the population's replay buffers and agents
    won't fit in ``fraction`` of ``device_bytes`` (default: queried from ``device``).

    Returns the bytes needed. The message says how many bodies fit and the largest
    ``td3.buffer_size`` that fits, e.g.::

        256 bodies × 1,000,000 transitions × 1,234 B = 316 GB (+ 0.5 GB networks) >
        72 GB usable (90% of 80 GB on cuda:0); at most 58 bodies fit; lower
        td3.buffer_size to ≤ 219,000 or use storage bfloat16
    """
    if device_bytes is None:
        device_bytes, name = device_memory(device)
    else:
        name = str(device) if device is not None else str(jax.devices()[0])
    bpt = bytes_per_transition(obs_size, action_size, cfg)
    per_agent = agent_bytes(obs_size, action_size, cfg)
    buf = num_bodies * cfg.buffer_size * bpt
    nets = num_bodies * per_agent
    need = buf + nets
    usable = int(device_bytes * fraction)
    if need <= usable:
        return need
    per_body = cfg.buffer_size * bpt + per_agent
    max_bodies = usable // per_body
    max_buf = max(0, (usable - nets) // (num_bodies * bpt))
    if max_buf >= 1000:
        max_buf = max_buf // 1000 * 1000
    msg = (f"{num_bodies} bodies × {cfg.buffer_size:,} transitions × {bpt:,} B = "
           f"{_fmt_gb(buf)} (+ {_fmt_gb(nets)} networks) > {_fmt_gb(usable)} usable "
           f"({fraction:.0%} of {_fmt_gb(device_bytes)} on {name}); "
           f"at most {max_bodies} bodies fit; lower td3.buffer_size to ≤ {max_buf:,}")
    if cfg.storage_dtype == "float32":
        msg += " or use storage bfloat16"
    raise ValueError(msg)
