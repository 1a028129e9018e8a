"""Any genome on any registered task as a Brax environment, for Brax's wrappers and agents.

    from brax.training.agents.ppo.train import train
    from evojax_morph.body import genome
    from evojax_morph.sim import brax_env
    make_policy, params, metrics = train(brax_env.make(genome.load("ind_03.json"), task="goal"),
                                         num_timesteps=1_000_000, episode_length=1000, num_envs=256)

``make`` returns a ``brax.envs.base.Env`` of ONE body on its own MJCF (``mjcf.to_mjcf``
without a capacity: no padding, exactly the model ``CpuEnv`` steps and users export), put
on MJX with the batch's physics options (``cfg.physics``). Its ``reset(rng)`` and
``step(state, action)`` are one environment's, unbatched, without a time limit or auto-reset:
``brax.envs.wrappers.training.wrap`` (what PPO and SAC apply) adds the vmap, the episode
length and the auto-reset, as for Brax's own environments (``cfg.episode_length`` is not
used; pass the agent's ``episode_length``).

The task is the same code the batch and the CPU twin run (``evojax_morph.tasks``: reward,
termination, per-episode draws, observation), read through an index map of this model
built from its MuJoCo names (``cpu.own_slots``). Only the interface is the body's own:

- action (action_size,): one per segment of the genome, legs in order, segments within a
  leg in order, in [-1, 1]: the batch's one-per-slot layout without its absent slots
  (``action_slots``: each action's slot);
- observation (observation_size,): the task's observation without the entries of absent
  slots (``obs_index``: the padded layout's entries kept, in order), the task's extra last.

``cfg.capacity`` is not used (the body has exactly its own parts). ``state.info["task"]``
holds the episode's draws, ``state.info["fitness"]`` the step's fitness reward (``env.fitness``); Brax's auto-reset restores the first state of the batch, and
with it those draws, as it does for its own environments. ``sys`` is the ``mjx.Model``,
read on every call, so Brax's domain randomisation (``randomization_fn``) can replace it;
``mj_model`` is the MuJoCo model (for rendering a rollout's ``pipeline_state``).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State

from evojax_morph import tasks
from evojax_morph.body import genome as G
from evojax_morph.body import mjcf
from evojax_morph.body._mjx import mjx
from evojax_morph.body.template import slot_masks
from evojax_morph.sim import cpu, env, recipe
from evojax_morph.tasks.base import FITNESS
from evojax_morph.tasks.config import EnvConfig

# Brax 0.14.2's agents (PPO, SAC, APG) replicate their state with jax.device_put_replicated,
# which jax 0.10 took out of its namespace (still defined in jax._src.api): put it back for
# them, only where it is missing, so that they run on this project's jax.
# Where jax has dropped it altogether, nothing is patched: the env itself still works, and
# only those agents fail, with jax's own AttributeError.
if "device_put_replicated" not in vars(jax):
    from jax._src import api as _jax_api

    if hasattr(_jax_api, "device_put_replicated"):
        jax.device_put_replicated = _jax_api.device_put_replicated


def make(genome: G.Genome, task: str = "walk", **cfg) -> "BraxEnv":
    """The Brax env of ``genome`` on ``task`` with the task's defaults and ``cfg`` overrides
    (``EnvConfig`` fields: ``frame_skip=5``, ``contact_forces=False``, ``physics=...``)."""
    return BraxEnv(genome, tasks.get(task).default_config(**cfg))


class BraxEnv(Env):
    """One body, one environment, Brax's interface (see the module docstring)."""

    def __init__(self, genome: G.Genome, cfg: EnvConfig = EnvConfig()):
        G.validate(genome)
        # the tightest template that holds the body: its slot layout is what the task reads
        capacity = G.Capacity(max_legs=len(genome.legs), max_segments=max(len(leg.segments) for leg in genome.legs))
        self.genome, self.cfg = genome, dataclasses.replace(cfg, capacity=capacity)
        self.task = tasks.get(cfg.task)
        self.mj_model = mjcf.compile_model(genome, cfg.physics)
        self.sys = mjx.put_model(self.mj_model)
        self.index = cpu.own_slots(cpu.slot_map(genome, self.mj_model, capacity), self.mj_model, capacity)
        self.hinge, self.ball = slot_masks(genome, capacity)
        self.obs_mask = self.task.obs_mask(self.cfg, self.hinge, self.ball)
        self.obs_index = np.flatnonzero(self.obs_mask)  # (observation_size,) the padded entries kept
        self.action_slots = np.flatnonzero(self.hinge + self.ball)  # (action_size,) each action's slot
        self._qpos0 = cpu.init_qpos(self.mj_model).astype(np.float32)
        # the body's own healthy range (cpu.healthy_range, as the batch and the CPU twin), or None
        self.healthy_z = (jnp.asarray(cpu.healthy_range(genome, self.cfg), jnp.float32)
                          if self.cfg.healthy_z_mode == "relative" else None)
        self._quats = cpu.quaternion_index(self.mj_model)  # (k, 4) qpos of the free and ball quaternions

    # -- Brax's Env interface ----------------------------------------------------------------

    @property
    def observation_size(self) -> int:
        return len(self.obs_index)

    @property
    def action_size(self) -> int:
        return len(self.action_slots)

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def dt(self) -> float:
        """Seconds per ``step`` (frame_skip physics steps)."""
        return self.cfg.dt

    def reset(self, rng: jax.Array) -> State:
        """rng: one PRNG key. The start pose with the env's reset noise (as ``CpuEnv.reset``:
        every joint and the torso) and the task's draws for the episode."""
        cfg, m = self.cfg, self.sys
        k_pos, k_vel, k_task = recipe.reset_keys(rng)  # the batch's own keys
        n, nq, nv = cfg.reset_noise, self.mj_model.nq, self.mj_model.nv
        qpos = self._qpos0 + jax.random.uniform(k_pos, (nq,), minval=-n, maxval=n)
        qpos = recipe.unit_quaternions(jnp, qpos, self._quats)
        qvel = n * jax.random.normal(k_vel, (nv,))
        data = recipe.settle(env.MJX, m, mjx.make_data(m).replace(qpos=qpos, qvel=qvel), cfg)
        info = self.task.reset_info(jnp, k_task, jnp.asarray(self._qpos0), cfg)
        obs = (self.task.observation(jnp, env.reading(data, info), self.index, cfg) * self.obs_mask)[self.obs_index]
        zero = jnp.zeros(())
        return State(pipeline_state=data, obs=obs, reward=zero, done=zero,
                     metrics={k: zero for k in self.task.metrics}, info={"task": info, FITNESS: zero})

    def step(self, state: State, action: jax.Array) -> State:
        """action (action_size,) -> the state one control step later; ``done`` 1.0 when the
        task's termination (or a non-finite state, whose obs and reward are zeroed) ends it.
        The task's terms update ``metrics``, whose other keys (a wrapper's) are kept."""
        cfg, info = self.cfg, state.info["task"]
        per_slot = jnp.zeros(cfg.capacity.slots).at[self.action_slots].set(action)
        wiring = recipe.Wiring(self.hinge, self.ball, self.index, self.mj_model.nu, self.obs_mask)
        data, (obs, reward, healthy, _, terms) = recipe.step(
            env.MJX, self.task, cfg, self.sys, state.pipeline_state, per_slot, wiring,
            lambda d: env.reading(d, info, self.healthy_z))
        fitness = terms.pop(FITNESS)  # the step's fitness reward (env.fitness), as the batch's info holds it
        return state.replace(pipeline_state=data, obs=obs[self.obs_index], reward=reward,
                             done=(~healthy).astype(jnp.float32), metrics={**state.metrics, **terms},
                             info={**state.info, FITNESS: fitness})
