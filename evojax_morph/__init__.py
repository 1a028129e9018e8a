"""evojax-morph: evolve robot bodies for walking, a whole population trained at once on MJX.

The sub-packages are the pipeline, each importing only those below it (checked by the
import-linter contracts in pyproject.toml): ``body`` (genome, template, MJCF, the padded
batch) -> ``tasks`` -> ``sim`` (the MJX env, the CPU twin, the Brax env) -> ``td3`` (the
learner) -> ``evolve`` -> ``config`` -> ``store`` (the run directory) -> ``loop`` (the
evolution loop) -> ``view`` (queries, pictures, the report) -> ``cli``; ``errors``,
``files`` and ``fields`` below them all.
"""

from evojax_morph.sim import _xla_cpu

# Batched Cholesky / triangular solves (MJX's solver, vmapped) deadlock XLA:CPU's thread
# pool in jax 0.10.x; see sim/_xla_cpu.py. Lowering rules are read at lowering time, so
# registering them once jax is imported covers every program compiled in this process;
# importing the package does not import jax itself.
_xla_cpu.apply_once_jax_is_imported()
