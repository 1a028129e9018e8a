"""Fidelity of the padded MJX batch against each genome alone in CPU MuJoCo.

Per physics preset (``common.PRESETS`` or NAME=k=v,...) and genome (``common.GENOMES``: test_env.py's
four, the five- and six-legged examples, the Ant without joint ranges as a diagnostic; --random N adds
N random genomes of 5-6 legs), every genome runs from the noise-free initial pose under the same
random slot actions (``default_rng(seed)``, uniform [-1, 1] a control step, masked by its slots;
--sequences K runs seeds --seed .. --seed+K-1, all in one MJX batch) in:

* mjx-pad: inside the padded batch (``env.bodies``), ``env._step_one`` vmapped, one jitted scan;
* C:       its own MJCF in CPU MuJoCo (``CpuEnv``);
* C-pad:   the padded template's MJCF in CPU MuJoCo, motors mapped by name;
* mjx-own (--mjx-own): its own MJCF in MJX, unpadded (one compile per genome);
* C-nudged (--padding [EPS]): C with one hinge moved EPS rad (1e-4) at t = 0, the worst hinge: how
  far the task itself amplifies a tiny change. CPU MuJoCo only, float64, no MJX: where C-pad vs C
  (padding) is large only on sequences where C-nudged vs C is large too, the contact or limit event
  is the cause, not the padding.

Printed: the torso gap in mm at 0.5, 1, 2 s (several sequences: median (max)), the first time it
passes 1 mm, runs gone non-finite (MuJoCo C: or reset for a bad acceleration), and the first time C
has an active joint limit (lim). --lift H starts every torso H m higher (it falls 1.23 m in 0.5 s):
the comparisons without contacts. --x64: MJX in float64.

    python benchmarks/fidelity.py --physics default newton8          # CPU
    python benchmarks/fidelity.py --physics default --genomes five-legs six-legs --random 10 --random-seed 1 \\
        --sequences 8 --seconds 1 --mjx-own                           # the 5-6 legged bodies of RESULTS.md
    python benchmarks/fidelity.py --padding --sequences 16 --seconds 0.5 --physics default 'conv=iterations=100'
    python3 benchmarks/fidelity.py --json fidelity.json               # GPU: every preset and genome
    python benchmarks/fidelity.py --physics rk4 --impl warp --genomes limit-5x4 limit-5x4-ball limit-1x4 \\
        --population paper --sequences 3 --seconds 0.5   # the genome's limits and paper's generation 0, Warp

``--impl warp`` runs mjx-pad through the env's own reset and step (``run_mjx_env``), the only way
under Warp, whose Data and per-world models the env builds. ``--population PRESET`` adds the bodies
``train --preset PRESET`` trains in generation 0.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time

import jax

if "--x64" in sys.argv:  # before any array is made
    jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import mjx  # noqa: E402

from evojax_morph.sim import cpu  # noqa: E402
import evojax_morph as em  # noqa: E402
from evojax_morph import EnvConfig, MorphEnv  # noqa: E402

from common import (GENOMES, LIMIT_GENOMES, PRESETS, device_line, first_cohort, physics_label,  # noqa: E402
                    run_cpu, run_cpu_padded, unique_physics, write_json)

CHECK_TIMES = (0.5, 1.0, 2.0)
GAP_MM = 1.0


def random_many_legs(n: int, seed: int) -> list[em.Genome]:
    """n random genomes of 5 or 6 legs, drawn as the initial population is, from default_rng(seed)."""
    from evojax_morph.evolve import operators

    rng, cfg = np.random.default_rng(seed), em.EvolveConfig(init_legs=(5, 6))
    return [operators.random_genome(rng, cfg) for _ in range(n)]


def _dtype():
    return jnp.float64 if jax.config.jax_enable_x64 else jnp.float32


def run_mjx(env: MorphEnv, bodies, actions: np.ndarray, lift: float):
    """actions (T, P, slots) -> torso positions (T+1, P, 3), finite (T, P), wall s."""
    if env.warp:
        return run_mjx_env(env, bodies, actions)

    def rollout(bodies, actions):
        def init(body):
            return mjx.forward(body.model, mjx.make_data(body.model).replace(qpos=env.init_qpos(body.model).at[2].add(lift)))

        def body(d, a):
            d, _, _, _, nonfinite, _ = jax.vmap(env._step_one)(bodies, d, a)
            return d, (d.qpos[:, :3], nonfinite)

        data = jax.vmap(init)(bodies)
        _, (pos, nonfinite) = jax.lax.scan(body, data, actions)
        return jnp.concatenate([data.qpos[None, :, :3], pos]), nonfinite == 0

    t0 = time.perf_counter()
    pos, finite = jax.jit(rollout)(bodies, jnp.asarray(actions, _dtype()))
    return np.asarray(pos), np.asarray(finite), time.perf_counter() - t0


def run_mjx_env(env: MorphEnv, bodies, actions: np.ndarray):
    """run_mjx through the env's own reset and step (one env a body, no auto-reset), as a run steps
    under either impl; the start is the noise-free init pose when ``cfg.reset_noise`` is 0."""
    def rollout(bodies, actions):
        keys = jax.vmap(lambda k: k[None])(jax.random.split(jax.random.key(0), actions.shape[1]))
        state = env.vmap_reset(bodies, keys)

        def body(s, a):
            s = env.vmap_step(bodies, s, a[:, None], auto_reset=False)
            return s, (s.pipeline_state.qpos[:, 0, :3], s.metrics["nonfinite"][:, 0])

        _, (pos, nonfinite) = jax.lax.scan(body, state, actions)
        return jnp.concatenate([state.pipeline_state.qpos[None, :, 0, :3], pos]), nonfinite == 0

    t0 = time.perf_counter()
    pos, finite = jax.jit(rollout)(bodies, jnp.asarray(actions, _dtype()))
    return np.asarray(pos), np.asarray(finite), time.perf_counter() - t0


def run_mjx_own(g: em.Genome, cfg: EnvConfig, actions: np.ndarray, lift: float):
    """The genome's own MJCF in MJX, one model for every sequence: actions (T, K, slots) -> as run_mjx."""
    w = cpu.CpuEnv(g, cfg)  # the own model and its slot -> motor map
    m = mjx.put_model(w.model)
    slot_of_act = np.zeros(w.model.nu, np.int32)
    for slot, (_, _, aid, _) in w._slot.items():
        slot_of_act[aid] = slot
    q0 = cpu.init_qpos(w.model)
    q0[2] += lift

    def rollout(actions):  # (T, slots)
        def body(d, a):
            d = d.replace(ctrl=jnp.clip(a[slot_of_act], -1.0, 1.0))
            d = jax.lax.fori_loop(0, cfg.frame_skip, lambda _, d: mjx.step(m, d), d)
            return d, (d.qpos[:3], jnp.all(jnp.isfinite(d.qpos)))

        data = mjx.forward(m, mjx.make_data(m).replace(qpos=jnp.asarray(q0)))
        _, (pos, finite) = jax.lax.scan(body, data, actions)
        return jnp.concatenate([data.qpos[None, :3], pos]), finite

    t0 = time.perf_counter()
    pos, finite = jax.jit(jax.vmap(rollout, in_axes=1, out_axes=1))(jnp.asarray(actions, _dtype()))
    return np.asarray(pos), np.asarray(finite), time.perf_counter() - t0


def run_nudged(g: em.Genome, cfg: EnvConfig, actions: np.ndarray, lift: dict, eps: float):
    """C with each hinge in turn moved ``eps`` rad -> torso positions (hinges, T+1, 3), all ok."""
    m = cpu.CpuEnv(g, cfg).model
    hinges = [int(m.jnt_qposadr[j]) for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    runs = [run_cpu(g, cfg, actions, {**lift, i: eps}) for i in hinges]
    return np.array([r[0] for r in runs]), all(r[1] for r in runs)


# -- one genome on one sequence --------------------------------------------------------------


def summarize(gap: np.ndarray, dt: float) -> dict:
    """gap (T+1,) mm -> at the check times, when it first passes 1 mm (nan counts), its max."""
    at = {f"{t:g}s": float(gap[round(t / dt)]) for t in CHECK_TIMES if round(t / dt) < len(gap)}
    over = np.nonzero(~(gap <= GAP_MM))[0]
    return {"mm": at, "first_over_1mm_s": float(over[0] * dt) if len(over) else None, "max_mm": float(np.nanmax(gap))}


def compare(g, cfg, a, args, mjx_side=None, own=None) -> tuple[dict, dict, float | None]:
    """One genome on one sequence ``a`` (T, slots): ({comparison: summary}, {run: ok}, first limit s).
    ``mjx_side``/``own``: its (positions (T+1, 3), finite (T,)) in the batch / own model in MJX."""
    lift = {2: args.lift} if args.lift else {}
    c_pos, c_ok, t_lim = run_cpu(g, cfg, a, lift or None)
    p_pos, p_ok = run_cpu_padded(g, cfg, a, args.lift)
    pos, oks = {"C": c_pos, "C-pad": p_pos}, {"C": c_ok, "C-pad": p_ok}
    for name, side in (("mjx-pad", mjx_side), ("mjx-own", own)):
        if side is not None:
            pos[name], oks[name] = side[0], bool(np.all(side[1]))
    pairs = [("mjx-pad", "C"), ("C-pad", "C"), ("mjx-pad", "C-pad"), ("mjx-own", "C"), ("mjx-pad", "mjx-own")]
    comps = {f"{x} vs {y}": summarize(1e3 * np.linalg.norm(pos[x] - pos[y], axis=-1), cfg.dt)
             for x, y in pairs if x in pos and y in pos}
    if args.padding is not None:
        nudged, oks["C-nudged"] = run_nudged(g, cfg, a, lift, args.padding)
        comps["C-nudged vs C"] = summarize(np.max(1e3 * np.linalg.norm(nudged - c_pos, axis=-1), axis=0), cfg.dt)
    return comps, oks, t_lim


# -- report ------------------------------------------------------------------------------------


def _mm(x: float) -> str:
    if not math.isfinite(x):
        return "nan"
    return f"{x:.1e}" if x < 0.01 else f"{x:.3f}" if x < 10 else f"{x:.1f}"


def _cell(values: list[float]) -> str:
    """One sequence: its value; several: median (max)."""
    return _mm(values[0]) if len(values) == 1 else f"{_mm(float(np.median(values)))} ({_mm(float(np.max(values)))})"


def print_genome(name: str, rows: list[dict], times, col: int) -> None:
    """A genome's lines: one per comparison, cells over its sequences."""
    bad = sorted({n for r in rows for n in r["nonfinite"]})
    t_lim = min((r["first_limit_s"] for r in rows if r["first_limit_s"] is not None), default=None)
    for c, comp in enumerate(rows[0]["comparisons"]):
        per = [r["comparisons"][comp] for r in rows]
        cells = [_cell([s["mm"].get(f"{t:g}s", float("nan")) for s in per]) for t in times]
        firsts = [s["first_over_1mm_s"] for s in per if s["first_over_1mm_s"] is not None]
        over, lim = f"{min(firsts):.2f}s" if firsts else "-", "-" if t_lim is None else f"{t_lim:.2f}"
        print(f"{name if c == 0 else '':<13} {comp:<18} " + " ".join(f"{x:>{col}}" for x in cells)
              + f" {over:>8} {_mm(max(s['max_mm'] for s in per)):>8}  "
              + f"{(','.join(bad) or 'no') if c == 0 else '':<22} {lim if c == 0 else '':>5}")
    if "C-nudged vs C" in rows[0]["comparisons"]:
        t = f"{times[0]:g}s"
        pad = [r["comparisons"]["C-pad vs C"]["mm"][t] > GAP_MM for r in rows]
        both = sum(p and r["comparisons"]["C-nudged vs C"]["mm"][t] > GAP_MM for p, r in zip(pad, rows))
        print(f"{'':<13} padding > 1 mm at {t} on {sum(pad)} of {len(rows)} sequences, {both} of them nudged > 1 mm too")


def preset_rows(pname, physics, names, genomes, seeds, args) -> list[dict]:
    """Every genome on every sequence under one preset, printed as it goes."""
    cfg = EnvConfig(physics=physics, reset_noise=0.0)
    steps, n, K = int(round(args.seconds / cfg.dt)), len(genomes), len(seeds)
    env = MorphEnv(cfg)
    bodies = env.bodies(genomes * K)  # batch index k * n + i: genome i, sequence k
    # sequence k is the same for every genome (masked by its slots), whatever --genomes lists
    seq = [np.random.default_rng(s).uniform(-1, 1, (steps, env.action_size)) for s in seeds]
    actions = np.stack([seq[k] for k in range(K) for _ in range(n)], axis=1) * np.asarray(bodies.action_mask)
    print(f"\n== {pname}: {physics_label(physics)}, timestep {physics.timestep}, frame_skip {cfg.frame_skip}, "
          f"{steps} control steps ==")
    batch, own = None, {}
    if args.padding is None:
        batch = run_mjx(env, bodies, actions, args.lift)
        print(f"(MJX compile + run {batch[2]:.0f} s)")
    if args.mjx_own:
        own = {i: run_mjx_own(g, cfg, actions[:, i::n], args.lift) for i, g in enumerate(genomes)}
        print(f"(MJX own models: compile + run {sum(o[2] for o in own.values()):.0f} s)")
    times = [t for t in CHECK_TIMES if t <= args.seconds + 1e-9]
    col = 9 if K == 1 else 17
    hdr = (f"{'genome':<13} {'comparison':<18} " + " ".join(f"{f'{t:g}s mm':>{col}}" for t in times)
           + f" {'>1mm at':>8} {'max mm':>8}  {'nonfinite':<22} {'lim':>5}")
    print(f"{hdr}\n{'-' * len(hdr)}")
    rows = []
    for i, (gname, g) in enumerate(zip(names, genomes)):
        mine = []
        for k in range(K):
            b = k * n + i
            side = None if batch is None else (batch[0][:, b], batch[1][:, b])
            o = (own[i][0][:, k], own[i][1][:, k]) if i in own else None
            comps, oks, t_lim = compare(g, cfg, actions[:, b], args, side, o)
            mine.append({"preset": pname, "physics": dataclasses.asdict(physics), "genome": gname, "seed": seeds[k],
                         "lift": args.lift, "x64": bool(jax.config.jax_enable_x64),
                         "nonfinite": sorted(r for r, ok in oks.items() if not ok), "first_limit_s": t_lim,
                         "comparisons": comps})
        print_genome(gname, mine, times, col)
        rows += mine
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--physics", nargs="+", default=list(PRESETS), metavar="PRESET",
                    help=f"presets ({', '.join(PRESETS)}) or NAME=k=v,k=v (default: all presets)")
    ap.add_argument("--genomes", nargs="*", default=list(GENOMES), choices=list(GENOMES) + list(LIMIT_GENOMES),
                    help=f"default: {' '.join(GENOMES)}; at the initial draw's limits: {' '.join(LIMIT_GENOMES)}")
    ap.add_argument("--population", metavar="PRESET",
                    help="add the generation-0 bodies of train --preset PRESET (its evolved ones, then the Ant)")
    ap.add_argument("--impl", choices=["jax", "warp"],
                    help="every preset's MJX implementation (default: EnvConfig's); warp steps through the env")
    ap.add_argument("--seconds", type=float, default=max(CHECK_TIMES), help="simulated time (default 2)")
    ap.add_argument("--seed", type=int, default=0, help="numpy seed of the first action sequence (default 0)")
    ap.add_argument("--sequences", type=int, default=1, help="action sequences a genome (default 1)")
    ap.add_argument("--lift", type=float, default=0.0, help="start every torso this many m higher: no contacts")
    ap.add_argument("--mjx-own", action="store_true", help="also each genome's own MJCF in MJX")
    ap.add_argument("--padding", type=float, nargs="?", const=1e-4, metavar="EPS",
                    help="CPU MuJoCo only: padding's gap beside a hinge nudged EPS rad (default 1e-4)")
    ap.add_argument("--random", type=int, default=0, metavar="N", help="add N random genomes of 5-6 legs")
    ap.add_argument("--random-seed", type=int, default=0)
    ap.add_argument("--x64", action="store_true", help="run MJX in float64 (jax_enable_x64)")
    ap.add_argument("--json", metavar="OUT", help="write the rows and the run's metadata as JSON")
    args = ap.parse_args(argv)
    if args.sequences < 1 or args.seconds <= 0:
        ap.error("--sequences must be >= 1 and --seconds > 0")
    if args.padding is not None and args.mjx_own:
        ap.error("--padding runs CPU MuJoCo only: not with --mjx-own")
    if args.impl == "warp" and (args.lift or args.mjx_own):
        ap.error("--impl warp: --lift and --mjx-own are the JAX impl's only")
    try:
        presets = unique_physics(args.physics, args.impl)
        population = first_cohort(args.population)[1] if args.population else []
    except (argparse.ArgumentTypeError, ValueError, TypeError) as e:
        ap.error(str(e))
    print(device_line())
    seeds = list(range(args.seed, args.seed + args.sequences))
    print(f"MJX dtype: {_dtype().__name__}; actions: default_rng(seed), seeds {seeds[0]}..{seeds[-1]}, uniform "
          f"[-1, 1], the same for every genome, masked; noise-free start" + (f", lifted {args.lift:g} m" if args.lift else ""))
    names, genomes = list(args.genomes), [{**GENOMES, **LIMIT_GENOMES}[n]() for n in args.genomes]
    names += ["gen0-ant" if g == em.ant() else f"gen0-{j}" for j, g in enumerate(population)]
    genomes += population
    for j, g in enumerate(random_many_legs(args.random, args.random_seed)):
        names.append(f"rand{args.random_seed}-{j}")
        genomes.append(g)
    results = []
    for pname, physics in presets:
        results += preset_rows(pname, physics, names, genomes, seeds, args)
    print("\nmm: torso-position distance" + ("; cells: median (max) over the sequences" if len(seeds) > 1 else "")
          + "; '>1mm at': first time past 1 mm on any sequence; nonfinite: runs gone non-finite (C: or a bad-qacc"
          " reset); lim: first time C has an active joint limit ('-': never)")
    if args.json:
        write_json(args.json, argv, {"rows": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
