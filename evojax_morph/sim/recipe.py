"""The one reset and control-step recipe every simulator follows: the MJX env (``env.py``),
the CPU twin (``cpu.py``) and the Brax env (``brax_env.py``) each bring their simulator (a
:class:`Simulator`: MJX's pure functions over ``jax.numpy``, or MuJoCo C's, which step
``MjData`` in place, over ``numpy``); what a reset and a step do is written here once.

* A reset: the start pose with its reset noise, the free joint's and the ball joints'
  quaternions made unit again (:func:`unit_quaternions`), then :func:`settle` (forward
  kinematics, and the constraint forces the observation and the contact cost read). The
  JAX simulators draw the noise and the task's episode from one key (:func:`reset_keys`).
* A control step (:func:`step`): the action clipped and masked into the motors' controls
  (``tasks.base.controls``), ``cfg.frame_skip`` physics steps, the post-constraint forces
  (``cfg.contact_forces``), then what the task makes of it (``tasks.base.outcome``).

Imports no JAX, so the CPU twin stays free of it.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import numpy as np

from evojax_morph.tasks.base import controls, outcome


class Simulator(NamedTuple):
    """A simulator's physics, as functions of (model, data) that return the data, and the
    array namespace its states live in."""

    step: Callable  # (m, d) -> d: one physics step
    forward: Callable  # (m, d) -> d: forward kinematics and dynamics
    rne_postconstraint: Callable  # (m, d) -> d: the constraint (contact) forces, cfrc_ext
    set_ctrl: Callable  # (d, ctrl) -> d
    repeat: Callable  # (n, f, d) -> d: f applied n times (a loop, or lax.fori_loop under JAX)
    xp: Any  # jax.numpy or numpy


class Wiring(NamedTuple):
    """Where one body's action and observation entries sit in its model: which slots carry a
    hinge or a ball motor, their actuator indices, how many motors there are and which
    observation entries the body has."""

    hinge: Any  # (slots,) 1 where the slot's segment has a hinge
    ball: Any  # (slots,) 1 where it has a ball joint
    slots: Any  # tasks.base.SlotIndex: each slot's actuator (and qpos/qvel) indices
    nu: int  # motors of the model
    obs_mask: Any  # (obs,) 1 for the observation entries the body has


def reset_keys(key):
    """(qpos noise key, qvel noise key, the task's key) of one environment's reset from its
    JAX key. The task's key is folded in, not a third split: the reset noise of a seed stays
    what it was before tasks drew anything."""
    import jax  # here: only the JAX simulators reset from a key

    k_pos, k_vel = jax.random.split(key)
    return k_pos, k_vel, jax.random.fold_in(key, 1)


def unit_quaternions(xp, qpos, idx):
    """``qpos`` with the quaternions at ``idx`` ((k, 4) qpos indices) normalised."""
    q = qpos[idx]
    q = q / xp.linalg.norm(q, axis=-1, keepdims=True)
    if hasattr(qpos, "at"):  # a jax array: functional update
        return qpos.at[idx].set(q)
    out = np.array(qpos)
    out[idx] = q
    return out


def settle(physics: Simulator, m, d, cfg):
    """The state ``d`` made consistent: forward kinematics, then (``cfg.contact_forces``) the
    post-constraint forces the observation and the contact cost read."""
    d = physics.forward(m, d)
    return physics.rne_postconstraint(m, d) if cfg.contact_forces else d


def step(physics: Simulator, task, cfg, m, d, action, wiring: Wiring, read):
    """One control step of ``task`` from state ``d`` under ``action`` (slots,): the controls of
    the body's motors set, ``cfg.frame_skip`` physics steps, the post-constraint forces.
    ``read(d)`` is the task's ``Reading`` of a state (a copy where the physics steps in place).
    Returns (data, (obs, reward, healthy, finite, terms)) (``tasks.base.outcome``)."""
    xp, w = physics.xp, wiring
    a, ctrl = controls(xp, action, w.hinge, w.ball, w.slots, w.nu)
    before = read(d)
    d = physics.set_ctrl(d, ctrl)
    d = physics.repeat(cfg.frame_skip, lambda d: physics.step(m, d), d)
    if cfg.contact_forces:
        d = physics.rne_postconstraint(m, d)
    return d, outcome(task, xp, before, read(d), a, w.slots, w.obs_mask, cfg)
