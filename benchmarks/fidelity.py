"""Fidelity of the padded MJX batch against each genome alone in CPU MuJoCo.

For a fixed set of genomes (tests/test_env.py's mixed population: the Ant, a capsule body
with ball joints, a sphere with unrestricted hinges, a ball-only body; plus, as a
diagnostic, the Ant with every joint range removed) and every physics preset of
``benchmarks/physics.py``, three trajectories are run from the noise-free initial pose
with the same random slot actions (numpy ``default_rng(--seed)``, uniform in [-1, 1],
masked by ``bodies.action_mask``):

* mjx-pad: the genome inside the padded batch (``env.bodies``), started from
  ``mjx.forward(model, make_data(model).replace(qpos=env.init_qpos(model)))`` and stepped
  with ``env._step_one`` vmapped over bodies (one jitted scan of all control steps);
* C:       ``CpuWalker(genome, cfg)`` (the per-genome MJCF in CPU MuJoCo), ``reset()``;
* C-pad:   the padded MJCF (``mjcf.compile_model(g, physics, capacity)``) in CPU MuJoCo,
  actuators mapped by name ``legI_segJ`` -> ``legI_segJ_hinge`` / ``legI_segJ_ball``.

Printed per preset and genome: torso-position divergence (mm) at 0.5 s, 1 s and 2 s and
the first time it exceeds 1 mm, for mjx-pad vs C (end to end), C-pad vs C (padding
alone) and mjx-pad vs C-pad (MJX vs MuJoCo C on the same model); whether any run went
non-finite (or MuJoCo C hit a bad-acceleration reset); and the time MuJoCo C first has an
active joint-limit row (``lim``) for that genome.

Usage:
    python benchmarks/fidelity.py                          # every preset, float32 MJX
    python benchmarks/fidelity.py --physics default newton8
    python benchmarks/fidelity.py --x64                    # MJX in float64
    python benchmarks/fidelity.py --seconds 4 --json fid.json
    python benchmarks/fidelity.py --cone pyramidal         # every preset with pyramidal friction cones
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import jax  # noqa: E402

if "--x64" in sys.argv:  # must happen before any array is made
    jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import mjx  # noqa: E402

from evojax_morph import cpu  # noqa: E402
from evojax_morph import genome as G  # noqa: E402
from evojax_morph import mjcf  # noqa: E402
from evojax_morph.cpu import CpuWalker  # noqa: E402
from evojax_morph.env import EnvConfig, WalkEnv  # noqa: E402

from physics import PRESETS, device_line, make_physics, parse_preset, physics_label, versions  # noqa: E402

S = G.Segment
CHECK_TIMES = (0.5, 1.0, 2.0)
GAP_MM = 1.0


def mixed_population() -> list[G.Genome]:
    return G.examples()


def without_limits(g: G.Genome) -> G.Genome:
    legs = tuple(G.Leg(l.attach, tuple(dataclasses.replace(s, range=None) for s in l.segments)) for l in g.legs)
    return G.Genome(g.body, legs)


GENOMES = {
    "ant": lambda: mixed_population()[0],
    "capsule-ball": lambda: mixed_population()[1],
    "sphere-hinge": lambda: mixed_population()[2],
    "ball-only": lambda: mixed_population()[3],
    "ant-nolimits": lambda: without_limits(G.ant()),  # diagnostic: are the Ant's joint limits the cause?
}


# -- the three simulators ----------------------------------------------------------------


def run_mjx(env: WalkEnv, bodies, actions: np.ndarray):
    """actions (T, P, slots) -> torso positions (T+1, P, 3) and finite flags (T, P)."""

    def init(body):
        m = body.model
        return mjx.forward(m, mjx.make_data(m).replace(qpos=env.init_qpos(m)))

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


def _limit_active(m, d) -> bool:
    return bool(np.any(d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT))


def _bad(m, d) -> bool:
    return (not np.all(np.isfinite(d.qpos))) or d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0


def run_cpu(g: G.Genome, cfg: EnvConfig, actions: np.ndarray, qpos_eps: dict | None = None):
    """The per-genome model via CpuWalker, qpos[i] moved by eps for each {i: eps} at t = 0.
    actions (T, slots) -> (T+1, 3), ok, first limit time."""
    w = CpuWalker(g, cfg)
    w.reset()
    if qpos_eps:
        for i, eps in qpos_eps.items():
            w.data.qpos[i] += eps
        mujoco.mj_forward(w.model, w.data)
    pos, ok, t_lim = [w.data.qpos[:3].copy()], True, None
    for t, a in enumerate(actions):
        w.step(a)
        pos.append(w.data.qpos[:3].copy())
        ok &= not _bad(w.model, w.data)
        if t_lim is None and _limit_active(w.model, w.data):
            t_lim = (t + 1) * cfg.dt
    return np.array(pos), ok, t_lim


def run_cpu_padded(g: G.Genome, cfg: EnvConfig, actions: np.ndarray):
    """The padded template model of the genome in CPU MuJoCo. actions (T, slots) -> (T+1, 3), ok."""
    m = mjcf.compile_model(g, cfg.physics, cfg.capacity)
    d = mujoco.MjData(m)
    d.qpos[:] = cpu.init_qpos(m)
    mujoco.mj_forward(m, d)
    slot_act = {}
    for i, leg in enumerate(g.legs):
        for j, seg in enumerate(leg.segments):
            name = f"leg{i}_seg{j}_{'hinge' if seg.joint == 'hinge' else 'ball'}"
            slot_act[i * cfg.capacity.max_segments + j] = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
    pos, ok = [d.qpos[:3].copy()], True
    for a in actions:
        d.ctrl[:] = 0.0
        for s, aid in slot_act.items():
            d.ctrl[aid] = np.clip(a[s], -1, 1)
        for _ in range(cfg.frame_skip):
            mujoco.mj_step(m, d)
        pos.append(d.qpos[:3].copy())
        ok &= not _bad(m, d)
    return np.array(pos), ok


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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--physics", nargs="+", default=list(PRESETS), metavar="PRESET",
                    help=f"presets ({', '.join(PRESETS)}) or NAME=k=v,k=v (default: all presets)")
    ap.add_argument("--genomes", nargs="+", default=list(GENOMES), choices=list(GENOMES))
    ap.add_argument("--seconds", type=float, default=max(CHECK_TIMES), help="simulated time (default 2)")
    ap.add_argument("--seed", type=int, default=0, help="numpy seed of the slot actions (default 0)")
    ap.add_argument("--x64", action="store_true", help="run MJX in float64 (jax_enable_x64)")
    ap.add_argument("--cone", choices=["pyramidal", "elliptic"],
                    help="override the friction cone of every preset (default: EnvConfig's)")
    ap.add_argument("--json", metavar="OUT", help="write the results as JSON")
    args = ap.parse_args(argv)
    try:
        presets = [parse_preset(p) for p in args.physics]
        for _, knobs in presets:
            make_physics(knobs, cone=args.cone)
    except (argparse.ArgumentTypeError, ValueError, TypeError) as e:
        ap.error(str(e))

    print(device_line())
    print(versions())
    print(f"MJX dtype: {'float64' if jax.config.jax_enable_x64 else 'float32'}; actions: default_rng({args.seed}) "
          f"uniform [-1, 1] per slot, masked; start: noise-free init pose")
    names = args.genomes
    genomes = [GENOMES[n]() for n in names]
    results, done = [], {}
    for pname, knobs in presets:
        physics = make_physics(knobs, cone=args.cone)
        cfg = EnvConfig(physics=physics, reset_noise=0.0)
        steps = int(round(args.seconds / cfg.dt))
        print()
        print(f"== {pname}: {physics_label(physics)}, timestep {physics.timestep}, frame_skip {cfg.frame_skip}, "
              f"{steps} control steps ==")
        if physics in done:
            print(f"same physics as {done[physics]}: see above")
            continue
        done[physics] = pname
        env = WalkEnv(cfg)
        bodies = env.bodies(genomes)
        mask = np.asarray(bodies.action_mask)
        actions = np.random.default_rng(args.seed).uniform(-1, 1, (steps, len(genomes), env.action_size)) * mask
        mjx_pos, mjx_ok, wall = run_mjx(env, bodies, actions)
        print(f"(MJX compile + run {wall:.0f} s)")
        hdr = (f"{'genome':<13} {'comparison':<17} " + " ".join(f"{f'{t:g}s mm':>9}" for t in CHECK_TIMES)
               + f" {'>1mm at':>8} {'max mm':>8}  {'nonfinite':<22} {'lim':>5}")
        print(hdr)
        print("-" * len(hdr))
        for i, (gname, g) in enumerate(zip(names, genomes)):
            c_pos, c_ok, t_lim = run_cpu(g, cfg, actions[:, i])
            p_pos, p_ok = run_cpu_padded(g, cfg, actions[:, i])
            bad = [k for k, ok in (("mjx-pad", bool(np.all(mjx_ok[:, i]))), ("C", c_ok), ("C-pad", p_ok)) if not ok]
            nonfinite = ",".join(bad) if bad else "no"
            rows = {
                "mjx-pad vs C": summarize(_gap_mm(mjx_pos[:, i], c_pos), cfg.dt),
                "C-pad vs C": summarize(_gap_mm(p_pos, c_pos), cfg.dt),
                "mjx-pad vs C-pad": summarize(_gap_mm(mjx_pos[:, i], p_pos), cfg.dt),
            }
            for k, (comp, s) in enumerate(rows.items()):
                over = "-" if s["first_over_1mm_s"] is None else f"{s['first_over_1mm_s']:.2f}s"
                lim = ("-" if t_lim is None else f"{t_lim:.2f}") if k == 0 else ""
                print(f"{gname if k == 0 else '':<13} {comp:<17} "
                      + " ".join(f"{_fmt_mm(s['mm'].get(f'{t:g}s', float('nan'))):>9}" for t in CHECK_TIMES)
                      + f" {over:>8} {_fmt_mm(s['max_mm']):>8}  {nonfinite if k == 0 else '':<22} {lim:>5}")
            results.append({"preset": pname, "physics": dataclasses.asdict(physics), "genome": gname,
                            "x64": bool(jax.config.jax_enable_x64), "nonfinite": bad, "first_limit_s": t_lim,
                            "comparisons": rows})
    print()
    print("mm = torso-position distance; '>1mm at' = first time it exceeds 1 mm ('-': never within the run);")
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
