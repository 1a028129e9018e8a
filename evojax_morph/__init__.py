"""evojax-morph: evolve robot bodies for walking, a whole population trained at once on MJX."""

from evojax_morph import _xla_cpu

# Batched Cholesky / triangular solves (MJX's solver, vmapped) deadlock XLA:CPU's thread
# pool in jax 0.10.x; see _xla_cpu. Lowering rules are read at lowering time, so
# registering them on import covers every program the package compiles.
_xla_cpu.apply()
