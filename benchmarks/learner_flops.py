"""Learner-only throughput of population TD3: ``python benchmarks/learner_flops.py``.

Uses a trivial env (``common.LinearEnv``: linear dynamics, ~free) so the numbers are the learner's cost:
collect + store + sample + update per vector step, vmapped over the population, with the
shared-counter conds (``population``) or plain ``jax.vmap`` (``plain``: conds become
selects). Warm-up is 0, so every vector step updates.

FLOPs: XLA's cost analysis of one compiled update of one agent (sample + critic step, and
the same with the delayed actor/target step), averaged over ``policy_delay`` updates.
Multiplied by the measured agent-updates/s it gives the learner's achieved FLOP/s, to set
against the device's peak (``--peak-tflops``).

``--grid`` times nothing: it prices ``TD3Config.parallel()`` for a population of ``--pops`` bodies
at an observation and action size (``--obs``, ``--act``: a template's, e.g. the ``paper``
preset's first cohort in its fitted 5 x 4 template under walk-ant-v4, 191 and 20), per critic
width (``--critics``) and batch (``--batches``): the learner's TFLOP and GB per vector step (its
updates per vector step x the bodies x one update), which do not depend on the envs per body,
and, per ``--envs`` E, that cost per env step. ``--env-step MFLOP MB`` (XLA's cost of one
control step of one env: ``template_cost.py --population paper``'s mjx.step x frame_skip) adds
the physics' share of the vector step at each E::

    python benchmarks/learner_flops.py --grid --pops 11 --obs 191 --act 20 --envs 64 128 256 \
        --batches 8192 16384 32768 --critics 512,256 1024,512,256 --env-step 60 120
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp

from evojax_morph import TD3Config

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


def grid(a) -> None:
    """The learner's XLA cost per vector step of ``TD3Config.parallel()`` over a grid (``--grid``)."""
    pop, envs = int(a.pops.split(",")[0]), a.envs
    print(f"TD3Config.parallel() for {pop} bodies, observation {a.obs}, action {a.act}; XLA cost analysis of one "
          f"update (policy-delay mean) x updates per vector step x bodies"
          + (f"; env: {a.env_step[0]:g} MFLOP, {a.env_step[1]:g} MB per control step of one env" if a.env_step else ""))
    head = f"{'critic':>14} {'batch':>6} {'upd/vs':>6} {'TFLOP/vs':>9} {'GB/vs':>7}"
    for e in envs:
        head += f" | E={e}: {'MFLOP/es':>8} {'MB/es':>6}" + (f" {'env %F':>6} {'env %B':>6}" if a.env_step else "")
    print(head)
    for critic in a.critics:
        widths = tuple(int(w) for w in critic.split(","))
        for batch in a.batches:
            cfg = TD3Config.parallel(num_envs=envs[0], batch_size=batch, critic_hidden=widths,
                                     buffer_size=a.buffer, warmup_steps=0)
            c = update_cost(cfg, a.obs, a.act)
            u = cfg.updates_per_vector_step
            flops, gb = u * pop * c["flops"], u * pop * c["bytes"]
            row = f"{critic:>14} {batch:>6} {u:>6} {flops / 1e12:>9.3f} {gb / 1e9:>7.1f}"
            for e in envs:
                row += f" | {'':>5}{flops / (pop * e) / 1e6:>11.1f} {gb / (pop * e) / 1e6:>6.2f}"
                if a.env_step:
                    ef, eb = pop * e * a.env_step[0] * 1e6, pop * e * a.env_step[1] * 1e6
                    row += f" {100 * ef / (ef + flops):>6.1f} {100 * eb / (eb + gb):>6.1f}"
            print(row, flush=True)
    print("(vs: one vector step of every body; es: one env step of one body (the vector step / (bodies x E)); "
          "env %F / %B: the physics' share of the vector step's FLOPs / bytes at that E. XLA counts the whole "
          f"replay as read by each sampled batch's gather: --buffer {a.buffer:,} keeps that artefact small)")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--pops", default="16,128")
    p.add_argument("--steps", type=int, default=500)
    p.add_argument("--fast", action="store_true")
    p.add_argument("--plain", action="store_true", help="also time plain vmap")
    p.add_argument("--buffer", type=int, help="replay per body (default 100,000; --grid: 10,000)")
    p.add_argument("--peak-tflops", type=float, default=None,
                   help="device peak for the ratio (H100 SXM: 67 FP32, 495 TF32 dense)")
    p.add_argument("--grid", action="store_true", help="price TD3Config.parallel() over a grid, time nothing "
                                                        "(its replay: --buffer, default 10,000 there)")
    p.add_argument("--obs", type=int, default=191, help="--grid: observation size")
    p.add_argument("--act", type=int, default=20, help="--grid: action size")
    p.add_argument("--envs", type=int, nargs="+", default=[64, 128, 256], help="--grid: envs per body")
    p.add_argument("--batches", type=int, nargs="+", default=[8192, 16384, 32768], help="--grid: batch sizes")
    p.add_argument("--critics", nargs="+", default=["512,256", "1024,512,256"], help="--grid: critic widths")
    p.add_argument("--env-step", type=float, nargs=2, metavar=("MFLOP", "MB"),
                   help="--grid: XLA's cost of one control step of one env")
    a = p.parse_args()
    if a.grid:
        a.buffer = a.buffer or 10_000
        return grid(a)
    a.buffer = a.buffer or 100_000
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
