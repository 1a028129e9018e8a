"""TD3's gradient steps for ONE body (:class:`Updates`): the critic step, the delayed actor
and target step, and U of them in a row, each skipped (params and optimiser state kept,
counted in ``skipped_updates``) when its loss or gradient is not finite."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from evojax_morph.td3 import obsnorm, replay
from evojax_morph.td3.config import TD3Config
from evojax_morph.td3.losses import make_losses
from evojax_morph.td3.networks import AgentState, Networks, polyak
from evojax_morph.td3.replay import ReplayBuffer, Transition

_UPDATE_METRICS = ("critic_loss", "q1", "actor_loss", "critic_updates", "actor_updates",
                   "skipped_updates")


def zero_metrics() -> dict:
    """Every update metric at 0 (the sums a chunk's updates add to)."""
    return {k: jnp.zeros((), jnp.float32) for k in _UPDATE_METRICS}


def _all_finite(*trees) -> jax.Array:
    ok = jnp.array(True)
    for t in trees:
        for leaf in jax.tree.leaves(t):
            ok = ok & jnp.all(jnp.isfinite(leaf))
    return ok


def _select(ok, new, old):
    return jax.tree.map(lambda n, o: jnp.where(ok, n, o), new, old)


def _add(m, extra):
    return {k: m[k] + extra.get(k, 0.0) for k in m}


# ---- the gradient steps, over networks built once -------------------------------------

class Updates:
    """TD3's gradient steps for ONE body, closing over its networks and losses (Brax's
    ``make_losses`` style): built once per learner, never per call."""

    def __init__(self, nets: Networks, cfg: TD3Config):
        self.nets, self.cfg = nets, cfg
        self.critic_loss, self.actor_loss = make_losses(nets, cfg)

    def critic(self, agent: AgentState, batch: Transition, key, mask, has_data):
        """One Adam step on both critics. Skipped (state kept) if the loss/grads are
        non-finite or there is no data. -> (agent, metrics)."""
        nets = self.nets
        (loss, aux), grads = jax.value_and_grad(self.critic_loss, has_aux=True)(
            agent.critic_params, agent.target_actor_params, agent.target_critic_params, batch,
            key, mask)
        upd, opt_state = nets.critic_opt.update(grads, agent.critic_opt_state, agent.critic_params)
        params = jax.tree.map(lambda p, u: p + u, agent.critic_params, upd)
        ok = has_data & jnp.isfinite(loss) & _all_finite(grads)
        agent = agent.replace(
            critic_params=_select(ok, params, agent.critic_params),
            critic_opt_state=_select(ok, opt_state, agent.critic_opt_state))
        m = {"critic_loss": jnp.where(ok, loss, 0.0), "q1": jnp.where(ok, aux["q1"], 0.0),
             "critic_updates": ok.astype(jnp.float32),
             "skipped_updates": (has_data & ~ok).astype(jnp.float32)}
        return agent, m

    def actor(self, agent: AgentState, obs, mask, has_data):
        """The delayed step: one Adam step on the actor (against the current Q1, or both critics:
        td3.actor_q), then Polyak updates of both targets. Skipped entirely if non-finite or no
        data. -> (agent, m)."""
        nets, cfg = self.nets, self.cfg
        (loss, _), grads = jax.value_and_grad(self.actor_loss, has_aux=True)(
            agent.actor_params, agent.critic_params, obs, mask)
        upd, opt_state = nets.actor_opt.update(grads, agent.actor_opt_state, agent.actor_params)
        params = jax.tree.map(lambda p, u: p + u, agent.actor_params, upd)
        ok = has_data & jnp.isfinite(loss) & _all_finite(grads)
        new = agent.replace(
            actor_params=params, actor_opt_state=opt_state,
            target_actor_params=polyak(agent.target_actor_params, params, cfg.tau),
            target_critic_params=polyak(agent.target_critic_params, agent.critic_params, cfg.tau))
        agent = _select(ok, new, agent)
        m = {"actor_loss": jnp.where(ok, loss, 0.0), "actor_updates": ok.astype(jnp.float32),
             "skipped_updates": (has_data & ~ok).astype(jnp.float32)}
        return agent, m

    def update(self, agent: AgentState, buffer: ReplayBuffer, key, mask, update_index, actor_due=None):
        """One TD3 update: sample a batch, critic step, and — when update number
        ``update_index + 1`` is a multiple of ``policy_delay`` — the actor/target step on the
        same batch. ``actor_due`` (a Python bool) skips the runtime test when known statically.
        -> (agent, metrics summed over the update)."""
        cfg = self.cfg
        k_batch, k_noise = jax.random.split(key)
        batch = replay.sample(buffer, k_batch, cfg.batch_size)
        if agent.obs_stats is not None:  # td3.obs_norm: both observations through today's statistics
            batch = batch.replace(obs=obsnorm.normalize(agent.obs_stats, batch.obs),
                                  next_obs=obsnorm.normalize(agent.obs_stats, batch.next_obs))
        has_data = buffer.count > 0
        agent, mc = self.critic(agent, batch, k_noise, mask, has_data)
        m = _add(zero_metrics(), mc)

        def do_actor(agent):
            agent, ma = self.actor(agent, batch.obs, mask, has_data)
            return agent, _add(zero_metrics(), ma)

        if actor_due is None:
            due = (update_index + 1) % cfg.policy_delay == 0
            agent, ma = jax.lax.cond(due, do_actor, lambda a: (a, zero_metrics()), agent)
        elif actor_due:
            agent, ma = do_actor(agent)
        else:
            ma = zero_metrics()
        return agent, {k: m[k] + ma[k] for k in m}

    def many(self, agent: AgentState, buffer: ReplayBuffer, key, mask, num_updates):
        """U = cfg.updates_per_vector_step updates starting at global update ``num_updates``.

        If U is a multiple of policy_delay, the delayed actor step falls on a fixed position
        in every block of policy_delay updates, so it is unrolled statically (no cond).
        -> (agent, summed metrics)."""
        u, d = self.cfg.updates_per_vector_step, self.cfg.policy_delay

        if u % d == 0:
            def block(agent, k):
                ks = jax.random.split(k, d)
                tot = zero_metrics()
                for i in range(d):
                    agent, m = self.update(agent, buffer, ks[i], mask, None, actor_due=(i == d - 1))
                    tot = _add(tot, m)
                return agent, tot
            agent, ms = jax.lax.scan(block, agent, jax.random.split(key, u // d))
        else:
            def one(agent, xs):
                k, i = xs
                return self.update(agent, buffer, k, mask, num_updates + i)
            agent, ms = jax.lax.scan(one, agent, (jax.random.split(key, u), jnp.arange(u)))
        return agent, jax.tree.map(lambda x: x.sum(0), ms)


# ---- one body's training on an env ------------------------------------------------------
