"""MJX physics steps/s of a mixed population against the Ant; --cost: XLA's cost of one step.

Per --physics preset and P x E (every --pop x --envs), in one padded --template: a jitted scan of K
control steps (--steps) of random actions, its median wall over --repeats; physics steps/s =
P*E*frame_skip*K / wall. Env rows (the default): the env's vmap_step of ``common.mixed_genomes(P,
--seed)`` and of the Ant tiled P times. --plain-ant (--plain-only: these alone): bare physics (mjx.step
alone) of the mixed bodies against the Ant's own MJCF, one model for the batch, under MJX's --impl;
--programs K ..: the mixed bodies in K programs, one after another, as ``run.programs`` splits them.
--cost (no timing, any backend): those bare sides' sizes and XLA's cost of one mjx.step of one env,
the Ant among the bodies (--lowered: before XLA's passes, in seconds); XLA counts a loop body once,
so the solver's FLOPs are floors. benchmarks/README.md tells each, with examples.
"""

from __future__ import annotations

import argparse
import operator
import sys
import time

import jax
import jax.numpy as jnp
from mujoco import mjx

import evojax_morph as em
from evojax_morph.body import mjx_warp, padded
from evojax_morph.body import template as T

from common import (PRESETS, compiled_cost, device_line, mixed_genomes, physics_label, rounded, timed,
                    unique_physics, write_json)

SIDES = {"mixed": "mixed-padded", "ant": "plain-ant"}  # --only's names of the bare-physics sides
COSTS = ("flops", "bytes", "hlo_instructions")


def scans(step, count, shape, starts: dict, args, total: bool, physics_steps: int) -> dict:
    """Per {name: (p, state)}: ``args.steps`` times ``state = step(p, state, a)`` of ``a`` uniform in
    [-1, 1] of ``shape``, one jitted scan compiled on the first (all p of one structure), timed from
    ``state`` (``common.timed``) -> {name: {compile_s, first_run_s, wall_s, walls_s, physics_steps_per_s,
    bad}}; bad: ``count(state)`` summed over every step if ``total``, else the last state's."""
    def run(p, state, key, bad):
        def body(carry, _):
            s, k, bad = carry
            k, sub = jax.random.split(k)
            s = step(p, s, jax.random.uniform(sub, shape, minval=-1.0, maxval=1.0))
            n = count(s).astype(bad.dtype)
            return (s, k, bad + n if total else n), None

        return jax.lax.scan(body, (state, key, bad), None, length=args.steps)[0]

    rest, t0 = (jax.random.key(1), jnp.zeros(())), time.perf_counter()
    compiled = jax.jit(run).lower(*next(iter(starts.values())), *rest).compile()
    compile_s = time.perf_counter() - t0
    out = {}
    for name, (p, state) in starts.items():
        wall, walls, carry, first = timed(lambda c, p=p: compiled(p, *c), (state, *rest), args.repeats)
        out[name] = {"compile_s": compile_s, "first_run_s": first, "wall_s": wall, "walls_s": walls,
                     "physics_steps_per_s": physics_steps / wall, "bad": float(carry[2])}
        print(f"  {name} P={shape[0]} E={shape[1]}: {physics_steps / wall:.0f} phys/s (compile "
              f"{compile_s:.1f} s, first run {first:.1f} s; non-finite {'env steps' if total else 'envs'} "
              f"{carry[2]:.0f})", flush=True)
    return out


def env_rows(env: em.MorphEnv, populations: dict, pop: int, envs: int, args) -> list[dict]:
    """One row per population {name: bodies}: every genome of a template gives the same model
    structure, so the reset and the scan are compiled once, on the first population."""
    fs, shape, reset = env.cfg.frame_skip, (pop, envs, env.action_size), jax.jit(env.vmap_reset)
    keys = jax.random.split(jax.random.key(0), pop * envs).reshape(pop, envs)
    starts = {kind: (bodies, reset(bodies, keys)) for kind, bodies in populations.items()}
    timings = scans(env.vmap_step, lambda s: jnp.sum(s.metrics["nonfinite"]), shape, starts, args, True,
                    pop * envs * fs * args.steps)
    return [{"population": kind, "P": pop, "E": envs, "frame_skip": fs, "steps": args.steps,
             "template": str(env.spec), "compile_scan_s": t.pop("compile_s"),
             "nonfinite_env_steps": t.pop("bad"), **t} for kind, t in timings.items()]


def over_batch(fn, model_axis, envs: int, warp: bool = False):
    """``fn(m, *xs)`` of one env over (pop, envs): envs inner (model shared), bodies outer (the
    model on ``model_axis``, None: one model for all). Warp reads world p*E+e's fields at index
    (p*E+e) mod len, so a population-batched model is repeated per env."""
    def per_body(m, *xs):
        if warp and model_axis == 0:
            return jax.vmap(fn)(mjx_warp.per_env(m, envs), *xs)
        return jax.vmap(fn, in_axes=(None,) + (0,) * len(xs))(m, *xs)

    return lambda m, *xs: jax.vmap(per_body, in_axes=(model_axis,) + (0,) * len(xs))(m, *xs)


def bare(mjs: list, pop: int, envs: int, frame_skip: int, args, impl: str, name: str) -> dict:
    """Bare physics, ``frame_skip`` mjx.step calls a control step, over a (pop, envs) batch of the
    MuJoCo models ``mjs``: one a body, or one for the whole batch (``len(mjs) < pop``); --cost: their
    ``step_cost`` instead (the models of one template share it)."""
    if args.cost:
        return step_cost(mjs[0], args.lowered, name)
    warp, axis = impl == "warp", 0 if len(mjs) == pop else None
    model = padded.put(mjs, impl) if axis == 0 else (mjx_warp.put_model if warp else mjx.put_model)(mjs[0])
    world = mjx_warp.make_data(mjs[0], pop * envs) if warp else None  # one world's Warp Data

    def one_env(m, _):
        return mjx.forward(m, world.replace(qpos=m.qpos0) if warp else mjx.make_data(m))

    def step_env(m, d, a):
        d = d.replace(ctrl=a)
        for _ in range(frame_skip):
            d = mjx.step(m, d)
        return d

    d0 = jax.jit(over_batch(one_env, axis, envs, warp))(model, jnp.zeros((pop, envs)))
    step, shape = over_batch(step_env, axis, envs, warp), (pop, envs, d0.ctrl.shape[-1])
    bad = lambda d: jnp.sum(~jnp.all(jnp.isfinite(d.qvel), axis=-1))  # noqa: E731
    t = scans(step, bad, shape, {name: (model, d0)}, args, False, pop * envs * frame_skip * args.steps)[name]
    return {"nv": int(mjs[0].nv), "nonfinite_envs_at_end": t.pop("bad"), **t}


def step_cost(mj, lowered: bool, name: str) -> dict:
    """Sizes of ``mj`` in MJX and XLA's cost of one mjx.step of one env (depends on shapes only)."""
    m = mjx.put_model(mj)
    d = mjx.make_data(m)
    low = jax.jit(mjx.step).lower(m, d)  # --lowered: hlo_instructions counts the lowered module's ops
    c = {"nv": int(mj.nv), "nu": int(mj.nu), "ncon": int(d._impl.contact.dist.shape[0]),
         "nefc": int(d._impl.efc_J.shape[0]), **compiled_cost(low if lowered else low.compile())}
    print(f"  {name}: nv {c['nv']:>3} nu {c['nu']:>2} ncon {c['ncon']:>3} nefc {c['nefc']:>3}: "
          f"{c['flops'] / 1e6:8.3f} MFLOP {c['bytes'] / 1e6:7.3f} MB", flush=True)
    return c


def plain_rows(env, label, genomes, envs, args, impl) -> list[dict]:
    """The P ``genomes`` padded in ``env``'s template (one model each), then the plain Ant (one model
    for all), or --only one of them; per K of --programs, the genomes in K programs, one after another
    (compile and walls summed over them; --cost: the mean cost over the bodies, the largest sizes)."""
    pop, physics, fs = len(genomes), env.cfg.physics, env.cfg.frame_skip
    row = {"config": label + "/warp" * (impl == "warp"), "impl": impl, "P": pop, "E": envs, "frame_skip": fs,
           "template": str(env.spec)}  # a programs row: its groups' templates
    sides = {"mixed-padded": [em.compile_model(g, physics, env.spec) for g in genomes],
             "plain-ant": [em.compile_model(em.ant(), physics)]}
    rows = [{**row, "population": k, **bare(sides[k], pop, envs, fs, args, impl, k)}
            for k in ([SIDES[args.only]] if args.only else sides)]
    for n in args.programs:  # the genomes' indices in groups as run.programs splits them, their templates
        groups = T.partition(genomes, n, env.cfg.capacity)
        specs = [T.fit([genomes[i] for i in g], env.cfg.capacity) for g in groups]
        parts = [bare([em.compile_model(genomes[i], physics, spec) for i in g], len(g), envs, fs, args, impl,
                      f"{len(groups)} programs: {spec}") for g, spec in zip(groups, specs)]
        r = {**row, "population": "mixed-programs", "programs": len(groups), "groups": groups,
             "template": "; ".join(map(str, specs)), "group_nv": [p["nv"] for p in parts],
             **{k: max(p[k] for p in parts) for k in ("nv", "nu", "ncon", "nefc") if k in parts[0]}}
        if args.cost:
            r |= {k: sum(len(g) * p[k] for g, p in zip(groups, parts)) / pop for k in COSTS}
        else:
            summed = ("compile_s", "first_run_s", "wall_s", "nonfinite_envs_at_end")
            r |= {k: sum(p[k] for p in parts) for k in summed}
            r |= {"walls_s": [p["wall_s"] for p in parts],
                  "physics_steps_per_s": pop * envs * fs * args.steps / r["wall_s"]}
        rows.append(r)
    return rows


def ratios(rows, num: str, den: str, name: str, key: str = "physics_steps_per_s") -> list[dict]:
    """Per row of population ``num``, its ``key`` over the matching ``den`` row's."""
    out, size = [], operator.itemgetter("config", "P", "E")
    for a in (r for r in rows if r["population"] == num):
        same = [r for r in rows if r["population"] == den and size(r) == size(a)]
        if same:
            out.append({k: a[k] for k in ("config", "P", "E", "programs") if k in a}
                       | {name: a[key] / same[0][key]})
            print(f"{a['population']} / {den} {key}  {a['config']:<22} P={a['P']:<5} E={a['E']:<4} "
                  + (f"K={a['programs']:<3} " if "programs" in a else "") + f"{out[-1][name]:.3f}")
    return out


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pop", type=int, nargs="+", default=[4], help="population sizes P (default 4)")
    ap.add_argument("--envs", type=int, nargs="+", default=[2], help="envs per body E (default 2)")
    ap.add_argument("--steps", type=int, default=20, help="control steps K a timed scan (default 20)")
    ap.add_argument("--repeats", type=int, default=3, help="timed calls; the median is reported (default 3)")
    ap.add_argument("--seed", type=int, default=0, help="numpy seed of the mixed population (default 0)")
    ap.add_argument("--physics", nargs="+", default=["default"], metavar="PRESET",
                    help=f"{', '.join(PRESETS)} or NAME=k=v,k=v of Physics fields (default: default)")
    ap.add_argument("--template", choices=["full", "fit"], default="full",
                    help="full: the capacity's; fit: fitted to the bodies and the Ant")
    ap.add_argument("--only", choices=list(SIDES), help="time one population or bare-physics side alone")
    ap.add_argument("--plain-ant", action="store_true", help="also bare physics against the Ant's own MJCF")
    ap.add_argument("--plain-only", action="store_true", help="only the bare-physics rows")
    ap.add_argument("--impl", nargs="+", choices=["jax", "warp"], default=["jax"],
                    help="MJX implementations of the bare-physics rows, each in turn (warp: needs warp-lang)")
    ap.add_argument("--cost", action="store_true", help="only the sizes and XLA cost of one step, no timing")
    ap.add_argument("--programs", type=int, nargs="+", default=[], metavar="K",
                    help="--cost, --plain-ant, --plain-only: also the mixed bodies in K programs")
    ap.add_argument("--lowered", action="store_true", help="--cost: of the HLO before XLA's passes")
    ap.add_argument("--json", metavar="OUT", help="write the rows and the run's metadata as JSON")
    args = ap.parse_args(argv)
    if args.impl != ["jax"] and (args.cost or not args.plain_only):
        ap.error("--impl times bare physics: add --plain-only (env rows under Warp: --physics w=impl=warp)")
    if args.lowered and not args.cost:
        ap.error("--lowered goes with --cost")
    if args.programs and not (args.cost or args.plain_ant or args.plain_only):
        ap.error("--programs goes with --cost, --plain-ant or --plain-only")
    if min(args.programs, default=1) < 1 or min(args.pop + args.envs) < 1:
        ap.error("--pop, --envs and --programs: counts must be >= 1")
    try:
        args.configs = unique_physics(args.physics)
        for impl in {*args.impl, *(p.impl for _, p in args.configs)}:  # warp: warp-lang must be here
            mjx_warp.resolve(impl, "RK4")
    except ValueError as e:  # the package's ConfigError too
        ap.error(str(e))
    return args


def run_size(label, physics, pop, envs, args, out) -> None:
    """One preset at one P x E: the bare-physics rows, then the env rows, as the flags ask; --cost: the
    bare sides' cost, of the P bodies and the Ant (--pop 10: paper's generation 0; 256: large's)."""
    genomes = mixed_genomes(pop, args.seed) + ([em.ant()] if args.cost else [])  # --cost: with the Ant
    cfg = em.EnvConfig(physics=physics)
    env = em.MorphEnv(cfg, T.grow(None, genomes + [em.ant()], cfg.capacity, args.template))
    print(f"  template {env.spec} (nv {env.layout.nv}), P={len(genomes)} E={envs}", flush=True)
    for impl in args.impl if args.plain_ant or args.plain_only or args.cost else []:
        rows = plain_rows(env, label, genomes, envs, args, impl)
        out["plain_rows"] += [r for r in rows if "programs" not in r]
        out["program_rows"] += [r for r in rows if "programs" in r]
    if not (args.plain_only or args.cost):
        ant = jax.tree.map(lambda x: jnp.repeat(x, pop, axis=0), env.bodies([em.ant()]))  # tiled P times
        kinds = [args.only] if args.only else SIDES
        pops = {k: env.bodies(genomes) if k == "mixed" else ant for k in kinds}
        out["rows"] += [{"config": label, "physics": vars(physics), **r}
                        for r in env_rows(env, pops, pop, envs, args)]


def physics_figures(d: dict) -> dict:
    """The largest batch: bare physics of the padded mixed population against the plain Ant (one side
    alone under --only, a call's baseline), then the env step, mixed population against the Ant."""
    out = {}
    if plain := {x["population"]: x for x in d["plain_rows"][-2:]}:
        x = next(iter(plain.values()))
        out.update(P=x["P"], E=x["E"], batch=x["P"] * x["E"])
        for side, key in (("mixed-padded", "padded_phys_s"), ("plain-ant", "plain_phys_s")):
            out[key] = rounded(plain[side].get("physics_steps_per_s"), 0) if side in plain else None
        last = d["plain_ratios"][-1] if d["plain_ratios"] else {}
        out["padded_over_plain"] = rounded(last.get("ratio"), 3)
    if env := {x["population"]: x for x in d["rows"][-2:]}:
        m = env.get("mixed") or next(iter(env.values()))
        out.update(P=m["P"], E=m["E"], batch=m["P"] * m["E"],
                   env_mixed_phys_s=rounded(m.get("physics_steps_per_s"), 0),
                   env_ant_phys_s=rounded(env.get("ant", {}).get("physics_steps_per_s"), 0),
                   mixed_over_ant=rounded(d["ratios"][-1]["throughput_ratio"], 3) if d["ratios"] else None,
                   scan_compile_s=rounded(m.get("compile_scan_s")))
    return out


def main(argv=None) -> int:
    args = parse(argv)
    print(device_line())
    out = {k: [] for k in ("rows", "plain_rows", "program_rows", "plain_ratios", "program_ratios")}
    for label, physics in args.configs:
        print(f"{label}: {physics_label(physics)}", flush=True)
        for pop, envs in [(p, e) for p in args.pop for e in (args.envs[:1] if args.cost else args.envs)]:
            run_size(label, physics, pop, envs, args, out)
    out["ratios"] = ratios(out["rows"], "mixed", "ant", "throughput_ratio")
    plain = out["plain_rows"]
    for key in ("flops", "bytes") if args.cost else ["physics_steps_per_s"]:  # over the plain Ant's
        name = f"{key}_over_ant" if args.cost else "ratio"
        out["plain_ratios"] += ratios(plain, "mixed-padded", "plain-ant", name, key)
        out["program_ratios"] += ratios(out["program_rows"] + plain, "mixed-programs", "plain-ant", name, key)
    out["figures"] = physics_figures(out)  # python -m benchmarks's row
    if args.json:
        write_json(args.json, argv, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
