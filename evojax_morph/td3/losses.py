"""TD3 losses for ONE body (B = batch, A = action size), made once over the body's networks
(:func:`make_losses`).

Critic: clipped double-Q with target policy smoothing,
    a' = clip(pi_targ(s') + clip(N(0, policy_noise), ±noise_clip) * mask, -1, 1)
    y  = r + discount * (1 - terminated) * min(Q1'(s', a'), Q2'(s', a'))
    L  = mean((Q1(s, a) - y)^2) + mean((Q2(s, a) - y)^2)
``terminated`` excludes time-limit truncation, so truncated transitions bootstrap. An n-step
batch (``td3.n_step``) carries its own bootstrap factor per row (``batch.discount``: discount^m,
m <= n the steps it sums), which replaces ``discount``.
Actor: L = -mean(Q1(s, pi(s))).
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


def make_losses(nets: Networks, cfg: TD3Config):
    """(critic_loss, actor_loss) of one body, closing over its networks and config (Brax's
    ``make_losses`` style):

    critic_loss(critic_params, target_actor_params, target_critic_params, batch, key, mask)
        -> (loss (), aux dict of scalars): the twin-critic TD loss;
    actor_loss(actor_params, critic_params, obs, mask) -> (loss (), aux):
        the deterministic policy gradient loss -mean(Q1(s, pi(s))), obs (B, obs).
    """

    def critic_loss(critic_params, target_actor_params, target_critic_params, batch: Transition, key, mask):
        next_pi = nets.actor.apply(target_actor_params, batch.next_obs, mask)
        next_a = target_action(next_pi, key, mask, cfg.policy_noise, cfg.noise_clip)
        next_q = nets.critic.apply(target_critic_params, batch.next_obs, next_a)  # (2, B)
        y = jax.lax.stop_gradient(
            td_target(batch.reward, batch.terminated, next_q[0], next_q[1], bootstrap_discount(batch, cfg)))
        q = nets.critic.apply(critic_params, batch.obs, batch.action)  # (2, B)
        loss = jnp.mean((q - y[None]) ** 2, axis=-1).sum()
        return loss, {"critic_loss": loss, "q1": q[0].mean(), "target": y.mean()}

    def actor_loss(actor_params, critic_params, obs, mask):
        a = nets.actor.apply(actor_params, obs, mask)
        loss = -nets.q1(critic_params, obs, a).mean()
        return loss, {"actor_loss": loss}

    return critic_loss, actor_loss
