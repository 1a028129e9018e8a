"""What every task shares, written once over plain arrays for both simulators.

The batched env (``sim/env.py``: ``jax.numpy`` on one body's ``mjx.Data`` of the padded
template) and the CPU twin (``sim/cpu.py``: ``numpy`` on ``mujoco.MjData`` of the genome's own
MJCF) call the same functions here, passing their array namespace as ``xp`` and the state
as a :class:`Reading`. What differs between the two models is only *where* each segment
slot's joint, motor and body sit in those arrays: a :class:`SlotIndex` says so
(``body.padded.Layout`` is the padded template's; the CPU twin builds one for its own model,
pointing absent slots at index 0, which the masks then zero).

Observation (the same size for every body of a template; entries of absent parts are exactly 0)::

    torso z, quaternion (5) | torso linear + angular velocity (6)
    | per slot: hinge angle, ball quaternion, hinge velocity, ball angular velocity (9)
    | optionally clip(cfrc_ext, -1, 1) of the torso and every slot body (6 each)
    | what the task adds (``Task.extra_observation``: e.g. where the goal lies)

The slots are the template's (``template.TemplateSpec``: ``legs x segments``, slot
``i * segments + j`` is segment j of leg i); a template without ball joints leaves out the
ball entries (hinge angle and velocity only, 2 per slot), one without hinges the hinge entries
(7 per slot). Without a spec a layout is the full template of ``cfg.capacity``.
:func:`observation_labels` names every entry, so two templates' layouts can be matched
(``template.Remap``).

A task may draw something per episode at reset (``Task.reset_info``: a goal, a rest
height); both simulators keep it beside their state and hand it to the task in
``Reading.info``.

Actions: one per segment slot, in [-1, 1], driving the slot's hinge or ball motor; actions
on absent slots are masked to 0.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, NamedTuple, Protocol

import numpy as np

from evojax_morph.body.template import TemplateSpec, as_spec

# ---------------------------------------------------------------------------------------
# The state, and where each slot lives in it


class Reading(NamedTuple):
    """The arrays a task reads from a simulator's state (a pytree under JAX).

    qpos (nq,), qvel (nv,): the torso's free joint first (x, y, z, quaternion; linear then
    angular velocity), as both models lay it out. cfrc_ext (nbody, 6): external contact
    forces per body (body 0 the world, 1 the torso); zeros unless the simulator computed
    them (``cfg.contact_forces``). info: the episode's draws of ``Task.reset_info`` (a dict
    of arrays; empty for a task that draws nothing, None where no episode is running).
    healthy_z: (2,) the body's own healthy torso height range (``env.healthy_z_mode``
    relative: ``cpu.healthy_range``, computed once per body); None: ``cfg.healthy_z``."""

    qpos: Any
    qvel: Any
    cfrc_ext: Any
    info: Any = None
    healthy_z: Any = None


class SlotIndex(Protocol):
    """Per slot (slots,) int indices into a model's arrays; ``body.padded.Layout`` is one."""

    hinge_qpos: np.ndarray  # qpos index of the slot's hinge angle
    ball_qpos: np.ndarray  # first of the 4 qpos entries of the slot's ball quaternion
    hinge_dof: np.ndarray  # qvel index of the hinge
    ball_dof: np.ndarray  # first of the ball's 3 qvel entries
    hinge_act: np.ndarray  # actuator index of the hinge motor
    ball_act: np.ndarray  # actuator index of the ball motor
    slot_body: np.ndarray  # body index of the slot's segment
    spec: Any  # the template whose layout these slots are (TemplateSpec; None: the full capacity's)


@dataclasses.dataclass(frozen=True)
class Slots:
    """A :class:`SlotIndex` built field by field (the CPU twin's)."""

    hinge_qpos: np.ndarray
    ball_qpos: np.ndarray
    hinge_dof: np.ndarray
    ball_dof: np.ndarray
    hinge_act: np.ndarray
    ball_act: np.ndarray
    slot_body: np.ndarray
    spec: Any = None


def template_of(cfg, spec=None) -> TemplateSpec:
    """The template a layout is of: ``spec`` (a TemplateSpec or a Capacity), else the full
    template of ``cfg.capacity``."""
    return as_spec(cfg.capacity if spec is None else spec)


# ---------------------------------------------------------------------------------------
# Actions


def controls(xp, action, hinge, ball, slots: SlotIndex, nu: int):
    """action (slots,) -> (a (slots,), ctrl (nu,)): the action clipped to [-1, 1] and zeroed
    on the slots the body lacks, and the controls of the motors it drives (each slot's hinge
    or ball motor).

    ``where``, not a product with the mask, so that even a NaN on an absent slot changes
    nothing; scatter-*add* onto zeros, because the CPU twin points absent slots at actuator
    0, where they must add 0 rather than overwrite a real motor's control."""
    a = xp.where(hinge + ball > 0, xp.clip(action, -1.0, 1.0), 0.0)
    ctrl = _scatter_add(xp, nu, slots.hinge_act, xp.where(hinge > 0, a, 0.0))
    return a, _scatter_add(xp, ctrl, slots.ball_act, xp.where(ball > 0, a, 0.0))


def _scatter_add(xp, base, idx, values):
    """``base`` (or zeros(base) for an int) with ``values`` added at ``idx``, in either namespace."""
    out = xp.zeros(base) if isinstance(base, int) else base
    if hasattr(out, "at"):  # a jax array: functional update
        return out.at[idx].add(values)
    out = np.array(out, dtype=np.result_type(out, values))
    np.add.at(out, idx, values)
    return out


# ---------------------------------------------------------------------------------------
# Observation


def proprioception_size(cfg, spec=None) -> int:
    """Length of :func:`proprioception` for ``cfg`` (an ``EnvConfig``) in template ``spec``."""
    t = template_of(cfg, spec)
    s = t.slots
    return 11 + (2 * s if t.hinge else 0) + (7 * s if t.ball else 0) + (6 * (1 + s) if cfg.contact_forces else 0)


def proprioception(xp, r: Reading, slots: SlotIndex, cfg):
    """The body's own state in the layout of the module docstring, (obs,), before masking;
    the layout of ``slots.spec``'s template."""
    t = template_of(cfg, getattr(slots, "spec", None))
    qpos, qvel = r.qpos, r.qvel
    hinge_q, hinge_v = ([qpos[slots.hinge_qpos]], [qvel[slots.hinge_dof]]) if t.hinge else ([], [])
    ball_q = [qpos[slots.ball_qpos[:, None] + np.arange(4)].reshape(-1)] if t.ball else []
    ball_v = [qvel[slots.ball_dof[:, None] + np.arange(3)].reshape(-1)] if t.ball else []
    parts = [qpos[2:7], qvel[:6], *hinge_q, *ball_q, *hinge_v, *ball_v]
    if cfg.contact_forces:
        bodies = np.concatenate([[1], slots.slot_body])  # torso + slot bodies
        parts.append(xp.clip(r.cfrc_ext[bodies], -1.0, 1.0).reshape(-1))
    return xp.concatenate(parts)


def proprioception_mask(cfg, hinge: np.ndarray, ball: np.ndarray, spec=None) -> np.ndarray:
    """(obs,) float32: 1.0 for the entries of :func:`proprioception` that belong to real parts."""
    t = template_of(cfg, spec)
    used = hinge + ball
    parts = [np.ones(11), *([hinge] if t.hinge else []), *([np.repeat(ball, 4)] if t.ball else []),
             *([hinge] if t.hinge else []), *([np.repeat(ball, 3)] if t.ball else [])]
    if cfg.contact_forces:
        parts.append(np.repeat(np.concatenate([[1.0], used]), 6))
    return np.concatenate(parts).astype(np.float32)


def slot_labels(spec) -> list[tuple[int, int]]:
    """(leg, segment) of every slot of a template, in slot order (the action layout)."""
    return [(i, j) for i in range(spec.max_legs) for j in range(spec.max_segments)]


def proprioception_labels(cfg, spec=None) -> list[tuple]:
    """A name for every entry of :func:`proprioception` in template ``spec``, e.g.
    ``("hinge_q", (leg, segment))``: the same part has the same name in every template."""
    t = template_of(cfg, spec)
    slots = slot_labels(t)
    labels = [("torso_qpos", k) for k in range(2, 7)] + [("torso_qvel", k) for k in range(6)]
    if t.hinge:
        labels += [("hinge_q", s) for s in slots]
    if t.ball:
        labels += [("ball_q", s, k) for s in slots for k in range(4)]
    if t.hinge:
        labels += [("hinge_v", s) for s in slots]
    if t.ball:
        labels += [("ball_v", s, k) for s in slots for k in range(3)]
    if cfg.contact_forces:
        labels += [("cfrc", b, k) for b in ["torso"] + slots for k in range(6)]
    return labels


# ---------------------------------------------------------------------------------------
# Costs, health, and a state gone bad


def ctrl_cost(xp, a, cfg):
    """ctrl_cost_weight * sum(a^2), over the masked action (slots,)."""
    return cfg.ctrl_cost_weight * xp.sum(a**2)


def contact_cost(xp, r: Reading, cfg):
    """contact_cost_weight * sum(clip(cfrc_ext, -1, 1)^2) over every body; 0 without contact forces."""
    if not cfg.contact_forces:
        return xp.zeros(())
    return cfg.contact_cost_weight * xp.sum(xp.clip(r.cfrc_ext, -1.0, 1.0) ** 2)


def healthy_bounds(r: Reading, cfg):
    """(low, high) of the torso height this body's episode stays healthy in: its own range
    (``Reading.healthy_z``, relative mode) or ``cfg.healthy_z``."""
    return tuple(cfg.healthy_z) if r.healthy_z is None else (r.healthy_z[0], r.healthy_z[1])


def torso_height_ok(xp, r: Reading, cfg):
    """Whether the torso height lies within the body's healthy range (a bool scalar)."""
    z = r.qpos[2]
    lo, hi = healthy_bounds(r, cfg)
    return (z >= lo) & (z <= hi)


def torso_height_reason(r: Reading, cfg) -> str | None:
    """Why :func:`torso_height_ok` fails, in words (numpy; for people); None when it holds."""
    lo, hi = (float(v) for v in healthy_bounds(r, cfg))
    z = float(r.qpos[2])
    if lo <= z <= hi:
        return None
    if r.healthy_z is None:
        return f"torso height z = {z:.3f} m outside env.healthy_z [{lo:g}, {hi:g}]"
    a, b = cfg.healthy_z
    return (f"torso height z = {z:.3f} m outside this body's healthy range [{lo:.3f}, {hi:.3f}] "
            f"(env.healthy_z [{a:g}, {b:g}] fitted to it: env.healthy_z_mode relative)")


def is_finite(xp, r: Reading, obs, cfg):
    """False for a state gone bad: NaN/inf, or any |qvel| >= ``cfg.max_velocity``.

    A diverging simulation can stay finite for many steps while its velocity (and so the
    reward) explodes; it counts as blown up, like NaN, so it can't win on numerical error."""
    ok = xp.all(xp.isfinite(r.qpos)) & xp.all(xp.isfinite(obs))
    return ok & xp.all(xp.abs(r.qvel) < cfg.max_velocity)


def inside_range(q, lo, hi, xp=np):
    """q if it lies in [lo, hi], else the nearest end moved 5% of the range inwards.

    The start pose of a hinge whose range excludes 0 (the Ant's ankles, 30-70 degrees):
    MuJoCo C and MJX resolve a violated (or exactly touching) limit differently."""
    inset = 0.05 * (hi - lo)
    return xp.where((q >= lo) & (q <= hi), q, xp.clip(q, lo + inset, hi - inset))


# ---------------------------------------------------------------------------------------
# Per-episode draws, and the torso's orientation


def uniform(xp, rng, shape, lo: float, hi: float):
    """U[lo, hi) of ``shape`` from a JAX key (the batch) or a numpy Generator (the twin).

    ``rng`` None gives the middle of the range: the twin's reset without noise (a still, a
    scripted test) then sees one fixed, typical episode."""
    if rng is None:
        return xp.full(shape, (lo + hi) / 2.0)
    if isinstance(rng, np.random.Generator):
        return rng.uniform(lo, hi, shape)
    import jax  # only reached with a JAX key, so the twin never imports JAX

    return jax.random.uniform(rng, shape, minval=lo, maxval=hi)


def split(rng, n: int) -> list:
    """Sources for n draws: n keys split from a JAX key; a numpy Generator (or None) n times
    over, its draws following one another."""
    if rng is None or isinstance(rng, np.random.Generator):
        return [rng] * n
    import jax

    return list(jax.random.split(rng, n))


def no_info(xp, rng, qpos0, cfg) -> dict:
    """The ``reset_info`` of a task that draws nothing per episode."""
    return {}


def quat_mul(xp, p, q):
    """The Hamilton product p * q of (w, x, y, z) quaternions (4,): q's rotation, then p's."""
    pw, pv, qw, qv = p[0], p[1:], q[0], q[1:]
    w = pw * qw - xp.sum(pv * qv)
    return xp.concatenate([w[None], pw * qv + qw * pv + xp.cross(pv, qv)])


def quat_conj(xp, q):
    """The inverse rotation of a unit quaternion (4,)."""
    return q * xp.asarray([1.0, -1.0, -1.0, -1.0])


def to_torso_frame(xp, quat, v):
    """A world-frame vector v (3,) in the frame of a body with orientation ``quat`` (4,)."""
    vq = xp.concatenate([xp.zeros(1, dtype=v.dtype), v])
    return quat_mul(xp, quat_mul(xp, quat_conj(xp, quat), vq), quat)[1:]


# ---------------------------------------------------------------------------------------
# A task


@dataclasses.dataclass(frozen=True)
class Task:
    """A task: pure functions of the state, called alike by the batch and the CPU twin.

    name: its registry name (``env.task``)
    reward(xp, before, after, a, healthy, cfg) -> (reward, terms): one control step from
        Reading ``before`` to ``after`` under the masked action ``a`` (slots,); terms: a dict
        of scalars kept in the env's metrics, with exactly the keys of ``metrics``
    metrics: the names of ``reward``'s terms
    default_config(**overrides) -> EnvConfig: the task's settings (``task`` set to ``name``)
    summary: one line of what it rewards (for --help and the README)
    reset_info(xp, rng, qpos0, cfg) -> dict of arrays: what the task draws for an episode,
        from the body's noiseless start pose qpos0 (nq,) and a JAX key or numpy Generator
        (``uniform``); it reaches the task as ``Reading.info``. Fixed shapes: it lives in
        the batch's state
    extra_observation(xp, reading, cfg) -> (extra_size,): appended to the body's
        proprioception (never masked); None for none
    healthy(xp, reading, cfg) -> bool; why_unhealthy(reading, cfg) -> str | None (numpy,
        words for the render command): the torso-height check unless replaced

    The observation is the same size for every body of a template (``observation_size``):
    the proprioception's padded layout plus the task's fixed-size extra. ``spec``: the
    template (a ``template.TemplateSpec``; None: the full template of ``cfg.capacity``).
    """

    name: str
    reward: Callable
    metrics: tuple[str, ...]
    default_config: Callable
    summary: str = ""
    reset_info: Callable = no_info
    extra_observation: Callable | None = None
    extra_size: int = 0
    healthy: Callable = torso_height_ok
    why_unhealthy: Callable = torso_height_reason

    def observation(self, xp, r: Reading, slots: SlotIndex, cfg):
        """(observation_size(cfg),): the body's proprioception, then the task's extra."""
        body = proprioception(xp, r, slots, cfg)
        if self.extra_observation is None:
            return body
        return xp.concatenate([body, self.extra_observation(xp, r, cfg)])

    def observation_size(self, cfg, spec=None) -> int:
        return proprioception_size(cfg, spec) + self.extra_size

    def obs_mask(self, cfg, hinge: np.ndarray, ball: np.ndarray, spec=None) -> np.ndarray:
        """(observation_size(cfg, spec),) float32: the proprioception's mask, 1.0 on the extra."""
        return np.concatenate([proprioception_mask(cfg, hinge, ball, spec), np.ones(self.extra_size, np.float32)])

    def observation_labels(self, cfg, spec=None) -> list[tuple]:
        """A name for every observation entry (:func:`proprioception_labels`, then the extra's)."""
        return proprioception_labels(cfg, spec) + [("extra", k) for k in range(self.extra_size)]


# The key of ``outcome``'s terms that holds the step's fitness reward (``env.fitness``); the
# simulators move it out of the task's terms into their step's info
FITNESS = "fitness"


def outcome(task: Task, xp, before: Reading, after: Reading, a, slots: SlotIndex, obs_mask, cfg):
    """One control step's consequences, the same in both simulators.

    Returns (obs (obs,), reward, healthy, finite, terms): terms are the task's (``metrics``)
    and :data:`FITNESS`, the step's fitness reward: the task's reward under ``env.fitness``'s
    weights (``EnvConfig.fitness_config``), of the same step, the same terms and the same
    health (so episodes end where training's do); the reward itself where those weights are
    the training's. A state that is not finite (:func:`is_finite`) is unhealthy (the episode
    ends) and its observation, rewards and terms are zeroed, so nothing non-finite reaches
    the learner."""
    obs = task.observation(xp, after, slots, cfg) * obs_mask
    finite = is_finite(xp, after, obs, cfg)
    healthy = task.healthy(xp, after, cfg) & finite
    reward, terms = task.reward(xp, before, after, a, healthy, cfg)
    fitness = task.reward(xp, before, after, a, healthy, cfg.fitness_config())[0] if cfg.fitness_differs else reward
    zero = lambda x: xp.where(finite, x, 0.0)  # noqa: E731
    return zero(obs), zero(reward), healthy, finite, {**{k: zero(v) for k, v in terms.items()}, FITNESS: zero(fitness)}
