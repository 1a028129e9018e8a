"""The peers: TD3s from outside the project, the other sides of the train, e2e and learn benchmarks.

    python benchmarks/peers.py reference --steps 200000 --seed 0 --out benchmarks/parity/walk/reference_ant_seed0.csv
    python benchmarks/peers.py sb3 --weights v5 --steps 200000 --seed 0 --out benchmarks/parity/walk-ant-v5/sb3_ant_seed0.csv

``reference``: the seed paper's loop for one body (its gym Ant-v3 subclass, Fujimoto's TD3 in PyTorch;
``pip install -e .[bench]``), timed by train_throughput.py and end_to_end.py too; ``sb3``:
Stable-Baselines3's TD3 on Gymnasium's Ant-v5 (``.[bench]``); rejax's TD3 on Brax's Ant, timed only
(``train_throughput.py --rejax``, ``.[peer]``). A curve: ``step,eval_return,wall_s`` rows, the mean
return of ``--eval-episodes`` deterministic episodes on an env of its own reseeded alike (seed + 100),
at t = 0 and every ``--eval-every`` env steps. benchmarks/README.md ("peers.py") says more.
"""

from __future__ import annotations

import argparse
import copy
import csv
import dataclasses
import os
import sys
import time

import numpy as np

import evojax_morph as em
from evojax_morph.body.mjcf import INTEGRATORS, option_element
from evojax_morph.sim.cpu import init_qpos

# -- the reference: the seed's task on CPU MuJoCo, Fujimoto's TD3 in PyTorch -----------------------


class SeedAnt:
    """One genome on CPU MuJoCo under the seed's Ant-v3 task: reward = torso x-velocity
    - 0.05 |a|^2 - 5e-4 |clip(cfrc_ext, -1, 1)|^2; terminal when the state goes bad (MuJoCo's
    auto-reset counts, its jump is no motion) or the torso leaves z in [0, 2]; truncated at
    1000 steps. Observation qpos[2:], qvel, clip(cfrc_ext[1:]); cfrc_ext from
    mj_rnePostConstraint after each frame skip, so all of it describes one state."""

    def __init__(self, genome: em.Genome, seed: int | None = None, frame_skip: int = 5):
        import mujoco

        self.mj, self.frame_skip = mujoco, frame_skip
        self.model = mujoco.MjModel.from_xml_string(em.to_mjcf(genome, em.Physics()))
        self.data = mujoco.MjData(self.model)
        self.torso = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self.dt = self.model.opt.timestep * frame_skip
        self.action_dim, self.max_action = self.model.nu, float(self.model.actuator_ctrlrange[:, 1].max())
        self.rng = np.random.default_rng(seed)
        self.obs_dim = self.reset().shape[0]

    def reset(self) -> np.ndarray:
        m, d = self.model, self.data
        self.mj.mj_resetData(m, d)
        d.qpos[:] = init_qpos(m) + self.rng.uniform(-0.1, 0.1, m.nq)  # joints inside their ranges, as the batch's
        d.qvel[:] = 0.1 * self.rng.standard_normal(m.nv)
        self._forward()
        self.t = 0
        return self._obs()

    def step(self, action: np.ndarray):
        d = self.data
        x, bad = d.xpos[self.torso, 0], self._bad()
        d.ctrl[:] = action
        self.mj.mj_step(self.model, d, nstep=self.frame_skip)
        self._forward()
        self.t += 1
        unstable = self._bad() > bad
        velocity = 0.0 if unstable else (d.xpos[self.torso, 0] - x) / self.dt
        reward = velocity - 0.05 * np.sum(np.square(action)) - 5e-4 * np.sum(np.square(np.clip(d.cfrc_ext, -1, 1)))
        ok = np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all() and 0.0 <= d.xpos[self.torso, 2] <= 2.0
        return self._obs(), float(reward), bool(unstable or not ok), self.t >= 1000

    def _forward(self) -> None:
        self.mj.mj_forward(self.model, self.data)
        self.mj.mj_rnePostConstraint(self.model, self.data)

    def _bad(self) -> int:
        W = self.mj.mjtWarning
        return sum(int(self.data.warning[k].number) for k in (W.mjWARN_BADQPOS, W.mjWARN_BADQVEL, W.mjWARN_BADQACC))

    def _obs(self) -> np.ndarray:
        d = self.data
        return np.concatenate([d.qpos[2:], d.qvel, np.clip(d.cfrc_ext[1:], -1, 1).ravel()])


class TD3:
    """Fujimoto's TD3.py: actor 256-256 tanh x max_action, twin critics 256-256, Adam 3e-4,
    gamma 0.99, tau 0.005, target noise 0.2 clipped at 0.5 (x max_action), the actor and the
    targets every second update. utils.ReplayBuffer's ring in float32 (the original keeps
    float64 and samples the same float32 batches)."""

    def __init__(self, obs_dim: int, act_dim: int, max_action: float, device: str, seed: int):
        import torch
        from torch import nn

        def mlp(n_in, n_out):
            return nn.Sequential(nn.Linear(n_in, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(),
                                 nn.Linear(256, n_out)).to(device)

        self.torch, self.device, self.m, self.it = torch, torch.device(device), max_action, 0
        self.nets = [mlp(obs_dim, act_dim), mlp(obs_dim + act_dim, 1), mlp(obs_dim + act_dim, 1)]  # actor, q1, q2
        self.targets = copy.deepcopy(self.nets)
        self.actor_opt = torch.optim.Adam(self.nets[0].parameters(), lr=3e-4)
        self.critic_opt = torch.optim.Adam([*self.nets[1].parameters(), *self.nets[2].parameters()], lr=3e-4)
        self.replay = [np.zeros((1_000_000, n), np.float32) for n in (obs_dim, act_dim, obs_dim, 1, 1)]
        self.ptr, self.size, self.rng = 0, 0, np.random.default_rng(seed)

    def act(self, obs: np.ndarray) -> np.ndarray:
        with self.torch.no_grad():
            s = self.torch.as_tensor(obs.reshape(1, -1), dtype=self.torch.float32, device=self.device)
            return (self.m * self.torch.tanh(self.nets[0](s))).cpu().numpy().flatten()

    def add(self, *row) -> None:
        """(state, action, next state, reward, not done)"""
        for a, x in zip(self.replay, row):
            a[self.ptr] = x
        self.ptr, self.size = (self.ptr + 1) % len(self.replay[0]), min(self.size + 1, len(self.replay[0]))

    def train(self, batch: int = 256) -> None:
        torch, F, m = self.torch, self.torch.nn.functional, self.m
        i = self.rng.integers(0, self.size, size=batch)
        state, action, next_state, reward, not_done = (torch.as_tensor(a[i], device=self.device) for a in self.replay)
        (actor, q1, q2), (actor_t, q1_t, q2_t) = self.nets, self.targets
        self.it += 1
        with torch.no_grad():
            noise = (torch.randn_like(action) * 0.2 * m).clamp(-0.5 * m, 0.5 * m)
            next_sa = torch.cat([next_state, (m * torch.tanh(actor_t(next_state)) + noise).clamp(-m, m)], 1)
            target = reward + not_done * 0.99 * torch.min(q1_t(next_sa), q2_t(next_sa))
        sa = torch.cat([state, action], 1)
        loss = F.mse_loss(q1(sa), target) + F.mse_loss(q2(sa), target)
        self.critic_opt.zero_grad()
        loss.backward()
        self.critic_opt.step()
        if self.it % 2:
            return
        loss = -q1(torch.cat([state, m * torch.tanh(actor(state))], 1)).mean()
        self.actor_opt.zero_grad()
        loss.backward()
        self.actor_opt.step()
        with torch.no_grad():
            for net, target in zip(self.nets, self.targets):
                for p, tp in zip(net.parameters(), target.parameters()):
                    tp.mul_(0.995).add_(0.005 * p)


class Reference:
    """main.py's loop for one body: uniform random actions for ``start_steps``, then the actor
    plus N(0, 0.1 max_action); one update per env step after that; truncation is not terminal."""

    def __init__(self, genome: em.Genome, seed: int = 0, device: str = "cpu", start_steps: int = 25_000):
        import torch

        torch.manual_seed(seed)
        self.env, self.start_steps, self.t = SeedAnt(genome, seed), start_steps, 0
        self.agent = TD3(self.env.obs_dim, self.env.action_dim, self.env.max_action, device, seed)
        self.rng, self.state = np.random.default_rng(seed + 1), self.env.reset()

    def step(self) -> None:
        e, m = self.env, self.env.max_action
        if self.t < self.start_steps:
            action = self.rng.uniform(-m, m, e.action_dim)
        else:
            action = (self.agent.act(self.state) + self.rng.normal(0.0, 0.1 * m, e.action_dim)).clip(-m, m)
        nxt, reward, terminated, truncated = e.step(action)
        self.agent.add(self.state, action, nxt, reward, 1.0 - terminated)
        self.state = e.reset() if terminated or truncated else nxt
        if self.t >= self.start_steps:
            self.agent.train()
        self.t += 1


def reference_steps_per_s(n_steps: int, device: str = "cpu", warmup: int = 300) -> float:
    """The reference loop's steady state on the Ant: (env step + one update) per second, updates
    from the first step; ``warmup`` steps first, untimed (allocation, cuBLAS's start)."""
    import torch

    loop = Reference(em.ant(), device=device, start_steps=0)
    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)
    for _ in range(warmup):
        loop.step()
    sync()
    t = time.perf_counter()
    for _ in range(n_steps):
        loop.step()
    sync()
    return n_steps / (time.perf_counter() - t)


# -- rejax: TD3 on Brax's Ant, vmapped agents (timed only) -----------------------------------------


def rejax_measure(agents: int, steps: int, envs: int = 1, buffer: int = 100_000, repeats: int = 1) -> dict:
    """rejax's TD3 at our faithful recipe's settings (``TD3Config()``: 256-256 ReLU nets, batch 256, one
    update per env step, its lr, gamma, tau, noises, delay), ``jit(vmap(algo.train))`` continuing from
    ``agents`` train states for ``steps`` env steps an agent a call (rejax rounds it up). Untimed calls
    until rejax's warm-up (``fill_buffer``: one batch) is over, then the fastest of ``repeats`` calls ->
    train_throughput.py's row. ``global_step`` stays an unbatched scalar, as rejax keeps it, so its
    conds stay branches under vmap."""
    import jax
    from flax import linen as nn
    from rejax import TD3 as RejaxTD3
    from rejax.networks import DeterministicPolicy, QNetwork

    cfg = em.TD3Config(num_envs=envs, buffer_size=buffer, warmup_steps=0)
    assert cfg.actor_lr == cfg.critic_lr and cfg.max_grad_norm is None, "rejax: one lr, no global-norm clipping"
    algo = RejaxTD3.create(
        env="brax/ant", env_params={"backend": "mjx"}, num_envs=envs, num_epochs=cfg.updates_per_vector_step,
        batch_size=cfg.batch_size, buffer_size=buffer, fill_buffer=cfg.batch_size, learning_rate=cfg.actor_lr,
        gamma=cfg.discount, polyak=1.0 - cfg.tau, exploration_noise=cfg.expl_noise, target_noise=cfg.policy_noise,
        target_noise_clip=cfg.noise_clip, policy_delay=cfg.policy_delay, total_timesteps=steps, eval_freq=steps,
        skip_initial_evaluation=True)
    act, space = getattr(nn, cfg.activation), algo.env.action_space(algo.env_params)
    algo = algo.replace(  # TD3.create always builds 64-64 swish nets; evaluation is not timed work
        actor=DeterministicPolicy(action_dim=space.shape[0], action_range=(space.low, space.high),
                                  hidden_layer_sizes=cfg.hidden, activation=act),
        critic=QNetwork(hidden_layer_sizes=cfg.hidden, activation=act), eval_callback=lambda algo, ts, rng: ())
    t = time.perf_counter()
    ts = jax.jit(jax.vmap(algo.init_state))(jax.random.split(jax.random.PRNGKey(0), agents))
    ts = ts.replace(global_step=ts.global_step[0])
    axes = jax.tree.map(lambda _: 0, ts).replace(global_step=None)
    train = jax.jit(jax.vmap(lambda s: algo.train(train_state=s)[0], in_axes=(axes,), out_axes=axes),
                    donate_argnums=(0,) if jax.default_backend() != "cpu" else ())
    ts = jax.block_until_ready(train(ts))
    compile_s = time.perf_counter() - t
    while int(ts.global_step) <= algo.fill_buffer:
        ts = train(ts)
    walls = []
    for _ in range(repeats):
        start, t = int(ts.global_step), time.perf_counter()
        ts = jax.block_until_ready(train(ts))
        walls.append(time.perf_counter() - t)
    done, wall = int(ts.global_step) - start, min(walls)  # env steps an agent, after rejax's rounding
    return {"pop": agents, "envs": envs, "batch": algo.batch_size, "updates/vstep": algo.num_epochs,
            "steps_per_call": done, "compile_s": compile_s, "seq_step_ms": 1e3 * wall * envs / done,
            "agent_steps_s": agents * done / wall, "agent_updates_s": agents * done * algo.num_epochs / envs / wall}


# -- SB3 on Gymnasium's Ant-v5 -------------------------------------------------------------------

WEIGHTS = {  # Ant-v5's keyword arguments of each weighting, and the project's task it stands for
    "v5": ({}, "walk-ant-v5"),
    "v4": (dict(contact_cost_weight=0.0, include_cfrc_ext_in_observation=False), "walk-ant-v4"),
    "seed": (dict(ctrl_cost_weight=0.05, contact_cost_weight=5e-4, healthy_reward=0.0, healthy_z_range=(0.0, 2.0)),
             "walk"),
}


def model_xml(model: str, cone: str | None, physics: str = "own", integrator: str | None = None) -> str | None:
    """The path of the Ant model for Ant-v5 (None: Gymnasium's own, unchanged): the project's MJCF of
    the Ant, or Gymnasium's ant.xml with its ``<option>`` replaced by ours, in a temporary file.
    ``physics`` "own": RK4 at 0.01 s, 100/50 (``Physics()``, what ant.xml's option means); "batch":
    the batched env's (``EnvConfig().physics``). The cone and integrator, unless given, are the
    options' own (ant.xml sets no cone: MuJoCo's pyramidal)."""
    import tempfile
    import xml.etree.ElementTree as ET

    if model == "gymnasium" and physics == "own" and cone in (None, "pyramidal") and integrator in (None, "RK4"):
        return None
    options = em.EnvConfig().physics if physics == "batch" else em.Physics()
    options = dataclasses.replace(options, cone=cone or options.cone, integrator=integrator or options.integrator)
    if model == "ours":
        text = em.to_mjcf(em.ant(), options)
    else:
        import gymnasium

        root = ET.parse(os.path.join(os.path.dirname(gymnasium.__file__), "envs", "mujoco", "assets", "ant.xml")).getroot()
        root.remove(root.find("option"))
        option_element(root, options)
        text = ET.tostring(root, encoding="unicode")
    with tempfile.NamedTemporaryFile("w", suffix=".xml", prefix="ant_", delete=False) as f:
        f.write(text)
    return f.name


def mjx_ant(task: str):
    """The project's env of the Ant under ``task`` (MJX, float32, one env, jitted) as a Gymnasium env:
    reset noise from the env's Generator, the task's termination, its episode length a truncation."""
    import gymnasium as gym
    import jax
    import jax.numpy as jnp

    from evojax_morph.sim import brax_env

    class MjxAnt(gym.Env):
        def __init__(self):
            self.env = brax_env.make(em.ant(), task=task)
            self._reset, self._step = jax.jit(self.env.reset), jax.jit(self.env.step)
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.env.observation_size,), np.float32)
            self.action_space = gym.spaces.Box(-1.0, 1.0, (self.env.action_size,), np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.state, self.t = self._reset(jax.random.key(int(self.np_random.integers(2**31)))), 0
            return np.asarray(self.state.obs), {}

        def step(self, action):
            self.state, self.t = self._step(self.state, jnp.asarray(action, jnp.float32)), self.t + 1
            terminated = bool(self.state.done)
            return (np.asarray(self.state.obs), float(self.state.reward), terminated,
                    self.t >= self.env.cfg.episode_length and not terminated, {})

    return MjxAnt()


def sb3(a):
    """(train to ``--steps``, calling record(step) at each evaluation; the mean evaluation return) of
    SB3's TD3 at Fujimoto's settings (as ``TD3Config()``)."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import TD3 as SB3TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    torch.set_num_threads(1)  # one core a seed, as the reference
    kwargs, task = WEIGHTS[a.weights]
    if a.physics == "mjx":
        env, eval_env = mjx_ant(task), mjx_ant(task)
    else:
        xml = model_xml(a.model, a.cone, a.physics, a.integrator)
        env, eval_env = (gym.make("Ant-v5", **kwargs, **({"xml_file": xml} if xml else {})) for _ in range(2))
    n = env.action_space.shape[0]
    model = SB3TD3("MlpPolicy", env, learning_rate=3e-4, buffer_size=1_000_000, learning_starts=a.start_steps,
                   batch_size=256, tau=0.005, gamma=0.99, train_freq=1, gradient_steps=1, policy_delay=2,
                   action_noise=NormalActionNoise(np.zeros(n), 0.1 * np.ones(n)), target_policy_noise=0.2,
                   target_noise_clip=0.5, policy_kwargs=dict(net_arch=[256, 256]), seed=a.seed, device="cpu")

    def train(record):
        class Every(BaseCallback):  # after a step's transition, before its update, as SB3 calls it
            def _on_step(self) -> bool:
                if self.num_timesteps % a.eval_every == 0:
                    record(self.num_timesteps)
                return True

        model.learn(total_timesteps=a.steps, callback=Every())

    return train, lambda: mean_return(lambda e: eval_env.reset(seed=a.seed + 100 + e)[0], lambda x: eval_env.step(x)[:4],
                                      lambda obs: model.predict(obs, deterministic=True)[0], a.eval_episodes)


def reference(a):
    """(train to ``--steps``, calling record(step) at each evaluation; the mean evaluation return) of the
    reference loop on the Ant."""
    loop, eval_env = Reference(em.ant(), a.seed, a.device, a.start_steps), SeedAnt(em.ant())

    def evaluate():
        eval_env.rng = np.random.default_rng(a.seed + 100)
        return mean_return(lambda e: eval_env.reset(), eval_env.step, loop.agent.act, a.eval_episodes)

    def train(record):
        while loop.t < a.steps:
            loop.step()
            if loop.t % a.eval_every == 0:
                record(loop.t)

    return train, evaluate


def mean_return(reset, step, act, episodes: int) -> float:
    total = 0.0
    for e in range(episodes):
        obs, done = reset(e), False
        while not done:
            obs, reward, terminated, truncated = step(act(obs))
            total, done = total + float(reward), terminated or truncated
    return total / episodes


def curve(train, evaluate, a) -> None:
    """Evaluate at t = 0, then ``train(record)`` evaluates at every ``--eval-every`` steps; the CSV is
    rewritten whole after each evaluation, so a killed run keeps its rows."""
    rows, t0 = [], time.perf_counter()

    def record(step: int) -> None:
        rows.append((step, evaluate(), time.perf_counter() - t0))
        print(f"step {step}: eval return {rows[-1][1]:.1f} ({rows[-1][2]:.0f} s)", flush=True)
        if a.out:
            os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
            with open(a.out + ".tmp", "w", newline="") as f:
                csv.writer(f).writerows([("step", "eval_return", "wall_s"),
                                         *((s, f"{r:.6g}", f"{t:.3f}") for s, r, t in rows)])
            os.replace(a.out + ".tmp", a.out)

    record(0)
    train(record)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="peer", required=True)
    ref, sb = sub.add_parser("reference", help="the paper's loop"), sub.add_parser("sb3", help="Stable-Baselines3")
    for q in ref, sb:
        q.add_argument("--steps", type=int, default=200_000, help="env steps to train")
        q.add_argument("--seed", type=int, default=0)
        q.add_argument("--eval-every", type=int, default=5000)
        q.add_argument("--eval-episodes", type=int, default=10)
        q.add_argument("--start-steps", type=int, default=25_000, help="random-action warm-up steps")
        q.add_argument("--out", help="write the step,eval_return,wall_s rows to this CSV")
    ref.add_argument("--device", default="cpu", choices=["cpu", "cuda"], help="where the networks run")
    ref.add_argument("--time", type=int, metavar="N", help="only print the steps/s of N steps, updates from the first")
    sb.add_argument("--weights", choices=tuple(WEIGHTS), default="v5",
                    help="Ant-v5's defaults, Ant-v4's on Ant-v5, or the seed paper's (ctrl 0.05, healthy 0, z in [0, 2])")
    sb.add_argument("--model", choices=("gymnasium", "ours"), default="gymnasium", help="ant.xml or our MJCF")
    sb.add_argument("--cone", choices=("pyramidal", "elliptic"), help="default: the model's own")
    sb.add_argument("--physics", choices=("own", "batch", "mjx"), default="own",
                    help="RK4 100/50, the batch's options, or mjx: the project's own env of the Ant")
    sb.add_argument("--integrator", choices=INTEGRATORS, help="instead of the options' own")
    a = p.parse_args(argv)
    if a.peer == "sb3" and a.physics == "mjx" and (a.model != "gymnasium" or a.cone or a.integrator):
        p.error("--physics mjx is the project's own env of the Ant: no --model, --cone or --integrator")
    try:
        if a.peer == "reference" and a.time:
            print(f"reference steps_per_s={reference_steps_per_s(a.time, a.device):.2f} device={a.device}")
            return 0
        curve(*(reference if a.peer == "reference" else sb3)(a), a)
    except ImportError as e:
        print(f"error: {e} (pip install -e .[bench])", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
