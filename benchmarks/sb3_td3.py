"""A TD3 from outside the project: Stable-Baselines3 on Gymnasium's Ant-v5 (the peer of parity.py).

    python benchmarks/sb3_td3.py --weights v5 --steps 200000 --seed 0 \
        --out benchmarks/parity/walk-ant-v5/sb3_ant_seed0.csv
    python benchmarks/sb3_td3.py --weights seed --steps 200000 --seed 1 \
        --out benchmarks/parity/walk/sb3_ant_seed1.csv

Needs ``pip install -e .[bench]`` (torch, stable-baselines3; gymnasium and mujoco come with the
test extra and the package). Fujimoto's settings, as ``TD3Config()``: 256-256 ReLU actor and
twin critics, Adam 3e-4, batch 256, replay 1e6, 25k random warm-up steps, Gaussian exploration
noise 0.1, target noise 0.2 clipped at 0.5, policy delay 2, tau 0.005, gamma 0.99, one gradient
step per env step. Evaluation: the mean return of 10 deterministic episodes on a separate env,
at t = 0 and every 5k env steps (``step,eval_return,wall_s`` rows, as parity.py reads them).

``--weights v5``: Ant-v5's defaults (ctrl cost 0.5, contact cost 5e-4, healthy reward 1,
healthy z in [0.2, 1.0]), the ``walk-ant-v5`` task's; ``--weights v4``: Ant-v4's (as v5 without
the contact forces in the observation, 27 wide, and no contact cost), ``walk-ant-v4``'s; ``--weights seed``: the seed paper's
(ctrl cost 0.05, contact cost 5e-4, healthy reward 0, z in [0, 2]), the ``walk`` task's. Both use
Ant-v5's reset noise 0.1, frame skip 5 and 1000-step episodes, the time limit a truncation.
Gymnasium's Ant model is its own ant.xml, not the project's MJCF of the Ant genome (the same
design: 4 legs of 2 hinged segments, gear 150). With pyramidal friction cones the two are the
same model: the same controls, mapped by joint, give the same motion (tests/test_mjcf.py,
``test_ant_trajectory_matches_gymnasium``); the project's default cone is elliptic (MJX and
MuJoCo C agree on it: docs/padding.md). So ``--cone elliptic`` (Gymnasium's ant.xml with
elliptic cones) changes only the cone, which our MJCF and the paper's code's loop share
(our MJX batch also steps Euler with Newton 4/8, where this steps RK4 with 100/50), and tells
whether a gap between ``parity.py ours`` and this peer is the cone's or the learner's. ``--model ours`` gives
Gymnasium's Ant-v5 the project's MJCF instead (``mjcf.to_mjcf(genome.ant())``, elliptic unless
``--cone pyramidal``): its actuators in another order, each leg's connector a geom of the torso,
so its observation is 81 wide (cfrc_ext of the 9 bodies after the world, as ours under
``walk-ant-v5``) instead of 105. ``--physics batch`` takes the rest of our batch's solver
options too (Euler, Newton 4 / line search 8, eulerdamp, elliptic unless ``--cone``; MuJoCo C
in float64 still, where the batch is MJX in float32): with it, a gap that remains is the
learner's, the observation's or float32's. ``--physics mjx`` steps the project's own env of
the Ant instead (``brax_env.make(genome.ant(), task=...)``: MJX in float32 on our MJCF, the
task's physics options (walk-ant-v4/v5: RK4, the batch's solver), reward, termination and
observation, as ``parity.py ours`` trains on), so SB3 then differs from ``ours`` only in the
learner: a gap left is the learner's. ``--integrator`` replaces the options' integrator
(``--physics batch --integrator RK4``: the batch's solver options under RK4, as walk-ant-v4's).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import sys
import time

import numpy as np

from evojax_morph.body.mjcf import INTEGRATORS

WEIGHTS = {
    "v5": {},  # Ant-v5's defaults
    # Ant-v4's defaults on Ant-v5 (the walk-ant-v4 task's): obs 27 wide, no contact cost
    "v4": dict(contact_cost_weight=0.0, include_cfrc_ext_in_observation=False),
    "seed": dict(ctrl_cost_weight=0.05, contact_cost_weight=5e-4, healthy_reward=0.0, healthy_z_range=(0.0, 2.0)),
}


def model_xml(model: str, cone: str | None, physics: str = "own", integrator: str | None = None) -> str | None:
    """The path of the Ant model to give Ant-v5 (None: Gymnasium's own, unchanged): the
    project's MJCF of the Ant genome, or Gymnasium's ant.xml with its ``<option>`` replaced by
    the project's (``mjcf.option_element``), written to a temporary file (Gymnasium loads a path).

    ``physics``: "own" keeps RK4 at 0.01 s with 100/50 iterations (``mjcf.Physics()``, which is
    what ant.xml's option means with MuJoCo's defaults); "batch" takes the batched env's options
    (``EnvConfig().physics``: Euler, Newton 4 / line search 8, eulerdamp). The cone, unless given,
    is the options' own: elliptic for ours, while ant.xml sets none (MuJoCo's pyramidal); so is the
    integrator, unless ``integrator`` is given (RK4 with the batch's solver options, say)."""
    import tempfile
    import xml.etree.ElementTree as ET

    if model == "gymnasium" and physics == "own" and cone in (None, "pyramidal") and integrator in (None, "RK4"):
        return None
    from evojax_morph.body import genome, mjcf
    from evojax_morph import EnvConfig

    options = EnvConfig().physics if physics == "batch" else mjcf.Physics()
    options = dataclasses.replace(options, cone=cone or options.cone, integrator=integrator or options.integrator)
    if model == "ours":
        text = mjcf.to_mjcf(genome.ant(), options)
    else:
        import gymnasium

        path = os.path.join(os.path.dirname(gymnasium.__file__), "envs", "mujoco", "assets", "ant.xml")
        root = ET.parse(path).getroot()
        if root.find("option") is None:
            raise SystemExit(f"error: {path} has no <option> to replace")
        root.remove(root.find("option"))
        mjcf.option_element(root, options)
        text = ET.tostring(root, encoding="unicode")
    f = tempfile.NamedTemporaryFile("w", suffix=".xml", prefix="ant_", delete=False)
    with f:
        f.write(text)
    return f.name


TASKS = {"v5": "walk-ant-v5", "v4": "walk-ant-v4", "seed": "walk"}  # the project's task of each weighting


def mjx_ant(weights: str):
    """The project's env of the Ant under ``TASKS[weights]`` (MJX, float32, one env, jitted) as a
    Gymnasium env: reset noise from the env's own Generator, the task's termination, the time
    limit (the task's episode length, 1000) a truncation."""
    import gymnasium as gym
    import jax
    import jax.numpy as jnp

    from evojax_morph.body import genome
    from evojax_morph.sim import brax_env

    class MjxAnt(gym.Env):
        def __init__(self):
            self.env = brax_env.make(genome.ant(), task=TASKS[weights])
            self.limit = self.env.cfg.episode_length
            self._reset, self._step = jax.jit(self.env.reset), jax.jit(self.env.step)
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.env.observation_size,), np.float32)
            self.action_space = gym.spaces.Box(-1.0, 1.0, (self.env.action_size,), np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.state, self.t = self._reset(jax.random.key(int(self.np_random.integers(2**31)))), 0
            return np.asarray(self.state.obs), {}

        def step(self, action):
            self.state = self._step(self.state, jnp.asarray(action, jnp.float32))
            self.t += 1
            terminated = bool(self.state.done)
            return (np.asarray(self.state.obs), float(self.state.reward), terminated,
                    self.t >= self.limit and not terminated, {})

    return MjxAnt()


def evaluate(model, env, episodes: int, seed: int) -> float:
    """Mean return of ``episodes`` deterministic episodes, the env reseeded alike every time."""
    total = 0.0
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        done, ret = False, 0.0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, terminated, truncated, _ = env.step(action)
            ret += float(r)
            done = terminated or truncated
        total += ret
    return total / episodes


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--weights", choices=tuple(WEIGHTS), default="v5")
    p.add_argument("--steps", type=int, default=200_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-every", type=int, default=5000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--start-steps", type=int, default=25_000)
    p.add_argument("--model", choices=("gymnasium", "ours"), default="gymnasium",
                   help="Gymnasium's ant.xml, or the project's MJCF of the Ant genome")
    p.add_argument("--cone", choices=("pyramidal", "elliptic"),
                   help="friction cone (default: the model's own: Gymnasium's pyramidal, ours elliptic)")
    p.add_argument("--physics", choices=("own", "batch", "mjx"), default="own",
                   help="the model's own RK4 with 100/50 solver iterations, or the batched env's options "
                        "(Euler, Newton 4/8, eulerdamp; elliptic unless --cone), or mjx: the project's own "
                        "env of the Ant (MJX, float32; --model and --cone do not apply)")
    p.add_argument("--integrator", choices=INTEGRATORS,
                   help="the integrator instead of the --physics options' own (e.g. RK4 with --physics batch)")
    p.add_argument("--out", help="write step,eval_return,wall_s rows to this CSV (rewritten after every evaluation)")
    a = p.parse_args(argv)

    try:
        import gymnasium as gym
        import torch
        from stable_baselines3 import TD3
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.noise import NormalActionNoise
    except ImportError as e:
        print(f"error: {e} (pip install -e .[bench])", file=sys.stderr)
        return 2

    torch.set_num_threads(1)  # one core per seed, as reference_td3.py
    if a.physics == "mjx":
        if a.model != "gymnasium" or a.cone or a.integrator:
            print("error: --physics mjx is the project's own env of the Ant: no --model, --cone or --integrator", file=sys.stderr)
            return 2
        env, eval_env = mjx_ant(a.weights), mjx_ant(a.weights)
    else:
        kwargs = dict(WEIGHTS[a.weights])
        xml = model_xml(a.model, a.cone, a.physics, a.integrator)
        if xml:
            kwargs["xml_file"] = xml
        env = gym.make("Ant-v5", **kwargs)
        eval_env = gym.make("Ant-v5", **kwargs)
    n_act = env.action_space.shape[0]
    model = TD3("MlpPolicy", env, learning_rate=3e-4, buffer_size=1_000_000, learning_starts=a.start_steps,
                batch_size=256, tau=0.005, gamma=0.99, train_freq=1, gradient_steps=1,
                action_noise=NormalActionNoise(np.zeros(n_act), 0.1 * np.ones(n_act)), policy_delay=2,
                target_policy_noise=0.2, target_noise_clip=0.5,
                policy_kwargs=dict(net_arch=[256, 256]), seed=a.seed, device="cpu", verbose=0)
    rows, t0 = [], time.time()

    def record(step: int) -> None:
        ret = evaluate(model, eval_env, a.eval_episodes, a.seed + 100)
        rows.append((step, ret, time.time() - t0))
        print(f"step {step}: eval return {ret:.1f} ({rows[-1][2]:.0f} s)", flush=True)
        if a.out:
            os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
            with open(a.out + ".tmp", "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["step", "eval_return", "wall_s"])
                w.writerows([(s, f"{r:.4f}", f"{t:.3f}") for s, r, t in rows])
            os.replace(a.out + ".tmp", a.out)

    class Every(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % a.eval_every == 0:
                record(self.num_timesteps)
            return True

    record(0)
    model.learn(total_timesteps=a.steps, callback=Every())
    return 0


if __name__ == "__main__":
    sys.exit(main())
