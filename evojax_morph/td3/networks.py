"""Actor, twin critics and the agent's parameter/optimiser state, for ONE body.

Shapes (B = any batch of observations; leading axes broadcast):
  Actor:        (B, obs), mask (act,)      -> (B, act) in [-1, 1], exactly 0 where mask == 0
  DoubleCritic: (B, obs), (B, act)         -> (2, B)  (Q1, Q2 as one batched network);
                td3.critic c51: (2, B, atoms), logits over the support (``Networks.support``)

Layers use PyTorch's default initialisation (uniform ±1/sqrt(fan_in) for weights and
biases), as Fujimoto's reference implementation does; ``td3.actor_out_scale`` draws the actor's
last layer as FastTD3 does (N(0, scale^2) weights, zero biases).
"""

from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple, Optional, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from evojax_morph.td3.config import TD3Config

_ACTIVATIONS: dict[str, Callable] = {
    "relu": nn.relu, "tanh": jnp.tanh, "elu": nn.elu, "gelu": nn.gelu, "silu": nn.silu,
}


def _uniform(bound: float):
    def init(key, shape, dtype=jnp.float32):
        return jax.random.uniform(key, shape, dtype, -bound, bound)
    return init


def _dense(features: int, fan_in: int, name: str, std: Optional[float] = None,
           bias: Optional[Callable] = None, dtype: Any = jnp.float32) -> nn.Dense:
    """nn.Dense with torch.nn.Linear's default init, or with ``std`` weights N(0, std^2) and
    zero biases (FastTD3's actor output layer), or zero weights and the biases ``bias`` gives
    (td3.c51_peak's output layer); computing in ``dtype``, its parameters float32."""
    if bias is not None:
        return nn.Dense(features, name=name, dtype=dtype, kernel_init=nn.initializers.zeros, bias_init=bias)
    if std is not None:
        return nn.Dense(features, name=name, dtype=dtype, kernel_init=nn.initializers.normal(std),
                        bias_init=nn.initializers.zeros)
    return nn.Dense(features, name=name, dtype=dtype,
                    kernel_init=nn.initializers.variance_scaling(1 / 3, "fan_in", "uniform"),
                    bias_init=_uniform(1 / math.sqrt(fan_in)))


class MLP(nn.Module):
    hidden: Sequence[int]
    out: int
    activation: str = "relu"
    layer_norm: bool = False  # LayerNorm before each hidden activation (as FastTD3's and CrossQ's critics)
    out_std: Optional[float] = None  # the output layer's init std; None: torch's default init
    out_bias: Optional[Callable] = None  # the output layer's bias init over zero weights (c51_peak)
    dtype: Any = jnp.float32  # td3.compute_dtype; the output is float32 whatever it is

    @nn.compact
    def __call__(self, x):
        act = _ACTIVATIONS[self.activation]
        for i, h in enumerate(self.hidden):
            x = _dense(h, x.shape[-1], f"hidden_{i}", dtype=self.dtype)(x)
            x = act(nn.LayerNorm(name=f"norm_{i}", dtype=self.dtype)(x) if self.layer_norm else x)
        # losses, TD targets and the tanh's gradient in float32 (mixed precision's usual split)
        return _dense(self.out, x.shape[-1], "out", self.out_std, self.out_bias, self.dtype)(x).astype(jnp.float32)


class Actor(nn.Module):
    """Deterministic policy ``tanh(MLP(obs)) * mask``: (..., obs), (act,) -> (..., act).

    Multiplying by the 0/1 mask makes padded action entries exactly 0 and stops every
    gradient through them.
    """

    hidden: Sequence[int]
    action_size: int
    activation: str = "relu"
    out_std: Optional[float] = None  # td3.actor_out_scale
    dtype: Any = jnp.float32  # td3.compute_dtype

    @nn.compact
    def __call__(self, obs, mask):
        mlp = MLP(self.hidden, self.action_size, self.activation, out_std=self.out_std, dtype=self.dtype, name="mlp")
        a = jnp.tanh(mlp(obs))
        return a * mask


class QNetwork(nn.Module):
    """One critic: (..., obs), (..., act) -> (...,), or with ``atoms`` > 1 (..., atoms) logits."""

    hidden: Sequence[int]
    activation: str = "relu"
    layer_norm: bool = False
    atoms: int = 1
    out_bias: Optional[Callable] = None  # td3.c51_peak: the logits' initial biases (weights zero)
    dtype: Any = jnp.float32  # td3.compute_dtype

    @nn.compact
    def __call__(self, obs, action):
        x = jnp.concatenate([obs, action], axis=-1)
        out = MLP(self.hidden, self.atoms, self.activation, self.layer_norm, out_bias=self.out_bias, dtype=self.dtype,
                  name="mlp")(x)
        return out[..., 0] if self.atoms == 1 else out


class DoubleCritic(nn.Module):
    """Twin critics as one module: params carry a leading ensemble axis of 2, so both
    critics run as one batched matmul. (..., obs), (..., act) -> (2, ...)."""

    hidden: Sequence[int]
    activation: str = "relu"
    layer_norm: bool = False
    atoms: int = 1
    out_bias: Optional[Callable] = None
    dtype: Any = jnp.float32  # td3.compute_dtype

    @nn.compact
    def __call__(self, obs, action):
        ensemble = nn.vmap(QNetwork, variable_axes={"params": 0}, split_rngs={"params": True},
                           in_axes=None, out_axes=0, axis_size=2)
        return ensemble(self.hidden, self.activation, self.layer_norm, self.atoms, self.out_bias, self.dtype,
                        name="ensemble")(obs, action)


class Networks(NamedTuple):
    actor: Actor
    critic: DoubleCritic
    actor_opt: optax.GradientTransformation
    critic_opt: optax.GradientTransformation
    support: Any = None  # td3.critic c51: (atoms,) the values the critics' probabilities are over

    def value(self, logits):
        """A c51 critic's expected value: (..., atoms) logits -> (...,)."""
        return jnp.sum(jax.nn.softmax(logits, axis=-1) * self.support, axis=-1)

    def q1(self, critic_params, obs, action):
        """Q1's value alone (half the work of ``critic.apply``): (..., obs), (..., act) -> (...,)."""
        p1 = jax.tree.map(lambda p: p[0], critic_params["params"]["ensemble"])
        c = self.critic
        out = QNetwork(c.hidden, c.activation, c.layer_norm, c.atoms, c.out_bias, c.dtype).apply({"params": p1}, obs,
                                                                                               action)
        return out if self.support is None else self.value(out)

    def values(self, critic_params, obs, action):
        """Both critics' values (expected values under c51): (..., obs), (..., act) -> (2, ...)."""
        out = self.critic.apply(critic_params, obs, action)
        return out if self.support is None else self.value(out)


def _adam(lr: float, max_grad_norm, weight_decay: float = 0.0) -> optax.GradientTransformation:
    # eps 1e-8 as torch.optim.Adam; adamw decays every leaf, as torch.optim.AdamW (FastTD3's)
    opt = optax.adamw(lr, weight_decay=weight_decay) if weight_decay > 0 else optax.adam(lr)
    if max_grad_norm is not None:
        opt = optax.chain(optax.clip_by_global_norm(max_grad_norm), opt)
    return opt


def peaked_logits(support, width: float) -> Callable:
    """td3.c51_peak's bias init: logits -|z| / (width dz) over the support (K,), so the untrained
    distribution is a two-sided exponential about the value 0, ``width`` atoms wide (and value
    about 0 whatever the support's middle). -> an initializer of shape (K,)."""
    dz = float(support[1] - support[0])
    logits = -np.abs(support) / (width * dz)  # host numbers: the initializer holds no traced array

    def init(key, shape, dtype=jnp.float32):
        return jnp.broadcast_to(jnp.asarray(logits, dtype), shape)
    return init


def make_networks(cfg: TD3Config, action_size: int) -> Networks:
    """Flax modules and optax optimisers for the config: what a learner builds once
    (``learner.Learner``) and everything of it closes over."""
    atoms = np.linspace(*cfg.support_range, cfg.num_atoms) if cfg.critic == "c51" else None
    support = None if atoms is None else jnp.asarray(atoms, jnp.float32)
    peak = None if atoms is None or cfg.c51_peak is None else peaked_logits(atoms, cfg.c51_peak)
    dtype = jnp.dtype(cfg.compute_dtype)
    return Networks(
        actor=Actor(tuple(cfg.hidden), action_size, cfg.activation, cfg.actor_out_scale, dtype),
        critic=DoubleCritic(cfg.critic_widths, cfg.activation, cfg.critic_layer_norm, cfg.critic_outputs, peak, dtype),
        actor_opt=_adam(cfg.actor_lr, cfg.max_grad_norm, cfg.weight_decay),
        critic_opt=_adam(cfg.critic_lr, cfg.max_grad_norm, cfg.weight_decay),
        support=support,
    )


@struct.dataclass
class AgentState:
    """Online and target parameters and Adam states of one body's agent (and, with
    ``td3.obs_norm``, the observation statistics its networks read their inputs through)."""

    actor_params: Any
    critic_params: Any  # leaves have a leading axis of 2 (the twin critics)
    target_actor_params: Any
    target_critic_params: Any
    actor_opt_state: Any
    critic_opt_state: Any
    obs_stats: Any = None  # td3.obs_norm: the running statistics the networks' inputs are normalised by
    #   (``obsnorm.Stats``, leaves (obs,)); here so they travel with the actor; None: raw observations


def init_agent(key: jax.Array, nets: Networks, obs_size: int, real=None) -> AgentState:
    """Fresh agent of the networks ``nets`` for observations of ``obs_size``; targets start
    as copies of the online networks. ``real``: (observations, actions) the body really has
    (its masks' sums; scalars, traced or not), or None for every entry: the first layers are
    drawn by those counts (:func:`first_layers_by`)."""
    action_size = nets.actor.action_size
    k_actor, k_critic = jax.random.split(key)
    obs = jnp.zeros((1, obs_size), jnp.float32)
    act = jnp.zeros((1, action_size), jnp.float32)
    actor_params = nets.actor.init(k_actor, obs, jnp.ones((action_size,)))
    critic_params = nets.critic.init(k_critic, obs, act)
    if real is not None:
        n_obs, n_act = real
        actor_params = first_layers_by(actor_params, jnp.sqrt(obs_size / n_obs))
        critic_params = first_layers_by(critic_params, jnp.sqrt((obs_size + action_size) / (n_obs + n_act)))
    return AgentState(
        actor_params=actor_params,
        critic_params=critic_params,
        target_actor_params=jax.tree.map(jnp.copy, actor_params),
        target_critic_params=jax.tree.map(jnp.copy, critic_params),
        actor_opt_state=nets.actor_opt.init(actor_params),
        critic_opt_state=nets.critic_opt.init(critic_params),
    )


def first_layers_by(params, scale):
    """``params`` with the first hidden layer's kernel and bias times ``scale``. PyTorch's init
    bound 1/sqrt(fan_in) counts a padded template's width, so a body with fewer real inputs would
    start with weights sqrt(width / real) times smaller than in its own template (the Ant in the
    paper cohort's 5 x 4: 2.7x), and how a body starts would depend on its cohort. Scaled, it
    starts as its own inputs give; the weights of padded inputs see only zeros."""
    def scaled(path, x):
        first = any(getattr(k, "key", None) == "hidden_0" for k in path)
        return x * scale.astype(x.dtype) if first else x
    return jax.tree_util.tree_map_with_path(scaled, params)


def param_count(obs_size: int, action_size: int, cfg: TD3Config) -> int:
    """Number of online parameters (actor + both critics) — for memory estimates."""
    def mlp(n_in, hidden, n_out, norm=False):
        sizes = (n_in, *hidden, n_out)
        return sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:])) + (2 * sum(hidden) if norm else 0)
    return (mlp(obs_size, cfg.hidden, action_size)
            + 2 * mlp(obs_size + action_size, cfg.critic_widths, cfg.critic_outputs, cfg.critic_layer_norm))


def polyak(target, online, tau: float):
    """target <- tau * online + (1 - tau) * target (leafwise)."""
    return jax.tree.map(lambda t, o: t + tau * (o - t), target, online)
