"""Learner-only throughput of population TD3: ``python benchmarks/learner_flops.py``.

Uses a trivial env (``common.LinearEnv``: linear dynamics, ~free) so the numbers are the learner's cost:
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

import jax
import jax.numpy as jnp

from evojax_morph.td3.config import TD3Config

from common import LinearEnv, linear_bodies, time_chunks, update_cost


def bench(cfg: TD3Config, pop: int, steps: int, plain: bool = False, env=None) -> dict:
    env = env or LinearEnv()
    bodies = linear_bodies(pop, env.action_size)
    _, _, m, compile_s, walls = time_chunks(env, cfg, bodies, steps, 3, axes=0 if plain else None)
    dt = sorted(walls)[1]
    u = steps * cfg.updates_per_vector_step
    return dict(pop=pop, plain=plain, batch=cfg.batch_size, envs=cfg.num_envs, u=u,
                first_s=compile_s, chunk_s=dt, updates_per_s=u / dt,
                agent_updates_per_s=pop * u / dt,
                agent_env_steps_per_s=pop * steps * cfg.num_envs / dt,
                finite=bool(jnp.all(jnp.isfinite(m["critic_loss"]))))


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
