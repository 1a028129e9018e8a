"""evojax-morph: evolve robot bodies for walking, a whole population trained at once on MJX."""

import os

# XLA:CPU deadlocked training runs on 2-core machines with jax 0.10.2 (every thread idle,
# the main thread waiting on a result), reproducibly for some populations. Synchronous
# dispatch plus a single-threaded Eigen pool avoided it; both touch the CPU backend only,
# and must be set before JAX starts a backend.
_CPU_FLAGS = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
if "xla_cpu_multi_thread_eigen" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + _CPU_FLAGS).strip()

import jax  # noqa: E402

jax.config.update("jax_cpu_enable_async_dispatch", False)
