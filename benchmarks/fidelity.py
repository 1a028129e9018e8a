"""Fidelity of the padded MJX batch against each genome alone in CPU MuJoCo.

For a fixed set of genomes (tests/test_env.py's mixed population: the Ant, a capsule body
with ball joints, a sphere with unrestricted hinges, a ball-only body; the five- and
six-legged examples with mixed joints, ``genome.examples_many_legs()``; as a diagnostic,
the Ant with every joint range removed; with ``--random N``, N random genomes of 5-6 legs)
and every physics preset (``common.PRESETS``, physics.py's ``--physics``), three trajectories are run from the
noise-free initial pose with the same random slot actions (numpy ``default_rng(seed)``,
uniform in [-1, 1], one row per control step, the same sequence for every genome, masked by
``bodies.action_mask``; ``--sequences K`` runs seeds ``--seed`` .. ``--seed`` + K - 1, all in
one MJX batch):

* mjx-pad: the genome inside the padded batch (``env.bodies``), started from
  ``mjx.forward(model, make_data(model).replace(qpos=env.init_qpos(model)))`` and stepped
  with ``env._step_one`` vmapped over bodies (one jitted scan of all control steps);
* C:       ``CpuEnv(genome, cfg)`` (the per-genome MJCF in CPU MuJoCo), ``reset()``;
* C-pad:   the padded MJCF (``mjcf.compile_model(g, physics, capacity)``) in CPU MuJoCo,
  actuators mapped by name ``legI_segJ`` -> ``legI_segJ_hinge`` / ``legI_segJ_ball``;
* mjx-own (``--mjx-own``): the genome's own MJCF in MJX, unpadded (one compile per genome).

Printed per preset and genome: torso-position divergence (mm) at 0.5 s, 1 s and 2 s (with
several sequences: median and max over them) and the first time it exceeds 1 mm, for
mjx-pad vs C (end to end), C-pad vs C (padding alone), mjx-pad vs C-pad (MJX vs MuJoCo C on
the same model) and, with ``--mjx-own``, mjx-own vs C (MJX vs C without padding) and mjx-pad
vs mjx-own (padding on the MJX side); whether any run went non-finite (or MuJoCo C hit a
bad-acceleration reset); and the time MuJoCo C first has an active joint-limit row (``lim``).
``--lift H`` starts every torso H metres higher, so no body touches the floor for a while
(it falls 1.23 m in 0.5 s): the same comparisons without contacts.

Usage:
    python benchmarks/fidelity.py                          # every preset, float32 MJX
    python benchmarks/fidelity.py --physics default newton8
    python benchmarks/fidelity.py --x64                    # MJX in float64
    python benchmarks/fidelity.py --seconds 4 --json fid.json
    python benchmarks/fidelity.py --cone pyramidal         # every preset with pyramidal friction cones
    python benchmarks/fidelity.py --physics default --genomes five-legs six-legs --random 10 --random-seed 1 \
        --sequences 8 --seconds 1 --mjx-own              # the 5-6 legged bodies of RESULTS.md
    python benchmarks/fidelity.py --physics rk4 --impl warp --genomes limit-5x4 limit-5x4-ball limit-1x4 \
        --population paper --sequences 3 --seconds 0.5   # issue 41's list under MJX's Warp impl

``--impl warp`` runs mjx-pad through the env's own reset and step (``run_mjx_env``).
``--population PRESET`` adds the bodies ``train --preset PRESET`` trains in generation 0.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time

import jax

if "--x64" in sys.argv:  # must happen before any array is made
    jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import mjx  # noqa: E402

from evojax_morph.sim import cpu  # noqa: E402
from evojax_morph.body import genome as G  # noqa: E402
from evojax_morph.sim.cpu import CpuEnv  # noqa: E402
from evojax_morph import EnvConfig, MorphEnv  # noqa: E402

from common import (GENOMES, LIMIT_GENOMES, POPULATION, PRESETS, device_line, first_cohort, make_physics,  # noqa: E402
                    parse_preset, physics_label, run_cpu, run_cpu_padded, versions)

S = G.Segment
CHECK_TIMES = (0.5, 1.0, 2.0)
GAP_MM = 1.0


def random_many_legs(n: int, seed: int) -> list[G.Genome]:
    """n random genomes of 5 or 6 legs drawn the way the initial population is
    (``operators.random_genome``), from ``default_rng(seed)``."""
    from evojax_morph.evolve import operators
    from evojax_morph.evolve import config as evolve_config

    rng, cfg = np.random.default_rng(seed), evolve_config.EvolveConfig(init_legs=(5, 6))
    return [operators.random_genome(rng, cfg) for _ in range(n)]


# -- the three simulators ----------------------------------------------------------------


def run_mjx(env: MorphEnv, bodies, actions: np.ndarray, lift: float = 0.0):
    """actions (T, P, slots) -> torso positions (T+1, P, 3) and finite flags (T, P); the
    torso starts ``lift`` metres above the init pose."""
    if env.warp:
        return run_mjx_env(env, bodies, actions)

    def init(body):
        m = body.model
        return mjx.forward(m, mjx.make_data(m).replace(qpos=env.init_qpos(m).at[2].add(lift)))

    def rollout(bodies, actions):
        data = jax.vmap(init)(bodies)

        def body(d, a):
            d, _, _, _, nonfinite, _ = jax.vmap(env._step_one)(bodies, d, a)
            return d, (d.qpos[:, :3], nonfinite)

        _, (pos, nonfinite) = jax.lax.scan(body, data, actions)
        return jnp.concatenate([data.qpos[None, :, :3], pos]), nonfinite

    dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
    t0 = time.perf_counter()
    pos, nonfinite = jax.jit(rollout)(bodies, jnp.asarray(actions, dtype))
    pos = np.asarray(pos)
    return pos, np.asarray(nonfinite) == 0, time.perf_counter() - t0


def run_mjx_env(env: MorphEnv, bodies, actions: np.ndarray):
    """run_mjx through the env's own reset and step (one env a body, no auto-reset): the way a
    run steps under either impl, and the only one under Warp, whose Data and per-world models
    the env builds (``body/mjx_warp.py``). The start is the noise-free init pose when
    ``cfg.reset_noise`` is 0, as run_mjx's."""

    def rollout(bodies, actions):
        keys = jax.vmap(lambda k: k[None])(jax.random.split(jax.random.key(0), actions.shape[1]))
        state = env.vmap_reset(bodies, keys)
        step = jax.vmap(lambda b, s, a: env.step(b, s, a, auto_reset=False), axis_name=POPULATION)

        def body(s, a):
            s = step(bodies, s, a[:, None])
            return s, (s.pipeline_state.qpos[:, 0, :3], s.metrics["nonfinite"][:, 0])

        _, (pos, nonfinite) = jax.lax.scan(body, state, actions)
        return jnp.concatenate([state.pipeline_state.qpos[None, :, 0, :3], pos]), nonfinite

    dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
    t0 = time.perf_counter()
    pos, nonfinite = jax.jit(rollout)(bodies, jnp.asarray(actions, dtype))
    pos = np.asarray(pos)
    return pos, np.asarray(nonfinite) == 0, time.perf_counter() - t0


def run_mjx_own(g: G.Genome, cfg: EnvConfig, actions: np.ndarray, lift: float = 0.0):
    """The genome's own (unpadded) MJCF in MJX, one model for every sequence.
    actions (T, K, slots) -> torso positions (T+1, K, 3), finite flags (T, K), wall s."""
    w = CpuEnv(g, cfg)  # the per-genome model and its slot -> actuator map
    m = mjx.put_model(w.model)
    slot_of_act = np.zeros(w.model.nu, np.int32)
    for slot, (_, _, aid, _) in w._slot.items():
        slot_of_act[aid] = slot
    q0 = cpu.init_qpos(w.model)
    q0[2] += lift

    def rollout(actions):  # (T, slots)
        data = mjx.forward(m, mjx.make_data(m).replace(qpos=jnp.asarray(q0)))

        def body(d, a):
            d = d.replace(ctrl=jnp.clip(a[slot_of_act], -1.0, 1.0))
            d = jax.lax.fori_loop(0, cfg.frame_skip, lambda _, d: mjx.step(m, d), d)
            return d, (d.qpos[:3], jnp.all(jnp.isfinite(d.qpos)))

        _, (pos, finite) = jax.lax.scan(body, data, actions)
        return jnp.concatenate([data.qpos[None, :3], pos]), finite

    dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
    t0 = time.perf_counter()
    pos, finite = jax.jit(jax.vmap(rollout, in_axes=1, out_axes=1))(jnp.asarray(actions, dtype))
    return np.asarray(pos), np.asarray(finite), time.perf_counter() - t0


# -- report -------------------------------------------------------------------------------


def _gap_mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return 1000.0 * np.linalg.norm(a - b, axis=-1)


def _fmt_mm(x: float) -> str:
    if not math.isfinite(x):
        return "nan"
    if x < 0.01:
        return f"{x:.1e}"
    return f"{x:.3f}" if x < 10 else f"{x:.1f}"


def summarize(gap: np.ndarray, dt: float) -> dict:
    at = {f"{t:g}s": float(gap[round(t / dt)]) for t in CHECK_TIMES if round(t / dt) < len(gap)}
    over = np.nonzero(~(gap <= GAP_MM))[0]  # nan counts as over
    return {"mm": at, "first_over_1mm_s": float(over[0] * dt) if len(over) else None, "max_mm": float(np.nanmax(gap))}


def _cell(values: list[float]) -> str:
    """One sequence: its value; several: median (max)."""
    if len(values) == 1:
        return _fmt_mm(values[0])
    v = np.asarray(values)
    return f"{_fmt_mm(float(np.median(v)))} ({_fmt_mm(float(np.max(v)))})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--physics", nargs="+", default=list(PRESETS), metavar="PRESET",
                    help=f"presets ({', '.join(PRESETS)}) or NAME=k=v,k=v (default: all presets)")
    ap.add_argument("--genomes", nargs="*", default=list(GENOMES), choices=list(GENOMES) + list(LIMIT_GENOMES),
                    help=f"default: {' '.join(GENOMES)}; at the initial draw's limits: {' '.join(LIMIT_GENOMES)}")
    ap.add_argument("--population", metavar="PRESET",
                    help="add the generation-0 bodies of train --preset PRESET (its evolved ones, then the Ant)")
    ap.add_argument("--impl", choices=["jax", "warp"],
                    help="override every preset's MJX implementation (default: EnvConfig's); warp steps "
                         "through the env's reset and step")
    ap.add_argument("--seconds", type=float, default=max(CHECK_TIMES), help="simulated time (default 2)")
    ap.add_argument("--seed", type=int, default=0, help="numpy seed of the slot actions (default 0)")
    ap.add_argument("--sequences", type=int, default=1,
                    help="action sequences per genome, seeds SEED..SEED+K-1, all in one MJX batch (default 1); "
                         "with K > 1 each cell is 'median (max)' over them")
    ap.add_argument("--lift", type=float, default=0.0,
                    help="start every torso this many metres higher: no floor contact while it falls "
                         "(1.23 m in 0.5 s), so contacts are out of the comparison")
    ap.add_argument("--mjx-own", action="store_true",
                    help="also run each genome's own (unpadded) MJCF in MJX (one compile per genome)")
    ap.add_argument("--random", type=int, default=0, metavar="N",
                    help="add N random genomes of 5-6 legs (operators.random_genome, default_rng(--random-seed))")
    ap.add_argument("--random-seed", type=int, default=0)
    ap.add_argument("--x64", action="store_true", help="run MJX in float64 (jax_enable_x64)")
    ap.add_argument("--cone", choices=["pyramidal", "elliptic"],
                    help="override the friction cone of every preset (default: EnvConfig's)")
    ap.add_argument("--json", metavar="OUT", help="write the results as JSON")
    args = ap.parse_args(argv)
    if args.sequences < 1:
        ap.error("--sequences: must be >= 1")
    if args.impl == "warp" and (args.lift or args.mjx_own):
        ap.error("--impl warp: --lift and --mjx-own are JAX-impl only")
    try:
        presets = [parse_preset(p) for p in args.physics]
        for _, knobs in presets:
            make_physics(knobs, cone=args.cone, impl=args.impl)
        population = first_cohort(args.population)[1] if args.population else []
    except (argparse.ArgumentTypeError, ValueError, TypeError) as e:
        ap.error(str(e))

    print(device_line())
    print(versions())
    seeds = list(range(args.seed, args.seed + args.sequences))
    print(f"MJX dtype: {'float64' if jax.config.jax_enable_x64 else 'float32'}; actions: default_rng(seed) for seed in "
          f"{seeds[0]}..{seeds[-1]}, uniform [-1, 1] (control steps x slots), the same for every genome, masked; "
          f"start: noise-free init pose"
          + (f", torso lifted {args.lift:g} m" if args.lift else ""))
    names = list(args.genomes)
    genomes = [{**GENOMES, **LIMIT_GENOMES}[n]() for n in names]
    names += ["gen0-ant" if g == G.ant() else f"gen0-{j}" for j, g in enumerate(population)]
    genomes += population
    if args.random:
        for j, g in enumerate(random_many_legs(args.random, args.random_seed)):
            names.append(f"rand{args.random_seed}-{j}")
            genomes.append(g)
    times = [t for t in CHECK_TIMES if t <= args.seconds + 1e-9]
    n, K = len(genomes), len(seeds)
    results, done = [], {}
    for pname, knobs in presets:
        physics = make_physics(knobs, cone=args.cone, impl=args.impl)
        cfg = EnvConfig(physics=physics, reset_noise=0.0)
        steps = int(round(args.seconds / cfg.dt))
        print()
        print(f"== {pname}: {physics_label(physics)}, timestep {physics.timestep}, frame_skip {cfg.frame_skip}, "
              f"{steps} control steps ==")
        if physics in done:
            print(f"same physics as {done[physics]}: see above")
            continue
        done[physics] = pname
        env = MorphEnv(cfg)
        bodies = env.bodies(genomes * K)  # batch index k * n + i: genome i, sequence k
        mask = np.asarray(bodies.action_mask)
        # Sequence k is the same for every genome (masked by its slots), whatever --genomes lists.
        seq = [np.random.default_rng(s).uniform(-1, 1, (steps, env.action_size)) for s in seeds]
        actions = np.stack([seq[k] for k in range(K) for _ in range(n)], axis=1) * mask
        mjx_pos, mjx_ok, wall = run_mjx(env, bodies, actions, args.lift)
        print(f"(MJX compile + run {wall:.0f} s)")
        own = {}
        if args.mjx_own:
            for i, g in enumerate(genomes):
                own[i] = run_mjx_own(g, cfg, actions[:, i::n], args.lift)
            print(f"(MJX own models: compile + run {sum(o[2] for o in own.values()):.0f} s)")
        col = 9 if K == 1 else 17
        hdr = (f"{'genome':<13} {'comparison':<18} " + " ".join(f"{f'{t:g}s mm':>{col}}" for t in times)
               + f" {'>1mm at':>8} {'max mm':>8}  {'nonfinite':<22} {'lim':>5}")
        print(hdr)
        print("-" * len(hdr))
        for i, (gname, g) in enumerate(zip(names, genomes)):
            per_seq, bad, lims = [], set(), []
            for k in range(K):
                b, a = k * n + i, actions[:, k * n + i]
                c_pos, c_ok, t_lim = run_cpu(g, cfg, a, {2: args.lift} if args.lift else None)
                p_pos, p_ok = run_cpu_padded(g, cfg, a, args.lift)
                oks = [("mjx-pad", bool(np.all(mjx_ok[:, b]))), ("C", c_ok), ("C-pad", p_ok)]
                rows = {
                    "mjx-pad vs C": summarize(_gap_mm(mjx_pos[:, b], c_pos), cfg.dt),
                    "C-pad vs C": summarize(_gap_mm(p_pos, c_pos), cfg.dt),
                    "mjx-pad vs C-pad": summarize(_gap_mm(mjx_pos[:, b], p_pos), cfg.dt),
                }
                if i in own:
                    o_pos, o_ok = own[i][0][:, k], own[i][1][:, k]
                    oks.append(("mjx-own", bool(np.all(o_ok))))
                    rows["mjx-own vs C"] = summarize(_gap_mm(o_pos, c_pos), cfg.dt)
                    rows["mjx-pad vs mjx-own"] = summarize(_gap_mm(mjx_pos[:, b], o_pos), cfg.dt)
                bad |= {name for name, ok in oks if not ok}
                lims.append(t_lim)
                per_seq.append(rows)
                results.append({"preset": pname, "physics": dataclasses.asdict(physics), "genome": gname,
                                "seed": seeds[k], "lift": args.lift, "x64": bool(jax.config.jax_enable_x64),
                                "nonfinite": sorted(name for name, ok in oks if not ok), "first_limit_s": t_lim,
                                "comparisons": rows})
            nonfinite = ",".join(sorted(bad)) if bad else "no"
            t_lim = min((t for t in lims if t is not None), default=None)
            for c, comp in enumerate(per_seq[0]):
                cells = [_cell([r[comp]["mm"].get(f"{t:g}s", float("nan")) for r in per_seq]) for t in times]
                firsts = [r[comp]["first_over_1mm_s"] for r in per_seq if r[comp]["first_over_1mm_s"] is not None]
                over = f"{min(firsts):.2f}s" if firsts else "-"
                lim = ("-" if t_lim is None else f"{t_lim:.2f}") if c == 0 else ""
                print(f"{gname if c == 0 else '':<13} {comp:<18} " + " ".join(f"{x:>{col}}" for x in cells)
                      + f" {over:>8} {_fmt_mm(max(r[comp]['max_mm'] for r in per_seq)):>8}  "
                      + f"{nonfinite if c == 0 else '':<22} {lim:>5}")
    print()
    print("mm = torso-position distance" + ("; cells: median (max) over the sequences" if K > 1 else "")
          + "; '>1mm at' = first time it exceeds 1 mm on any sequence ('-': never within the run);")
    print("nonfinite lists runs that went non-finite (MuJoCo C: or hit a bad-qacc reset); lim = first time MuJoCo C")
    print("(per-genome model) has an active joint-limit constraint ('-': never)")
    if args.json:
        meta = {"device": jax.devices()[0].device_kind, "versions": versions(), "argv": sys.argv[1:] if argv is None else list(argv)}
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "rows": results}, f, indent=1)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
