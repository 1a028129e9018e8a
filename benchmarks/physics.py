"""MJX physics steps/s of a mixed population against the Ant; --stages and --cost: where a step's time
and FLOPs go.

Env rows (the default): per --physics preset and P x E (every --pop x --envs), the mixed population
(``common.mixed_genomes(P, --seed)``) and the Ant tiled P times in one padded template (--template full:
the capacity's; fit: fitted to the mixed bodies and the Ant, as a run fits them; kinds: fit before slot
patterns, both joint kinds in every slot). Compile seconds of vmap_reset / vmap_step / a jitted scan of K
env steps (--steps) of random actions, auto-reset included as in training; then that scan's median wall
over --repeats. physics steps/s = P*E*frame_skip*K / wall. Both populations run the same executables.

--plain-ant (--plain-only: these rows alone): bare physics (frame_skip mjx.step calls a control step,
random controls, no observation, reward or reset) of the mixed bodies in the template against the Ant's
own MJCF (nv 14, unpadded, one model for the batch, as Brax and MuJoCo Playground step it), at the same
batch and physics, under MJX's --impl (jax, warp); with XLA's cost of one control step. --programs K ..:
also the mixed bodies in K programs, as ``run.programs`` splits and trains them (``template.partition``),
each group in its own fitted template, one group after another: steps/s = all groups' env steps / their
summed walls, against the plain Ant of the same run (with --only too).

--stages: the bare-physics sides after K control steps of random actions (the legs on the floor), MJX's
step cut into its stages (kinematics .. solve, integrate), each its own program on the state the stages
before it wrote, timed over the whole batch; the whole step beside their sum says what XLA's fusion
saves. Euler presets only (RK4 runs the same stages four times).

--cost: no timing, any backend: sizes (nv, nu, contact candidates ncon, constraint rows nefc) and XLA's
cost of one mjx.step of one env, for the plain Ant and the bodies (the mixed population with the Ant,
or --cohort PRESET's first cohort as ``train`` draws it) in the full, kinds and fit templates, and with
--programs K .. split into K programs as ``run.programs`` splits them (``template.partition``; the mean
over the bodies). --lowered: the HLO before XLA's passes (seconds, not a minute a row; about 0.8 x the
compiled FLOPs). XLA counts a loop body once, so the solver's FLOPs are floors: read the ratios.

    python benchmarks/physics.py                                          # CPU: P=4, E=2 (~3 min)
    python3 benchmarks/physics.py --plain-only --template fit --pop 256 --envs 32 --steps 20 --json F
    python3 benchmarks/physics.py --plain-only --only ant --pop 256 --envs 32 --programs 1 2 4 8 --impl warp
    python3 benchmarks/physics.py --stages --template fit --pop 256 --envs 32 --repeats 20
    python benchmarks/physics.py --cost --cohort paper --programs 1 2 4 11 --lowered
    python benchmarks/physics.py --physics default rk4 'pyr=cone=pyramidal' 'sc=self_collision=true'

A preset is one of ``common.PRESETS`` or ``NAME=k=v,k=v`` with ``evojax_morph.Physics`` fields as keys,
applied over EnvConfig's physics; one identical to an earlier one is run once.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import jax
import jax.numpy as jnp
from mujoco import mjx

import evojax_morph as em
from evojax_morph.body import mjx_warp, padded
from evojax_morph.body import template as T
from evojax_morph import EnvConfig, MorphEnv

from common import (PRESETS, compiled_cost, device_line, first_cohort, mixed_genomes, physics_label, timed,
                    unique_physics, write_json)


def fitted(genomes, capacity, template: str) -> T.TemplateSpec:
    """The template ``template`` (full, fit, kinds) of ``genomes`` and the Ant."""
    if template == "full":
        return T.TemplateSpec.full(capacity)
    spec = T.fit(genomes + [em.ant()], capacity)
    return spec if template == "fit" else dataclasses.replace(spec, pattern=None)


def make_env(physics: em.Physics, template: str, pop: int, seed: int) -> MorphEnv:
    cfg = EnvConfig(physics=physics)
    return MorphEnv(cfg, fitted(mixed_genomes(pop, seed), cfg.capacity, template))


def ant_bodies(env: MorphEnv, pop: int):
    """The Ant compiled once and tiled along the population axis."""
    return jax.tree.map(lambda x: jnp.repeat(x, pop, axis=0), env.bodies([em.ant()]))


def _compile(fn, *args):
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    return compiled, time.perf_counter() - t0


def uniform(key, shape):
    return jax.random.uniform(key, shape, minval=-1.0, maxval=1.0)


# -- env rows --------------------------------------------------------------------------------


def env_rows(env: MorphEnv, populations: dict, pop: int, envs: int, args) -> list[dict]:
    """One row per population {name: bodies}: every genome of a template gives the same model
    structure, so the reset / step / scan are compiled once, on the first population."""
    first = next(iter(populations.values()))
    keys = jax.random.split(jax.random.key(0), pop * envs).reshape(pop, envs)
    reset, reset_s = _compile(env.vmap_reset, first, keys)
    state = jax.eval_shape(env.vmap_reset, first, keys)
    step_s = None if args.no_step_compile else _compile(
        env.vmap_step, first, state, jax.ShapeDtypeStruct((pop, envs, env.action_size), jnp.float32))[1]

    def rollout(bodies, state, key, bad):
        def body(carry, _):
            s, k, bad = carry
            k, sub = jax.random.split(k)
            s = env.vmap_step(bodies, s, uniform(sub, (pop, envs, env.action_size)))
            return (s, k, bad + jnp.sum(s.metrics["nonfinite"])), None

        return jax.lax.scan(body, (state, key, bad), None, length=args.steps)[0]

    scan, scan_s = _compile(rollout, first, state, jax.random.key(1), jnp.zeros(()))
    rows = []
    for kind, bodies in populations.items():
        carry = (reset(bodies, keys), jax.random.key(1), jnp.zeros(()))
        wall, walls, carry, _ = timed(lambda c: scan(bodies, *c), carry, args.repeats)
        ctrl = pop * envs * args.steps / wall
        rows.append({"population": kind, "P": pop, "E": envs, "frame_skip": env.cfg.frame_skip, "steps": args.steps,
                     "template": str(env.spec), "compile_reset_s": reset_s, "compile_step_s": step_s,
                     "compile_scan_s": scan_s, "wall_s": wall, "walls_s": walls, "ctrl_steps_per_s": ctrl,
                     "physics_steps_per_s": ctrl * env.cfg.frame_skip, "nonfinite_env_steps": float(carry[2])})
    return rows


# -- bare physics: the padded batch against the Ant's own model ------------------------------


def over_batch(fn, model_axis, envs: int, warp: bool = False):
    """``fn(m, *xs)`` of one env over (pop, envs): envs inner (model shared), bodies outer (the
    model on ``model_axis``, None: one model for all). Warp reads world p*E+e's fields at index
    (p*E+e) mod len, so a population-batched model is repeated per env."""
    def per_body(m, *xs):
        if warp and model_axis == 0:
            return jax.vmap(fn)(mjx_warp.per_env(m, envs), *xs)
        return jax.vmap(fn, in_axes=(None,) + (0,) * len(xs))(m, *xs)

    return lambda m, *xs: jax.vmap(per_body, in_axes=(model_axis,) + (0,) * len(xs))(m, *xs)


def bare_sides(env: MorphEnv, genomes, envs: int, impl: str, only: str | None):
    """[(population, make model, model axis, one MjModel, one world's Warp data or None)]: the
    P ``genomes`` padded (one model each), the plain Ant (one model for all)."""
    pop, mixed = len(genomes), [padded.compile_padded(g, env.layout) for g in genomes]
    ant = em.compile_model(em.ant(), env.cfg.physics)
    put = mjx_warp.put_model if impl == "warp" else mjx.put_model
    sides = [("mixed-padded", lambda: padded.put(mixed, impl), 0, mixed[0]), ("plain-ant", lambda: put(ant), None, ant)]
    return [(kind, make, axis, mj, mjx_warp.make_data(mj, pop * envs) if impl == "warp" else None)
            for kind, make, axis, mj in sides if only is None or kind.startswith({"mixed": "m", "ant": "p"}[only])]


def bare(model, axis, pop: int, envs: int, frame_skip: int, warp_data=None):
    """(step, rollout, d0) of bare physics over a (pop, envs) batch: ``step(m, d, a)`` one
    control step, ``rollout(m, d, key, steps)`` K of them -> (d, key, non-finite envs)."""
    warp = warp_data is not None

    def one_env(m, _):
        return mjx.forward(m, warp_data.replace(qpos=m.qpos0) if warp else mjx.make_data(m))

    def step_env(m, d, a):
        d = d.replace(ctrl=a)
        for _ in range(frame_skip):
            d = mjx.step(m, d)
        return d

    step = over_batch(step_env, axis, envs, warp)

    def rollout(m, d, key, steps):
        def body(carry, _):
            d, k = carry
            k, sub = jax.random.split(k)
            return (step(m, d, uniform(sub, (pop, envs, d.ctrl.shape[-1]))), k), None

        d, key = jax.lax.scan(body, (d, key), None, length=steps)[0]
        return d, key, jnp.sum(~jnp.all(jnp.isfinite(d.qvel), axis=-1))

    d0 = jax.jit(over_batch(one_env, axis, envs, warp))(model, jnp.zeros((pop, envs)))
    return step, rollout, d0


def bare_row(model, axis, pop, envs, steps, frame_skip, repeats, warp_data) -> dict:
    step, rollout, d0 = bare(model, axis, pop, envs, frame_skip, warp_data)
    run, compile_s = _compile(lambda m, d, k: rollout(m, d, k, steps), model, d0, jax.random.key(1))
    # XLA's cost analysis counts a loop body once: one control step is compiled apart, unrolled
    # (under Warp the physics is a custom call XLA does not count)
    a0 = jnp.zeros((pop, envs, d0.ctrl.shape[-1]), jnp.float32)
    cost = compiled_cost(jax.jit(step).lower(model, d0, a0).compile())
    wall, walls, (_, _, bad), first = timed(lambda c: run(model, c[0], c[1]), (d0, jax.random.key(1), 0), repeats)
    return {"compile_s": compile_s, "first_run_s": first, "wall_s": wall, "walls_s": walls,
            "physics_steps_per_s": pop * envs * frame_skip * steps / wall, "nonfinite_envs_at_end": float(bad), **cost}


def plain_rows(env, label, genomes, envs, args, impl, only) -> list[dict]:
    rows, pop = [], len(genomes)
    for kind, make, axis, mj, warp_data in bare_sides(env, genomes, envs, impl, only):
        r = bare_row(make(), axis, pop, envs, args.steps, env.cfg.frame_skip, args.repeats, warp_data)
        rows.append({"config": label + ("/warp" if impl == "warp" else ""), "impl": impl, "population": kind, "P": pop,
                     "E": envs, "nv": int(mj.nv), "template": str(env.spec), "frame_skip": env.cfg.frame_skip, **r})
        print(f"  bare {rows[-1]['config']} {kind} P={pop} E={envs}: {r['physics_steps_per_s']:.0f} phys/s "
              f"(compile {r['compile_s']:.1f} s, first run {r['first_run_s']:.1f} s)", flush=True)
    return rows


def program_rows(env, label, pop, envs, args, impl) -> list[dict]:
    """Per K of --programs: the P mixed bodies in K groups as ``run.programs`` splits them
    (``template.partition``), each group plain_rows' mixed side in its own fitted template, one
    after another; steps/s: all groups' env steps over their summed walls (compile s summed)."""
    genomes, cap, rows = mixed_genomes(pop, args.seed), env.cfg.capacity, []
    for k in args.programs:
        groups = T.partition(genomes, k, cap)
        print(f"  {len(groups)} programs of {', '.join(str(len(g)) for g in groups)} bodies", flush=True)
        parts = [plain_rows(MorphEnv(env.cfg, T.fit(gs, cap)), label, gs, envs, args, impl, "mixed")[0]
                 for gs in ([genomes[i] for i in g] for g in groups)]
        total = {key: sum(r[key] for r in parts) for key in
                 ("compile_s", "first_run_s", "wall_s", "nonfinite_envs_at_end", "flops", "bytes", "hlo_instructions")}
        rows.append({**parts[0], "population": "mixed-programs", "programs": len(groups), "P": pop, "groups": groups,
                     "nv": max(r["nv"] for r in parts), "group_nv": [r["nv"] for r in parts],
                     "template": "; ".join(r["template"] for r in parts), "walls_s": [r["wall_s"] for r in parts],
                     **total, "physics_steps_per_s": pop * envs * env.cfg.frame_skip * args.steps / total["wall_s"]})
    return rows


# -- --stages: MJX's step cut into stages ----------------------------------------------------


def _stages():
    from mujoco.mjx._src import collision_driver, constraint, forward, smooth, solver

    return (("kinematics", smooth.kinematics), ("com_pos", smooth.com_pos), ("crb", smooth.crb),
            ("factor_m", smooth.factor_m), ("collision", collision_driver.collision),
            ("make_constraint", constraint.make_constraint), ("transmission", smooth.transmission),
            ("fwd_velocity", forward.fwd_velocity), ("fwd_actuation", forward.fwd_actuation),
            ("fwd_acceleration", forward.fwd_acceleration), ("solve", solver.solve), ("integrate", forward.euler))


def written(stage):
    """``stage(m, d) -> d`` as a function returning only the leaves it wrote (an unchanged leaf
    is the input object while tracing): timing it times no copy of the rest of Data."""
    def f(m, d):
        ids = {id(x) for x in jax.tree.leaves(d)}
        return [x for x in jax.tree.leaves(stage(m, d)) if id(x) not in ids]
    return f


def stage_row(model, axis, pop, envs, args, frame_skip) -> dict:
    step, rollout, d = bare(model, axis, pop, envs, frame_skip)
    d, _, bad = jax.jit(lambda m, d: rollout(m, d, jax.random.key(1), args.steps))(model, d)
    row = {"nonfinite_envs_after_warm": int(bad), "nv": int(d.qvel.shape[-1]), "nefc": int(d._impl.efc_J.shape[-2]),
           "ncon": int(d._impl.contact.dist.shape[-1]), "stages_ms": {}}

    def ms(fn):
        f = jax.jit(over_batch(written(fn), axis, envs))
        return 1e3 * timed(lambda _: f(model, d), None, args.repeats)[0]

    for name, stage in _stages():
        t0 = time.perf_counter()
        row["stages_ms"][name] = ms(stage)
        d = jax.jit(over_batch(stage, axis, envs))(model, d)
        # a line a stage: a GPU call that runs out while compiling (stages.py's did) says how far it got
        print(f"    {name}: {row['stages_ms'][name]:.3f} ms ({time.perf_counter() - t0:.0f} s)", flush=True)
    row["sum_of_stages_ms"] = sum(row["stages_ms"].values())
    row["step_ms"] = ms(mjx.step)
    return row


def print_stages(rows: list[dict]) -> None:
    for mixed, plain in zip(rows[::2], rows[1::2]):
        print(f"\nstages of one physics step, {mixed['config']}, {mixed['P']} x {mixed['E']} envs a side, ms (share);"
              f" mixed nv {mixed['nv']} nefc {mixed['nefc']} ncon {mixed['ncon']} in {mixed['template']}, plain Ant"
              f" nv {plain['nv']} nefc {plain['nefc']} ncon {plain['ncon']}")
        print(f"{'stage':<18}{'mixed ms':>10}{'share':>8}{'ant ms':>10}{'share':>8}{'mixed/ant':>11}")
        sm, sp = mixed["sum_of_stages_ms"], plain["sum_of_stages_ms"]
        ms = [{**r["stages_ms"], "sum of stages": r["sum_of_stages_ms"], "whole step": r["step_ms"]} for r in (mixed, plain)]
        for name, m in ms[0].items():
            p = ms[1][name]
            print(f"{name:<18}{m:>10.3f}{m / sm:>8.1%}{p:>10.3f}{p / sp:>8.1%}{m / p:>11.1f}")
        print(f"non-finite envs after the warm-up: mixed {mixed['nonfinite_envs_after_warm']}, "
              f"ant {plain['nonfinite_envs_after_warm']}")


# -- --cost: XLA's cost of one step -----------------------------------------------------------


def step_cost(mj, lowered: bool) -> dict:
    """Sizes of ``mj`` in MJX and XLA's cost of one mjx.step of one env (depends on shapes only)."""
    m = mjx.put_model(mj)
    d = mjx.make_data(m)
    low = jax.jit(mjx.step).lower(m, d)
    if lowered:
        ca = low.cost_analysis()
        cost = {"flops": float(ca["flops"]), "bytes": float(ca.get("bytes accessed", "nan")), "hlo_instructions": 0}
    else:
        cost = compiled_cost(low.compile())
    return {"nv": int(mj.nv), "nu": int(mj.nu), "ncon": int(d._impl.contact.dist.shape[0]),
            "nefc": int(d._impl.efc_J.shape[0]), **cost}


def cost_rows(physics, genomes, capacity, args) -> list[dict]:
    """The plain Ant, the bodies in each template, then in K programs (per program its template's
    cost, weighted by its bodies; sizes: the largest)."""
    rows = [{"model": "plain Ant (own MJCF)", **step_cost(em.compile_model(em.ant(), physics), args.lowered)}]
    for template in ("full", "kinds", "fit"):
        spec = fitted(genomes, capacity, template)
        rows.append({"model": f"{template} {spec.legs}x{spec.segments}", "template": str(spec),
                     **step_cost(em.compile_model(genomes[0], physics, spec), args.lowered)})
    for k in args.programs:
        groups = T.partition(genomes, k, capacity)
        specs = [T.fit([genomes[i] for i in g], capacity) for g in groups]
        parts = [step_cost(em.compile_model(genomes[g[0]], physics, s), args.lowered) for g, s in zip(groups, specs)]
        mean = {key: sum(len(g) * c[key] for g, c in zip(groups, parts)) / len(genomes)
                for key in ("flops", "bytes", "hlo_instructions")}
        rows.append({"model": f"{len(groups)} programs", "template": "; ".join(map(str, specs)), "groups": groups,
                     **{key: max(c[key] for c in parts) for key in ("nv", "nu", "ncon", "nefc")}, **mean})
    for r in rows:
        r.update(flops_over_ant=r["flops"] / rows[0]["flops"], bytes_over_ant=r["bytes"] / rows[0]["bytes"])
    return rows


def print_cost(rows: list[dict]) -> None:
    print(f"{'model':<20} {'nv':>4} {'nu':>4} {'ncon':>5} {'nefc':>5} {'MFLOP':>8} {'MB':>7} {'hlo':>6} "
          f"{'FLOPs/Ant':>10} {'bytes/Ant':>10}")
    for r in rows:
        print(f"{r['model']:<20} {r['nv']:>4} {r['nu']:>4} {r['ncon']:>5} {r['nefc']:>5} {r['flops'] / 1e6:>8.3f} "
              f"{r['bytes'] / 1e6:>7.3f} {r['hlo_instructions']:>6.0f} {r['flops_over_ant']:>10.2f} "
              f"{r['bytes_over_ant']:>10.2f}")


# -- tables and main -------------------------------------------------------------------------


def ratios(rows, num: str, den: str, name: str, same=("config", "P", "E")) -> list[dict]:
    """Per row of population ``num``, its steps/s over the matching ``den`` row's."""
    out = []
    for a in (r for r in rows if r["population"] == num):
        b = next((r for r in rows if r["population"] == den and all(r[k] == a[k] for k in same)), None)
        if b is not None:
            out.append({k: a[k] for k in ("config", "P", "E", "programs") if k in a} |
                       {name: a["physics_steps_per_s"] / b["physics_steps_per_s"]})
    return out


def print_env(rows, out) -> None:
    print(f"\n{'config':<22} {'pop':<5} {'P':>5} {'E':>4} {'reset_c':>8} {'step_c':>7} {'scan_c':>7} {'wall':>7} "
          f"{'phys/s':>10} {'ctrl/s':>9} {'nonfin':>6}")
    for r in rows:
        step_c = "-" if r["compile_step_s"] is None else f"{r['compile_step_s']:.1f}"
        print(f"{r['config']:<22} {r['population']:<5} {r['P']:>5} {r['E']:>4} {r['compile_reset_s']:>8.1f} "
              f"{step_c:>7} {r['compile_scan_s']:>7.1f} {r['wall_s']:>7.3f} {r['physics_steps_per_s']:>10.0f} "
              f"{r['ctrl_steps_per_s']:>9.0f} {r['nonfinite_env_steps']:>6.0f}")
    print("(_c: trace+compile s, once per config and size; wall: median s a K-step scan; nonfin: non-finite env steps)")
    for q in out:
        print(f"mixed / ant steps/s  {q['config']:<22} P={q['P']:<5} E={q['E']:<4} {q['throughput_ratio']:.3f}")


def print_plain(rows, out) -> None:
    print(f"\nbare physics; MFLOP/st, MB/st: XLA's cost of one control step per env and physics step (loops counted"
          f" once: floors)\n{'config':<22} {'population':<13} {'P':>5} {'E':>4} {'nv':>4} {'compile':>8} {'wall':>7} "
          f"{'phys/s':>11} {'MFLOP/st':>9} {'MB/st':>8} {'hlo':>6} {'nonfin':>6}")
    for r in rows:
        per = r["P"] * r["E"] * r["frame_skip"]
        print(f"{r['config']:<22} {r['population']:<13} {r['P']:>5} {r['E']:>4} {r['nv']:>4} {r['compile_s']:>8.1f} "
              f"{r['wall_s']:>7.3f} {r['physics_steps_per_s']:>11.0f} {r['flops'] / per / 1e6:>9.3f} "
              f"{r['bytes'] / per / 1e6:>8.3f} {r['hlo_instructions']:>6} {r['nonfinite_envs_at_end']:>6.0f}")
    for q in out:  # the target: >= 0.5 at a batch of >= 8192 envs
        print(f"mixed-padded / plain-Ant steps/s  {q['config']:<22} P={q['P']:<5} E={q['E']:<4} {q['ratio']:.3f}")
    for w in (r for r in rows if r["impl"] == "warp"):
        j = next((r for r in rows if r["impl"] == "jax" and r["config"] + "/warp" == w["config"]
                  and all(r[k] == w[k] for k in ("population", "P", "E"))), None)
        if j is not None:
            print(f"warp / jax steps/s  {w['config']:<22} {w['population']:<13} P={w['P']:<5} E={w['E']:<4} "
                  f"{w['physics_steps_per_s'] / j['physics_steps_per_s']:.3f}")


def print_programs(rows, out) -> None:
    print(f"\nbare physics, the mixed bodies in K programs one after another (compile, wall: summed over the groups)"
          f"\n{'config':<22} {'K':>3} {'P':>5} {'E':>4} {'compile':>8} {'wall':>7} {'phys/s':>11} {'nonfin':>6}  nv a group")
    for r in rows:
        print(f"{r['config']:<22} {r['programs']:>3} {r['P']:>5} {r['E']:>4} {r['compile_s']:>8.1f} {r['wall_s']:>7.3f} "
              f"{r['physics_steps_per_s']:>11.0f} {r['nonfinite_envs_at_end']:>6.0f}  {' '.join(map(str, r['group_nv']))}")
    for q in out:
        print(f"K programs / plain-Ant steps/s  {q['config']:<22} P={q['P']:<5} E={q['E']:<4} K={q['programs']:<3} "
              f"{q['ratio']:.3f}")


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--pop", type=int, nargs="+", default=[4], help="population sizes P (default 4)")
    ap.add_argument("--envs", type=int, nargs="+", default=[2], help="envs per body E (default 2)")
    ap.add_argument("--steps", type=int, default=20, help="control steps K a timed scan, or of --stages' warm-up")
    ap.add_argument("--repeats", type=int, default=3, help="timed calls; the median is reported (default 3)")
    ap.add_argument("--seed", type=int, default=0, help="numpy seed of the mixed population (default 0)")
    ap.add_argument("--physics", nargs="+", default=["default"], metavar="PRESET",
                    help=f"presets ({', '.join(PRESETS)}) or NAME=k=v,k=v (default: default)")
    ap.add_argument("--template", choices=["full", "fit", "kinds"], default="full", help="the padded template")
    ap.add_argument("--only", choices=["mixed", "ant"], help="time one population or bare-physics side alone")
    ap.add_argument("--no-step-compile", action="store_true", help="skip compiling vmap_step alone (the scan is timed)")
    ap.add_argument("--plain-ant", action="store_true", help="also bare physics against the Ant's own MJCF")
    ap.add_argument("--plain-only", action="store_true", help="only the bare-physics rows")
    ap.add_argument("--impl", nargs="+", choices=["jax", "warp"], default=["jax"],
                    help="MJX implementations of the bare-physics rows, each in turn (warp: needs warp-lang)")
    ap.add_argument("--stages", action="store_true", help="only the stage profile of the bare-physics sides")
    ap.add_argument("--cost", action="store_true", help="only the sizes and XLA cost of one step, no timing")
    ap.add_argument("--cohort", metavar="PRESET", help="--cost: the preset's first cohort instead of the mixed bodies")
    ap.add_argument("--programs", type=int, nargs="+", default=[], metavar="K",
                    help="--cost, --plain-ant, --plain-only: also the mixed bodies in K programs")
    ap.add_argument("--lowered", action="store_true", help="--cost: of the HLO before XLA's passes (no compile)")
    ap.add_argument("--json", metavar="OUT", help="write the rows and the run's metadata as JSON")
    args = ap.parse_args(argv)
    try:
        args.configs = unique_physics(args.physics)
    except (argparse.ArgumentTypeError, ValueError, TypeError) as e:
        ap.error(str(e))
    if args.impl != ["jax"] and not args.plain_only:
        ap.error("--impl times the bare-physics rows (add --plain-only); env rows under Warp: --physics 'w=impl=warp'")
    if args.stages and (args.impl != ["jax"] or any(p.impl != "jax" or p.integrator != "Euler" for _, p in args.configs)):
        ap.error("--stages: MJX's JAX stages of an Euler step (no warp, no RK4)")
    if (args.cohort or args.lowered) and not args.cost:
        ap.error("--cohort and --lowered go with --cost")
    if args.programs and (args.stages or not (args.cost or args.plain_ant or args.plain_only)):
        ap.error("--programs goes with --cost, --plain-ant or --plain-only")
    if args.cohort:
        try:
            args.cohort = first_cohort(args.cohort)
        except ValueError as e:  # the package's ConfigError, naming the presets
            ap.error(f"--cohort: {str(e).removeprefix('--preset: ')}")
    if min(args.programs, default=1) < 1 or min(args.pop + args.envs) < 1:
        ap.error("--pop, --envs and --programs: counts must be >= 1")
    return args


def main(argv=None) -> int:
    args = parse(argv)
    if ("warp" in args.impl or any(p.impl == "warp" for _, p in args.configs)) and not mjx_warp.available():
        print("error: --impl warp needs warp-lang (NVIDIA Warp), which mujoco.mjx cannot import here", file=sys.stderr)
        return 2
    print(device_line())
    out = {k: [] for k in ("rows", "ratios", "plain_rows", "plain_ratios", "program_rows", "stage_rows", "cost_rows")}
    sizes = [(p, e) for p in args.pop for e in args.envs]
    for label, physics in args.configs:
        print(f"{label}: {physics_label(physics)}", flush=True)
        if args.cost:
            cfg, genomes = args.cohort or (None, mixed_genomes(args.pop[0], args.seed) + [em.ant()])
            cap = cfg.env.capacity if cfg else EnvConfig().capacity
            out["cost_rows"] += [dict(r, config=label) for r in cost_rows(physics, genomes, cap, args)]
            continue
        for pop, envs in sizes:
            env = make_env(physics, args.template, pop, args.seed)
            print(f"  template {env.spec} (nv {env.layout.nv}), P={pop} E={envs}", flush=True)
            if args.stages:
                for kind, make, axis, _, _ in bare_sides(env, mixed_genomes(pop, args.seed), envs, "jax", None):
                    row = stage_row(make(), axis, pop, envs, args, env.cfg.frame_skip)
                    out["stage_rows"].append({"config": label, "population": kind, "P": pop, "E": envs,
                                              "template": str(env.spec), **row})
                continue
            if args.plain_ant or args.plain_only:
                for impl in args.impl:
                    out["plain_rows"] += plain_rows(env, label, mixed_genomes(pop, args.seed), envs, args, impl, args.only)
                    out["program_rows"] += program_rows(env, label, pop, envs, args, impl)
            if not args.plain_only:
                kinds = [args.only] if args.only else ["mixed", "ant"]
                pops = {k: env.bodies(mixed_genomes(pop, args.seed)) if k == "mixed" else ant_bodies(env, pop)
                        for k in kinds}
                for r in env_rows(env, pops, pop, envs, args):
                    out["rows"].append({"config": label, "physics": dataclasses.asdict(physics), **r})
                    print(f"  {r['population']}: {r['physics_steps_per_s']:.0f} phys/s", flush=True)
    out["ratios"] = ratios(out["rows"], "mixed", "ant", "throughput_ratio")
    out["plain_ratios"] = ratios(out["plain_rows"], "mixed-padded", "plain-ant", "ratio")
    out["program_ratios"] = ratios(out["program_rows"] + out["plain_rows"], "mixed-programs", "plain-ant", "ratio")
    if out["rows"]:
        print_env(out["rows"], out["ratios"])
    if out["plain_rows"]:
        print_plain(out["plain_rows"], out["plain_ratios"])
    if out["program_rows"]:
        print_programs(out["program_rows"], out["program_ratios"])
    if out["stage_rows"]:
        print_stages(out["stage_rows"])
    if out["cost_rows"]:
        print_cost(out["cost_rows"])
    if args.json:
        write_json(args.json, argv, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
