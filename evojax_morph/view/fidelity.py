"""Does the CPU replay simulate the body the batch trained? An open-loop comparison.

A trained policy's closed-loop return is chaotic: float32 MJX in a padded template against
float64 CPU MuJoCo on the body's own MJCF, or one set of reset draws against another, give
returns that differ by far more than any tolerance on them could allow without also letting
a wrong model through. So the replay check compares what must agree instead: from the
noise-free start pose, the same action sequence (the saved policy's own actions, recorded on
the CPU) applied to the body in the batch's simulator and in CPU MuJoCo, over the first
:data:`SECONDS` of simulated time. A wrong model, wrong physics options or a wrong
observation layout moves the torso or the observation far more than the padding does.

The batch's side runs in float64 (``jax.enable_x64`` around this one program) under MJX's JAX
impl, for a run trained under Warp too (``env.physics.impl``; Warp is float32 only): the same
template, body construction and step as training's, without float32's rounding. In float32
a correct body failed: the smoke run's one-legged body (tests/test_render.py, EDGE_GENOME)
reaches a joint limit at 0.34 s and its foot's floor contact comes and goes at the edge of
its margin at 0.43 s; which step each constraint starts on is float32's rounding against
float64's, and the torso ended 20.4 mm apart, on the body's own model as in any template
(float64 MJX: 0.0001 mm). Over the smoke run's 10 bodies the float64 gap is at most 0.22 mm
(the held joints of the padded template; CPU MuJoCo in the template gives the same).

:func:`open_loop` runs it and returns a :class:`Fidelity`. JAX and MJX are imported when it
runs; it compiles one program per template and physics (about a minute on 2 CPU cores,
measured 60 s for a 4 x 2 template; ``render`` and ``report`` keep it in the train command's
persistent compilation cache, so a later check of the same run loads it in seconds).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

SECONDS = 0.5  # the window compared: early enough that contacts have not amplified float32 rounding
TORSO_MM = 20.0  # allowed torso-position gap: over 2x the largest float32 gap once seen on correct bodies (7.8 mm)
OBS_GAP = 0.01  # allowed observation gap (largest entry) over the first OBS_STEPS control steps
OBS_STEPS = 3  # the first steps, where both sides are still the same state to float32 rounding

# Measured with the batch's side in float32, before it ran in float64 (CPU, 4 x 3 template, the
# batch's default physics; the policy's or random actions):
# on correct bodies, the 10 of a smoke run and 5 example bodies x 4 action sequences, the torso
# gap was at most 3.3 mm and the first steps' observation gap at most 1.2e-4. With the CPU
# model made wrong, the observation gap was at least 1.1 (every gear x 1.2), 0.21 (every joint
# damping x 1.5) and 0.021 (the torso's mass doubled): a changed gear, damping or mass fails on
# the observations alone. A mass change on a body still in the air at 0.5 s moves its joints
# little: a torso mass x 1.2 gave 0.0065 on one such body (passed), 0.023 on the Ant (failed).


@dataclass(frozen=True)
class Fidelity:
    """The open-loop comparison of one body: the largest torso-position gap (mm) over
    ``seconds`` and the largest observation-entry gap over the first OBS_STEPS steps."""

    torso_mm: float
    obs_gap: float
    seconds: float
    steps: int

    @property
    def agree(self) -> bool:
        return bool(self.torso_mm <= TORSO_MM and self.obs_gap <= OBS_GAP)

    def line(self) -> str:
        """``open loop (...): torso X mm apart (allowed 20), observations Y apart (allowed 0.01); same body and physics: yes|no``."""
        return (f"open loop (the policy's actions from the start pose, {self.seconds:g} s, through the batch's MJX "
                f"and CPU MuJoCo): torso {self.torso_mm:.2f} mm apart (allowed {TORSO_MM:g}), observations "
                f"{self.obs_gap:.2g} apart (allowed {OBS_GAP:g}); same body and physics: "
                f"{'yes' if self.agree else 'no'}")

    def mismatch(self) -> str:
        """One line on what disagrees ('' when both agree)."""
        if self.agree:
            return ""
        what = []
        if self.torso_mm > TORSO_MM:
            what.append(f"the torso {self.torso_mm:.1f} mm apart within {self.seconds:g} s (allowed {TORSO_MM:g})")
        if self.obs_gap > OBS_GAP:
            what.append(f"observations {self.obs_gap:.3g} apart in the first {OBS_STEPS} steps (allowed {OBS_GAP:g})")
        return ("the batch's MJX and CPU MuJoCo simulate this body differently under the same actions: "
                + " and ".join(what))


def record_actions(walker, policy, steps: int) -> np.ndarray:
    """(steps, slots): the policy's actions from the noise-free start pose on the CPU twin
    (fewer rows when the episode ends before ``steps``)."""
    obs, actions = walker.reset(None), []
    for _ in range(steps):
        a = np.asarray(policy(obs), np.float32)
        actions.append(a)
        obs, _, terminated, truncated = walker.step(a)
        if terminated or truncated:
            break
    return np.stack(actions)


def _cpu_trajectory(walker, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Torso positions (steps, 3) and observations (steps + 1, obs) of the CPU twin."""
    obs, torso = [walker.reset(None)], []
    for a in actions:
        obs.append(walker.step(a)[0])
        torso.append(walker.data.qpos[:3].copy())
    return np.stack(torso), np.stack(obs)


@functools.lru_cache(maxsize=8)
def _batch_program(env_cfg, spec):
    """(env, jitted (body, actions, info) -> (torso, obs)), built and called under
    ``jax.enable_x64(True)`` (:func:`_batch_trajectory`): the batch's simulator stepping one
    body of template ``spec`` under a given action sequence, built once per (cfg, template) in
    a process (the body, the actions and the episode's draws are arguments, so one program
    serves every body of a template and JAX's persistent cache keeps it across processes)."""
    import jax
    import jax.numpy as jnp

    from evojax_morph.body._mjx import mjx  # quiet: without the warp package, mujoco.mjx prints two lines
    from evojax_morph.sim import recipe
    from evojax_morph.sim.env import MJX, MorphEnv, reading

    env = MorphEnv(env_cfg, spec)

    @jax.jit
    def run(body, actions, info):
        m = body.model
        data = recipe.settle(MJX, m, mjx.make_data(m).replace(qpos=env.init_qpos(m)), env.cfg)
        obs0 = env.task.observation(jnp, reading(data, info, env.healthy_z(body)), env.layout, env.cfg) * body.obs_mask

        def step(d, a):
            d, obs, *_ = env._step_one(body, d, a, info)
            return d, (d.qpos[:3], obs)

        _, (torso, obs) = jax.lax.scan(step, data, actions)
        return torso, jnp.concatenate([obs0[None], obs])

    return env, run


def _batch_trajectory(genome, env_cfg, spec, actions: np.ndarray, info) -> tuple[np.ndarray, np.ndarray]:
    """The same in the batch's simulator: the genome in the template ``spec`` (MJX, float64)."""
    import jax
    import jax.numpy as jnp

    # float64: the check compares models and physics, not float32's rounding (module docstring);
    # the env is built inside too, so that its constants are traced in the program's precision.
    # MJX's JAX impl whatever the run stepped with: Warp's kernels are float32 only, and a run
    # trained under Warp then replays where warp-lang is absent (fidelity.py --impl compares them)
    env_cfg = dataclasses.replace(env_cfg, physics=dataclasses.replace(env_cfg.physics, impl="jax"))
    with jax.enable_x64(True):
        env, run = _batch_program(env_cfg, spec)
        body = jax.tree.map(lambda x: x[0], env.bodies([genome]))
        torso, obs = run(body, jnp.asarray(actions, jnp.float32), jax.tree.map(jnp.asarray, info))
    return np.asarray(torso), np.asarray(obs)


def _gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| per entry, 0 where both are non-finite (both blew up), inf where one is."""
    fa, fb = np.isfinite(a), np.isfinite(b)
    return np.where(fa & fb, np.abs(np.where(fa, a, 0) - np.where(fb, b, 0)), np.where(fa | fb, np.inf, 0.0))


def open_loop(walker, policy, spec, seconds: float = SECONDS) -> Fidelity:
    """Compare the CPU twin ``walker`` (a ``CpuEnv`` of template ``spec``) with the batch's
    simulator on the same genome, under the policy's own actions, over ``seconds`` from the
    noise-free start pose."""
    steps = max(1, round(seconds / walker.cfg.dt))
    cfg = walker.cfg
    actions = record_actions(walker, policy, steps)
    cpu_torso, cpu_obs = _cpu_trajectory(walker, actions)
    # the batch always steps `steps` (zero actions past an early end, not compared): one program per template
    padded = np.zeros((steps, actions.shape[1]), np.float32)
    padded[: len(actions)] = actions
    mjx_torso, mjx_obs = _batch_trajectory(walker.genome, cfg, spec, padded, walker.info)
    mjx_torso, mjx_obs = mjx_torso[: len(actions)], mjx_obs[: len(actions) + 1]
    torso_mm = float(np.max(np.linalg.norm(_gap(cpu_torso, mjx_torso), axis=-1))) * 1000.0
    n = min(OBS_STEPS + 1, len(cpu_obs))
    obs_gap = float(np.max(_gap(cpu_obs[:n], mjx_obs[:n])))
    return Fidelity(torso_mm, obs_gap, len(actions) * walker.cfg.dt, len(actions))
