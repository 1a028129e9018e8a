"""What standing still and random actions score under a preset's training reward and its fitness.

    python benchmarks/standing_fitness.py [--preset paper] [--seed 0] [--starts 3]

The preset's first population (``Evolver.init`` with ``--seed``) and the Ant, each in the CPU
twin (``CpuEnv``, its own MJCF, the preset's env: for ``paper``, trained under ``walk-ant-v4``
and scored by the paper's weights, ``env.fitness``). Per body: ``--starts`` episodes of zero
actions and one of uniform random actions, each from the preset's reset noise (start s: numpy
seed s), printed as episode length, training return / fitness return. Issue 40: under (b) a
body that only stands collects the healthy reward in training and about 0 as fitness. CPU
MuJoCo only: seconds.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from evojax_morph import config as C
import evojax_morph as em
from evojax_morph.evolve.evolver import Evolver
from evojax_morph.sim import cpu


def episode(twin: cpu.CpuEnv, policy, seed: int) -> tuple[int, float, float]:
    """(steps, training return, fitness return) of one episode from start ``seed``."""
    ret = twin.episode(policy, np.random.default_rng(seed))
    return twin.steps, ret, twin.fitness_return


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--preset", default="paper", choices=sorted(C.PRESETS))
    p.add_argument("--seed", type=int, default=0, help="the evolution's seed (default: the preset's)")
    p.add_argument("--starts", type=int, default=3, help="zero-action episodes per body")
    a = p.parse_args(argv)
    cfg = C.preset(a.preset)
    bodies = list(Evolver(cfg.evolve, cfg.env.capacity).init(np.random.default_rng(a.seed)).population)
    print(f"{a.preset}: task {cfg.env.task}, fitness weights {cfg.env.fitness}, {cfg.env.episode_length}-step "
          "episodes; steps training/fitness")
    standing = []
    for i, genome in enumerate(bodies + [em.ant()]):
        twin = cpu.CpuEnv(genome, cfg.env)
        zero = [episode(twin, lambda obs: np.zeros(twin.slots), s) for s in range(a.starts)]
        rng = np.random.default_rng(a.seed)
        rand = episode(twin, lambda obs: rng.uniform(-1, 1, twin.slots), 0)
        standing += [f for _, _, f in zero]
        name = "ant" if i == len(bodies) else f"{i}"
        cells = "  ".join(f"{n} {t:.1f}/{f:.2f}" for n, t, f in zero)
        print(f"{name:>4} ({len(genome.legs)} legs)  zero: {cells}  |  random: {rand[0]} {rand[1]:.1f}/{rand[2]:.1f}")
    print(f"standing still: fitness in [{min(standing):.2f}, {max(standing):.2f}] over {len(standing)} episodes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
