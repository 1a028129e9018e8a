"""Spread the population over several devices (and hosts) with JAX's own machinery.

Bodies never talk to each other while they train, so the population axis (axis 0 of every
leaf of ``Bodies`` and of the population ``TrainState``, except the two shared step counters
``env_steps`` / ``num_updates``) is split over a 1-D device mesh whose axis is ``"pop"``.
Each device runs the unchanged vmapped TD3 program on its own slice of bodies
(``jax.shard_map`` inside ``jax.jit``, with explicit in/out ``NamedSharding``\\ s); the
shared counters are replicated (every device computes the same schedule). No collective
runs inside a training step except a tiny all-gather of the per-body metrics and fitness
at the end, so the host can read them with ``np.asarray`` (the evolution step stays on
the host, identical on every host).

    mesh = sharding.make_mesh()                       # all visible devices (jax.devices())
    idx = sharding.pad_population(len(genomes), mesh.size)   # P -> ceil(P / D) * D
    bodies = sharding.shard_bodies(env.bodies([genomes[i] for i in idx]), mesh)
    trainer = make_population_train(env, cfg.td3, mesh=mesh)   # td3.population
    keys = jax.random.split(key, len(genomes))[idx]
    state = trainer.init(keys, bodies)
    state, metrics = trainer.step(state, bodies)          # the same PopulationTrain interface
    fitness = np.asarray(trainer.fitness(state))[: len(genomes)]   # padding discarded

Padding (choice): the population must be a multiple of the device count. Rather than
refuse other sizes, :func:`pad_population` returns an index list that repeats genome 0
(with genome 0's key) in the extra slots; those slots are trained like any body and their
results are dropped with :func:`unpad`. Keys are drawn for the real population and then
indexed, so the real bodies get exactly the keys, and therefore the results, of an
unsharded run. :func:`shard_bodies` itself requires divisibility and says so.

Several hosts (multi-controller JAX): start one process per host (or per GPU), each calling
``jax.distributed.initialize`` before any other JAX call; afterwards ``jax.devices()``
lists the devices of *all* hosts, so ``make_mesh()`` builds one global mesh that spans
them (``jax.local_devices()`` are this host's). Every process runs the same program on the
same genomes (the host-side evolution is deterministic given the seed and the gathered
fitness), places only its own slice of the population (:func:`put`), and reads gathered
results (fitness/metrics come back replicated; :func:`gather` fetches sharded state
leaves). Only process 0 should write files. Example, 2 hosts × 8 GPUs = 16 shards::

    # host 0 (10.0.0.1)                          # host 1
    JAX_COORDINATOR_ADDRESS=10.0.0.1:1234 \\      JAX_COORDINATOR_ADDRESS=10.0.0.1:1234 \\
    JAX_NUM_PROCESSES=2 JAX_PROCESS_ID=0 \\       JAX_NUM_PROCESSES=2 JAX_PROCESS_ID=1 \\
      python -m evojax_morph.train ...             python -m evojax_morph.train ...

which :func:`initialize_distributed_from_env` turns into::

    jax.distributed.initialize(coordinator_address="10.0.0.1:1234",
                               num_processes=2, process_id=0)   # 1 on host 1
    mesh = sharding.make_mesh()   # 16 devices: jax.devices() of both hosts, axis "pop"

Under Slurm (``srun``, SLURM_NTASKS > 1) or Open MPI (``mpirun``, OMPI_COMM_WORLD_SIZE > 1)
the same function calls ``jax.distributed.initialize()`` and JAX reads the cluster itself.
"""

from __future__ import annotations

import os
from typing import Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from evojax_morph.td3.state import state_axes

AXIS = "pop"

# The per-device program is the unchanged vmapped TD3, written without shard_map in mind
# (e.g. its eval while-loop starts from constant carries), so the varying-manual-axes type
# check is off; the replicated outputs (the shared counters) depend on replicated inputs only.
try:  # jax >= 0.6.1
    _shard_map = jax.shard_map

    def _smap(f, mesh, in_specs, out_specs):
        return _shard_map(f, mesh=mesh, in_specs=in_specs, out_specs=out_specs,
                          check_vma=False)
except AttributeError:  # older jax
    from jax.experimental.shard_map import shard_map as _shard_map

    def _smap(f, mesh, in_specs, out_specs):
        return _shard_map(f, mesh=mesh, in_specs=in_specs, out_specs=out_specs,
                          check_rep=False)


# ---- devices and the mesh --------------------------------------------------------------

def make_mesh(num_devices: Optional[int] = None, devices: Optional[Sequence] = None) -> Mesh:
    """A 1-D mesh with axis ``"pop"`` over the first ``num_devices`` of ``devices``
    (default ``jax.devices()``: every device of every host once jax.distributed is up;
    ``None`` or 0 = all of them). Raises ValueError if more are asked than are visible."""
    devs = list(jax.devices() if devices is None else devices)
    n = len(devs) if not num_devices else int(num_devices)
    if n < 1 or n > len(devs):
        raise ValueError(f"devices: asked for {num_devices}, but {len(devs)} "
                         f"{devs[0].platform if devs else ''} device(s) are visible")
    return Mesh(np.asarray(devs[:n]), (AXIS,))


def num_devices(trainer) -> int:
    """Devices a trainer spreads the population over (1 without a mesh)."""
    return trainer.num_devices


def pad_population(n: int, num_devices: int, at_least: int = 0) -> np.ndarray:
    """Index list for a population of ``n`` padded to a multiple of ``num_devices`` (and to
    at least ``at_least`` rows): ``[0, 1, ..., n-1]`` then copies of genome 0. Index genomes,
    ok-flags and keys with it (``[genomes[i] for i in idx]``, ``keys[idx]``); drop the extra
    results with :func:`unpad` (they are genome 0 trained again with genome 0's key)."""
    if n < 1:
        raise ValueError(f"population: must hold at least 1 genome, got {n}")
    if num_devices < 1:
        raise ValueError(f"devices: must be >= 1, got {num_devices}")
    total = -(-max(n, at_least) // num_devices) * num_devices
    return np.concatenate([np.arange(n), np.zeros(total - n, np.int64)]).astype(np.int64)


def unpad(tree, n: int):
    """Keep the first ``n`` entries along axis 0 of every leaf (the real population)."""
    return jax.tree.map(lambda x: x[:n], tree)


# ---- placing and fetching arrays --------------------------------------------------------

def pop_sharding(mesh: Mesh) -> NamedSharding:
    return NamedSharding(mesh, P(AXIS))


def replicated(mesh: Mesh) -> NamedSharding:
    return NamedSharding(mesh, P())


def _is_key(x) -> bool:
    return hasattr(x, "dtype") and jnp.issubdtype(x.dtype, jax.dtypes.prng_key)


def _put_leaf(x, sharding: NamedSharding):
    if isinstance(x, jax.Array) and x.sharding == sharding:
        return x
    if jax.process_count() == 1:
        return jax.device_put(x, sharding)
    # several processes: every process holds the same host value and places its own part
    if _is_key(x):
        impl = jax.random.key_impl(x)
        return jax.random.wrap_key_data(_put_leaf(jax.random.key_data(x), sharding),
                                        impl=impl)
    if isinstance(x, jax.Array) and not x.is_fully_addressable:
        return jax.device_put(x, sharding)  # already global: a reshard
    value = np.asarray(x)
    return jax.make_array_from_callback(value.shape, sharding, lambda i: value[i])


def put(tree, shardings):
    """device_put ``tree`` onto ``shardings`` (a sharding or a pytree prefix of them);
    with several processes, builds global arrays from the (identical) host values."""
    return jax.tree.map(lambda s, sub: jax.tree.map(lambda x: _put_leaf(x, s), sub),
                        shardings, tree, is_leaf=lambda x: isinstance(x, NamedSharding))


def _check_pop(tree, mesh: Mesh, what: str) -> int:
    leaves = jax.tree.leaves(tree)
    if not leaves:
        raise ValueError(f"{what}: empty pytree")
    n = int(leaves[0].shape[0]) if np.ndim(leaves[0]) else 0
    for x in leaves:
        if np.ndim(x) == 0 or x.shape[0] != n:
            raise ValueError(f"{what}: every leaf needs the same leading population axis; "
                             f"got shapes {leaves[0].shape} and {np.shape(x)}")
    if n % mesh.size:
        raise ValueError(f"{what}: population {n} is not a multiple of the {mesh.size} "
                         f"devices; pad it with sharding.pad_population({n}, {mesh.size})")
    return n


def shard_bodies(bodies, mesh: Mesh):
    """Place a batched ``Bodies`` (any pytree with a leading pop axis) split along ``pop``."""
    return place(bodies, mesh)


def place_bodies(trainer, bodies):
    """Bodies placed for ``trainer``: split over its mesh if it has one, else unchanged.
    Do it once per generation (trainer.step would otherwise re-place them every step)."""
    return trainer.place(bodies)


def gather(tree):
    """Host numpy copy of a (possibly sharded, possibly multi-host) pytree."""
    if jax.process_count() == 1:
        return jax.device_get(tree)
    from jax.experimental import multihost_utils
    return multihost_utils.process_allgather(tree, tiled=True)


def state_specs():
    """PartitionSpec prefix of a population TrainState: P("pop") but for the replicated
    shared counters (derived from td3.train.state_axes, so new fields follow)."""
    return jax.tree.map(lambda ax: P() if ax is None else P(AXIS), state_axes(),
                        is_leaf=lambda x: x is None)


def state_shardings(mesh: Mesh):
    return jax.tree.map(lambda s: NamedSharding(mesh, s), state_specs(),
                        is_leaf=lambda x: isinstance(x, P))


# ---- the trainer's programs over a mesh --------------------------------------------------

def place(tree, mesh: Mesh, what: str = "bodies"):
    """``tree`` (leading pop axis, a multiple of the device count) split over ``mesh``."""
    _check_pop(tree, mesh, what)
    return put(tree, pop_sharding(mesh))


def jit_over_mesh(v_init, v_step, v_eval, v_fit, v_finish, *, mesh: Mesh, donate: bool):
    """The vmapped population functions of ``td3.population.make_population_train``, each run
    per device on its slice of the population (shard_map) and jitted with explicit
    shardings: state and bodies split along ``pop`` (so is the history an evaluation
    returns), the shared counters and every output the host reads (metrics, evaluations,
    fitness) replicated."""
    sspec, pspec = state_specs(), P(AXIS)
    s_sh, p_sh, rep = state_shardings(mesh), pop_sharding(mesh), replicated(mesh)
    init_fn = jax.jit(_smap(v_init, mesh, (pspec, pspec), sspec), in_shardings=(p_sh, p_sh), out_shardings=s_sh)
    step_fn = jax.jit(_smap(v_step, mesh, (sspec, pspec), (sspec, pspec)), in_shardings=(s_sh, p_sh),
                      out_shardings=(s_sh, rep), donate_argnums=(0,) if donate else ())
    evaluate_fn = jax.jit(_smap(v_eval, mesh, (sspec, pspec), (pspec, pspec)), in_shardings=(s_sh, p_sh),
                          out_shardings=(p_sh, rep))
    fitness_fn = jax.jit(_smap(v_fit, mesh, (sspec,), pspec), in_shardings=(s_sh,), out_shardings=rep)
    finish_fn = jax.jit(_smap(v_finish, mesh, (sspec, pspec), sspec), in_shardings=(s_sh, p_sh), out_shardings=s_sh,
                        donate_argnums=(0,) if donate else ())
    return init_fn, step_fn, evaluate_fn, fitness_fn, finish_fn


# ---- several hosts --------------------------------------------------------------------

def initialize_distributed_from_env(environ=None) -> bool:
    """Call ``jax.distributed.initialize`` from the environment, before any other JAX use.

    * JAX_COORDINATOR_ADDRESS (host:port of process 0), JAX_NUM_PROCESSES, JAX_PROCESS_ID
      and optionally JAX_LOCAL_DEVICE_IDS ("0,1,...") -> initialize with them;
    * else Slurm with SLURM_NTASKS > 1 or Open MPI with OMPI_COMM_WORLD_SIZE > 1 ->
      ``jax.distributed.initialize()`` (JAX detects the cluster);
    * else nothing (a single process): returns False.

    Returns True once the distributed system is up (also if it already was)."""
    env = os.environ if environ is None else environ
    if _distributed_is_initialized():
        return True
    addr = env.get("JAX_COORDINATOR_ADDRESS")
    if addr:
        missing = [k for k in ("JAX_NUM_PROCESSES", "JAX_PROCESS_ID") if not env.get(k)]
        if missing:
            raise ValueError(f"JAX_COORDINATOR_ADDRESS is set but {', '.join(missing)} "
                             f"is not")
        try:
            nproc, pid = int(env["JAX_NUM_PROCESSES"]), int(env["JAX_PROCESS_ID"])
            ids = env.get("JAX_LOCAL_DEVICE_IDS")
            local = [int(i) for i in ids.split(",")] if ids else None
        except ValueError as e:
            raise ValueError(f"JAX_NUM_PROCESSES / JAX_PROCESS_ID / JAX_LOCAL_DEVICE_IDS: "
                             f"not integers ({e})") from None
        jax.distributed.initialize(coordinator_address=addr, num_processes=nproc,
                                   process_id=pid, local_device_ids=local)
        return True
    if int(env.get("SLURM_NTASKS", "1") or 1) > 1 or \
            int(env.get("OMPI_COMM_WORLD_SIZE", "1") or 1) > 1:
        jax.distributed.initialize()
        return True
    return False


def _distributed_is_initialized() -> bool:
    fn = getattr(jax.distributed, "is_initialized", None)
    if fn is not None:
        return bool(fn())
    from jax._src import distributed as _d  # older jax
    return _d.global_state.client is not None
