"""Work around a deadlock of batched linear algebra on XLA:CPU (jax 0.10.x).

jaxlib's CPU LAPACK kernels (``potrf`` for Cholesky, ``trsm`` for triangular solves) split
a batch into chunks on XLA's intra-op thread pool and block until the chunks are done. When
the thunk executor runs as many such calls at once as the pool has threads, every thread
blocks on chunks that no thread is free to run: the program hangs with all threads idle.
MJX's Newton solver and its dense mass-matrix solve are exactly such calls, vmapped over
(pop, envs), so a 2-core machine hung within a generation or two (tests/test_xla_cpu.py
has the pattern). jax 0.11.2 compiles that parallel path out of its open-source builds.

The fix: on CPU, a batched call is lowered as a loop (``lax.map``) of unbatched LAPACK
calls, which run inline on the calling thread. Lowering both primitives to XLA's own HLO
ops instead also avoids the hang, but made MJX stepping 4x slower on CPU. GPU lowerings
are untouched.

The package registers them as soon as jax is imported (:func:`apply_once_jax_is_imported`),
not by importing jax itself: the command line parses and checks its arguments first.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys

FIXED_IN = (0, 11, 2)


def _version() -> tuple:
    import jax

    return tuple(int("".join(c for c in p if c.isdigit()) or 0) for p in jax.__version__.split(".")[:3])


def _looped(prim, lapack_rule, n_batched_operands):
    """A CPU lowering of ``prim``: unbatched -> jaxlib's LAPACK rule; batched -> lax.map of it."""
    from jax._src.interpreters import mlir

    import jax

    def rule(ctx, *operands, **params):
        batch = ctx.avals_in[0].shape[:-2]
        if not batch:
            return lapack_rule(ctx, *operands, **params)

        def loop(*xs):
            flat = [x.reshape((-1, *x.shape[-2:])) for x in xs[:n_batched_operands]]
            out = jax.lax.map(lambda args: prim.bind(*args, **params), tuple(flat))
            return out.reshape(batch + out.shape[1:])

        return mlir.lower_fun(loop, multiple_results=False)(ctx, *operands)

    return rule


def apply() -> bool:
    """Register the looped lowerings for CPU; returns whether they were registered."""
    if _version() >= FIXED_IN:
        return False
    from jax._src.interpreters import mlir
    from jax._src.lax import linalg

    mlir.register_lowering(linalg.cholesky_p, _looped(linalg.cholesky_p, linalg._cholesky_cpu_lowering, 1),
                           platform="cpu")
    mlir.register_lowering(linalg.triangular_solve_p,
                           _looped(linalg.triangular_solve_p, linalg._triangular_solve_cpu_lower, 2),
                           platform="cpu")
    return True


class _AfterImport(importlib.abc.MetaPathFinder):
    """Runs ``then()`` right after module ``name`` has been imported (first import only)."""

    def __init__(self, name: str, then):
        self.name, self.then = name, then

    def find_spec(self, fullname, path=None, target=None):
        if fullname != self.name:
            return None
        sys.meta_path.remove(self)  # the other finders locate the module as usual
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        exec_module, then = spec.loader.exec_module, self.then

        def exec_then(module):
            exec_module(module)
            then()

        spec.loader.exec_module = exec_then
        return spec


def apply_once_jax_is_imported() -> None:
    """:func:`apply` now if jax is imported, else as soon as it is (before anything can be
    lowered: a lowering rule is read when a program is lowered)."""
    if "jax" in sys.modules:
        apply()
    elif not any(isinstance(f, _AfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterImport("jax", apply))
