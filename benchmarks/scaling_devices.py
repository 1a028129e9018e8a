"""Population TD3 over devices, weak scaling: agent-steps/s with 1, 2, 4, 8 devices at a fixed
population per device, the population sharded along "pop" (evojax_morph.td3.sharding).

Per device count D (powers of two up to the visible devices, or --devices): the sharded trainer on a
D-device mesh trains D x --per-device mixed bodies (init, then one untimed ``step`` for the compile:
eval_every env steps and an evaluation), then --evals timed steps. agent-steps/s = P x eval_every x
evals / wall (updates and evaluations included); efficiency = throughput(D) / (D x throughput(1)).
Row "1 plain": the unsharded trainer, the sharding's overhead.

    python3 benchmarks/scaling_devices.py --json scaling.json          # every visible GPU
    XLA_FLAGS=--xla_force_host_platform_device_count=2 JAX_PLATFORMS=cpu \\
        python benchmarks/scaling_devices.py --tiny                     # CPU check: fake devices share the cores
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import jax
import numpy as np

import evojax_morph as em
from evojax_morph.td3 import sharding as shard
from evojax_morph import EnvConfig, MorphEnv, TD3Config, make_population_train

from common import seeded_genomes, write_json

def setup(args) -> tuple[MorphEnv, TD3Config]:
    if args.tiny:
        env = MorphEnv(EnvConfig(capacity=em.Capacity(max_legs=2, max_segments=2), episode_length=10))
        return env, TD3Config(hidden=(32, 32), batch_size=32, buffer_size=1024, warmup_steps=0, num_envs=2,
                              eval_every=50, eval_episodes=2, history_length=8)
    base = TD3Config.fast() if args.recipe == "fast" else TD3Config()
    kw = {"num_envs": args.envs} if args.envs else {}
    return MorphEnv(EnvConfig()), dataclasses.replace(base, warmup_steps=0, eval_every=args.eval_every,
                                                      buffer_size=args.buffer, **kw)


def population(n: int, tiny: bool) -> list[em.Genome]:
    """n initial genomes (seeds 0, 1, ...), of 1-2 legs of 1-2 segments where ``tiny``."""
    return seeded_genomes(n, em.EvolveConfig(population=4, breeds=1, init_legs=(1, 2), init_segments=(1, 2))
                          if tiny else None)


def measure(trainer, bodies, evals: int) -> dict:
    pop = jax.tree.leaves(bodies)[0].shape[0]
    t = time.perf_counter()
    state = trainer.init(jax.random.split(jax.random.key(0), pop), bodies)
    state, _ = trainer.step(state, bodies)
    jax.block_until_ready(state)
    compile_s, t = time.perf_counter() - t, time.perf_counter()
    for _ in range(evals):
        state, _ = trainer.step(state, bodies)
    np.asarray(trainer.fitness(state))  # the host gathers fitness, as the evolution loop does
    jax.block_until_ready(state)
    wall, cfg = time.perf_counter() - t, trainer.cfg
    return {"pop": pop, "compile_s": compile_s, "step_s": wall / evals,
            "agent_steps_s": pop * cfg.vector_steps_per_eval * cfg.num_envs * evals / wall}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--devices", type=int, nargs="+", help="device counts (default: 1, 2, 4, 8 up to the visible ones)")
    p.add_argument("--per-device", type=int, default=4, help="bodies a device (default 4)")
    p.add_argument("--evals", type=int, default=2, help="timed steps (evaluations)")
    p.add_argument("--recipe", choices=["fast", "faithful"], default="fast")
    p.add_argument("--envs", type=int, help="envs a body (default: the recipe's)")
    p.add_argument("--eval-every", type=int, default=2048, help="env steps a timed step")
    p.add_argument("--buffer", type=int, default=50_000, help="replay size a body")
    p.add_argument("--tiny", action="store_true", help="tiny sizes (a CPU check)")
    p.add_argument("--json", help="write the rows here")
    args = p.parse_args(argv)
    shard.initialize_distributed_from_env()
    visible = len(jax.devices())
    counts = args.devices or [d for d in (1, 2, 4, 8) if d <= visible]
    if max(counts) > visible or min(counts) < 1:
        print(f"error: --devices {counts}: give counts from 1 to the {visible} visible", file=sys.stderr)
        return 2
    env, cfg = setup(args)
    genomes = population(args.per_device * max(counts), args.tiny)
    dev = jax.devices()[0]
    print(f"{visible} x {dev.platform} ({dev.device_kind}), {args.per_device} bodies a device, E={cfg.num_envs}, "
          f"batch {cfg.batch_size}, {cfg.eval_every} env steps + 1 eval a step, {args.evals} timed steps", flush=True)
    rows = [{"devices": 1, "mode": "plain",
             **measure(make_population_train(env, cfg), env.bodies(genomes[:args.per_device]), args.evals)}]
    for d in counts:
        mesh = shard.make_mesh(d)
        bodies = shard.shard_bodies(env.bodies(genomes[:args.per_device * d]), mesh)
        rows.append({"devices": d, "mode": "sharded", **measure(make_population_train(env, cfg, mesh=mesh), bodies,
                                                                args.evals)})
        print(f"  {d} sharded: {rows[-1]['agent_steps_s']:,.0f} agent-steps/s", flush=True)
    base = next((r for r in rows if r["mode"] == "sharded" and r["devices"] == 1), None)
    print(f"\n{'devices':>8} {'mode':>8} {'pop':>5} {'compile s':>10} {'step s':>9} {'agent-steps/s':>14} "
          f"{'speed-up':>9} {'efficiency':>10}")
    for r in rows:
        if base is not None:
            r["speedup"] = r["agent_steps_s"] / base["agent_steps_s"]
            r["efficiency"] = r["speedup"] / r["devices"]
        sp, ef = (f"{r['speedup']:.2f}x", f"{r['efficiency']:.0%}") if base else ("-", "-")
        print(f"{r['devices']:>8} {r['mode']:>8} {r['pop']:>5} {r['compile_s']:>10.1f} {r['step_s']:>9.3f} "
              f"{r['agent_steps_s']:>14,.0f} {sp:>9} {ef:>10}")
    if args.json:
        write_json(args.json, argv, {"visible": visible, "per_device": args.per_device, "cfg": dataclasses.asdict(cfg),
                                     "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
