"""Any registered task on the padded template, batched as ``(pop, envs, ...)``.

``MorphEnv`` follows Brax's ``Env`` interface (``reset``, ``step``, a ``State`` with
``pipeline_state, obs, reward, done, metrics, info``), written for one body and its ``E``
parallel environments; the population axis comes from ``jax.vmap`` over ``padded.Bodies``
(``vmap_reset`` / ``vmap_step`` do exactly that, naming the axis ``POPULATION``: then a step
computes the resets only when some episode of the population ended, see
:func:`any_in_population`; a vmap without the name gives the same numbers, resets computed
every step). This module owns the physics (MJX steps,
resets, auto-reset at the end of an episode); what the body observes, what it is rewarded
for and when its episode ends come from the task (``evojax_morph.tasks``, chosen by
``cfg.task``), whose functions the CPU twin (``cpu.py``) calls too.

A body whose state goes non-finite (or blows up: any |qvel| above ``max_velocity``) is
terminated, its observation and reward zeroed, counted in ``metrics["nonfinite"]`` and
reset; vmap keeps every body's numbers apart.

What a task draws for an episode at reset (``Task.reset_info``: a goal, a rest height) is
kept in ``State.info["task"]`` (``(E, ...)`` arrays), drawn again whenever an env resets.
``State.info["fitness"]`` (E,) is each step's fitness reward beside its ``reward``: the task's
reward under ``env.fitness``'s weights (``tasks.base.outcome``; the reward itself by default).

The template is ``spec`` (``template.TemplateSpec``, fitted to the bodies a generation
trains; default: the full template of ``cfg.capacity``): it fixes the observation and action
sizes, so a learner is built for one env (a new template: a new env, a new learner, one
compile).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from evojax_morph import tasks
from evojax_morph.body import mjx_warp, padded
from evojax_morph.body._mjx import mjx
from evojax_morph.body.template import TemplateSpec, as_spec
from evojax_morph.sim import cpu, recipe
from evojax_morph.tasks.base import FITNESS, Reading, inside_range
from evojax_morph.tasks.config import EnvConfig


@struct.dataclass
class State:
    """Brax-style env state for one body's ``E`` environments: every field has a leading
    ``(E,)`` axis (``(pop, E)`` once vmapped over bodies)."""

    pipeline_state: mjx.Data
    obs: jax.Array  # (E, obs)
    reward: jax.Array  # (E,)
    done: jax.Array  # (E,) 1.0 when the episode ended this step (terminated or truncated)
    metrics: dict[str, jax.Array]
    info: dict[str, Any]


# MJX for the recipe (``recipe.Simulator``): pure functions, the frame-skip loop a fori_loop
MJX = recipe.Simulator(step=mjx.step, forward=mjx.forward, rne_postconstraint=mjx.rne_postconstraint,
                       set_ctrl=lambda d, ctrl: d.replace(ctrl=ctrl),
                       repeat=lambda n, f, d: jax.lax.fori_loop(0, n, lambda _, d: f(d), d), xp=jnp)
# MJX's Warp implementation (env.physics.impl "warp"): cfrc_ext comes out of the step itself
# (the model's run_rne_postconstraint, set in MorphEnv.bodies)
MJX_WARP = MJX._replace(rne_postconstraint=lambda m, d: d)


def make_env(cfg: EnvConfig, spec: TemplateSpec | None = None) -> "MorphEnv":
    """The batched env of ``cfg.task`` in template ``spec`` (the one place a run builds its env)."""
    return MorphEnv(cfg, spec)


def reading(data: mjx.Data, info: dict | None = None, healthy_z=None) -> Reading:
    """What a task reads from one environment's ``mjx.Data``, its episode's ``info`` and its
    body's own healthy range (None: ``cfg.healthy_z``)."""
    return Reading(data.qpos, data.qvel, data._impl.cfrc_ext, info, healthy_z)


class MorphEnv:
    """The task ``cfg.task`` for any genome of one template (``spec``; default: the full
    template of ``cfg.capacity``, which bounds it)."""

    def __init__(self, cfg: EnvConfig = EnvConfig(), spec: TemplateSpec | None = None):
        # env.physics.impl "auto" made concrete (mjx_warp.resolve), so self.cfg says what steps
        cfg = dataclasses.replace(cfg, physics=mjx_warp.resolved(cfg.physics))
        self.cfg = cfg
        self.task = tasks.get(cfg.task)
        self.spec = as_spec(cfg.capacity if spec is None else spec)
        if not self.spec.within(cfg.capacity):
            raise ValueError(f"template {self.spec} exceeds env.capacity {cfg.capacity}")
        self.layout = padded.layout(self.spec, cfg.physics)
        self.slots = self.layout.slots
        self.action_size = self.layout.slots
        self.observation_size = self.task.observation_size(cfg, self.spec)
        # One jit each, so JAX traces one environment's physics step and reset once per
        # shape, however many programs and call sites use them (training, evaluation, the
        # resets inside a step): tracing MJX is most of a warm start (XLA inlines the calls).
        self._step_one_traced = jax.jit(self._step_one)
        self._reset_one_traced = jax.jit(self._reset_one)
        self.warp = cfg.physics.impl == "warp"
        self.sim = MJX_WARP if self.warp else MJX
        if self.warp:
            self._warp_model = padded.compile_padded(padded.probe(self.spec), self.layout)
            self._warp_caps = mjx_warp.capacities(self._warp_model)

    # -- building the batch -----------------------------------------------------------

    def bodies(self, genomes) -> padded.Bodies:
        """Compile genomes into the batched ``Bodies`` this env steps (leading pop axis)."""
        b = padded.build(genomes, self.layout, self.obs_mask, healthy_fn=self.healthy_range)
        if self.warp:
            b = b.replace(model=mjx_warp.with_contact_forces(b.model, self.cfg.contact_forces))
        return b

    def healthy_range(self, genome) -> tuple[float, float]:
        """(low, high) torso height of a body's healthy range (``cpu.healthy_range``: the same
        numbers the CPU twin and ``brax_env`` use), computed on the host when a batch is built."""
        return cpu.healthy_range(genome, self.cfg)

    def healthy_z(self, body: padded.Bodies):
        """What the task's health check reads as the body's own range: its ``healthy_z`` in
        relative mode; None (``cfg.healthy_z`` as it is) in absolute mode, whose program is
        then the seed's."""
        return body.healthy_z if self.cfg.healthy_z_mode == "relative" else None

    def obs_mask(self, hinge: np.ndarray, ball: np.ndarray) -> np.ndarray:
        """(obs,) mask of the observation entries that belong to real parts of a body."""
        return self.task.obs_mask(self.cfg, hinge, ball, self.spec)

    # -- one environment ----------------------------------------------------------------

    def _reset_one(self, body: padded.Bodies, key: jax.Array, data0: mjx.Data | None = None):
        """One environment's start: (data, the task's info for the episode, obs). ``data0``:
        the Warp impl's empty Data (``_warp_data``), None under the JAX impl."""
        t, m = self.layout, body.model
        k_pos, k_vel, k_task = recipe.reset_keys(key)
        qmask, vmask = self._noise_masks(body)
        n = self.cfg.reset_noise
        qpos0 = self.init_qpos(m)
        qpos = qpos0 + qmask * jax.random.uniform(k_pos, (t.nq,), minval=-n, maxval=n)
        qvel = vmask * n * jax.random.normal(k_vel, (t.nv,))
        qpos = recipe.unit_quaternions(jnp, qpos, self._quaternions())
        data = mjx.make_data(m) if data0 is None else data0
        data = recipe.settle(self.sim, m, data.replace(qpos=qpos, qvel=qvel), self.cfg)
        info = self.task.reset_info(jnp, k_task, qpos0, self.cfg)
        return data, info, self.task.observation(jnp, reading(data, info), t, self.cfg) * body.obs_mask

    def init_qpos(self, m: mjx.Model) -> jax.Array:
        """The rest pose with every hinge whose range excludes 0 started just inside it
        (``tasks.base.inside_range``)."""
        t = self.layout
        if not t.hinge_on.any():
            return m.qpos0
        qpos, jnt = t.hinge_qpos[t.hinge_on], t.hinge_jnt[t.hinge_on]  # the slots that carry a hinge
        lo, hi = m.jnt_range[jnt, 0], m.jnt_range[jnt, 1]
        return m.qpos0.at[qpos].set(inside_range(m.qpos0[qpos], lo, hi, xp=jnp))

    def _noise_masks(self, body: padded.Bodies):
        """Reset noise only on the torso and joints the genome uses (held joints stay put)."""
        t = self.layout
        qmask = jnp.zeros(t.nq).at[:7].set(1.0)
        vmask = jnp.zeros(t.nv).at[:6].set(1.0)
        # a kind a slot does not carry has its indices at 0: only the slots that carry it are written
        h, b = t.hinge_on, t.ball_on
        qmask = qmask.at[t.hinge_qpos[h]].set(body.slot_hinge[h])
        vmask = vmask.at[t.hinge_dof[h]].set(body.slot_hinge[h])
        for k in range(4):
            qmask = qmask.at[t.ball_qpos[b] + k].set(body.slot_ball[b])
        for k in range(3):
            vmask = vmask.at[t.ball_dof[b] + k].set(body.slot_ball[b])
        return qmask, vmask

    def _quaternions(self) -> np.ndarray:
        """(k, 4) qpos indices of the torso's and every slot's ball quaternion."""
        t = self.layout
        quat_starts = np.concatenate([[3], t.ball_qpos[t.ball_on]]).astype(np.int64)
        return quat_starts[:, None] + np.arange(4)

    def _step_one(self, body: padded.Bodies, data: mjx.Data, action: jax.Array, info: dict | None = None):
        """Advance one control step; returns (data, obs, reward, terminated, nonfinite, terms).
        info: the episode's task draws (``State.info["task"]``; a task drawing nothing needs none)."""
        t, hz = self.layout, self.healthy_z(body)
        wiring = recipe.Wiring(body.slot_hinge, body.slot_ball, t, t.nu, body.obs_mask)
        data, (obs, reward, healthy, finite, terms) = recipe.step(
            self.sim, self.task, self.cfg, body.model, data, action, wiring, lambda d: reading(d, info, hz))
        f32 = lambda x: x.astype(jnp.float32)  # noqa: E731
        return data, obs, reward, f32(~healthy), f32(~finite), terms

    # -- Brax-style interface over E environments of one body -----------------------------

    def reset(self, body: padded.Bodies, keys: jax.Array) -> State:
        """keys: (E,) PRNG keys, one per environment. Returns a State with (E, ...) fields."""
        keys, sub = _split_each(keys)
        data, task_info, obs = self._resets(body, sub)
        zeros = jnp.zeros(obs.shape[0])
        metrics = {"episode_return": zeros, "episode_length": zeros, "nonfinite": zeros}
        metrics.update({k: zeros for k in self.task.metrics})
        info = {"steps": zeros, "truncation": zeros, "final_obs": obs, "key": keys, "return": zeros,
                "task": task_info, FITNESS: zeros}
        return State(pipeline_state=data, obs=obs, reward=zeros, done=zeros, metrics=metrics, info=info)

    def step(self, body: padded.Bodies, state: State, action: jax.Array, auto_reset: bool = True) -> State:
        """action: (E, act). Steps every env, then resets those whose episode ended (the
        resets computed only on a step where one did, under the population's named vmap).

        ``info["final_obs"]`` keeps the true next observation of an env that was reset
        (the learner needs it: a time-limit truncation is not terminal). ``auto_reset=False``
        (static) leaves an ended env where it ended: for an evaluation, which sums each
        episode until its first done, so its program compiles no reset inside the step."""
        data, obs, reward, terminated, nonfinite, terms = jax.vmap(
            self._step_one_traced, in_axes=(self._body_axis(), 0, 0, 0))(
            self._per_env(body, action.shape[0]), state.pipeline_state, action, state.info["task"])
        steps = state.info["steps"] + 1
        truncation = (steps >= self.cfg.episode_length) * (1.0 - terminated)
        done = jnp.maximum(terminated, truncation)
        ret = state.info["return"] + reward
        keys, sub = _split_each(state.info["key"])

        def fresh(_):  # every env reset, then the ended ones picked: (data, obs, the task's info)
            reset_data, reset_info, reset_obs = self._resets(body, sub)
            pick = lambda new, old: jnp.where(done.reshape((-1,) + (1,) * (old.ndim - 1)) > 0, new, old)  # noqa: E731
            picked = mjx_warp.select(done, reset_data, data) if self.warp else jax.tree.map(pick, reset_data, data)
            return (picked, pick(reset_obs, obs),
                    jax.tree.map(pick, reset_info, state.info["task"]))

        # A reset costs about one physics step; most steps end no episode, so it is computed
        # only when one did (anywhere in the population: see any_in_population).
        if auto_reset:
            data, next_obs, task_info = jax.lax.cond(
                any_in_population(jnp.any(done > 0)), fresh, lambda _: (data, obs, state.info["task"]), None)
        else:
            next_obs, task_info = obs, state.info["task"]
        metrics = {k: v for k, v in terms.items() if k != FITNESS}
        metrics["nonfinite"] = nonfinite
        metrics["episode_return"] = jnp.where(done > 0, ret, state.metrics["episode_return"])
        metrics["episode_length"] = jnp.where(done > 0, steps, state.metrics["episode_length"])
        info = {
            "steps": jnp.where(done > 0, 0.0, steps),
            "truncation": truncation,
            "final_obs": obs,
            "key": keys,
            "return": jnp.where(done > 0, 0.0, ret),
            "task": task_info,
            FITNESS: terms[FITNESS],  # the step's fitness reward (env.fitness), beside its reward
        }
        return State(pipeline_state=data, obs=next_obs, reward=reward, done=done, metrics=metrics, info=info)

    # -- E environments of one body under either MJX implementation --------------------------

    def _resets(self, body: padded.Bodies, keys: jax.Array):
        """``_reset_one`` over the (E,) keys."""
        data0 = self._warp_data(keys.shape[0]) if self.warp else None
        return jax.vmap(self._reset_one_traced, in_axes=(self._body_axis(), 0, None))(
            self._per_env(body, keys.shape[0]), keys, data0)

    def map_envs(self, f, envs: int, *states: State) -> State:
        """``f`` over every leaf of ``states`` (each leaf's leading axis their envs), giving a
        State of ``envs`` envs: to join, split or scatter batches of envs. Under Warp the
        Data's fields shared by all worlds (the contact pool) are not per env: they are made
        afresh for the result's worlds (their contents are a step's scratch)."""
        if not self.warp:
            return jax.tree.map(f, *states)
        data = mjx_warp.map_worlds(f, self._warp_data(envs), *(s.pipeline_state for s in states))
        rest = jax.tree.map(f, *(s.replace(pipeline_state=None) for s in states))
        return rest.replace(pipeline_state=data)

    def _body_axis(self):
        return 0 if self.warp else None

    def _per_env(self, body: padded.Bodies, envs: int) -> padded.Bodies:
        """Under Warp, the body repeated per env: MJX flattens the (bodies, envs) vmaps into one
        axis of worlds, and Warp reads world w's model at w mod its length (``body/mjx_warp.py``)."""
        return mjx_warp.per_env(body, envs) if self.warp else body

    def _warp_data(self, envs: int) -> mjx.Data:
        """The Warp impl's empty Data, its contact pool sized for every world of the call
        (E envs times the population's size, when under its named vmap)."""
        try:
            pop = jax.lax.axis_size(POPULATION)
        except NameError:
            pop = 1
        return mjx_warp.make_data(self._warp_model, pop * envs, self._warp_caps)

    # -- the whole population ---------------------------------------------------------------

    def vmap_reset(self, bodies: padded.Bodies, keys: jax.Array) -> State:
        """bodies with a (pop,) axis, keys (pop, E) -> State with (pop, E, ...) fields."""
        return jax.vmap(self.reset, axis_name=POPULATION)(bodies, keys)

    def vmap_step(self, bodies: padded.Bodies, state: State, action: jax.Array, auto_reset: bool = True) -> State:
        """action (pop, E, act) -> State with (pop, E, ...) fields (``auto_reset``: as :meth:`step`'s)."""
        step = lambda b, s, a: self.step(b, s, a, auto_reset=auto_reset)  # noqa: E731
        return jax.vmap(step, axis_name=POPULATION)(bodies, state, action)


POPULATION = "bodies"  # the name of the vmap axis over bodies (vmap_step, td3's population programs)


def any_in_population(flag: jax.Array) -> jax.Array:
    """``flag`` (a () bool of one body) or-ed over the bodies of the population when traced
    under ``jax.vmap(..., axis_name=POPULATION)``, else as it is. The reduction makes the
    flag unbatched, so a ``lax.cond`` on it stays a branch under vmap instead of both sides
    computed for every body; it decides only whether work is done, never a body's numbers."""
    try:
        return jax.lax.pmax(flag.astype(jnp.int32), POPULATION) > 0
    except NameError:  # not under the population's vmap: one body (or a vmap of another name)
        return flag


def _split_each(keys: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Split every key of a batch: returns (carried keys, keys to use now)."""
    both = jax.vmap(lambda k: jax.random.split(k))(keys)
    return both[:, 0], both[:, 1]
