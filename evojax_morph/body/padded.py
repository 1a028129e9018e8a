"""Padded genomes compiled by MuJoCo and stacked into one batched ``mjx.Model`` of fixed
structure: the body layer's last step, what the simulators (``sim/``) step.

Each genome is written in the padded template form (``mjcf.to_mjcf(..., capacity)``),
compiled by MuJoCo on the host (so MuJoCo computes masses, inertias, ``*_invweight0``
and every other derived field), put on the device and stacked along a leading
population axis. All genomes of one template share every *static* field of
``mjx.Model`` (the tree structure JAX hashes into compiled programs), so replacing the
population between generations reuses the same compiled program.

Besides the model the batch carries the per-body masks the environment and learner
need: which actions and observation entries are real (:class:`Bodies`). :class:`Layout` is
where every slot's joint, motor and body sit in the padded template's compiled model (the
same for every genome of one template), built by :func:`layout`.

A template is a :class:`TemplateSpec` (``body/template.py``: slots, joint kinds, torso
shapes; fitted to a generation's bodies) or a ``genome.Capacity`` (its full template).
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

from evojax_morph.body import genome as G
from evojax_morph.body import mjcf
from evojax_morph.body._mjx import mjx
from evojax_morph.body.template import TemplateSpec, as_spec, slot_masks


@struct.dataclass
class Bodies:
    """Everything body-specific the jitted programs read, with a leading ``(pop,)`` axis
    when batched (``vmap`` gives one body's slice).

    model: the padded template ``mjx.Model``
    action_mask: (act,) 1.0 where the slot holds a real segment (one action per slot)
    obs_mask: (obs,) 1.0 for observation entries that belong to real parts
    slot_hinge / slot_ball: (act,) 1.0 where the slot's segment is a hinge / a ball
    healthy_z: (2,) the body's healthy torso height range (``cpu.healthy_range``; the env
        reads it in ``env.healthy_z_mode`` relative), NaN where the builder gave none
    """

    model: mjx.Model
    action_mask: jax.Array
    obs_mask: jax.Array
    slot_hinge: jax.Array
    slot_ball: jax.Array
    healthy_z: jax.Array


@dataclasses.dataclass(frozen=True)
class Layout:
    """Index maps of the padded template (identical for every genome of a template); its
    slot fields make it the ``tasks.base.SlotIndex`` the tasks read the batch's state with.
    A joint kind a slot of the template does not carry (the template leaves it out, or its
    pattern does there) has the slot's indices at 0 (as the CPU twin's absent slots): the
    masks zero them, and ``sim/env.py`` writes only where ``hinge_on`` / ``ball_on``."""

    spec: TemplateSpec
    physics: mjcf.Physics
    nq: int
    nv: int
    nu: int
    nbody: int
    hinge_jnt: np.ndarray  # (slots,) joint id of each slot's hinge
    hinge_qpos: np.ndarray  # (slots,) qpos index of each slot's hinge
    ball_qpos: np.ndarray  # (slots,) first of the 4 quaternion entries of each slot's ball
    hinge_dof: np.ndarray  # (slots,)
    ball_dof: np.ndarray  # (slots,) first of 3 dofs
    hinge_act: np.ndarray  # (slots,) actuator index of each slot's hinge motor
    ball_act: np.ndarray  # (slots,)
    slot_body: np.ndarray  # (slots,) body id of each slot
    leg_of_slot: np.ndarray  # (slots,) leg index of each slot
    hinge_on: np.ndarray  # (slots,) bool: the slot carries a hinge (template.slot_joints)
    ball_on: np.ndarray  # (slots,) bool: the slot carries a ball

    @property
    def slots(self) -> int:
        return self.spec.slots

    @property
    def capacity(self) -> G.Capacity:
        return self.spec.capacity


def probe(spec: TemplateSpec) -> G.Genome:
    """A genome of one leg of one segment that the template holds."""
    body = G.Body("sphere", 0.25) if spec.sphere else G.Body("capsule", 0.08, 0.5)
    hinge = "hinge" in spec.slot_joints(0, 0)
    seg = G.Segment(0.2, 0.08, "hinge", (0, 0, 1)) if hinge else G.Segment(0.2, 0.08, "ball", range=(0.0, 60.0))
    return G.Genome(body, (G.Leg((0.3, 0.0, 0.0), (seg,)),))


def layout(spec: TemplateSpec | G.Capacity, physics: mjcf.Physics) -> Layout:
    """Read the index maps off the template compiled for any genome (here: one leg)."""
    spec = as_spec(spec)
    m = mjcf.compile_model(probe(spec), physics, spec)

    def idx(kind, name, present=True):
        if not present:
            return 0
        i = mujoco.mj_name2id(m, kind, name)
        assert i >= 0, name
        return i

    cells = [(i, j) for i in range(spec.max_legs) for j in range(spec.max_segments)]
    names = [f"leg{i}_seg{j}" for i, j in cells]
    hinge_on = np.array(["hinge" in spec.slot_joints(i, j) for i, j in cells], bool)
    ball_on = np.array(["ball" in spec.slot_joints(i, j) for i, j in cells], bool)
    J, A, B = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_BODY
    hinge_j = np.array([idx(J, n + "_hinge", on) for n, on in zip(names, hinge_on)], np.int64)
    ball_j = np.array([idx(J, n + "_ball", on) for n, on in zip(names, ball_on)], np.int64)
    at = lambda table, j, on: np.where(on, table[j], 0)  # noqa: E731  (absent: index 0, masked)
    return Layout(
        spec=spec,
        physics=physics,
        nq=m.nq,
        nv=m.nv,
        nu=m.nu,
        nbody=m.nbody,
        hinge_jnt=hinge_j,
        hinge_qpos=at(m.jnt_qposadr, hinge_j, hinge_on),
        ball_qpos=at(m.jnt_qposadr, ball_j, ball_on),
        hinge_dof=at(m.jnt_dofadr, hinge_j, hinge_on),
        ball_dof=at(m.jnt_dofadr, ball_j, ball_on),
        hinge_act=np.array([idx(A, n + "_hinge", on) for n, on in zip(names, hinge_on)], np.int64),
        ball_act=np.array([idx(A, n + "_ball", on) for n, on in zip(names, ball_on)], np.int64),
        slot_body=np.array([idx(B, n, h or b) for n, h, b in zip(names, hinge_on, ball_on)], np.int64),
        leg_of_slot=np.repeat(np.arange(spec.max_legs), spec.max_segments),
        hinge_on=hinge_on,
        ball_on=ball_on,
    )


def compile_padded(genome: G.Genome, layout: Layout) -> mujoco.MjModel:
    """MuJoCo model of one genome in the template (raises GenomeError if it can't be built,
    or if the template does not hold it)."""
    xml = mjcf.to_mjcf(genome, layout.physics, layout.spec)
    return mjcf.compile_model_from_xml(xml, "padded genome")


# Static numpy fields that differ between genomes but that MJX never reads in a step:
# geom_rbound_hfield (height fields only; we have none), the *_sameframe flags (a MuJoCo C
# shortcut) and body_margin (MuJoCo C's per-body broadphase bound; it differs where a slot is
# unused, whose geom has mjcf.PAD_MARGIN). Zeroing them keeps the compiled structure identical.
IGNORED_STATIC = ("body_sameframe", "geom_sameframe", "site_sameframe", "body_margin")


def _canonical(mx: mjx.Model, impl: str = "jax") -> mjx.Model:
    mx = mx.replace(**{f: np.zeros_like(getattr(mx, f)) for f in IGNORED_STATIC if hasattr(mx, f)})
    if impl == "jax":
        mx = mx.replace(_impl=mx._impl.replace(geom_rbound_hfield=np.zeros_like(mx._impl.geom_rbound_hfield)))
    return mx


def put(models: Sequence[mujoco.MjModel], impl: str = "jax") -> mjx.Model:
    """Stack compiled padded MuJoCo models into one batched mjx.Model (leading pop axis).

    ``impl`` "warp": MJX's Warp implementation (``body/mjx_warp.py``); a field that differs
    across the models but that Warp cannot batch is reported as a static field that differs."""
    if impl == "warp":
        from evojax_morph.body import mjx_warp

        mxs = [_canonical(mjx_warp.put_model(m), impl) for m in models]
    else:
        mxs = [_canonical(mjx.put_model(m)) for m in models]
    ref_def = jax.tree_util.tree_structure(mxs[0])
    for k, mx in enumerate(mxs[1:], 1):
        if jax.tree_util.tree_structure(mx) != ref_def:
            raise ValueError(f"genome {k}: static model fields differ from genome 0: {_static_diff(mxs[0], mx)}")
    return jax.tree.map(lambda *xs: jnp.stack(xs), *mxs)


def _static_diff(a: mjx.Model, b: mjx.Model) -> list[str]:
    out = []
    for obj_a, obj_b, prefix in ((a, b, ""), (a._impl, b._impl, "_impl.")):
        for f in dataclasses.fields(obj_a):
            va, vb = getattr(obj_a, f.name), getattr(obj_b, f.name)
            if isinstance(va, np.ndarray) and (va.shape != vb.shape or not np.array_equal(va, vb, equal_nan=True)):
                out.append(prefix + f.name)
            elif not isinstance(va, (np.ndarray, jax.Array)) and not dataclasses.is_dataclass(va) and not _same(va, vb):
                out.append(prefix + f.name)
    return out


def _same(a, b) -> bool:
    # the Warp model's static tuples hold numpy arrays, whose == is elementwise
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    return len(la) == len(lb) and all(np.array_equal(x, y) for x, y in zip(la, lb))


def build(genomes: Sequence[G.Genome], layout: Layout, obs_mask_fn,
          models: Sequence[mujoco.MjModel] | None = None, healthy_fn=None) -> Bodies:
    """Compile a population into the batched ``Bodies`` pytree (``models``: the genomes'
    :func:`compile_padded` models when the caller has compiled them already).

    ``obs_mask_fn(hinge_mask, ball_mask) -> (obs,) mask`` comes from the environment's
    task, which owns the observation layout; ``healthy_fn(genome) -> (low, high)`` from the
    environment too (``MorphEnv.healthy_range``: where each body's episode ends). Without it
    the ranges are NaN, which a relative-mode env takes as unhealthy everywhere.
    """
    if models is None:
        models = [compile_padded(g, layout) for g in genomes]
    for g in genomes:
        layout.spec.check(g)
    hinge, ball = zip(*(slot_masks(g, layout.spec) for g in genomes))
    hinge, ball = np.stack(hinge), np.stack(ball)
    return Bodies(
        model=put(models, layout.physics.impl),
        action_mask=jnp.asarray(hinge + ball),
        obs_mask=jnp.asarray(np.stack([obs_mask_fn(h, b) for h, b in zip(hinge, ball)])),
        slot_hinge=jnp.asarray(hinge),
        slot_ball=jnp.asarray(ball),
        healthy_z=jnp.asarray(np.array([healthy_fn(g) if healthy_fn else (np.nan, np.nan) for g in genomes],
                                       np.float32).reshape(len(genomes), 2)),
    )
