"""MJX's Warp implementation (``impl="warp"``, NVIDIA warp-lang) for the padded batch.

Optional: nothing here imports ``warp`` until it is used, and ``available()`` says whether it
can be. Three things differ from the JAX implementation when many bodies are stacked:

* **Which fields may differ across bodies.** Warp reads a batched model field only where
  ``mujoco.mjx.warp.types._BATCH_DIM['Model']`` says so (body_pos, geom_size, jnt_axis, ...).
  :func:`canonical` makes every other field static (numpy), so a population whose bodies differ
  in one of those fails the stacking's structure check instead of running body 0's value.
* **Which model a world reads.** MJX flattens nested vmaps into one axis of worlds
  (population-major: world ``p * E + e``) and Warp's kernels read a batched field at
  ``world % len(field)``. A model stacked over P bodies alone would give world ``p * E + e`` body
  ``(p * E + e) % P``. :func:`per_env` repeats the model along the env axis, so the model's batch
  is the worlds' batch.
* **Data is allocated from a MuJoCo model** with fixed capacities: constraint rows per world,
  contacts in one pool shared by all worlds (vmap leaves the pool unbatched). :func:`make_data`
  sizes both from the JAX implementation's static ones, so Warp never drops a contact or a
  constraint row that the JAX implementation would keep.

The batch runs the solver at few iterations on purpose, so :func:`put_model` silences Warp's
"solver (and line-search) iterations limit reached" prints (one per call); its
warnings of too small capacities (contacts, constraint rows) stay.

While Warp programs run, Python's cyclic garbage collector is off and runs only between them
(:class:`PausedGc`): a collection inside Warp's FFI callback can unregister the CUDA stream
that callback is about to capture on ("Warp error: unknown stream").
"""

from __future__ import annotations

import dataclasses
import gc

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from evojax_morph.body._mjx import mjx
from evojax_morph.errors import ConfigError

# A static field of Warp's model that differs between padded genomes but that no Warp step reads
# (it weights the sleep test, which our models never enable); the ones both implementations share
# are padded.IGNORED_STATIC, zeroed there.
IGNORED_IMPL_STATIC = ("dof_length",)


def available() -> bool:
    """Whether MJX's Warp implementation can run here (warp-lang importable by mujoco.mjx)."""
    try:
        from mujoco.mjx import warp as mjxw
    except ImportError:
        return False
    return bool(getattr(mjxw, "WARP_INSTALLED", False))


# what env.physics.impl may be; "auto" is resolved when a run starts and never recorded
IMPLS = ("auto", "jax", "warp")
INSTALL = "pip install 'evojax-morph[warp]'"


# Where Warp follows CPU MuJoCo within 1 mm at 0.5 s at the batch's Newton 4/8 (docs/padding.md):
# under RK4. Under Euler 4/8 its torso gaps reach 17.5 mm (medians; 127 mm at worst), so "auto"
# keeps JAX there.
WARP_FAITHFUL = ("RK4",)


def resolve(impl: str, integrator: str) -> str:
    """The MJX implementation ``impl`` ("auto", "jax" or "warp") stands for here, for physics
    stepped by ``integrator``: "auto" is warp where mujoco.mjx can use warp-lang, JAX's default
    backend is a GPU (on a CPU the JAX impl trains as fast and is what the tests pin) and the
    integrator is one under which Warp is faithful (WARP_FAITHFUL), else jax. A run records the
    result in its config.json, so a resume or a replay uses the impl that trained it, wherever it
    runs. "warp" where warp-lang is absent: a one-line ConfigError naming the install."""
    if impl not in IMPLS:
        raise ConfigError("env.physics.impl", f"must be one of {', '.join(IMPLS)}, got {impl!r}")
    if impl == "auto":
        return "warp" if integrator in WARP_FAITHFUL and _backend() == "gpu" and available() else "jax"
    if impl == "warp" and not available():
        raise ConfigError("env.physics.impl", f"warp needs warp-lang (NVIDIA Warp), which mujoco.mjx cannot "
                                              f"import here ({INSTALL}, or env.physics.impl jax)")
    return impl


def _backend() -> str:
    """JAX's default backend ("cpu", "gpu", "tpu"): one place, so a test can stand in for a GPU."""
    return jax.default_backend()


def resolved(physics):
    """``physics`` (a ``mjcf.Physics``) with its impl :func:`resolve` d."""
    impl = resolve(physics.impl, physics.integrator)
    return physics if impl == physics.impl else dataclasses.replace(physics, impl=impl)


def _batchable() -> dict:
    from mujoco.mjx.warp import types as wt

    return wt._BATCH_DIM["Model"]  # pylint: disable=protected-access


def canonical(mx: mjx.Model) -> mjx.Model:
    """``mx`` (a Warp-impl model of one genome) with the fields Warp cannot batch made static
    numpy, and Warp's own static fields that no step reads zeroed (so padded genomes share a
    structure; padded.put zeroes the rest)."""
    from mujoco.mjx._src.types import tree_path_to_attr_str

    batchable = _batchable()
    impl = mx._impl.replace(**{f: np.zeros_like(getattr(mx._impl, f)) for f in IGNORED_IMPL_STATIC})
    mx = mx.replace(_impl=impl)
    # fields absent from the map (stat, dof_M0) are not read by Warp: they may stay leaves
    return jax.tree_util.tree_map_with_path(
        lambda p, x: x if batchable.get(tree_path_to_attr_str(p), True) else np.asarray(x), mx)


def put_model(m: mujoco.MjModel) -> mjx.Model:
    """The Warp-impl model of ``m``, :func:`canonical`, iteration-limit warnings off."""
    from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType

    mx = mjx.put_model(m, impl="warp")
    warn = OverflowType.ALL & ~OverflowType.ITERATIONS & ~OverflowType.LS_ITERATIONS
    quiet = mx.opt._impl.replace(warn_overflow=int(warn))
    return canonical(mx.replace(opt=mx.opt.replace(_impl=quiet)))


def per_env(model, envs: int):
    """One body's model (or a pytree holding it) repeated ``envs`` times along a new leading
    axis (vmap it with the envs), so every world of a nested (bodies, envs) vmap reads its own
    body's fields."""
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (envs,) + x.shape), model)


def capacities(m: mujoco.MjModel) -> tuple[int, int]:
    """(contacts, constraint rows) per world that the JAX implementation allocates for ``m``."""
    d = jax.eval_shape(mjx.make_data, mjx.put_model(m))
    return int(d._impl.contact.dist.shape[0]), int(d._impl.efc_J.shape[0])


def make_data(m: mujoco.MjModel, worlds: int, caps: tuple[int, int] | None = None) -> mjx.Data:
    """One world's Warp-impl Data for ``m``, its contact pool sized for ``worlds`` worlds (vmap a
    function returning it, or replacing its qpos, to make the batch). ``caps``: ``capacities(m)``
    when known. Arrays holding one value are made with ``jnp.full``, so a traced program builds
    the pool instead of embedding it as a constant."""
    with jax.ensure_compile_time_eval():  # concrete even while a program is traced
        ncon, nefc = capacities(m) if caps is None else caps
        d = mjx.make_data(m, impl="warp", naconmax=max(ncon * worlds, 1), njmax=max(nefc, 1))
        host = jax.tree.map(np.asarray, d)

    def lazy(x, h):
        if h.size > 64 and (h == h.ravel()[0]).all():
            return jnp.full(h.shape, h.ravel()[0], h.dtype)
        return x

    return jax.tree.map(lazy, d, host)


def with_contact_forces(mx: mjx.Model, on: bool) -> mjx.Model:
    """``mx`` whose step also computes cfrc_ext (Warp's run_rne_postconstraint: MJX's separate
    ``rne_postconstraint`` is JAX-impl only)."""
    return mx.replace(opt=mx.opt.replace(_impl=mx.opt._impl.replace(run_rne_postconstraint=bool(on))))


def map_worlds(f, pool: mjx.Data, *datas: mjx.Data) -> mjx.Data:
    """``f`` over every field of ``datas`` that has the worlds' axis; the fields shared by all
    worlds (the contact pool, sized for a call's worlds, and its counters) are ``pool``'s, and
    so are the pool's static capacities (naconmax, naccdmax: the datas' may differ).
    Concatenating, slicing or scattering batches of worlds must not touch the pool: its length
    is the capacity of the call's worlds, not a world axis."""
    from mujoco.mjx._src.types import tree_path_to_attr_str
    from mujoco.mjx.warp import types as wt

    batched = wt._BATCH_DIM["Data"]  # pylint: disable=protected-access
    paths, treedef = jax.tree_util.tree_flatten_with_path(pool)
    columns = zip(*(jax.tree.leaves(d) for d in datas))  # same leaves, in order: only statics differ
    leaves = [f(*xs) if batched.get(tree_path_to_attr_str(path), True) else p
              for (path, p), xs in zip(paths, columns, strict=True)]
    return jax.tree.unflatten(treedef, leaves)


def select(done: jax.Array, new: mjx.Data, old: mjx.Data) -> mjx.Data:
    """``new`` where ``done`` (E,) else ``old``, field by field over E worlds; the contact pool,
    shared by all worlds, stays ``old``'s (``mjx.Data.where`` for a batch)."""
    return map_worlds(lambda n, o: jnp.where(done.reshape((-1,) + (1,) * (o.ndim - 1)) > 0, n, o), old, new, old)


class PausedGc:
    """Python's cyclic garbage collector off while Warp programs run (``on``: the env steps under
    impl "warp"), run by hand only where none is in flight: :meth:`between` programs, after
    waiting for one's outputs, and on entry and exit.

    Why (warp-lang 1.18, read on CPU; on an H200 a collection inside a capture failed it so and one
    between the programs did not, benchmarks/gpu_results/2026-12-25-h200/warpstreams.txt): ``wp.func``
    and ``wp.func_native`` keep their own frame in a local (``inspect.currentframe()``), a reference
    cycle. mujoco_warp builds such functions inside Warp's FFI callback on a kernel's first use, so that
    frame keeps its callers' frames, the callback's own included, alive past the callback until a
    collection. On CUDA the callback's frame holds the ``wp.Stream`` it wrapped XLA's stream in, and
    Warp's registry of streams (native/warp.cu ``g_streams``) is keyed by the raw stream, without a
    count: when that old wrapper is collected, ``Stream.__del__`` erases the entry that a later callback
    registered for the same XLA stream, and a collection that lands between that registration and the
    later callback's ``capture_begin`` fails it with "unknown stream"."""

    def __init__(self, on: bool):
        self.on = bool(on)

    def __enter__(self) -> "PausedGc":
        self.was = gc.isenabled()
        if self.on:
            gc.collect()  # what earlier programs left, while none is in flight
            gc.disable()
        return self

    def between(self, outputs) -> None:
        """Wait for ``outputs`` (a program's, the last one dispatched), then collect what the
        programs so far left: the young generation holds all of it, as nothing was collected
        since the last call."""
        if self.on:
            jax.block_until_ready(outputs)
            gc.collect(0)

    def __exit__(self, kind, *exc) -> None:
        if self.on:
            if self.was:
                gc.enable()
            if kind is None:  # an error may leave a program in flight: collect only after a clean end
                gc.collect()
