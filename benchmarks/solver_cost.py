"""XLA's cost (FLOPs, bytes accessed) of one physics step of the padded batch for Newton
solver settings, with the solver's loops unrolled so that the count follows the iteration
numbers.

XLA's cost analysis counts a loop body once, whatever its trip count, so on the plain
program ``iterations`` and ``ls_iterations`` would not show at all. Here, while the step is
traced, MJX's solver ``while_loop`` and its line-search loop are replaced by Python loops of
their maximum trip count (``iterations``, ``ls_iterations``), each iteration's result kept
or dropped with a select: the work a vmapped batch does when one of its bodies needs every
iteration (under ``vmap`` MJX's line search is such a select already; its solver loop runs
while any body is unconverged, in float32 usually to the maximum). The LAPACK calls
(Cholesky of the nv x nv matrices, CPU custom calls) are not counted by XLA: about 0.4
MFLOP per factorisation at nv = 102, against tens of MFLOP counted.

Compiling a fully unrolled program for large settings takes long on CPU, so the cost is
measured for a few small ones and fitted as

    flops(it, ls) = c0 + it * (c_it + ls * c_ls)

(one solver iteration = c_it plus ls line-search steps of c_ls each); ``--check`` compiles
further settings to test the fit. An env step is ``frame_skip`` (5) physics steps plus the
contact forces, observation and reward.

Usage:
    python benchmarks/solver_cost.py                          # fit on 2/1, 3/1, 2/2; predict
    python benchmarks/solver_cost.py --check 4/8 --predict 4/8 8/16 50/20 16/8
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
from mujoco.mjx._src import solver as mjx_solver

from evojax_morph import EnvConfig, MorphEnv

from common import compiled_cost, device_line, mixed_genomes, versions


def _select(keep, new, old):
    return jax.tree.map(lambda a, b: jnp.where(keep, a, b), new, old)


@contextlib.contextmanager
def unrolled(iterations: int):
    """While tracing: MJX's solver while_loop (``iterations`` trips) and its line-search loop
    (``ls_iterations`` trips) become Python loops."""

    def while_loop(cond, body, val):
        for _ in range(iterations):
            val = _select(cond(val), body(val), val)
        return val

    def while_loop_scan(cond, body, val, max_iter):
        for _ in range(int(max_iter)):
            val = _select(cond(val), body(val), val)
        return val

    saved = jax.lax.while_loop, mjx_solver._while_loop_scan
    jax.lax.while_loop, mjx_solver._while_loop_scan = while_loop, while_loop_scan
    try:
        yield
    finally:
        jax.lax.while_loop, mjx_solver._while_loop_scan = saved


def step_cost(genomes, it: int, ls: int, base: EnvConfig = EnvConfig()) -> dict:
    """Cost of one physics step (``mjx.step``) per body of a batch of ``genomes``, the
    solver's loops unrolled."""
    from mujoco import mjx

    cfg = dataclasses.replace(base, physics=dataclasses.replace(base.physics, iterations=it, ls_iterations=ls))
    env = MorphEnv(cfg)
    bodies = env.bodies(genomes)
    data = jax.jit(jax.vmap(lambda b: mjx.forward(b.model, mjx.make_data(b.model))))(bodies)
    t0 = time.perf_counter()
    with unrolled(it):
        lowered = jax.jit(jax.vmap(lambda b, d: mjx.step(b.model, d))).lower(bodies, data)
    compiled = lowered.compile()
    c = compiled_cost(compiled)
    text = compiled.as_text() or ""
    P = len(genomes)
    return {"iterations": it, "ls_iterations": ls, "flops": c["flops"] / P, "bytes": c["bytes"] / P,
            "hlo_instructions": c["hlo_instructions"], "while_loops_left": text.count(" while("),
            "lapack_calls": text.count("lapack_"), "compile_s": time.perf_counter() - t0}


def _setting(text: str) -> tuple[int, int]:
    it, ls = (int(v) for v in text.split("/"))
    return it, ls


def fit(rows: list[dict]) -> np.ndarray:
    """Least squares for (c0, c_it, c_ls) in flops = c0 + it * c_it + it * ls * c_ls."""
    A = np.array([[1.0, r["iterations"], r["iterations"] * r["ls_iterations"]] for r in rows])
    y = np.array([r["flops"] for r in rows])
    return np.linalg.lstsq(A, y, rcond=None)[0]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--fit", nargs="+", default=["2/1", "3/1", "2/2"], metavar="IT/LS", help="settings measured for the fit")
    p.add_argument("--check", nargs="*", default=[], metavar="IT/LS", help="settings also measured, to test the fit")
    p.add_argument("--predict", nargs="+", default=["4/8", "6/8", "8/8", "8/16", "16/8", "20/10", "50/20"], metavar="IT/LS")
    p.add_argument("--pop", type=int, default=4, help="bodies in the batch (a mixed population; default 4)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    print(device_line())
    print(versions())
    genomes = mixed_genomes(args.pop, args.seed)
    cfg = EnvConfig()
    print(f"one physics step (mjx.step) per body, {args.pop} mixed bodies in the {cfg.capacity.max_legs} x "
          f"{cfg.capacity.max_segments} template; {cfg.physics.integrator}, {cfg.physics.cone} cones; the solver's "
          f"loops unrolled to their maximum trip count")
    rows = []
    for s in args.fit + args.check:
        r = step_cost(genomes, *_setting(s))
        r["role"] = "fit" if s in args.fit else "check"
        rows.append(r)
        print(f"  measured {s:>6} ({r['role']}): {r['flops'] / 1e6:9.2f} MFLOP  {r['bytes'] / 1e6:9.2f} MB  "
              f"hlo {r['hlo_instructions']}  while loops left {r['while_loops_left']} (the LAPACK loops)  (compile {r['compile_s']:.0f} s)", flush=True)
    c0, c_it, c_ls = fit([r for r in rows if r["role"] == "fit"])
    print(f"fit: MFLOP per physics step = {c0 / 1e6:.2f} + it * {c_it / 1e6:.3f} + it * ls * {c_ls / 1e6:.3f}")
    for r in rows:
        if r["role"] == "check":
            pred = c0 + r["iterations"] * (c_it + r["ls_iterations"] * c_ls)
            print(f"  check {r['iterations']}/{r['ls_iterations']}: measured {r['flops'] / 1e6:.2f}, fit {pred / 1e6:.2f} MFLOP")
    base = c0 + 4 * (c_it + 8 * c_ls)
    print(f"{'it/ls':>6} {'MFLOP/phys step':>16} {'MFLOP/env step':>15} {'x 4/8':>7}")
    for s in args.predict:
        it, ls = _setting(s)
        f = c0 + it * (c_it + ls * c_ls)
        print(f"{s:>6} {f / 1e6:16.2f} {cfg.frame_skip * f / 1e6:15.1f} {f / base:7.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
