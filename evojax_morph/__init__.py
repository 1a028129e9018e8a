"""evojax-morph: evolve robot bodies for walking, a whole population trained at once on MJX."""

import jax

# On CPU, XLA's asynchronous dispatch deadlocked training runs (every thread idle, the main
# thread waiting on a result) on 2-core machines with jax 0.10.2, reproducibly for some
# populations; synchronous dispatch costs little on the CPU and does not affect GPUs.
jax.config.update("jax_cpu_enable_async_dispatch", False)
