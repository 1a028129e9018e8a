"""The peers, TD3s from outside the project: sides of the train and e2e benchmarks (imported, not run).

:func:`reference_steps_per_s` (``--reference-steps``): the seed paper's loop for one body, its gym Ant-v3
subclass and Fujimoto's TD3 in PyTorch (``.[bench]``); :func:`rejax_measure` (``--rejax``): rejax's TD3 on
Brax's Ant (``.[peer]``). Their curves (the learn benchmark's anchors) are committed, benchmarks/anchors/
README.md; the commands that made them went on 2026-12-25 (results-log). benchmarks/README.md says more.
"""

from __future__ import annotations

import copy
import time

import numpy as np

import evojax_morph as em
from evojax_morph.sim.cpu import init_qpos

# -- the reference: the seed's task on CPU MuJoCo, Fujimoto's TD3 in PyTorch -----------------------


class SeedAnt:
    """One genome on CPU MuJoCo under the seed's Ant-v3 task: reward = torso x-velocity - 0.05 |a|^2
    - 5e-4 |clip(cfrc_ext, -1, 1)|^2; terminal when the state goes bad (MuJoCo's auto-reset counts, its
    jump is no motion) or the torso leaves z in [0, 2]; truncated at 1000 steps. Observation qpos[2:],
    qvel, clip(cfrc_ext[1:]); cfrc_ext from mj_rnePostConstraint after each frame skip (one state)."""

    def __init__(self, genome: em.Genome, seed: int | None = None, frame_skip: int = 5):
        import mujoco

        self.mj, self.frame_skip, self.rng = mujoco, frame_skip, np.random.default_rng(seed)
        self.model = mujoco.MjModel.from_xml_string(em.to_mjcf(genome, em.Physics()))
        self.data = mujoco.MjData(self.model)
        self.torso = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self.dt = self.model.opt.timestep * frame_skip
        self.action_dim, self.max_action = self.model.nu, float(self.model.actuator_ctrlrange[:, 1].max())
        self.obs_dim = self.reset().shape[0]

    def reset(self) -> np.ndarray:
        m, d = self.model, self.data
        self.mj.mj_resetData(m, d)
        d.qpos[:] = init_qpos(m) + self.rng.uniform(-0.1, 0.1, m.nq)  # joints in their ranges, as the batch's
        d.qvel[:] = 0.1 * self.rng.standard_normal(m.nv)
        self.t = 0
        return self._forward()

    def step(self, action: np.ndarray):
        d = self.data
        x, bad = d.xpos[self.torso, 0], self._bad()
        d.ctrl[:] = action
        self.mj.mj_step(self.model, d, nstep=self.frame_skip)
        obs, self.t = self._forward(), self.t + 1
        unstable = self._bad() > bad
        velocity = 0.0 if unstable else (d.xpos[self.torso, 0] - x) / self.dt
        reward = velocity - 0.05 * np.sum(action**2) - 5e-4 * np.sum(np.clip(d.cfrc_ext, -1, 1) ** 2)
        ok = np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all() and 0.0 <= d.xpos[self.torso, 2] <= 2.0
        return obs, float(reward), bool(unstable or not ok), self.t >= 1000

    def _forward(self) -> np.ndarray:
        """The state's positions and contact forces (cfrc_ext: mj_rnePostConstraint) -> the observation."""
        m, d = self.model, self.data
        self.mj.mj_forward(m, d)
        self.mj.mj_rnePostConstraint(m, d)
        return np.concatenate([d.qpos[2:], d.qvel, np.clip(d.cfrc_ext[1:], -1, 1).ravel()])

    def _bad(self) -> int:
        W = self.mj.mjtWarning
        return sum(int(self.data.warning[k].number) for k in (W.mjWARN_BADQPOS, W.mjWARN_BADQVEL,
                                                              W.mjWARN_BADQACC))


class TD3:
    """Fujimoto's TD3.py: actor 256-256 tanh x max_action, twin critics 256-256, Adam 3e-4, gamma 0.99,
    tau 0.005, target noise 0.2 clipped at 0.5 (x max_action), the actor and the targets every second
    update. utils.ReplayBuffer's ring in float32 (the original keeps float64, samples float32 batches)."""

    def __init__(self, obs_dim: int, act_dim: int, max_action: float, device: str, seed: int):
        import torch
        from torch import nn

        def mlp(n_in, n_out):
            return nn.Sequential(nn.Linear(n_in, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(),
                                 nn.Linear(256, n_out)).to(device)

        self.torch, self.device, self.m, self.it = torch, torch.device(device), max_action, 0
        self.nets = [mlp(obs_dim, act_dim), mlp(obs_dim + act_dim, 1), mlp(obs_dim + act_dim, 1)]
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
        def descend(opt, loss):
            opt.zero_grad()
            loss.backward()
            opt.step()

        torch, F, m = self.torch, self.torch.nn.functional, self.m
        i = self.rng.integers(0, self.size, size=batch)
        obs, act, nxt, reward, not_done = (torch.as_tensor(a[i], device=self.device) for a in self.replay)
        (actor, q1, q2), (actor_t, q1_t, q2_t) = self.nets, self.targets
        self.it += 1
        with torch.no_grad():
            noise = (torch.randn_like(act) * 0.2 * m).clamp(-0.5 * m, 0.5 * m)
            next_sa = torch.cat([nxt, (m * torch.tanh(actor_t(nxt)) + noise).clamp(-m, m)], 1)
            target = reward + not_done * 0.99 * torch.min(q1_t(next_sa), q2_t(next_sa))
        sa = torch.cat([obs, act], 1)
        descend(self.critic_opt, F.mse_loss(q1(sa), target) + F.mse_loss(q2(sa), target))
        if self.it % 2:
            return
        descend(self.actor_opt, -q1(torch.cat([obs, m * torch.tanh(actor(obs))], 1)).mean())
        with torch.no_grad():
            for net, target in zip(self.nets, self.targets):
                for p, tp in zip(net.parameters(), target.parameters()):
                    tp.mul_(0.995).add_(0.005 * p)


def reference_steps_per_s(n_steps: int, device: str = "cpu", warmup: int = 300, seed: int = 0) -> float:
    """The reference loop's steady state on the Ant: (env step + one update) per second. main.py's
    loop past its random-action start: the actor plus N(0, 0.1 max_action), one update per env step,
    truncation not terminal; ``warmup`` steps first, untimed (allocation, cuBLAS's start)."""
    import torch

    torch.manual_seed(seed)
    env, rng = SeedAnt(em.ant(), seed), np.random.default_rng(seed + 1)
    m, state = env.max_action, env.reset()
    agent = TD3(env.obs_dim, env.action_dim, m, device, seed)
    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)
    for i in range(warmup + n_steps):
        if i == warmup:
            sync()
            t = time.perf_counter()
        action = (agent.act(state) + rng.normal(0.0, 0.1 * m, env.action_dim)).clip(-m, m)
        nxt, reward, terminated, truncated = env.step(action)
        agent.add(state, action, nxt, reward, 1.0 - terminated)
        state = env.reset() if terminated or truncated else nxt
        agent.train()
    sync()
    return n_steps / (time.perf_counter() - t)


# -- rejax: TD3 on Brax's Ant, vmapped agents (timed only) -----------------------------------------


def rejax_measure(agents: int, steps: int, envs: int = 1, buffer: int = 100_000) -> dict:
    """rejax's TD3 at our faithful recipe's settings (``TD3Config()``: 256-256 ReLU nets, batch 256, one
    update per env step, its lr, gamma, tau, noises, delay): ``jit(vmap(algo.train))`` over ``agents``
    train states, ``steps`` env steps an agent a call (rejax rounds it up); untimed calls until its
    warm-up (``fill_buffer``: one batch) is over, then one timed call -> train_throughput.py's row.
    ``global_step`` stays an unbatched scalar, as rejax keeps it, so its conds stay branches under vmap."""
    import jax
    from flax import linen as nn
    from rejax import TD3 as RejaxTD3
    from rejax.networks import DeterministicPolicy, QNetwork

    cfg = em.TD3Config(num_envs=envs, buffer_size=buffer, warmup_steps=0)
    assert cfg.actor_lr == cfg.critic_lr and cfg.max_grad_norm is None, "rejax: one lr, no norm clipping"
    algo = RejaxTD3.create(
        env="brax/ant", env_params={"backend": "mjx"}, num_envs=envs, num_epochs=cfg.updates_per_vector_step,
        batch_size=cfg.batch_size, buffer_size=buffer, fill_buffer=cfg.batch_size, learning_rate=cfg.actor_lr,
        gamma=cfg.discount, polyak=1.0 - cfg.tau, exploration_noise=cfg.expl_noise,
        target_noise=cfg.policy_noise, target_noise_clip=cfg.noise_clip, policy_delay=cfg.policy_delay,
        total_timesteps=steps, eval_freq=steps, skip_initial_evaluation=True)
    act, space = getattr(nn, cfg.activation), algo.env.action_space(algo.env_params)
    algo = algo.replace(  # TD3.create always builds 64-64 swish nets; evaluation is not timed work
        actor=DeterministicPolicy(action_dim=space.shape[0], action_range=(space.low, space.high),
                                  hidden_layer_sizes=cfg.hidden, activation=act),
        critic=QNetwork(hidden_layer_sizes=cfg.hidden, activation=act), eval_callback=lambda *_: ())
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
    start, t = int(ts.global_step), time.perf_counter()
    ts = jax.block_until_ready(train(ts))
    done, wall = int(ts.global_step) - start, time.perf_counter() - t  # env steps an agent, rejax's rounding
    return {"pop": agents, "envs": envs, "batch": algo.batch_size, "updates/vstep": algo.num_epochs,
            "steps_per_call": done, "compile_s": compile_s, "seq_step_ms": 1e3 * wall * envs / done,
            "agent_steps_s": agents * done / wall,
            "agent_updates_s": agents * done * algo.num_epochs / envs / wall}
