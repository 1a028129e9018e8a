"""TD3 losses for ONE body (B = batch, A = action size), made once over the body's networks
(:func:`make_losses`).

Critic: clipped double-Q with target policy smoothing,
    a' = clip(pi_targ(s') + clip(N(0, policy_noise), ±noise_clip) * mask, -1, 1)
    y  = r + discount * (1 - terminated) * min(Q1'(s', a'), Q2'(s', a'))
    L  = mean((Q1(s, a) - y)^2) + mean((Q2(s, a) - y)^2)
``terminated`` excludes time-limit truncation, so truncated transitions bootstrap. An n-step
batch (``td3.n_step``) carries its own bootstrap factor per row (``batch.discount``: discount^m,
m <= n the steps it sums), which replaces ``discount``.
Actor: L = -mean(Q1(s, pi(s))); ``td3.actor_q`` min: -mean(min(Q1, Q2)(s, pi(s))) (FastTD3's),
mean: -mean((Q1 + Q2)(s, pi(s)) / 2).

Distributional critics (``td3.critic`` c51, FastTD3's): each critic gives logits over the
``num_atoms`` values of the support z in [v_min, v_max], Q = sum softmax(logits) * z. The target
is each target critic's distribution at (s', a') projected onto the support after
z -> r + bootstrap * z (:func:`project`; bootstrap = discount^m (1 - terminated)), the one whose
value is lower taken for every sample (the clipped double-Q choice, made on the projected
distributions as FastTD3 makes it); both critics minimise its cross-entropy, summed as the
scalar critics' squared errors are. Truncation bootstraps here too (only ``terminated`` zeroes
the bootstrap). The actor ascends Q1's expected value, as Fujimoto's, unless ``td3.actor_q``
says otherwise (FastTD3's ascends the lower of both critics' values: ``min``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from evojax_morph.td3.config import TD3Config
from evojax_morph.td3.networks import Networks
from evojax_morph.td3.replay import Transition


def td_target(reward, terminated, next_q1, next_q2, discount):
    """(B,) x4 -> (B,): r + discount * (1 - terminated) * min(Q1', Q2'); ``discount`` a float
    or (B,)."""
    return reward + discount * (1.0 - terminated) * jnp.minimum(next_q1, next_q2)


def bootstrap_discount(batch: Transition, cfg: TD3Config):
    """The factor of the next state's value: the batch's own (n-step, (B,)) or cfg.discount."""
    return cfg.discount if batch.discount is None else batch.discount


def target_action(next_pi, key, mask, policy_noise: float, noise_clip: float):
    """Smoothed target action (B, A): clip(pi' + clip(eps, ±noise_clip) * mask, -1, 1)."""
    eps = jnp.clip(jax.random.normal(key, next_pi.shape, next_pi.dtype) * policy_noise,
                   -noise_clip, noise_clip)
    return jnp.clip(next_pi + eps * mask, -1.0, 1.0)


def project(probs, reward, bootstrap, support):
    """C51's projection: the distribution ``probs`` (B, K) over ``support`` (K,) moved by z ->
    reward + bootstrap * z ((B,) each), clipped into the support's range, and split back onto its
    atoms, each moved atom between its two neighbours in proportion to its distance (all of it
    on one where it lands on an atom). -> (B, K), rows summing to 1."""
    k = support.shape[0]
    v_min, v_max = support[0], support[-1]
    dz = (v_max - v_min) / (k - 1)
    z = jnp.clip(reward[:, None] + bootstrap[:, None] * support[None], v_min, v_max)
    b = (z - v_min) / dz                                     # (B, K) position in atoms
    lo, hi = jnp.floor(b), jnp.ceil(b)
    exact = lo == hi
    w_lo = probs * jnp.where(exact, 1.0, hi - b)
    w_hi = probs * jnp.where(exact, 0.0, b - lo)
    lo, hi = lo.astype(jnp.int32).clip(0, k - 1), hi.astype(jnp.int32).clip(0, k - 1)

    def one(lo, hi, w_lo, w_hi):
        return jnp.zeros((k,), probs.dtype).at[lo].add(w_lo).at[hi].add(w_hi)
    return jax.vmap(one)(lo, hi, w_lo, w_hi)


def c51_target(nets: Networks, next_logits, reward, bootstrap):
    """(2, B, K) target critics' logits at (s', a') -> (B, K): both projected (:func:`project`),
    for each sample the one of lower value."""
    p = jax.nn.softmax(next_logits, axis=-1)
    proj = jax.vmap(project, in_axes=(0, None, None, None))(p, reward, bootstrap, nets.support)
    value = jnp.sum(proj * nets.support, axis=-1)            # (2, B)
    return jnp.where((value[0] < value[1])[:, None], proj[0], proj[1])


def actor_value(nets: Networks, actor_q: str, critic_params, obs, action):
    """The value the actor ascends (``td3.actor_q``): (B, obs), (B, act) -> (B,). q1 runs Q1
    alone (half the work); min and mean both critics."""
    if actor_q == "q1":
        return nets.q1(critic_params, obs, action)
    q = nets.values(critic_params, obs, action)               # (2, B)
    return jnp.minimum(q[0], q[1]) if actor_q == "min" else q.mean(axis=0)


def make_losses(nets: Networks, cfg: TD3Config):
    """(critic_loss, actor_loss) of one body, closing over its networks and config (Brax's
    ``make_losses`` style):

    critic_loss(critic_params, target_actor_params, target_critic_params, batch, key, mask)
        -> (loss (), aux dict of scalars): the twin-critic TD loss;
    actor_loss(actor_params, critic_params, obs, mask) -> (loss (), aux):
        the deterministic policy gradient loss -mean(Q(s, pi(s))), Q per ``cfg.actor_q``
        (:func:`actor_value`), obs (B, obs).
    """

    def critic_loss(critic_params, target_actor_params, target_critic_params, batch: Transition, key, mask):
        next_pi = nets.actor.apply(target_actor_params, batch.next_obs, mask)
        next_a = target_action(next_pi, key, mask, cfg.policy_noise, cfg.noise_clip)
        next_q = nets.critic.apply(target_critic_params, batch.next_obs, next_a)  # (2, B), c51 (2, B, K)
        q = nets.critic.apply(critic_params, batch.obs, batch.action)
        if nets.support is not None:
            bootstrap = bootstrap_discount(batch, cfg) * (1.0 - batch.terminated)
            target = jax.lax.stop_gradient(c51_target(nets, next_q, batch.reward, bootstrap))
            loss = -jnp.mean(jnp.sum(target * jax.nn.log_softmax(q, axis=-1), axis=-1), axis=-1).sum()
            return loss, {"critic_loss": loss, "q1": nets.value(q[0]).mean(),
                          "target": jnp.sum(target * nets.support, axis=-1).mean()}
        y = jax.lax.stop_gradient(
            td_target(batch.reward, batch.terminated, next_q[0], next_q[1], bootstrap_discount(batch, cfg)))
        loss = jnp.mean((q - y[None]) ** 2, axis=-1).sum()
        return loss, {"critic_loss": loss, "q1": q[0].mean(), "target": y.mean()}

    def actor_loss(actor_params, critic_params, obs, mask):
        a = nets.actor.apply(actor_params, obs, mask)
        loss = -actor_value(nets, cfg.actor_q, critic_params, obs, a).mean()
        return loss, {"actor_loss": loss}

    return critic_loss, actor_loss
