"""The one reset and control-step recipe every simulator follows: the MJX env (``env.py``),
the CPU twin (``cpu.py``) and the Brax env (``brax_env.py``) each bring their physics (a
:class:`Physics`: MJX's pure functions, or MuJoCo C's, which step ``MjData`` in place) and
their arrays (``jax.numpy`` or ``numpy``); what a reset and a step do is written here once.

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

from typing import Callable, NamedTuple

import numpy as np

from evojax_morph.tasks.base import controls, outcome


class Physics(NamedTuple):
    """A simulator's physics, as functions of (model, data) that return the data."""

    step: Callable  # (m, d) -> d: one physics step
    forward: Callable  # (m, d) -> d: forward kinematics and dynamics
    rne_postconstraint: Callable  # (m, d) -> d: the constraint (contact) forces, cfrc_ext
    set_ctrl: Callable  # (d, ctrl) -> d
    repeat: Callable  # (n, f, d) -> d: f applied n times (a loop, or lax.fori_loop under JAX)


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


def settle(physics: Physics, m, d, cfg):
    """The state ``d`` made consistent: forward kinematics, then (``cfg.contact_forces``) the
    post-constraint forces the observation and the contact cost read."""
    d = physics.forward(m, d)
    return physics.rne_postconstraint(m, d) if cfg.contact_forces else d


def step(physics: Physics, task, xp, m, d, action, hinge, ball, slots, nu: int, obs_mask, read, cfg):
    """One control step of ``task`` from state ``d`` under ``action`` (slots,): the controls of
    the body's motors set, ``cfg.frame_skip`` physics steps, the post-constraint forces.
    ``read(d)`` is the task's ``Reading`` of a state (a copy where the physics steps in place).
    Returns (data, (obs, reward, healthy, finite, terms)) (``tasks.base.outcome``)."""
    a, ctrl = controls(xp, action, hinge, ball, slots, nu)
    before = read(d)
    d = physics.set_ctrl(d, ctrl)
    d = physics.repeat(cfg.frame_skip, lambda d: physics.step(m, d), d)
    if cfg.contact_forces:
        d = physics.rne_postconstraint(m, d)
    return d, outcome(task, xp, before, read(d), a, slots, obs_mask, cfg)
