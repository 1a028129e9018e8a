"""How long bodies last under zero actions with walk-ant-v5's healthy range, fixed and fitted.

    python benchmarks/healthy_range.py [--preset paper] [--seed 0] [--bodies 10]

The preset's first population (``Evolver.init`` with ``--seed``) and the Ant, each in the CPU
twin (``CpuEnv``, its own MJCF, the batch's physics) under ``walk.ant_v5_config()``: reset
without noise, zero actions until the episode ends, once with ``env.healthy_z_mode
absolute`` (Gymnasium's [0.2, 1] for every body) and once ``relative`` (fitted to each body,
``cpu.healthy_range``). Prints each body's rest height, both ranges and episode lengths, and
how many evolved bodies last the whole episode under each. CPU MuJoCo only: seconds.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np

from evojax_morph.sim import cpu
import evojax_morph as em
from evojax_morph.tasks import walk
from evojax_morph import EnvConfig
from evojax_morph.evolve.evolver import Evolver


def lasts(genome: em.Genome, cfg: EnvConfig) -> tuple[int, float]:
    """(control steps until the episode ended, or episode_length; the torso height then)."""
    twin = cpu.CpuEnv(genome, cfg)
    twin.reset(None)
    for t in range(cfg.episode_length):
        _, _, terminated, truncated = twin.step(np.zeros(twin.slots))
        if terminated or truncated:
            break
    return t + 1, float(twin.data.qpos[2])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--preset", default="paper")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--bodies", type=int, default=10, help="the first N of the population")
    args = p.parse_args(argv)
    run = em.preset(args.preset)
    population = Evolver(run.evolve, run.env.capacity).init(np.random.default_rng(args.seed)).population
    relative = walk.ant_v5_config(capacity=run.env.capacity)
    absolute = dataclasses.replace(relative, healthy_z_mode="absolute")
    rows = [(str(i), g) for i, g in enumerate(population[: args.bodies])] + [("ant", em.ant())]
    print(f"{'body':>4} {'torso':>13} {'rest z':>7} {'absolute range':>15} {'steps':>5} {'z end':>6} "
          f"{'relative range':>15} {'steps':>5} {'z end':>6}")
    full = {"absolute": 0, "relative": 0}
    for name, g in rows:
        out = []
        for mode, cfg in (("absolute", absolute), ("relative", relative)):
            lo, hi = cpu.healthy_range(g, cfg)
            steps, z = lasts(g, cfg)
            full[mode] += name != "ant" and steps == cfg.episode_length
            out.append(f"[{lo:.3f}, {hi:.2f}]".rjust(15) + f" {steps:>5} {z:>6.3f}")
        torso = f"{g.body.shape} {g.body.radius:.3f}"
        print(f"{name:>4} {torso:>13} {cpu.rest_height(g, relative.physics):>7.3f} {out[0]} {out[1]}")
    n = len(rows) - 1
    print(f"evolved bodies lasting all {relative.episode_length} steps: absolute {full['absolute']}/{n}, "
          f"relative {full['relative']}/{n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
