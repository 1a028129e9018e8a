"""Which mixed bodies blow up under random control, and why: the bare-physics table's non-finite
envs reproduced in CPU MuJoCo (C, float64), per physics option.

    python benchmarks/blowups.py                                   # 256 bodies x 4 envs, 80 control steps
    python benchmarks/blowups.py --physics default dt005 rk4 --model own template --json blowups.json

The bodies of ``physics.py --template fit`` (``common.mixed_genomes(pop, 0)``, the Ant's
template fitted with them), each env its own i.i.d. U(-1, 1) action per slot and control step
(``numpy`` seed ``1000 * body + env``), mapped to motors by ``tasks.base.controls`` so that the
body's own MJCF (``--model own``) and the fitted padded template (``template``) get the same
actions; no resets, no termination, as in ``physics.py``'s bare rollout (which runs 4 x 20
control steps of one carried state: hence 80). An env *blows up* at the first control step
where MuJoCo reports a bad qacc (its own non-finite check, after which it resets the state)
or |qvel| reaches ``env.max_velocity`` (what the batched env treats as non-finite).

Per blow-up: the body, env and control step, the torso's mass, its height and angular
velocity |w| x timestep one physics step before, how many contacts it had, and where |w| dt
first reached 0.5. Explicit (semi-implicit) Euler
rotates a body spinning at |w| by |w| dt radians a step, and its rotation gains energy once
|w| dt nears 1; joint damping is implicit (``eulerdamp``), the torso's free joint has none.
``--physics``: the names of ``common.PRESETS``, ``dt005`` (half the timestep at twice the
frame skip: the same 0.05 s control step), or ``NAME=k=v,...``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import mujoco
import numpy as np

import evojax_morph as em
from evojax_morph.body import padded
from evojax_morph.body import template as T
from evojax_morph.body.template import slot_masks
from evojax_morph.sim.cpu import init_qpos, own_slots, slot_map
from evojax_morph.tasks.base import controls
from evojax_morph import EnvConfig

from common import PRESETS, make_physics, mixed_genomes, parse_preset, physics_label

EXTRA = {"dt005": {"timestep": 0.005}}  # with twice the frame skip (configs below)


def configs(names: list[str]) -> list[tuple[str, EnvConfig]]:
    """(name, env config) per physics option; dt005 keeps the control step by doubling frame_skip."""
    out = []
    for text in names:
        name, knobs = (text, dict(EXTRA[text])) if text in EXTRA else parse_preset(text)
        base = EnvConfig()
        skip = base.frame_skip * (2 if name == "dt005" else 1)
        out.append((name, dataclasses.replace(base, physics=make_physics(knobs), frame_skip=skip)))
    return out


def rollout(m: mujoco.MjModel, slots, genome: em.Genome, spec: T.TemplateSpec, cfg: EnvConfig, seed: int,
            steps: int) -> dict | None:
    """None if the env stays sane for ``steps`` control steps, else what it was doing when it blew up."""
    hinge, ball = slot_masks(genome, spec)
    rng = np.random.default_rng(seed)
    d = mujoco.MjData(m)
    d.qpos[:] = init_qpos(m)
    mujoco.mj_forward(m, d)
    before, onset = (float(d.qpos[2]), 0.0, 0), None
    for t in range(steps):
        d.ctrl[:] = controls(np, rng.uniform(-1, 1, spec.slots), hinge, ball, slots, m.nu)[1]
        for _ in range(cfg.frame_skip):
            state = (float(d.qpos[2]), float(np.linalg.norm(d.qvel[3:6])), int(d.ncon))
            if onset is None and state[1] * m.opt.timestep >= 0.5:
                onset = (t, state[0], state[2])
            mujoco.mj_step(m, d)
            bad = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0 or not np.all(np.isfinite(d.qvel))
            if bad or np.max(np.abs(d.qvel)) >= cfg.max_velocity:
                z, w, ncon = before if bad else state
                return {"step": t, "torso_z": z, "w_dt": w * m.opt.timestep, "ncon": ncon,
                        "why": "bad qacc" if bad else "|qvel| >= max_velocity", "torso_kg": float(m.body_mass[1]),
                        "onset": onset}
            before = state
    return None


def count(genomes, spec, cfg: EnvConfig, model: str, envs: int, steps: int) -> list[dict]:
    """Every blow-up of ``genomes`` x ``envs`` in their own MJCF or the padded template."""
    layout = padded.layout(spec, cfg.physics)
    out = []
    for b, g in enumerate(genomes):
        if model == "own":
            m = em.compile_model(g, cfg.physics)
            slots = own_slots(slot_map(g, m, spec), m, spec)
        else:
            m, slots = padded.compile_padded(g, layout), layout
        for e in range(envs):
            r = rollout(m, slots, g, spec, cfg, 1000 * b + e, steps)
            if r is not None:
                out.append({"body": b, "env": e, "torso": f"{g.body.shape} r {g.body.radius:.3f}", **r})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pop", type=int, default=256, help="mixed bodies (common.mixed_genomes, seed 0)")
    ap.add_argument("--envs", type=int, default=4, help="envs per body")
    ap.add_argument("--steps", type=int, default=80, help="control steps per env")
    ap.add_argument("--physics", nargs="+", default=["default"], metavar="PRESET",
                    help=f"physics options: {', '.join(list(PRESETS) + list(EXTRA))}, or NAME=k=v,...")
    ap.add_argument("--model", nargs="+", choices=["template", "own"], default=["template", "own"],
                    help="the fitted padded template and/or each body's own MJCF")
    ap.add_argument("--json", metavar="OUT", help="write the rows as JSON")
    args = ap.parse_args(argv)
    if min(args.pop, args.envs, args.steps) < 1:
        ap.error("--pop, --envs and --steps must be >= 1")
    try:
        cfgs = configs(args.physics)
    except (argparse.ArgumentTypeError, ValueError, TypeError) as e:
        ap.error(str(e))
    genomes = mixed_genomes(args.pop, 0)
    spec = T.fit(genomes + [em.ant()], EnvConfig().capacity)
    print(f"{args.pop} mixed bodies x {args.envs} envs, {args.steps} control steps of U(-1, 1), CPU MuJoCo float64; "
          f"template {spec}")
    rows = []
    for name, cfg in cfgs:
        for model in args.model:
            t0 = time.perf_counter()
            bad = count(genomes, spec, cfg, model, args.envs, args.steps)
            rows.append({"physics": name, "label": physics_label(cfg.physics), "timestep": cfg.physics.timestep,
                         "frame_skip": cfg.frame_skip, "model": model, "envs": args.pop * args.envs,
                         "blown_up": len(bad), "cases": bad, "wall_s": time.perf_counter() - t0})
            print(f"{name:>10} ({physics_label(cfg.physics)}, dt {cfg.physics.timestep:g} x {cfg.frame_skip}) "
                  f"{model:>8}: {len(bad)} of {args.pop * args.envs} blew up", flush=True)
            for c in bad:
                on = c["onset"]
                print(f"    body {c['body']:>3} env {c['env']} step {c['step']:>2} ({c['torso']}, {c['torso_kg']:.3f} kg): "
                      f"{c['why']}; a physics step before: torso z {c['torso_z']:.2f} m, |w| dt {c['w_dt']:.2f}, "
                      f"{c['ncon']} contacts; |w| dt first >= 0.5 "
                      + ("never" if on is None else f"at step {on[0]} (torso z {on[1]:.2f} m, {on[2]} contacts)"))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
