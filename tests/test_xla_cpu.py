"""The CPU lowering workaround of evojax_morph.sim._xla_cpu: batched Cholesky and triangular
solves reach LAPACK one matrix at a time, agree with numpy, and no longer hang when the
thunk executor runs several of them at once."""

import re
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evojax_morph.sim import _xla_cpu

pytestmark = pytest.mark.skipif(_xla_cpu._version() >= _xla_cpu.FIXED_IN, reason="jax has the fix")


def _spd(batch, n, seed=0):
    x = np.random.default_rng(seed).normal(size=(batch, n, n)).astype(np.float32)
    return x @ np.swapaxes(x, -1, -2) + n * np.eye(n, dtype=np.float32)


def test_lapack_sees_one_matrix_at_a_time_and_same_numbers():
    a = _spd(16, 12)
    b = np.random.default_rng(1).normal(size=(16, 12, 3)).astype(np.float32)

    def solve(a, b):
        c = jax.scipy.linalg.cho_factor(a)
        return jax.scipy.linalg.cho_solve(c, b)

    hlo = jax.jit(solve).lower(a, b).as_text()
    calls = [line for line in hlo.splitlines() if "custom_call @lapack" in line]
    assert {c.split("@")[1].split("(")[0] for c in calls} == {"lapack_spotrf_ffi", "lapack_strsm_ffi"}
    # every operand of every LAPACK call is a single matrix: the batch is a loop around it
    assert all(re.findall(r"tensor<(\d+)x(\d+)xf32>", c) for c in calls)
    assert not any(re.search(r"tensor<\d+x\d+x\d+xf32>", c) for c in calls), calls
    np.testing.assert_allclose(np.asarray(jax.jit(solve)(a, b)), np.linalg.solve(a, b), rtol=2e-4, atol=2e-5)
    np.testing.assert_allclose(np.asarray(jnp.linalg.cholesky(a)), np.linalg.cholesky(a), rtol=2e-4, atol=2e-5)


def test_concurrent_batched_solves_finish():
    # Eight independent batched triangular solves in one program: with jaxlib's LAPACK
    # kernels this hung on the first call on a 2-core machine (all pool threads blocked).
    code = textwrap.dedent("""
        import jax, jax.numpy as jnp, evojax_morph
        def f(xs):
            outs = [jax.lax.linalg.triangular_solve(jnp.tril(x @ x.mT) + 30 * jnp.eye(30), x,
                                                    left_side=True, lower=True) for x in xs]
            outs += [jax.lax.linalg.cholesky(x @ x.mT + 30 * jnp.eye(30)) for x in xs]
            return sum(o.sum() for o in outs)
        xs = [jax.random.normal(jax.random.key(i), (256, 30, 30)) for i in range(8)]
        g = jax.jit(f)
        for _ in range(3):
            g(xs).block_until_ready()
        print("done")
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and "done" in out.stdout, out.stderr[-2000:]
