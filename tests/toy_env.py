"""A tiny pure-JAX env implementing the project's env protocol, for CPU tests.

A point mass in the plane pushed by A "actuators" (A = action_size, padded): actuator i
applies force ``motor_i * gear_i`` (gear (A, 2)), where ``motor`` follows the masked
action with a first-order lag. Reward = healthy_reward + forward_weight·vx − ctrl_cost·Σa²
(defaults 0 and 1; an Ant-like scale, values in the hundreds at discount 0.99, with
healthy_reward 1 and forward_weight 5); the episode
terminates when |y| > y_limit (or the state is non-finite) and is truncated at
``episode_length`` steps. Observation (O = 3 + A + pad_obs):
``[y, vx, vy, motor_1..A (0 for masked actuators), 0 × pad_obs]`` — padded entries are
constant 0.

Protocol: ``reset(body, keys (E,) or (E, 2)) -> ToyState``; ``step(body, state,
action (E, A), auto_reset=True) -> ToyState`` with auto-reset (``auto_reset=False``: an
ended env stays where it ended, as an evaluation steps it), ``info["truncation"]`` and
``info["final_obs"]``. Bodies differ by mass, gear and action mask.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ToyBody:
    action_mask: jax.Array  # (A,) float 0/1
    mass: jax.Array         # ()
    gear: jax.Array         # (A, 2) force direction × strength of each actuator
    nan_reward: jax.Array   # () 1.0 -> every reward is NaN (test hook for non-finite safety)


DEFAULT_GEAR = ((1.0, 0.0), (0.0, 1.0), (0.5, 0.0), (-0.5, 0.0))


def make_body(mask: Sequence[float] = (1, 1, 1, 0), mass: float = 1.0,
              gear: Sequence[Sequence[float]] = DEFAULT_GEAR,
              nan_reward: bool = False) -> ToyBody:
    return ToyBody(action_mask=jnp.asarray(mask, jnp.float32),
                   mass=jnp.asarray(mass, jnp.float32),
                   gear=jnp.asarray(gear, jnp.float32),
                   nan_reward=jnp.asarray(float(nan_reward), jnp.float32))


def stack_bodies(bodies: Sequence[ToyBody]) -> ToyBody:
    """A batch of bodies with a leading (pop,) axis."""
    return jax.tree.map(lambda *x: jnp.stack(x), *bodies)


@struct.dataclass
class ToyState:
    obs: jax.Array      # (E, O)
    reward: jax.Array   # (E,)
    done: jax.Array     # (E,) 1.0 if the episode ended this step
    info: dict          # truncation (E,), final_obs (E, O), nonfinite (E,)
    metrics: dict       # episode_return (E,) running return of the current episode
    pos: jax.Array      # (E, 2)
    vel: jax.Array      # (E, 2)
    motor: jax.Array    # (E, A)
    t: jax.Array        # (E,) int32 steps into the episode
    rng: jax.Array      # (E,) keys (or (E, 2) raw keys)


@dataclass(frozen=True)
class ToyEnv:
    action_size: int = 4
    pad_obs: int = 2
    episode_length: int = 100
    dt: float = 0.1
    drag: float = 1.0
    y_limit: float = 1.0
    ctrl_cost: float = 0.05
    reset_noise: float = 0.1
    motor_lag: float = 0.5
    healthy_reward: float = 0.0   # per step while the episode runs, as the Ant's healthy reward
    forward_weight: float = 1.0

    @property
    def observation_size(self) -> int:
        return 3 + self.action_size + self.pad_obs

    # ---- single env ------------------------------------------------------------------
    def _obs(self, body, pos, vel, motor):
        return jnp.concatenate([pos[1:2], vel, motor * body.action_mask,
                                jnp.zeros((self.pad_obs,), jnp.float32)])

    def _reset_one(self, body, key):
        rng, k_pos, k_vel = jax.random.split(key, 3)
        n = self.reset_noise
        pos = jnp.array([0.0, 1.0]) * jax.random.uniform(k_pos, (2,), minval=-n, maxval=n)
        vel = jax.random.uniform(k_vel, (2,), minval=-n, maxval=n)
        motor = jnp.zeros((self.action_size,), jnp.float32)
        return pos, vel, motor, rng

    def _state(self, body, pos, vel, motor, t, rng, reward, done, trunc, final_obs, nonfinite,
               ep_ret):
        return ToyState(obs=self._obs(body, pos, vel, motor), reward=reward, done=done,
                        info={"truncation": trunc, "final_obs": final_obs,
                              "nonfinite": nonfinite},
                        metrics={"episode_return": ep_ret}, pos=pos, vel=vel, motor=motor,
                        t=t, rng=rng)

    def _reset_state(self, body, key):
        pos, vel, motor, rng = self._reset_one(body, key)
        z = jnp.zeros((), jnp.float32)
        obs = self._obs(body, pos, vel, motor)
        return self._state(body, pos, vel, motor, jnp.zeros((), jnp.int32), rng, z, z, z, obs,
                           z, z)

    def _step_one(self, body, s: ToyState, action, auto_reset=True):
        a = jnp.clip(action, -1.0, 1.0) * body.action_mask
        motor = s.motor + self.motor_lag * (a - s.motor)
        force = motor @ body.gear
        vel = s.vel + self.dt * (force / body.mass - self.drag * s.vel)
        pos = s.pos + self.dt * vel
        t = s.t + 1
        reward = self.healthy_reward + self.forward_weight * vel[0] - self.ctrl_cost * jnp.sum(a * a)
        reward = jnp.where(body.nan_reward > 0, jnp.nan, reward)
        obs = self._obs(body, pos, vel, motor)
        bad_state = ~jnp.all(jnp.isfinite(obs))
        terminated = (jnp.abs(pos[1]) > self.y_limit) | bad_state
        truncated = (t >= self.episode_length) & ~terminated
        done = terminated | truncated
        nonfinite = (bad_state | ~jnp.isfinite(reward)).astype(jnp.float32)
        ep_ret = s.metrics["episode_return"] + reward
        rng, k_reset = jax.random.split(s.rng)
        r_pos, r_vel, r_motor, _ = self._reset_one(body, k_reset)
        pick = lambda new, old: jnp.where(done & auto_reset, new, old)  # noqa: E731
        return self._state(body, pick(r_pos, pos), pick(r_vel, vel), pick(r_motor, motor),
                           pick(0, t), rng, reward, done.astype(jnp.float32),
                           truncated.astype(jnp.float32), obs, nonfinite,
                           pick(0.0, ep_ret))

    # ---- protocol (E parallel envs) ----------------------------------------------------
    def reset(self, body: ToyBody, keys: jax.Array) -> ToyState:
        return jax.vmap(self._reset_state, in_axes=(None, 0))(body, keys)

    def step(self, body: ToyBody, state: ToyState, action: jax.Array, auto_reset: bool = True) -> ToyState:
        return jax.vmap(lambda s, a: self._step_one(body, s, a, auto_reset))(state, action)
