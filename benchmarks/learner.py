"""Learner-only throughput of population TD3: ``python benchmarks/learner.py``.

Uses a trivial built-in env (linear dynamics, ~free) so the numbers are the learner's cost:
collect + store + sample + update per vector step, vmapped over the population, with the
shared-counter conds (``population``) or plain ``jax.vmap`` (``plain``: conds become
selects). Warm-up is 0, so every vector step updates.

FLOPs: XLA's cost analysis of one compiled update of one agent (sample + critic step, and
the same with the delayed actor/target step), averaged over ``policy_delay`` updates.
Multiplied by the measured agent-updates/s it gives the learner's achieved FLOP/s, to set
against the device's peak (``--peak-tflops``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
from flax import struct  # noqa: E402

from evojax_morph.sim.env import POPULATION  # noqa: E402
from evojax_morph.td3 import replay  # noqa: E402
from evojax_morph.td3.config import TD3Config  # noqa: E402
from evojax_morph.td3.networks import init_agent, make_networks  # noqa: E402
from evojax_morph.td3.learner import Learner, Updates  # noqa: E402
from evojax_morph.td3.state import state_axes  # noqa: E402


@struct.dataclass
class _Body:
    action_mask: jax.Array
    gain: jax.Array


@struct.dataclass
class _State:
    obs: jax.Array
    reward: jax.Array
    done: jax.Array
    info: dict
    metrics: dict
    t: jax.Array


@dataclass(frozen=True)
class LinearEnv:
    """obs' = 0.9 obs + gain * pad(action); reward = obs'[0]; truncation every 1000."""

    observation_size: int = 100
    action_size: int = 18

    def reset(self, body, keys):
        e = keys.shape[0]
        obs = jax.vmap(lambda k: 0.1 * jax.random.normal(k, (self.observation_size,)))(keys)
        z = jnp.zeros((e,))
        return _State(obs, z, z, {"truncation": z, "final_obs": obs}, {}, jnp.zeros((e,), int))

    def step(self, body, s, action):
        a = jnp.zeros_like(s.obs).at[:, : self.action_size].set(action * body.action_mask)
        obs = 0.9 * s.obs + body.gain * a
        t = s.t + 1
        done = (t >= 1000).astype(jnp.float32)
        return _State(jnp.where(done[:, None] > 0, 0.0, obs), obs[:, 0], done,
                      {"truncation": done, "final_obs": obs}, {}, jnp.where(done > 0, 0, t))


def time_chunks(env, cfg: TD3Config, bodies, steps: int, repeats: int, axes=None):
    """Init a population (one row per body of ``bodies``) and time ``train_chunk`` of
    ``steps`` vector steps, vmapped and jitted (the state donated off CPU), as the trainer
    runs it. ``axes``: the state's vmap axes (default ``state_axes()``; 0 for plain vmap).
    Returns (chunk, state, metrics of the last call, compile_s: init and the first call,
    walls: the next ``repeats`` calls)."""
    axes = state_axes() if axes is None else axes
    learner = Learner(env, cfg)
    init_fn = jax.jit(jax.vmap(lambda k, b: learner.init(k, b), out_axes=axes, axis_name=POPULATION))
    chunk = jax.jit(
        jax.vmap(lambda s, b: learner.train_chunk(s, b, steps), in_axes=(axes, 0), out_axes=(axes, 0),
                 axis_name=POPULATION),
        donate_argnums=(0,) if jax.default_backend() != "cpu" else (),
    )
    t = time.perf_counter()
    state = init_fn(jax.random.split(jax.random.key(0), jax.tree.leaves(bodies)[0].shape[0]), bodies)
    state, m = chunk(state, bodies)
    jax.block_until_ready(state)
    compile_s, walls = time.perf_counter() - t, []
    for _ in range(repeats):
        t = time.perf_counter()
        state, m = chunk(state, bodies)
        jax.block_until_ready(state)
        walls.append(time.perf_counter() - t)
    return chunk, state, m, compile_s, walls


def bench(cfg: TD3Config, pop: int, steps: int, plain: bool = False, env=None) -> dict:
    env = env or LinearEnv()
    bodies = _Body(jnp.ones((pop, env.action_size)), jnp.linspace(0.5, 1.5, pop)[:, None])
    _, _, m, compile_s, walls = time_chunks(env, cfg, bodies, steps, 3, axes=0 if plain else None)
    dt = sorted(walls)[1]
    u = steps * cfg.updates_per_vector_step
    return dict(pop=pop, plain=plain, batch=cfg.batch_size, envs=cfg.num_envs, u=u,
                first_s=compile_s, chunk_s=dt, updates_per_s=u / dt,
                agent_updates_per_s=pop * u / dt,
                agent_env_steps_per_s=pop * steps * cfg.num_envs / dt,
                finite=bool(jnp.all(jnp.isfinite(m["critic_loss"]))))


def update_cost(cfg: TD3Config, obs_size: int, action_size: int) -> dict:
    """XLA's cost of one TD3 update of one agent, averaged over a policy_delay cycle:
    FLOPs, bytes accessed, and the optimised HLO's instruction count (of the update with the
    delayed actor/target step). Visible on any backend, so a change shows without a GPU."""
    nets = make_networks(cfg, action_size)
    agent = init_agent(jax.random.PRNGKey(0), nets, obs_size)
    updates = Updates(nets, cfg)
    buf = replay.init_buffer(cfg.buffer_size, obs_size, action_size, cfg.storage_dtype)
    buf = buf.replace(count=jnp.asarray(cfg.buffer_size, jnp.int32))
    mask, key = jnp.ones((action_size,)), jax.random.PRNGKey(1)

    def cost(actor_due: bool) -> dict:
        fn = jax.jit(lambda a, b, k: updates.update(a, b, k, mask, None, actor_due=actor_due))
        compiled = fn.lower(agent, buf, key).compile()
        ca = compiled.cost_analysis()
        ca = ca[0] if isinstance(ca, (list, tuple)) else ca  # older jax: one per device
        hlo = sum(1 for line in compiled.as_text().splitlines() if " = " in line)
        return {"flops": float(ca["flops"]), "bytes": float(ca.get("bytes accessed", float("nan"))), "hlo": hlo}

    d = cfg.policy_delay
    plain, delayed = cost(False), cost(True)
    mean = {k: ((d - 1) * plain[k] + delayed[k]) / d for k in ("flops", "bytes")}
    return {**mean, "hlo_instructions": delayed["hlo"]}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--pops", default="16,128")
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--fast", action="store_true")
    p.add_argument("--plain", action="store_true", help="also time plain vmap")
    p.add_argument("--buffer", type=int, default=100_000)
    p.add_argument("--peak-tflops", type=float, default=None,
                   help="device peak for the ratio (H100 SXM: 67 FP32, 495 TF32 dense)")
    a = p.parse_args()
    base = TD3Config.fast() if a.fast else TD3Config()
    cfg = base.replace(warmup_steps=0, buffer_size=a.buffer)
    print(jax.devices()[0].device_kind, "fast" if a.fast else "default", cfg)
    env = LinearEnv()
    c = update_cost(cfg, env.observation_size, env.action_size)
    per_update = c["flops"]
    print(f"one update of one agent (obs {env.observation_size}, act {env.action_size}, batch "
          f"{cfg.batch_size}, hidden {cfg.hidden}), XLA cost analysis: {per_update / 1e6:.1f} MFLOP, "
          f"{c['bytes'] / 1e6:.1f} MB accessed, {c['hlo_instructions']} HLO instructions (optimised)")
    for pop in map(int, a.pops.split(",")):
        for plain in ((False, True) if a.plain else (False,)):
            r = bench(cfg, pop, a.steps, plain, env)
            r["achieved_tflops"] = r["agent_updates_per_s"] * per_update / 1e12
            if a.peak_tflops:
                r["fraction_of_peak"] = r["achieved_tflops"] / a.peak_tflops
            print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                           for k, v in r.items()), flush=True)


if __name__ == "__main__":
    main()
