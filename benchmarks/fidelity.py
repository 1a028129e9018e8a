"""Fidelity of the padded MJX batch against each genome alone in CPU MuJoCo.

Per physics preset (``common.PRESETS`` or NAME=k=v,...) and genome (``common.GENOMES``; --random N: N
random ones of 5-6 legs; --population PRESET: ``train --preset PRESET``'s generation 0), every genome
runs from the noise-free initial pose under the same random slot actions (``default_rng(seed)``, uniform
[-1, 1] a control step, masked by its slots; --sequences K: seeds --seed .. --seed+K-1) in:

* mjx-pad: in the padded batch of them all, through the env's reset and step (--impl: MJX's);
* C:       its own MJCF in CPU MuJoCo (``CpuEnv``);
* C-pad:   the padded template's MJCF in CPU MuJoCo, motors mapped by name;
* mjx-own (--mjx-own): alone in the env, in the template it needs: its own MJCF (one compile a genome).

Printed: the torso gap in mm at 0.5, 1, 2 s (several sequences: median (max)), the first time it passes
1 mm and runs gone non-finite (or, MuJoCo C, reset for a bad acceleration). Float64: ``JAX_ENABLE_X64=1``.
"""

from __future__ import annotations

import argparse
import statistics
import dataclasses
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from evojax_morph.body import template as T
import evojax_morph as em

from common import (GENOMES, PRESETS, device_line, first_cohort, physics_label, run_cpu, rounded,
                    unique_physics, write_json)

CHECK_TIMES = (0.5, 1.0, 2.0)
PAIRS = (("mjx-pad", "C"), ("C-pad", "C"), ("mjx-pad", "C-pad"), ("mjx-own", "C"), ("mjx-pad", "mjx-own"))


def run_mjx(env: em.MorphEnv, bodies, actions: np.ndarray):
    """Through the env's reset (noise-free: ``cfg.reset_noise`` is 0) and step, as a run steps:
    actions (T, B, slots) -> torso positions (T+1, B, 3), finite (T, B), wall s."""
    def rollout(bodies, actions):
        state = env.vmap_reset(bodies, jax.random.split(jax.random.key(0), actions.shape[1])[:, None])

        def body(s, a):
            s = env.vmap_step(bodies, s, a[:, None], auto_reset=False)
            return s, (s.pipeline_state.qpos[:, 0, :3], s.metrics["nonfinite"][:, 0])

        _, (pos, nonfinite) = jax.lax.scan(body, state, actions)
        return jnp.concatenate([state.pipeline_state.qpos[None, :, 0, :3], pos]), nonfinite == 0

    t0 = time.perf_counter()
    pos, finite = jax.jit(rollout)(bodies, jnp.asarray(actions))  # float64 under JAX_ENABLE_X64, else 32
    return np.asarray(pos), np.asarray(finite), time.perf_counter() - t0


def run_mjx_own(g: em.Genome, cfg: em.EnvConfig, actions: np.ndarray):
    """The genome alone in the template it needs, which compiles to its own MJCF (in MuJoCo C the two
    step bit for bit), through the env: actions (T, K, its slots that act) -> as run_mjx (K for B)."""
    # contact forces feed the observation alone: off, its step compiles in 0.6 x the time (CPU)
    env = em.MorphEnv(dataclasses.replace(cfg, contact_forces=False), T.needs([g]))
    bodies = env.bodies([g] * actions.shape[1])
    own = np.zeros(actions.shape[:2] + (env.action_size,))
    own[..., np.asarray(bodies.action_mask[0]) > 0] = actions  # both templates' slots: leg-major
    return run_mjx(env, bodies, own)


def summarize(gap: np.ndarray, dt: float) -> dict:
    """gap (T+1,) mm -> at the check times, when it first passes 1 mm (nan counts), its max."""
    at = {f"{t:g}s": float(gap[round(t / dt)]) for t in CHECK_TIMES if round(t / dt) < len(gap)}
    over = np.nonzero(~(gap <= 1.0))[0]
    first = float(over[0] * dt) if len(over) else None
    return {"mm": at, "first_over_1mm_s": first, "max_mm": float(np.nanmax(gap))}


def print_genome(name: str, rows: list[dict]) -> None:
    """A genome's lines, one per comparison; a cell: its one sequence's mm, or median (max) over them."""
    bad = ",".join(sorted({n for r in rows for n in r["nonfinite"]})) or "no"
    for comp in rows[0]["comparisons"]:
        per = [r["comparisons"][comp] for r in rows]
        mm = [[s["mm"][t] for s in per] for t in per[0]["mm"]]  # the check times within --seconds
        cells = [f"{v[0]:.3g}" if len(v) == 1 else f"{np.median(v):.3g} ({max(v):.3g})" for v in mm]
        firsts = [s["first_over_1mm_s"] for s in per if s["first_over_1mm_s"] is not None]
        cells += [f"{min(firsts):.2f}s" if firsts else "-", f"{max(s['max_mm'] for s in per):.3g}", bad]
        print(f"{name:<13} {comp:<18} " + " ".join(f"{x:>17}" for x in cells))


def preset_rows(pname, physics, names, genomes, seeds, args) -> list[dict]:
    """Every genome on every sequence under one preset, printed a genome at a time."""
    cfg = em.EnvConfig(physics=physics, reset_noise=0.0)
    steps, n, K = int(round(args.seconds / cfg.dt)), len(genomes), len(seeds)
    env = em.MorphEnv(cfg)
    bodies = env.bodies(genomes * K)  # batch index b = k * n + i: genome i, sequence k
    # sequence k is the same for every genome (masked by its slots), whatever --genomes lists
    seq = [np.random.default_rng(s).uniform(-1, 1, (steps, env.action_size)) for s in seeds]
    actions = np.stack([seq[k] for k in range(K) for _ in range(n)], axis=1) * np.asarray(bodies.action_mask)
    print(f"\n== {pname}: {physics_label(physics)}, timestep {physics.timestep}, "
          f"frame_skip {cfg.frame_skip}, {steps} control steps ==")
    pad = run_mjx(env, bodies, actions)
    mask = np.asarray(bodies.action_mask) > 0
    own = [run_mjx_own(g, cfg, actions[:, i::n][..., mask[i]]) for i, g in enumerate(genomes) if args.mjx_own]
    walls = f"{pad[2]:.0f} s" + (f"; own models {sum(o[2] for o in own):.0f} s" if own else "")
    print(f"(MJX compile + run {walls})")
    cols = [f"{t:g}s mm" for t in CHECK_TIMES if round(t / cfg.dt) <= steps]
    cols += [">1mm at", "max mm", "nonfinite"]
    hdr = f"{'genome':<13} {'comparison':<18} " + " ".join(f"{c:>17}" for c in cols)
    print(f"{hdr}\n{'-' * len(hdr)}")
    rows = []
    for i, (gname, g) in enumerate(zip(names, genomes)):
        for k, b in enumerate(range(i, n * K, n)):
            at = {"C": run_cpu(g, cfg, actions[:, b]), "C-pad": run_cpu(g, cfg, actions[:, b], padded=True)}
            at["mjx-pad"] = pad[0][:, b], bool(np.all(pad[1][:, b]))
            if own:
                at["mjx-own"] = own[i][0][:, k], bool(np.all(own[i][1][:, k]))
            comps = {f"{x} vs {y}": summarize(1e3 * np.linalg.norm(at[x][0] - at[y][0], axis=-1), cfg.dt)
                     for x, y in PAIRS if x in at and y in at}
            rows.append({"preset": pname, "physics": vars(physics), "genome": gname,
                         "seed": seeds[k], "nonfinite": sorted(r for r, (_, ok) in at.items() if not ok),
                         "comparisons": comps})
        print_genome(gname, rows[-K:])
    return rows


def fidelity_figures(d: dict) -> dict:
    """The first preset, over its genomes and sequences: the torso gap at the last checked time."""
    if not (rs := [x for x in d["rows"] if x["preset"] == d["rows"][0]["preset"]] if d["rows"] else []):
        return {}
    t = max(rs[0]["comparisons"]["mjx-pad vs C"]["mm"], key=lambda k: float(k[:-1]))
    gap = {c: [x["comparisons"][c]["mm"][t] for x in rs if c in x["comparisons"]]
           for c in ("mjx-pad vs C", "C-pad vs C", "mjx-pad vs C-pad")}
    return {"preset": rs[0]["preset"], "genomes": len({x["genome"] for x in rs}),
            "sequences": len({x["seed"] for x in rs}), "at": t,
            "mjx_pad_vs_c_mm_median": rounded(statistics.median(gap["mjx-pad vs C"]), 3),
            "mjx_pad_vs_c_mm_max": rounded(max(gap["mjx-pad vs C"]), 3),
            "c_pad_vs_c_mm_max": rounded(max(gap["C-pad vs C"]), 3),
            "mjx_pad_vs_c_pad_mm_max": rounded(max(gap["mjx-pad vs C-pad"]), 3),
            "nonfinite_runs": sum(bool(x["nonfinite"]) for x in rs)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--physics", nargs="+", default=list(PRESETS), metavar="PRESET",
                    help=f"presets ({', '.join(PRESETS)}) or NAME=k=v,k=v (default: all)")
    ap.add_argument("--genomes", nargs="*", default=list(GENOMES), choices=GENOMES, help="default: all")
    ap.add_argument("--population", metavar="PRESET", help="add train --preset PRESET's generation 0")
    ap.add_argument("--impl", choices=["jax", "warp"], help="every preset's MJX impl (default: EnvConfig's)")
    ap.add_argument("--seconds", type=float, default=max(CHECK_TIMES), help="simulated time (default 2)")
    ap.add_argument("--seed", type=int, default=0, help="numpy seed of the first action sequence (default 0)")
    ap.add_argument("--sequences", type=int, default=1, help="action sequences a genome (default 1)")
    ap.add_argument("--mjx-own", action="store_true", help="also each genome's own MJCF in MJX")
    ap.add_argument("--random", type=int, default=0, metavar="N", help="add N random genomes of 5-6 legs")
    ap.add_argument("--random-seed", type=int, default=0, help="numpy seed of the random genomes (default 0)")
    ap.add_argument("--json", metavar="OUT", help="write the rows and the run's metadata as JSON")
    args = ap.parse_args(argv)
    if args.sequences < 1 or args.seconds <= 0 or args.random < 0:
        ap.error("--sequences must be >= 1, --seconds > 0 and --random >= 0")
    try:
        presets = unique_physics(args.physics, args.impl)
        population = first_cohort(args.population)[1] if args.population else []
    except ValueError as e:  # the package's ConfigError too
        ap.error(str(e))
    print(device_line())
    seeds = list(range(args.seed, args.seed + args.sequences))
    print(f"MJX in {jnp.asarray(0.0).dtype}; action sequences: default_rng of seeds {seeds[0]}..{seeds[-1]}")
    # the random genomes drawn as an initial population of 5-6 legs is (a config's population is >= 8)
    evolve = em.EvolveConfig(init_legs=(5, 6), population=max(args.random, 8))
    randoms = em.init_population(np.random.default_rng(args.random_seed), evolve)[:args.random]
    genomes = [GENOMES[n] for n in args.genomes] + population + randoms
    names = [*args.genomes, *("gen0-ant" if g == em.ant() else f"gen0-{j}" for j, g in enumerate(population)),
             *(f"rand{args.random_seed}-{j}" for j in range(len(randoms)))]
    results = [r for preset in presets for r in preset_rows(*preset, names, genomes, seeds, args)]
    if args.json:
        out = {"rows": results, "figures": fidelity_figures({"rows": results})}
        write_json(args.json, argv, out, x64=bool(jax.config.jax_enable_x64))
    return 0


if __name__ == "__main__":
    sys.exit(main())
