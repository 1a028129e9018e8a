"""Scaling of population TD3 over devices: throughput with 1, 2, 4, 8 devices at a fixed
population per device (weak scaling), the population sharded along "pop" (evojax_morph.td3.sharding).

    python benchmarks/scaling_devices.py                                  # every visible GPU
    XLA_FLAGS=--xla_force_host_platform_device_count=8 JAX_PLATFORMS=cpu \\
        python benchmarks/scaling_devices.py --env toy --tiny           # CPU check, fake devices

For every device count D (powers of two up to the visible devices, or --devices) it builds
the sharded trainer on a D-device mesh, trains P = D x --per-device bodies (init, then one
untimed ``step`` = cfg.eval_every env steps + an evaluation, for compilation), times
--evals further steps, and prints agent env-steps/s (= P x cfg.eval_every x evals / wall,
updates and evaluations included), the time per step, and the scaling efficiency
throughput(D) / (D x throughput(1)). Row "1 plain" is the unsharded PopulationTrain for
reference (the sharding wrapper's overhead). --json writes the rows.

Fake CPU devices share the host's cores, so on CPU the efficiency says nothing about GPUs;
the CPU run only checks that the script works.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import jax
import numpy as np

from evojax_morph.td3 import sharding as shard
from evojax_morph import TD3Config, make_population_train

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def walk_setup(pop: int, tiny: bool):
    from evojax_morph.evolve import operators
    from evojax_morph.evolve import config as evolve_config
    import evojax_morph as em
    from evojax_morph import EnvConfig, MorphEnv
    if tiny:
        cap = em.Capacity(max_legs=2, max_segments=2)
        env = MorphEnv(EnvConfig(capacity=cap, episode_length=10))
        ecfg = evolve_config.EvolveConfig(population=4, breeds=1, init_legs=(1, 2), init_segments=(1, 2))
    else:
        env, ecfg = MorphEnv(EnvConfig()), evolve_config.EvolveConfig()
    genomes, seed = [], 0
    while len(genomes) < pop:
        genomes += operators.init_population(np.random.default_rng(seed), ecfg)
        seed += 1
    return env, (lambda n: env.bodies(genomes[:n]))


def toy_setup(pop: int, tiny: bool):
    # the tests' toy env, loaded from its file (tests/ is no package and not on sys.path)
    import importlib.util

    spec = importlib.util.spec_from_file_location("toy_env", os.path.join(ROOT, "tests", "toy_env.py"))
    toy = sys.modules[spec.name] = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(toy)
    ToyEnv, make_body, stack_bodies = toy.ToyEnv, toy.make_body, toy.stack_bodies
    env = ToyEnv(episode_length=30 if tiny else 1000)
    masks = [(1, 1, 1, 0), (1, 1, 0, 0), (1, 1, 1, 1), (1, 0, 1, 0)]
    return env, (lambda n: stack_bodies([make_body(mask=masks[i % 4], mass=0.8 + 0.05 * i)
                                         for i in range(n)]))


def td3_config(args, env) -> TD3Config:
    if args.tiny:
        return TD3Config(hidden=(32, 32), batch_size=32, buffer_size=1024, warmup_steps=0,
                         num_envs=2, eval_every=50, eval_episodes=2, history_length=8)
    base = TD3Config.fast() if args.recipe == "fast" else TD3Config()
    kw = dict(warmup_steps=0, eval_every=args.eval_every, buffer_size=args.buffer)
    if args.envs:
        kw["num_envs"] = args.envs
    return dataclasses.replace(base, **kw)


def measure(trainer, make_bodies, pop: int, evals: int, mesh=None) -> dict:
    bodies = make_bodies(pop)
    if mesh is not None:
        bodies = shard.shard_bodies(bodies, mesh)
    keys = jax.random.split(jax.random.key(0), pop)
    t = time.perf_counter()
    state = trainer.init(keys, bodies)
    state, m = trainer.step(state, bodies)
    jax.block_until_ready(state)
    compile_s = time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(evals):
        state, m = trainer.step(state, bodies)
    np.asarray(trainer.fitness(state))  # host gathers fitness, as the evolution loop does
    jax.block_until_ready(state)
    wall = time.perf_counter() - t
    cfg = trainer.cfg
    env_steps = pop * cfg.vector_steps_per_eval * cfg.num_envs * evals
    return {"pop": pop, "compile_s": compile_s, "step_s": wall / evals,
            "agent_steps_s": env_steps / wall}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", choices=["walk", "toy"], default="walk")
    p.add_argument("--devices", type=int, nargs="+",
                   help="device counts (default: 1, 2, 4, 8 up to the visible ones)")
    p.add_argument("--per-device", type=int, default=4, help="bodies per device")
    p.add_argument("--evals", type=int, default=2, help="timed steps (evaluations)")
    p.add_argument("--recipe", choices=["fast", "faithful"], default="fast")
    p.add_argument("--envs", type=int, help="envs per body (default: the recipe's)")
    p.add_argument("--eval-every", type=int, default=2048, help="env steps per timed step")
    p.add_argument("--buffer", type=int, default=50_000, help="replay size per body")
    p.add_argument("--tiny", action="store_true", help="tiny sizes (CPU check)")
    p.add_argument("--no-plain", action="store_true", help="skip the unsharded 1-device row")
    p.add_argument("--json", help="write the rows here")
    args = p.parse_args(argv)

    shard.initialize_distributed_from_env()
    visible = len(jax.devices())
    counts = args.devices or [d for d in (1, 2, 4, 8) if d <= visible]
    if max(counts) > visible:
        print(f"error: asked for {max(counts)} devices, {visible} visible", file=sys.stderr)
        return 2
    setup = walk_setup if args.env == "walk" else toy_setup
    env, make_bodies = setup(args.per_device * max(counts), args.tiny)
    cfg = td3_config(args, env)
    dev = jax.devices()[0]
    print(f"{visible} x {dev.platform} ({getattr(dev, 'device_kind', '')}), env {args.env}, "
          f"{args.per_device} bodies/device, E={cfg.num_envs}, batch {cfg.batch_size}, "
          f"{cfg.updates_per_vector_step} updates/vector step, {cfg.eval_every} env steps "
          f"+ 1 eval per step, {args.evals} timed steps", flush=True)

    rows = []
    if not args.no_plain:
        r = measure(make_population_train(env, cfg), make_bodies, args.per_device, args.evals)
        rows.append({"devices": 1, "mode": "plain", **r})
        print(f"  1 plain: {r['agent_steps_s']:,.0f} agent-steps/s", flush=True)
    for d in counts:
        mesh = shard.make_mesh(d)
        trainer = make_population_train(env, cfg, mesh=mesh)
        r = measure(trainer, make_bodies, args.per_device * d, args.evals, mesh)
        rows.append({"devices": d, "mode": "sharded", **r})
        print(f"  {d} sharded: {r['agent_steps_s']:,.0f} agent-steps/s", flush=True)

    base = next((r for r in rows if r["mode"] == "sharded" and r["devices"] == 1), None)
    print()
    print(f"{'devices':>8} {'mode':>8} {'pop':>5} {'compile s':>10} {'step s':>9} "
          f"{'agent-steps/s':>14} {'speed-up':>9} {'efficiency':>10}")
    for r in rows:
        if base is not None:
            r["speedup"] = r["agent_steps_s"] / base["agent_steps_s"]
            r["efficiency"] = r["speedup"] / r["devices"]
        sp = f"{r['speedup']:.2f}x" if "speedup" in r else "-"
        ef = f"{100 * r['efficiency']:.0f}%" if "efficiency" in r else "-"
        print(f"{r['devices']:>8} {r['mode']:>8} {r['pop']:>5} {r['compile_s']:>10.1f} "
              f"{r['step_s']:>9.3f} {r['agent_steps_s']:>14,.0f} {sp:>9} {ef:>10}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"device": str(dev), "platform": dev.platform, "visible": visible,
                       "env": args.env, "per_device": args.per_device,
                       "cfg": dataclasses.asdict(cfg), "rows": rows}, f, indent=1, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())
