"""What padding does to the dynamics, told apart from what any tiny perturbation does.

For each example genome (``genome.examples()`` and ``genome.examples_many_legs()``, i.e.
``common.GENOMES``, fidelity.py's, but the diagnostic one) and each solver setting, both models run in
CPU MuJoCo (float64) from the same start with the same random slot actions (``--seeds``
sequences, numpy ``default_rng(1000 + i)``, uniform in [-1, 1], one per control step):

* the genome's own MJCF (``CpuEnv``) and the padded template MJCF
  (``common.run_cpu_padded``, as fidelity.py runs it): the torso gap at 0.5 s is "padding";
* the genome's own MJCF against itself with one hinge moved by ``--eps`` rad at t = 0 (each
  hinge in turn; the largest gap counts): the torso gap at 0.5 s is "perturbed", how far
  the task itself amplifies a tiny change.

A walking body passes through contact and joint-limit events; near one, any small change
switches which way it goes. Where "padding" is large only on the sequences where
"perturbed" is large too, padding is not the cause, the event is.

Usage:
    python benchmarks/padding.py                      # 16 sequences, Newton 4/8 and 100/50 (~3 min)
    python benchmarks/padding.py --seeds 4 --solver 4/8
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import mujoco
import numpy as np

import evojax_morph as em
from evojax_morph.sim.cpu import CpuEnv
from evojax_morph import EnvConfig

from common import GENOMES, run_cpu, run_cpu_padded

HORIZON_S = 0.5


def hinge_qpos(g: em.Genome, cfg: EnvConfig) -> list[int]:
    m = CpuEnv(g, cfg).model
    return [int(m.jnt_qposadr[j]) for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]


def gaps(g: em.Genome, cfg: EnvConfig, seeds: int, eps: float) -> np.ndarray:
    """(seeds, 2) torso gap in mm at HORIZON_S: [padding, perturbed] per action sequence."""
    t = round(HORIZON_S / cfg.dt)
    hinges = hinge_qpos(g, cfg)
    out = []
    for s in range(seeds):
        actions = np.random.default_rng(1000 + s).uniform(-1, 1, (t, cfg.capacity.slots))
        own, _, _ = run_cpu(g, cfg, actions)
        padded, _ = run_cpu_padded(g, cfg, actions)
        perturbed = [run_cpu(g, cfg, actions, {i: eps})[0][t] for i in hinges]
        out.append([1e3 * np.linalg.norm(padded[t] - own[t]),
                    max((1e3 * np.linalg.norm(q - own[t]) for q in perturbed), default=0.0)])
    return np.array(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=16, help="random action sequences per genome")
    p.add_argument("--eps", type=float, default=1e-4, help="joint perturbation, rad")
    p.add_argument("--solver", nargs="+", default=["4/8", "100/50"], help="Newton iterations/ls_iterations")
    p.add_argument("--genomes", nargs="+", default=[k for k in GENOMES if k != "ant-nolimits"], choices=list(GENOMES))
    args = p.parse_args(argv)

    print(f"mujoco {mujoco.__version__}, CPU float64, torso gap at {HORIZON_S} s over {args.seeds} action sequences, "
          f"perturbed = own model with one hinge moved {args.eps:g} rad (worst hinge)")
    print(f"{'solver':>7} {'genome':14} {'padding max':>11} {'median':>7} {'perturbed max':>13} "
          f"{'padding>1mm':>11} {'...where perturbed>1mm':>22}")
    for solver in args.solver:
        it, ls = (int(x) for x in solver.split("/"))
        base = EnvConfig()
        cfg = dataclasses.replace(base, physics=dataclasses.replace(base.physics, iterations=it, ls_iterations=ls))
        for name in args.genomes:
            r = gaps(GENOMES[name](), cfg, args.seeds, args.eps)
            big = r[:, 0] > 1.0
            print(f"{solver:>7} {name:14} {r[:, 0].max():11.3f} {np.median(r[:, 0]):7.3f} {r[:, 1].max():13.3f} "
                  f"{int(big.sum()):11d} {int((big & (r[:, 1] > 1.0)).sum()):22d}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
