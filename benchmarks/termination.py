"""How long the Ant's episodes last under random actions, per physics option: what a learner
pays for moving its legs.

    python benchmarks/termination.py [--task walk-ant-v4] [--episodes 20] [--amplitudes 0.3 0.5]

The Ant in the CPU twin (``sim.cpu.CpuEnv``: its own MJCF, MuJoCo C in float64, the task's
reset noise and healthy range; MJX steps the same options to float32 rounding), actions
i.i.d. uniform in [-a, a] every control step, ``--episodes`` seeds, until the episode ends
(the torso leaves the healthy range) or ``env.episode_length`` steps. One row per physics
option: the batch's default (Euler, Newton 4 / line search 8, elliptic), the same with RK4
(walk-ant-v4's and walk-ant-v5's own since this finding),
Euler at half the timestep and twice the frame skip (the same 0.05 s control step), and the
seed's own (``evojax_morph.Physics()``: RK4 with MuJoCo's 100/50 iterations). Columns: the mean
episode length, how many episodes reach the end, how many ended above the range (the torso
thrown up) and below it, and the mean length over the default's.

A policy that stands still scores about ``episode_length`` x the healthy reward under
walk-ant-v4; every episode a moving policy loses early costs it the rest of that reward, so
an option under which random leg motion ends episodes early makes standing still a trap.
CPU MuJoCo only: a few seconds per row.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from evojax_morph import tasks
import evojax_morph as em
from evojax_morph.errors import ConfigError
from evojax_morph.sim.cpu import CpuEnv
from evojax_morph import EnvConfig


def options(cfg: EnvConfig) -> dict[str, EnvConfig]:
    """The physics options compared, each as the task's env config with that physics."""
    batch = EnvConfig().physics  # the batch's default, whatever the task's own
    half = dataclasses.replace(batch, timestep=batch.timestep / 2)
    return {
        "batch default (Euler, 4/8)": dataclasses.replace(cfg, physics=batch),
        "RK4, 4/8": dataclasses.replace(cfg, physics=dataclasses.replace(batch, integrator="RK4")),
        "Euler, dt/2, 2 x frame_skip": dataclasses.replace(cfg, physics=half, frame_skip=2 * cfg.frame_skip),
        "the seed's (RK4, 100/50)": dataclasses.replace(cfg, physics=em.Physics()),
    }


def episode(twin: CpuEnv, amplitude: float, seed: int) -> tuple[int, str | None]:
    """(control steps the episode lasted, why it ended: "high", "low" or None at its end)."""
    cfg, rng = twin.cfg, np.random.default_rng(seed)
    twin.reset(rng)
    high = (cfg.healthy_z if twin.healthy_z is None else twin.healthy_z)[1]  # the twin's own range
    for t in range(cfg.episode_length):
        _, _, terminated, _ = twin.step(rng.uniform(-amplitude, amplitude, twin.slots))
        if terminated:
            return t + 1, "high" if twin.data.qpos[2] > high else "low"
    return cfg.episode_length, None


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="walk-ant-v4", help="a task with a healthy range (walk-ant-v4, walk-ant-v5)")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--amplitudes", type=float, nargs="+", default=[0.3, 0.5])
    a = p.parse_args(argv)
    try:
        cfg = tasks.get(a.task).default_config()
    except ConfigError as e:
        p.error(str(e))
    print(f"the Ant on {a.task}, {a.episodes} episodes of at most {cfg.episode_length} steps, actions U(-a, a)")
    print(f"{'a':>4}  {'physics':28s} {'mean length':>11} {'full':>6} {'high':>5} {'low':>4} {'x default':>9}")
    for amplitude in a.amplitudes:
        base = None
        for name, c in options(cfg).items():
            twin = CpuEnv(em.ant(), c)
            runs = [episode(twin, amplitude, s) for s in range(a.episodes)]
            lengths = np.array([n for n, _ in runs])
            why = [w for _, w in runs]
            base = base or lengths.mean()
            print(f"{amplitude:4.2f}  {name:28s} {lengths.mean():11.0f} {np.sum(lengths == cfg.episode_length):3d}/"
                  f"{a.episodes:<2d} {why.count('high'):5d} {why.count('low'):4d} {lengths.mean() / base:9.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
