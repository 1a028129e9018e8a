"""The batched env's CPU twin: one genome's own MJCF stepped by MuJoCo.

``CpuEnv`` compiles the per-genome MJCF (what users export and view) and runs the same
task as ``env.MorphEnv``: the task's functions (``evojax_morph.tasks``), the same action
mapping and masks, on numpy instead of jax.numpy. So a policy trained in the batch can be
replayed, rendered and checked on the body alone, the way a user would after downloading
a run, and tests can compare the batch with plain MuJoCo. No JAX is imported.

The observation and action layouts are those of a padded template (``spec``, a
``template.TemplateSpec``; default the full template of ``cfg.capacity``): a replay must use
the template the policy was trained in (a run records it per generation,
``store.generation.load_template``).

:func:`healthy_range` is where every simulator (this one, the batch, ``brax_env``) gets a
body's healthy torso height range from (``env.healthy_z_mode``).
"""

from __future__ import annotations

import functools
import math

import mujoco
import numpy as np

from evojax_morph import tasks
from evojax_morph.body import genome as G
from evojax_morph.body import mjcf
from evojax_morph.body.template import TemplateSpec, as_spec, slot_masks
from evojax_morph.sim import recipe
from evojax_morph.tasks.base import FITNESS, Reading, Slots, inside_range, is_finite
from evojax_morph.tasks.config import EnvConfig


def _in_place(fn):
    """A MuJoCo C function of (m, d), which changes ``d`` in place, as the recipe's (m, d) -> d."""
    def call(m, d):
        fn(m, d)
        return d
    return call


def _set_ctrl(d, ctrl):
    d.ctrl[:] = ctrl
    return d


def _repeat(n, f, d):
    for _ in range(n):
        d = f(d)
    return d


# MuJoCo C for the recipe (``recipe.Simulator``): MjData stepped in place
CPU = recipe.Simulator(step=_in_place(mujoco.mj_step), forward=_in_place(mujoco.mj_forward),
                       rne_postconstraint=_in_place(mujoco.mj_rnePostConstraint), set_ctrl=_set_ctrl, repeat=_repeat,
                       xp=np)


def init_qpos(m: mujoco.MjModel) -> np.ndarray:
    """The rest pose with every limited hinge moved inside its range (as ``MorphEnv.init_qpos``)."""
    qpos = m.qpos0.copy()
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE and m.jnt_limited[j]:
            a = m.jnt_qposadr[j]
            qpos[a] = inside_range(qpos[a], *m.jnt_range[j])
    return qpos


SETTLE_S = 2.0  # seconds of zero actions after which a body's torso height is its rest height


@functools.lru_cache(maxsize=4096)
def rest_height(genome: G.Genome, physics: mjcf.Physics) -> float:
    """The torso height a body comes to rest at: released from its noiseless start pose
    (:func:`init_qpos`) and left ``SETTLE_S`` seconds under zero actions in CPU MuJoCo on its
    own MJCF with ``physics``; rounded to 1 mm, so that the last bits of one machine's
    floating point do not move a range. NaN if the simulation blows up on its own.

    Measured on the ``paper`` preset's first 30 bodies (seeds 0-2) and the Ant: most are
    still within 0.1 mm after 1-2 s; a few sag on by a few centimetres over the next 3 s."""
    m = mjcf.compile_model(genome, physics)
    d = mujoco.MjData(m)
    d.qpos[:] = init_qpos(m)
    mujoco.mj_forward(m, d)
    for _ in range(round(SETTLE_S / m.opt.timestep)):
        mujoco.mj_step(m, d)
    z = float(d.qpos[2])
    return round(z, 3) if math.isfinite(z) else math.nan


def healthy_range(genome: G.Genome, cfg: EnvConfig) -> tuple[float, float]:
    """(low, high) torso height of ``genome``'s healthy range under ``cfg``.

    ``env.healthy_z_mode`` absolute: ``cfg.healthy_z`` for every body. relative:
    ``cfg.healthy_z`` is the Ant's range (Gymnasium's [0.2, 1] under ``walk-ant-v5``), fitted
    to each body by the Ant's own proportions:

    * low = low x (its rest height / the Ant's), :func:`rest_height` of both under the run's
      physics (the Ant's 0.3825 m under the batch's defaults). A body has *fallen* when its
      torso is below that share of the height it rests at on its own legs: 52 % under
      ``walk-ant-v5``, as for the Ant (0.2 of 0.3825 m). A body resting at 0.1 m ends its
      episode below 0.052 m: propped up on its legs by a torso of radius 0.04 m, that is its
      torso down on the floor (collapsed, or lying on its back); a body resting on its torso
      already (radius 0.1 m) cannot fall further, as the Ant (0.25 m) cannot under Gymnasium's
      0.2 m: only its being pushed into the floor ends its episode.
    * high = high x (its start height / the Ant's) (``mjcf.start_height``: 0.75 m for all but
      bodies whose legs reach further down). The upper end is not a fall: it ends an episode
      where the body was thrown up, and must hold the body's start pose, from where it is
      dropped; scaling it down to a low body's rest height would end its episodes before it
      landed.

    The Ant's range is exactly ``cfg.healthy_z`` (both ratios are 1). A body whose zero-action
    settle blows up keeps ``cfg.healthy_z`` (it blows up in training as well). Cached per
    (genome, physics): the batch, the CPU twin and ``brax_env`` compute the same numbers."""
    lo, hi = (float(v) for v in cfg.healthy_z)
    if cfg.healthy_z_mode == "absolute":
        return lo, hi
    ant, physics = G.ant(), cfg.physics
    rest, rest_ant = rest_height(genome, physics), rest_height(ant, physics)
    if not (math.isfinite(rest) and rest > 0 and math.isfinite(rest_ant) and rest_ant > 0):
        return lo, hi
    return lo * (rest / rest_ant), hi * (mjcf.start_height(genome, physics) / mjcf.start_height(ant, physics))


def quaternion_index(m: mujoco.MjModel) -> np.ndarray:
    """(k, 4) qpos indices of the quaternion of every free joint (its last 4) and ball joint."""
    # ``==`` with the numpy value first: ``jnt_type[j] in (enum, ...)`` compares enum == int32, always False
    free, ball = mujoco.mjtJoint.mjJNT_FREE, mujoco.mjtJoint.mjJNT_BALL
    starts = [m.jnt_qposadr[j] + (3 if m.jnt_type[j] == free else 0)
              for j in range(m.njnt) if m.jnt_type[j] == free or m.jnt_type[j] == ball]
    return np.asarray(starts, np.int64)[:, None] + np.arange(4)


def slot_map(genome: G.Genome, m: mujoco.MjModel, capacity: G.Capacity | TemplateSpec) -> dict[int, tuple]:
    """slot -> (joint kind, joint id, actuator id, body id) for the slots the genome uses
    (slots of ``capacity``: a Capacity or a TemplateSpec)."""
    out = {}
    for i, leg in enumerate(genome.legs):
        for j, seg in enumerate(leg.segments):
            name = f"leg{i}_seg{j}"
            out[i * capacity.max_segments + j] = (
                seg.joint,
                mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name),
                mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name),
                mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name),
            )
    return out


def own_slots(slots: dict[int, tuple], m: mujoco.MjModel, capacity: G.Capacity | TemplateSpec) -> Slots:
    """The ``SlotIndex`` of the genome's own model, from :func:`slot_map`, in the layout of
    template ``capacity`` (a Capacity: its full template). A slot the genome does not use
    (and the other joint kind of a used one) points at index 0, which the masks zero, so the
    shared functions read this model as they read the padded template."""
    spec = as_spec(capacity)
    idx = {f: np.zeros(spec.slots, np.int64) for f in Slots.__dataclass_fields__ if f != "spec"}
    for s, (kind, jid, aid, bid) in slots.items():
        idx[f"{kind}_qpos"][s] = m.jnt_qposadr[jid]
        idx[f"{kind}_dof"][s] = m.jnt_dofadr[jid]
        idx[f"{kind}_act"][s] = aid
        idx["slot_body"][s] = bid
    return Slots(**idx, spec=spec)


class CpuEnv:
    """One environment of one body: ``reset``, ``step``, ``episode`` (gym-style, numpy);
    observations and actions in the layout of template ``spec`` (default: the full template
    of ``cfg.capacity``), which must hold the genome."""

    def __init__(self, genome: G.Genome, cfg: EnvConfig = EnvConfig(), spec: TemplateSpec | None = None):
        self.genome, self.cfg = genome, cfg
        self.spec = as_spec(cfg.capacity if spec is None else spec)
        self.spec.check(genome)
        self.task = tasks.get(cfg.task)
        self.model = mjcf.compile_model(genome, cfg.physics)
        self.data = mujoco.MjData(self.model)
        self.slots = self.spec.slots
        self._slot = slot_map(genome, self.model, self.spec)  # also read by benchmarks/fidelity.py
        self.index = own_slots(self._slot, self.model, self.spec)
        self.hinge, self.ball = slot_masks(genome, self.spec)
        self.obs_mask = self.task.obs_mask(cfg, self.hinge, self.ball, self.spec)
        self.steps = 0
        self.fitness, self.fitness_return = 0.0, 0.0  # the last step's fitness reward; the episode's sum (episode)
        self.info = self.task.reset_info(np, None, init_qpos(self.model), cfg)  # the episode's draws (reset)
        # the body's own healthy range (healthy_range), None where env.healthy_z applies as it is
        self.healthy_z = np.asarray(healthy_range(genome, cfg)) if cfg.healthy_z_mode == "relative" else None

    # -- state -----------------------------------------------------------------------------

    def reading(self) -> Reading:
        """The current state as the task reads it (copies: MuJoCo steps its arrays in place)."""
        d = self.data
        return Reading(d.qpos.copy(), d.qvel.copy(), d.cfrc_ext.copy(), self.info, self.healthy_z)

    def reset(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """Reset to the initial pose, with the env's reset noise when ``rng`` is given, and
        draw the task's episode (``Task.reset_info``; without ``rng`` its fixed middle one)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        qpos0 = init_qpos(m)
        d.qpos[:] = qpos0
        if rng is not None and self.cfg.reset_noise > 0:
            n = self.cfg.reset_noise
            d.qpos[:] += rng.uniform(-n, n, m.nq)
            d.qvel[:] = n * rng.standard_normal(m.nv)
            d.qpos[:] = recipe.unit_quaternions(np, d.qpos, quaternion_index(m))
        # drawn after the noise, so that a seed's noise is what it was before tasks drew anything
        self.info = self.task.reset_info(np, rng, qpos0, self.cfg)
        self._forward()
        self.steps, self.fitness, self.fitness_return = 0, 0.0, 0.0
        return self.obs()

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray | None = None) -> np.ndarray:
        """Put the body in a given state (qvel zero unless given), keeping the episode's
        task draws; returns its observation. For scripted motions and recorded states."""
        self.data.qpos[:] = qpos
        self.data.qvel[:] = 0.0 if qvel is None else qvel
        self._forward()
        return self.obs()

    def _forward(self) -> None:
        recipe.settle(CPU, self.model, self.data, self.cfg)

    def obs(self) -> np.ndarray:
        """The observation in the batched env's padded layout (zeros for absent parts)."""
        obs = self.task.observation(np, self.reading(), self.index, self.cfg) * self.obs_mask
        return obs.astype(np.float32)

    # -- one control step ------------------------------------------------------------------

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool]:
        """action: (slots,) in [-1, 1]. Returns (obs, reward, terminated, truncated); the
        step's fitness reward (``env.fitness``, as the batch's ``info["fitness"]``) is left in
        ``self.fitness``."""
        cfg, m = self.cfg, self.model
        wiring = recipe.Wiring(self.hinge, self.ball, self.index, m.nu, self.obs_mask)
        _, (obs, reward, healthy, _, terms) = recipe.step(
            CPU, self.task, cfg, m, self.data, np.asarray(action, np.float64), wiring, lambda d: self.reading())
        self.fitness = float(terms[FITNESS])
        self.steps += 1
        healthy = bool(healthy)
        truncated = healthy and self.steps >= cfg.episode_length
        return obs.astype(np.float32), float(reward), not healthy, truncated

    def blown_up(self) -> bool:
        """A non-finite state or |qvel| >= env.max_velocity: ``step`` zeroes the reward and
        ends the episode; nothing past it is worth simulating."""
        r = self.reading()
        obs = self.task.observation(np, r, self.index, self.cfg) * self.obs_mask
        return not bool(is_finite(np, r, obs, self.cfg))

    def termination(self) -> str | None:
        """Why the current state ends an episode (``step``'s ``terminated``), in words; None
        while the body is healthy."""
        cfg, d = self.cfg, self.data
        if self.blown_up():
            if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
                return "non-finite state (the simulation blew up)"
            if np.max(np.abs(d.qvel)) >= cfg.max_velocity:
                return (f"|qvel| reached {np.max(np.abs(d.qvel)):.3g} >= env.max_velocity {cfg.max_velocity:g} "
                        "(the simulation blew up)")
            return "non-finite contact forces (the simulation blew up)"
        return self.task.why_unhealthy(self.reading(), cfg)

    def episode(self, policy, rng: np.random.Generator | None = None, frames: list | None = None, render=None):
        """Run one episode with ``policy(obs) -> action``; returns the return (its fitness
        return is left in ``self.fitness_return``).

        ``render(model, data)`` is called after every step when given (for videos)."""
        obs, ret = self.reset(rng), 0.0
        for _ in range(self.cfg.episode_length):
            obs, r, terminated, truncated = self.step(policy(obs))
            ret += r
            self.fitness_return += self.fitness
            if render is not None:
                render(self.model, self.data)
            if terminated or truncated:
                break
        return ret
