"""MJX physics throughput of a mixed population vs. the homogeneous Ant.

For every P bodies x E envs (``--pop``, ``--envs``: lists, every combination is run) and
every physics preset (``--physics``), two populations are timed at the same total batch:

* mixed: ``operators.init_population`` with a fixed numpy seed (``--seed``), in the padded
  template (more than 10 genomes are drawn by calling it again on the same generator);
* ant:   ``genome.ant()`` repeated P times, in the same padded template.

The template is the full capacity's (6 x 4, every part) unless ``--template fit``: the one
fitted to the mixed population and the Ant (``evojax_morph.body.template.fit``, what a run of
that population trains in, its slot pattern included); ``--template kinds``: that template
as it was before slot patterns (both joint kinds in every slot, the unused one held).

Per row: compile time of the jitted ``vmap_reset`` and ``vmap_step`` (trace + XLA compile,
reported separately), then the steady state: a jitted ``lax.scan`` of K env steps
(``--steps``) with random actions, timed with ``block_until_ready``, median of
``--repeats`` runs. physics steps/s = P*E*frame_skip*K / wall; control steps/s = P*E*K /
wall. The env step includes the auto-reset (``MorphEnv.step`` computes a fresh reset for
every env, on a step where an episode ended anywhere in the population, and selects it where
one did), as in training. The last
table gives mixed/ant throughput ratios from the same run.

Usage (CPU defaults are tiny):
    python benchmarks/physics.py                              # P=4, E=2, default physics
    python benchmarks/physics.py --pop 256 --envs 4 16 32     # on the GPU
    python benchmarks/physics.py --physics default rk4 newton8 'my=solver=CG,iterations=2'
    python benchmarks/physics.py --self-collision --no-contact-forces
    python benchmarks/physics.py --sweep --pop 64 --envs 16   # every preset and variant, one size
    python benchmarks/physics.py --json rows.json
    python benchmarks/physics.py --cone pyramidal           # every preset with pyramidal friction cones
    python benchmarks/physics.py --plain-only --template fit  # the fitted template vs the plain Ant
    python benchmarks/physics.py --plain-only --impl jax warp # the same under MJX's Warp impl too
    python benchmarks/physics.py --physics default 'warp=impl=warp'  # env rows under Warp too

A custom preset is ``NAME=k=v,k=v`` with ``evojax_morph.Physics`` fields as keys (e.g.
``integrator``, ``solver``, ``cone``, ``iterations``, ``ls_iterations``, ``timestep``, ``eulerdamp``),
applied on top of ``EnvConfig``'s default physics.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time

import jax
import jax.numpy as jnp

import evojax_morph as em
from evojax_morph.body import mjx_warp, padded
from evojax_morph.body import template as T
from evojax_morph import EnvConfig, MorphEnv

from common import (PRESETS, compiled_cost, device_line, make_physics, mixed_genomes, parse_preset, physics_label,
                    versions)

# -- populations (the presets, the mixed genomes: common.py) ------------------------------


def make_env(physics: em.Physics, contact_forces: bool, template: str, pop: int, seed: int) -> MorphEnv:
    """The env of a configuration: the full capacity template, or (``template`` "fit") the one
    fitted to the mixed population of ``pop`` (``seed``) and the Ant."""
    cfg = EnvConfig(physics=physics, contact_forces=contact_forces)
    if template == "full":
        return MorphEnv(cfg)
    spec = T.fit(mixed_genomes(pop, seed) + [em.ant()], cfg.capacity)
    return MorphEnv(cfg, spec if template == "fit" else dataclasses.replace(spec, pattern=None))


def ant_bodies(env: MorphEnv, pop: int):
    """The Ant compiled once and tiled along the population axis."""
    one = env.bodies([em.ant()])
    return jax.tree.map(lambda x: jnp.repeat(x, pop, axis=0), one)


# -- timing -------------------------------------------------------------------------------


def _compile(fn, *args):
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    return compiled, time.perf_counter() - t0


class Programs:
    """The compiled reset / step / K-step scan of one env at one (P, E).

    Every genome of a template gives the same static model structure, so the mixed
    population and the Ant run the very same executables (compiled once, here)."""

    def __init__(self, env: MorphEnv, bodies, pop: int, envs: int, steps: int, step_compile: bool = True):
        self.env, self.pop, self.envs, self.steps = env, pop, envs, steps
        keys = self.keys()
        self.reset, self.compile_reset_s = _compile(env.vmap_reset, bodies, keys)
        state = jax.eval_shape(env.vmap_reset, bodies, keys)
        act0 = jax.ShapeDtypeStruct((pop, envs, env.action_size), jnp.float32)
        self.compile_step_s = None
        if step_compile:
            _, self.compile_step_s = _compile(env.vmap_step, bodies, state, act0)

        def rollout(bodies, state, key):
            def body(carry, _):
                s, k, bad = carry
                k, sub = jax.random.split(k)
                a = jax.random.uniform(sub, (pop, envs, env.action_size), minval=-1.0, maxval=1.0)
                s = env.vmap_step(bodies, s, a)
                return (s, k, bad + jnp.sum(s.metrics["nonfinite"])), None

            (state, key, bad), _ = jax.lax.scan(body, (state, key, jnp.zeros(())), None, length=steps)
            return state, key, bad

        self.scan, self.compile_scan_s = _compile(rollout, bodies, state, jax.random.key(1))

    def keys(self, seed: int = 0):
        return jax.random.split(jax.random.key(seed), self.pop * self.envs).reshape(self.pop, self.envs)

    def time(self, bodies, repeats: int) -> dict:
        state = self.reset(bodies, self.keys())
        key = jax.random.key(1)
        state, key, bad = self.scan(bodies, state, key)  # warm-up run (not timed)
        jax.block_until_ready(state)
        walls, nonfinite = [], float(bad)
        for _ in range(repeats):
            t0 = time.perf_counter()
            state, key, bad = self.scan(bodies, state, key)
            jax.block_until_ready((state, bad))
            walls.append(time.perf_counter() - t0)
            nonfinite += float(bad)
        wall = statistics.median(walls)
        ctrl = self.pop * self.envs * self.steps / wall
        return {
            "compile_reset_s": self.compile_reset_s,
            "compile_step_s": self.compile_step_s,
            "compile_scan_s": self.compile_scan_s,
            "wall_s": wall,
            "walls_s": walls,
            "ctrl_steps_per_s": ctrl,
            "physics_steps_per_s": ctrl * self.env.cfg.frame_skip,
            "nonfinite_env_steps": nonfinite,
        }


# -- bare physics: the padded batch vs the Ant's own model -------------------------------
#
# The mixed/ant ratio above compares two populations inside the same padded template, so it
# says nothing about the template's own cost. The baseline a user would pick instead is the
# Ant's own MJCF (nv 14, 8 motors), unpadded, one mjx.Model for the whole batch: the model Brax
# and MuJoCo Playground step. Both sides here are bare MJX physics (frame_skip mjx.step calls
# per control step, random controls, no observation, reward or reset), at the same batch and
# physics options, so the ratio is the cost of one compiled program for many bodies.


def over_batch(fn, model_axis, envs: int, warp: bool):
    """``fn(m, *xs)`` of one env vmapped over (pop, envs): envs inner (model shared), bodies outer
    (the model on ``model_axis``). Under Warp a population-batched model is repeated per env
    (``mjx_warp.per_env``: Warp reads world p*E+e's fields at index (p*E+e) mod len)."""
    def per_body(m, *xs):
        if warp and model_axis == 0:
            return jax.vmap(fn)(mjx_warp.per_env(m, envs), *xs)
        return jax.vmap(fn, in_axes=(None,) + (0,) * len(xs))(m, *xs)

    return lambda m, *xs: jax.vmap(per_body, in_axes=(model_axis,) + (0,) * len(xs))(m, *xs)


def bare_rollout(model, model_axis, pop: int, envs: int, steps: int, frame_skip: int, warp_data=None):
    """Compiled K control steps of bare physics over a (pop, envs) batch of ``model``.

    ``model_axis``: 0 when ``model`` is batched over the population (the padded bodies), None
    when one model serves every env (the plain Ant). ``warp_data``: one world's Data of MJX's
    Warp implementation (``mjx_warp.make_data``) when ``model`` is a Warp-impl model."""
    from mujoco import mjx

    warp = warp_data is not None

    def one_env(m, key):
        d = warp_data.replace(qpos=m.qpos0) if warp else mjx.make_data(m)
        return mjx.forward(m, d), key

    def init(m, key):
        keys = jax.random.split(key, pop * envs).reshape(pop, envs)
        return over_batch(one_env, model_axis, envs, warp)(m, keys)[0]

    def step_env(m, d, a):
        d = d.replace(ctrl=a)
        for _ in range(frame_skip):
            d = mjx.step(m, d)
        return d

    step = over_batch(step_env, model_axis, envs, warp)

    def rollout(m, d, key):

        def body(carry, _):
            d, k = carry
            k, sub = jax.random.split(k)
            a = jax.random.uniform(sub, (pop, envs, d.ctrl.shape[-1]), minval=-1.0, maxval=1.0)
            return (step(m, d, a), k), None

        (d, key), _ = jax.lax.scan(body, (d, key), None, length=steps)
        bad = jnp.sum(~jnp.all(jnp.isfinite(d.qvel), axis=-1))
        return d, key, bad

    d0 = jax.jit(init)(model, jax.random.key(0))
    compiled, compile_s = _compile(rollout, model, d0, jax.random.key(1))
    # cost of ONE control step (frame_skip physics steps, unrolled), compiled apart: XLA's cost
    # analysis counts a loop body once, so the scan's own figures would not scale with K
    # (under Warp the physics is one custom call, whose cost XLA does not count)
    a0 = jnp.zeros((pop, envs, d0.ctrl.shape[-1]), jnp.float32)
    cost = compiled_cost(jax.jit(step).lower(model, d0, a0).compile())
    return compiled, d0, compile_s, cost


def time_bare(model, model_axis, pop, envs, steps, frame_skip, repeats, warp_data=None) -> dict:
    compiled, d, compile_s, cost = bare_rollout(model, model_axis, pop, envs, steps, frame_skip, warp_data)
    key = jax.random.key(1)
    t0 = time.perf_counter()
    d, key, bad = compiled(model, d, key)  # warm-up (under Warp: also builds its kernels, unless cached)
    jax.block_until_ready(d)
    first_s = time.perf_counter() - t0
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        d, key, bad = compiled(model, d, key)
        jax.block_until_ready((d, bad))
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    return {"compile_s": compile_s, "first_run_s": first_s, "wall_s": wall, "walls_s": walls,
            "physics_steps_per_s": pop * envs * frame_skip * steps / wall,
            "nonfinite_envs_at_end": float(bad), **cost}


def plain_vs_padded(env: MorphEnv, label: str, pop: int, envs: int, steps: int, repeats: int, seed: int,
                    impl: str = "jax", only: str | None = None) -> list[dict]:
    """Bare physics steps/s of the mixed padded population and of the plain Ant (its own
    MJCF, unpadded, one model), same total batch P*E and physics options, under MJX's ``impl``;
    ``only`` "mixed" or "ant": that side alone."""
    from mujoco import mjx

    mixed_mj = [padded.compile_padded(g, env.layout) for g in mixed_genomes(pop, seed)]
    plain_mj = em.compile_model(em.ant(), env.cfg.physics)
    put = lambda: mjx_warp.put_model(plain_mj) if impl == "warp" else mjx.put_model(plain_mj)  # noqa: E731
    sides = (("mixed-padded", lambda: padded.put(mixed_mj, impl), 0, mixed_mj[0]), ("plain-ant", put, None, plain_mj))
    rows = []
    for kind, model, axis, mj in sides:
        if only is not None and not kind.startswith({"mixed": "mixed", "ant": "plain"}[only]):
            continue
        model = model()
        warp_data = mjx_warp.make_data(mj, pop * envs) if impl == "warp" else None
        r = time_bare(model, axis, pop, envs, steps, env.cfg.frame_skip, repeats, warp_data)
        rows.append({"config": label + ("/warp" if impl == "warp" else ""), "impl": impl, "population": kind,
                     "P": pop, "E": envs, "nv": int(mj.nv), "template": str(env.spec), **r})
    return rows


def print_plain(rows: list[dict]) -> list[dict]:
    print()
    print("bare physics: mixed population in the padded template vs the plain Ant (own MJCF, one model);")
    print("MFLOP/st, MB/st: XLA cost analysis of one control step, per env and physics step (the solver's")
    print("while loops counted once, so a floor); hlo = instructions of that optimised one-step program")
    h = (f"{'config':<22} {'population':<13} {'P':>5} {'E':>4} {'nv':>4} {'compile':>8} {'wall':>7} "
         f"{'phys/s':>11} {'MFLOP/st':>9} {'MB/st':>8} {'hlo':>6} {'nonfin':>6}")
    print(h)
    print("-" * len(h))
    for r in rows:
        per = r["P"] * r["E"] * r["frame_skip"]
        print(f"{r['config']:<22} {r['population']:<13} {r['P']:>5} {r['E']:>4} {r['nv']:>4} {r['compile_s']:>8.1f} "
              f"{r['wall_s']:>7.3f} {r['physics_steps_per_s']:>11.0f} {r['flops'] / per / 1e6:>9.3f} "
              f"{r['bytes'] / per / 1e6:>8.3f} {r['hlo_instructions']:>6} {r['nonfinite_envs_at_end']:>6.0f}")
    ratios = []
    for m in (r for r in rows if r["population"] == "mixed-padded"):
        a = next((r for r in rows if r["population"] == "plain-ant" and r["config"] == m["config"]
                  and r["P"] == m["P"] and r["E"] == m["E"]), None)
        if a is None:  # --only mixed
            continue
        ratios.append({"config": m["config"], "P": m["P"], "E": m["E"],
                       "ratio": m["physics_steps_per_s"] / a["physics_steps_per_s"]})
    print()
    print("mixed-padded / plain-Ant bare physics steps/s (target >= 0.5 at a batch of >= 8192 envs)")
    for q in ratios:
        print(f"{q['config']:<22} P={q['P']:<5} E={q['E']:<4} batch={q['P'] * q['E']:<7} ratio={q['ratio']:.3f}")
    warp = [r for r in rows if r.get("impl") == "warp"]
    if warp:
        print()
        print("warp / jax bare physics steps/s (same population, size and physics)")
    for w in warp:
        j = next((r for r in rows if r.get("impl") == "jax" and r["config"] + "/warp" == w["config"]
                  and r["population"] == w["population"] and r["P"] == w["P"] and r["E"] == w["E"]), None)
        if j is not None:
            print(f"{w['config']:<22} {w['population']:<13} P={w['P']:<5} E={w['E']:<4} "
                  f"ratio={w['physics_steps_per_s'] / j['physics_steps_per_s']:.3f}")
    return ratios


# -- main ---------------------------------------------------------------------------------


def _configs(args) -> list[tuple[str, em.Physics, bool]]:
    """(label, physics, contact_forces) for every configuration to run; a configuration
    identical to an earlier one (e.g. newton1 while it equals EnvConfig's default) is dropped."""
    out, seen = [], {}
    for label, physics, cfrc in _all_configs(args):
        if (physics, cfrc) in seen:
            print(f"note: {label} is the same physics as {seen[(physics, cfrc)]}; not run twice")
            continue
        seen[(physics, cfrc)] = label
        out.append((label, physics, cfrc))
    return out


def _all_configs(args) -> list[tuple[str, em.Physics, bool]]:
    cone = args.cone
    if args.sweep:
        out = [(name, make_physics(k, cone=cone), True) for name, k in PRESETS.items()]
        out.append(("default+selfcoll", make_physics({}, True, cone), True))
        out.append(("default-noforce", make_physics({}, cone=cone), False))
        other = "pyramidal" if make_physics({}, cone=cone).cone == "elliptic" else "elliptic"
        out.append((f"default+{other}", make_physics({}, cone=other), True))
        return out
    out = []
    for spec in args.physics:
        name, knobs = parse_preset(spec)
        label = (name + ("+selfcoll" if args.self_collision else "") + (f"+{cone}" if cone else "")
                 + ("-noforce" if args.no_contact_forces else ""))
        out.append((label, make_physics(knobs, args.self_collision, cone), not args.no_contact_forces))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pop", type=int, nargs="+", default=[4], help="population sizes P (default 4)")
    ap.add_argument("--envs", type=int, nargs="+", default=[2], help="envs per body E (default 2)")
    ap.add_argument("--steps", type=int, default=20, help="env (control) steps K per timed scan (default 20)")
    ap.add_argument("--repeats", type=int, default=3, help="timed scans; the median is reported (default 3)")
    ap.add_argument("--seed", type=int, default=0, help="numpy seed of the mixed population (default 0)")
    ap.add_argument("--physics", nargs="+", default=["default"], metavar="PRESET",
                    help=f"presets ({', '.join(PRESETS)}) or NAME=k=v,k=v (default: default)")
    ap.add_argument("--self-collision", action="store_true", help="Physics(self_collision=True)")
    ap.add_argument("--no-contact-forces", action="store_true", help="EnvConfig(contact_forces=False)")
    ap.add_argument("--sweep", action="store_true",
                    help="every preset plus self-collision / no-contact-force variants, at the first --pop/--envs")
    ap.add_argument("--only", choices=["mixed", "ant"],
                    help="time only one population (no ratios); with --plain-only: the padded mixed batch or the "
                         "plain Ant alone (the fitted template's JAX compile takes > 330 s on an H100)")
    ap.add_argument("--no-step-compile", action="store_true",
                    help="skip compiling vmap_step on its own (saves one compile per config; the scan is still timed)")
    ap.add_argument("--cone", choices=["pyramidal", "elliptic"],
                    help="override the friction cone of every preset (default: EnvConfig's)")
    ap.add_argument("--plain-ant", action="store_true",
                    help="also time bare physics of the mixed padded population vs the Ant's own unpadded MJCF")
    ap.add_argument("--plain-only", action="store_true", help="only the --plain-ant comparison")
    ap.add_argument("--template", choices=["full", "fit", "kinds"], default="full",
                    help="the padded template: the full capacity's (default), or fitted to the mixed population + Ant "
                         "(kinds: fitted as before slot patterns, both joint kinds in every slot)")
    ap.add_argument("--impl", nargs="+", choices=["jax", "warp"], default=["jax"],
                    help="MJX implementations of the bare-physics rows (--plain-only), each timed in turn "
                         "(default jax; warp: MJX's Warp implementation, needs warp-lang)")
    ap.add_argument("--dry-run", action="store_true", help="list the configurations and sizes, run nothing")
    ap.add_argument("--json", metavar="OUT", help="write the rows (and run metadata) as JSON")
    try:
        args = ap.parse_args(argv)
        configs = _configs(args)
    except (argparse.ArgumentTypeError, ValueError, TypeError) as e:
        ap.error(str(e))
    if args.impl != ["jax"] and not args.plain_only:
        ap.error("--impl times the bare-physics rows (add --plain-only); env rows under Warp: --physics 'warp=impl=warp'")
    if ("warp" in args.impl or any(p.impl == "warp" for _, p, _ in configs)) and not mjx_warp.available():
        print("error: --impl warp needs warp-lang (NVIDIA Warp), which mujoco.mjx cannot import here", file=sys.stderr)
        return 2
    sizes = [(p, e) for p in args.pop for e in args.envs]
    if args.sweep:
        sizes = sizes[:1]

    if args.dry_run:
        for label, physics, cfrc in configs:
            print(f"{label:<22} {physics_label(physics):<24} contact_forces={cfrc} {physics}")
        print("sizes (P, E):", sizes)
        return 0

    print(device_line())
    print(versions())
    print(f"steps per timed scan K={args.steps}, repeats={args.repeats} (median), mixed seed={args.seed}")
    print()
    hdr = (f"{'config':<22} {'physics':<24} {'pop':<5} {'P':>5} {'E':>4} {'batch':>6} "
           f"{'reset_c':>8} {'step_c':>7} {'scan_c':>7} {'wall':>7} {'phys/s':>10} {'ctrl/s':>9} {'nonfin':>6}")
    if not args.plain_only:
        print(hdr)
        print("-" * len(hdr))
    rows, plain_rows = [], []
    kinds = [args.only] if args.only else ["mixed", "ant"]
    for label, physics, cfrc in configs:
        if args.plain_ant or args.plain_only:
            for pop, envs in sizes:
                env = make_env(physics, cfrc, args.template, pop, args.seed)
                print(f"  template {env.spec} (nv {env.layout.nv})", flush=True)
                for impl in args.impl:
                    for r in plain_vs_padded(env, label, pop, envs, args.steps, args.repeats, args.seed, impl,
                                             args.only):
                        r["frame_skip"] = env.cfg.frame_skip
                        plain_rows.append(r)
                        print(f"  bare {r['config']} {r['population']} P={pop} E={envs}: "
                              f"{r['physics_steps_per_s']:.0f} phys/s (compile {r['compile_s']:.1f} s, "
                              f"first run {r['first_run_s']:.1f} s)", flush=True)
        if args.plain_only:
            continue
        for pop, envs in sizes:
            env = make_env(physics, cfrc, args.template, pop, args.seed)
            populations = {k: (env.bodies(mixed_genomes(pop, args.seed)) if k == "mixed" else ant_bodies(env, pop))
                           for k in kinds}
            progs = Programs(env, populations[kinds[0]], pop, envs, args.steps, not args.no_step_compile)
            for kind, bodies in populations.items():
                r = progs.time(bodies, args.repeats)
                row = {"config": label, "physics": dataclasses.asdict(physics), "contact_forces": cfrc,
                       "template": str(env.spec), "population": kind, "P": pop, "E": envs, "frame_skip": env.cfg.frame_skip,
                       "steps": args.steps, **r}
                rows.append(row)
                step_c = "-" if r["compile_step_s"] is None else f"{r['compile_step_s']:.1f}"
                print(f"{label:<22} {physics_label(physics):<24} {kind:<5} {pop:>5} {envs:>4} {pop * envs:>6} "
                      f"{r['compile_reset_s']:>8.1f} {step_c:>7} {r['compile_scan_s']:>7.1f} "
                      f"{r['wall_s']:>7.3f} {r['physics_steps_per_s']:>10.0f} {r['ctrl_steps_per_s']:>9.0f} "
                      f"{r['nonfinite_env_steps']:>6.0f}", flush=True)
            del populations, progs

    plain_ratios = print_plain(plain_rows) if plain_rows else []
    ratios = []
    if not args.only and not args.plain_only:
        print()
        print("mixed / ant physics steps/s (same run, same compiled programs; < 1: the mixed population is slower)")
        rh = f"{'config':<22} {'P':>5} {'E':>4} {'mixed phys/s':>13} {'ant phys/s':>11} {'ratio':>7}"
        print(rh)
        print("-" * len(rh))
        for m in rows:
            if m["population"] != "mixed":
                continue
            a = next(r for r in rows if r["population"] == "ant" and r["config"] == m["config"]
                     and r["P"] == m["P"] and r["E"] == m["E"])
            ratio = m["physics_steps_per_s"] / a["physics_steps_per_s"]
            ratios.append({"config": m["config"], "P": m["P"], "E": m["E"], "throughput_ratio": ratio})
            print(f"{m['config']:<22} {m['P']:>5} {m['E']:>4} {m['physics_steps_per_s']:>13.0f} "
                  f"{a['physics_steps_per_s']:>11.0f} {ratio:>7.3f}")
    if args.plain_only:
        return _write_json(args, argv, rows, ratios, plain_rows, plain_ratios)
    print()
    print("columns: reset_c/step_c/scan_c = trace+compile seconds of vmap_reset / vmap_step / the K-step scan")
    print("(compiled once per config and size; the Ant reuses the mixed population's executables);")
    print("wall = median seconds per K-step scan; phys/s = P*E*frame_skip*K/wall; nonfin = non-finite env steps seen")

    return _write_json(args, argv, rows, ratios, plain_rows, plain_ratios)


def _write_json(args, argv, rows, ratios, plain_rows, plain_ratios) -> int:
    if args.json:
        meta = {"device": jax.devices()[0].device_kind, "platform": jax.devices()[0].platform,
                "versions": versions(), "argv": sys.argv[1:] if argv is None else list(argv)}
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "rows": rows, "ratios": ratios, "plain_rows": plain_rows,
                       "plain_ratios": plain_ratios}, f, indent=1)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
