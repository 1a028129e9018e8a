"""The original paper's pipeline as a sequential baseline: one body, CPU MuJoCo, PyTorch TD3.

This is what the seed implementation does for one morphology (gym Ant-v3 subclass on
mujoco_py + Fujimoto's TD3), rebuilt on the ``mujoco`` bindings so it runs next to the
MJX pipeline and can be timed against it:

* ``MorphEnv`` steps the per-genome MJCF (``evojax_morph.to_mjcf``) on CPU MuJoCo
  with the seed's reward, termination, time limit, reset noise and observation.
* ``TD3`` / ``ReplayBuffer`` mirror Fujimoto's reference implementation (TD3.py, utils.py,
  main.py): 256-256 ReLU networks, twin critics, target policy smoothing, delayed actor
  updates, one gradient step per environment step after a random-action warm-up.

The networks run on ``--device`` (cpu or cuda); the environment is always CPU MuJoCo.
torch is imported lazily, so importing this module is cheap.

Usage:
    python benchmarks/reference_td3.py [--genome FILE] [--steps N] [--seed S]
        [--eval-every 5000] [--eval-episodes 10] [--start-steps 25000]
        [--device cpu|cuda] [--out CSV] [--time-only N]

Learning run: prints and (with --out) writes ``step,eval_return,wall_s`` rows, one per
evaluation (t = 0 included), an evaluation being the mean return of deterministic episodes
on an evaluation environment reseeded identically each time (seed + 100).

``--time-only N`` prints ``reference_td3 steps_per_s=<float> device=<d> torch=<version>``:
the steady-state rate of (env step + one TD3 update) with updates from the first step,
warm-up excluded. Other scripts can call ``measure_steps_per_s(n_steps, device)``.
"""

from __future__ import annotations

import argparse
import copy
import csv
import sys
import time

import numpy as np

from evojax_morph.body import genome as G
import evojax_morph as em
from evojax_morph.sim.cpu import init_qpos


# --------------------------------------------------------------------------------------
# Environment: the seed's Ant-v3 subclass, on the mujoco bindings


class MorphEnv:
    """One genome's body on CPU MuJoCo, with the seed's (gym Ant-v3 style) task.

    reward = forward_weight * torso x-velocity - ctrl_cost_weight * sum(a^2)
             - contact_cost_weight * sum(clip(cfrc_ext, range)^2)   (all bodies, 6 each)
    terminated: state non-finite (MuJoCo's instability auto-reset counts) or torso z
    outside ``healthy_z_range``; truncated: ``max_steps`` reached (not terminal for TD3).
    observation = qpos[2:], qvel, clip(cfrc_ext[1:], range).flatten().

    ``cfrc_ext`` is filled by ``mj_forward`` + ``mj_rnePostConstraint`` after each frame
    skip, so observation, contact cost and torso position all describe the current state.
    On an instability step the velocity term is 0 (MuJoCo has reset the state, the jump is
    not motion).
    """

    def __init__(
        self,
        genome: G.Genome,
        physics: em.Physics = em.Physics(),
        *,
        frame_skip: int = 5,
        max_steps: int = 1000,
        forward_weight: float = 1.0,
        ctrl_cost_weight: float = 0.05,
        contact_cost_weight: float = 5e-4,
        contact_force_range: tuple[float, float] = (-1.0, 1.0),
        healthy_z_range: tuple[float, float] = (0.0, 2.0),
        reset_noise_scale: float = 0.1,
        seed: int | None = None,
    ):
        import mujoco

        self._mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(em.to_mjcf(genome, physics))
        self.data = mujoco.MjData(self.model)
        self.torso = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self.frame_skip = frame_skip
        self.dt = self.model.opt.timestep * frame_skip
        self.max_steps = max_steps
        self.forward_weight = forward_weight
        self.ctrl_cost_weight = ctrl_cost_weight
        self.contact_cost_weight = contact_cost_weight
        self.contact_force_range = contact_force_range
        self.healthy_z_range = healthy_z_range
        self.reset_noise_scale = reset_noise_scale
        self.action_dim = self.model.nu
        self.max_action = float(self.model.actuator_ctrlrange[:, 1].max())
        self.rng = np.random.default_rng(seed)
        self.t = 0
        self.obs_dim = self.reset().shape[0]

    def seed(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self) -> np.ndarray:
        m, d, s = self.model, self.data, self.reset_noise_scale
        self._mj.mj_resetData(m, d)
        d.qpos[:] = init_qpos(m) + self.rng.uniform(-s, s, m.nq)  # joints start inside their ranges, as in the batch
        d.qvel[:] = s * self.rng.standard_normal(m.nv)
        self._forward()
        self.t = 0
        return self._obs()

    def step(self, action: np.ndarray):
        m, d = self.model, self.data
        action = np.asarray(action, dtype=np.float64)
        x_before = d.xpos[self.torso, 0]
        bad_before = self._bad_count()
        d.ctrl[:] = action
        self._mj.mj_step(m, d, nstep=self.frame_skip)
        self._forward()
        self.t += 1
        unstable = self._bad_count() > bad_before
        velocity = 0.0 if unstable else (d.xpos[self.torso, 0] - x_before) / self.dt
        contact = np.clip(d.cfrc_ext, *self.contact_force_range)
        reward = (
            self.forward_weight * velocity
            - self.ctrl_cost_weight * float(np.sum(action**2))
            - self.contact_cost_weight * float(np.sum(contact**2))
        )
        z = d.xpos[self.torso, 2]
        finite = np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
        lo, hi = self.healthy_z_range
        terminated = bool(unstable or not finite or not (lo <= z <= hi))
        truncated = self.t >= self.max_steps
        return self._obs(), float(reward), terminated, truncated

    def _forward(self) -> None:
        self._mj.mj_forward(self.model, self.data)
        self._mj.mj_rnePostConstraint(self.model, self.data)

    def _bad_count(self) -> int:
        w, W = self.data.warning, self._mj.mjtWarning
        return sum(int(w[k].number) for k in (W.mjWARN_BADQPOS, W.mjWARN_BADQVEL, W.mjWARN_BADQACC))

    def _obs(self) -> np.ndarray:
        d = self.data
        contact = np.clip(d.cfrc_ext[1:], *self.contact_force_range).ravel()
        return np.concatenate([d.qpos[2:], d.qvel, contact])


# --------------------------------------------------------------------------------------
# TD3 (Fujimoto et al. 2018, reference implementation)


class ReplayBuffer:
    """Fujimoto's utils.ReplayBuffer: a ring of numpy arrays, uniform sampling.

    Stored as float32 (the original stores float64 and converts to float32 tensors at
    sampling, so the sampled batches are identical; this halves the memory).
    """

    def __init__(self, state_dim: int, action_dim: int, max_size: int = int(1e6), seed: int | None = None):
        self.max_size, self.ptr, self.size = max_size, 0, 0
        self.state = np.zeros((max_size, state_dim), np.float32)
        self.action = np.zeros((max_size, action_dim), np.float32)
        self.next_state = np.zeros((max_size, state_dim), np.float32)
        self.reward = np.zeros((max_size, 1), np.float32)
        self.not_done = np.zeros((max_size, 1), np.float32)
        self.rng = np.random.default_rng(seed)

    def add(self, state, action, next_state, reward, terminated) -> None:
        i = self.ptr
        self.state[i], self.action[i], self.next_state[i] = state, action, next_state
        self.reward[i], self.not_done[i] = reward, 1.0 - float(terminated)
        self.ptr = (self.ptr + 1) % self.max_size
        self.size = min(self.size + 1, self.max_size)

    def sample(self, batch_size: int):
        ind = self.rng.integers(0, self.size, size=batch_size)
        return self.state[ind], self.action[ind], self.next_state[ind], self.reward[ind], self.not_done[ind]


def _mlp(nn, n_in: int, n_out: int, hidden: int = 256):
    return nn.Sequential(nn.Linear(n_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, n_out))


class TD3:
    """Fujimoto's TD3: actor 256-256 tanh x max_action, twin critics 256-256, Adam 3e-4.

    ``policy_noise`` and ``noise_clip`` are in units of max_action (main.py scales them).
    """

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        max_action: float,
        device: str = "cpu",
        *,
        discount: float = 0.99,
        tau: float = 0.005,
        policy_noise: float = 0.2,
        noise_clip: float = 0.5,
        policy_freq: int = 2,
        lr: float = 3e-4,
    ):
        import torch
        from torch import nn

        self.torch, self.device = torch, torch.device(device)
        self.actor = _mlp(nn, state_dim, action_dim).to(self.device)
        self.q1 = _mlp(nn, state_dim + action_dim, 1).to(self.device)
        self.q2 = _mlp(nn, state_dim + action_dim, 1).to(self.device)
        self.actor_target = copy.deepcopy(self.actor)
        self.q1_target, self.q2_target = copy.deepcopy(self.q1), copy.deepcopy(self.q2)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=lr)
        self.critic_opt = torch.optim.Adam([*self.q1.parameters(), *self.q2.parameters()], lr=lr)
        self.max_action, self.discount, self.tau = max_action, discount, tau
        self.policy_noise, self.noise_clip = policy_noise * max_action, noise_clip * max_action
        self.policy_freq, self.total_it = policy_freq, 0

    def _pi(self, net, state):
        return self.max_action * self.torch.tanh(net(state))

    def select_action(self, state: np.ndarray) -> np.ndarray:
        with self.torch.no_grad():
            s = self.torch.as_tensor(state.reshape(1, -1), dtype=self.torch.float32, device=self.device)
            return self._pi(self.actor, s).cpu().numpy().flatten()

    def train(self, buffer: ReplayBuffer, batch_size: int = 256) -> None:
        torch, F = self.torch, self.torch.nn.functional
        self.total_it += 1
        state, action, next_state, reward, not_done = (
            torch.as_tensor(x, device=self.device) for x in buffer.sample(batch_size)
        )
        with torch.no_grad():
            noise = (torch.randn_like(action) * self.policy_noise).clamp(-self.noise_clip, self.noise_clip)
            next_action = (self._pi(self.actor_target, next_state) + noise).clamp(-self.max_action, self.max_action)
            next_sa = torch.cat([next_state, next_action], 1)
            target_q = torch.min(self.q1_target(next_sa), self.q2_target(next_sa))
            target_q = reward + not_done * self.discount * target_q
        sa = torch.cat([state, action], 1)
        critic_loss = F.mse_loss(self.q1(sa), target_q) + F.mse_loss(self.q2(sa), target_q)
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_opt.step()
        if self.total_it % self.policy_freq == 0:
            actor_loss = -self.q1(torch.cat([state, self._pi(self.actor, state)], 1)).mean()
            self.actor_opt.zero_grad()
            actor_loss.backward()
            self.actor_opt.step()
            self._soft_update()

    def _soft_update(self) -> None:
        with self.torch.no_grad():
            for net, target in ((self.q1, self.q1_target), (self.q2, self.q2_target), (self.actor, self.actor_target)):
                for p, tp in zip(net.parameters(), target.parameters()):
                    tp.mul_(1 - self.tau).add_(self.tau * p)


# --------------------------------------------------------------------------------------
# The training loop (Fujimoto's main.py)


class Trainer:
    """One body, one TD3 agent: ``step()`` is one env step plus (after warm-up) one update."""

    def __init__(
        self,
        genome: G.Genome,
        *,
        seed: int = 0,
        device: str = "cpu",
        start_steps: int = 25_000,
        expl_noise: float = 0.1,
        batch_size: int = 256,
        buffer_size: int = int(1e6),
        env_kwargs: dict | None = None,
        td3_kwargs: dict | None = None,
    ):
        import torch

        torch.manual_seed(seed)
        self.genome, self.seed, self.env_kwargs = genome, seed, dict(env_kwargs or {})
        self.env = MorphEnv(genome, seed=seed, **self.env_kwargs)
        e = self.env
        self.agent = TD3(e.obs_dim, e.action_dim, e.max_action, device, **(td3_kwargs or {}))
        self.buffer = ReplayBuffer(e.obs_dim, e.action_dim, buffer_size, seed=seed)
        self.rng = np.random.default_rng(seed + 1)
        self.start_steps, self.expl_noise, self.batch_size = start_steps, expl_noise, batch_size
        self.t, self.state = 0, e.reset()
        self._eval_env = None

    def action(self) -> np.ndarray:
        m = self.env.max_action
        if self.t < self.start_steps:
            return self.rng.uniform(-m, m, self.env.action_dim)
        noise = self.rng.normal(0.0, m * self.expl_noise, self.env.action_dim)
        return (self.agent.select_action(self.state) + noise).clip(-m, m)

    def step(self) -> None:
        action = self.action()
        next_state, reward, terminated, truncated = self.env.step(action)
        self.buffer.add(self.state, action, next_state, reward, terminated)  # truncation is not terminal
        self.state = self.env.reset() if (terminated or truncated) else next_state
        if self.t >= self.start_steps:
            self.agent.train(self.buffer, self.batch_size)
        self.t += 1

    def evaluate(self, episodes: int = 10) -> float:
        """Mean return of deterministic episodes; the eval env is reseeded identically each time."""
        if self._eval_env is None:
            self._eval_env = MorphEnv(self.genome, **self.env_kwargs)
        env, total = self._eval_env, 0.0
        env.seed(self.seed + 100)
        for _ in range(episodes):
            state, done = env.reset(), False
            while not done:
                state, reward, terminated, truncated = env.step(self.agent.select_action(state))
                total += reward
                done = terminated or truncated
        return total / episodes


def train(
    genome: G.Genome,
    steps: int,
    *,
    eval_every: int = 5000,
    eval_episodes: int = 10,
    out: str | None = None,
    **trainer_kwargs,
) -> list[tuple[int, float, float]]:
    """Train for ``steps`` env steps; returns (step, eval_return, wall_s) rows, t = 0 included."""
    trainer = Trainer(genome, **trainer_kwargs)
    start, rows = time.perf_counter(), []
    writer, f = None, None
    if out:
        f = open(out, "w", newline="")
        writer = csv.writer(f)
        writer.writerow(["step", "eval_return", "wall_s"])

    def record():
        row = (trainer.t, trainer.evaluate(eval_episodes), time.perf_counter() - start)
        rows.append(row)
        print(f"step={row[0]} eval_return={row[1]:.3f} wall_s={row[2]:.1f}", flush=True)
        if writer:
            writer.writerow([row[0], f"{row[1]:.6g}", f"{row[2]:.3f}"])
            f.flush()

    try:
        record()
        while trainer.t < steps:
            trainer.step()
            if trainer.t % eval_every == 0:
                record()
    finally:
        if f:
            f.close()
    return rows


def measure_steps_per_s(n_steps: int, device: str = "cpu", genome: G.Genome | None = None, warmup: int = 300) -> float:
    """Steady-state (env step + one TD3 update) per second, updates from the first step.

    ``warmup`` steps run first and are not timed (allocation, cuDNN/cuBLAS init).
    """
    trainer = Trainer(genome or G.ant(), device=device, start_steps=0)
    for _ in range(warmup):
        trainer.step()
    _sync(device)
    start = time.perf_counter()
    for _ in range(n_steps):
        trainer.step()
    _sync(device)
    return n_steps / (time.perf_counter() - start)


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        import torch

        torch.cuda.synchronize()


# --------------------------------------------------------------------------------------
# Command line


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--genome", help="genome JSON file (default: the hand-designed Ant)")
    p.add_argument("--steps", type=int, default=500_000, help="env steps to train (seed code: 500k)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-every", type=int, default=5000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--start-steps", type=int, default=25_000, help="random-action warm-up steps")
    p.add_argument("--device", default="cpu", choices=["cpu", "cuda"], help="where the networks run")
    p.add_argument("--out", help="write step,eval_return,wall_s rows to this CSV")
    p.add_argument("--time-only", type=int, metavar="N", help="only measure steps/s over N steps")
    args = p.parse_args(argv)
    genome = G.load(args.genome) if args.genome else G.ant()
    if args.time_only:
        import torch

        rate = measure_steps_per_s(args.time_only, args.device, genome)
        print(f"reference_td3 steps_per_s={rate:.2f} device={args.device} torch={torch.__version__}")
        return 0
    train(
        genome, args.steps, eval_every=args.eval_every, eval_episodes=args.eval_episodes, out=args.out,
        seed=args.seed, device=args.device, start_steps=args.start_steps,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
