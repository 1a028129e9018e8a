"""Where a physics step's time goes: MJX's ``step`` cut into its stages, each timed alone over
the whole batch, for the mixed population in its padded template and for the plain Ant (its own
MJCF, one model); then what one control step of the Ants' learning env costs at E envs a body.

    python benchmarks/stages.py --pop 2 --envs 2 --repeats 2            # CPU: checks it runs
    python3 benchmarks/stages.py --pop 256 --envs 32 --json stages.json  # GPU: 8192 envs a side

Part 1, the stages. Both sides start from a state after ``--warm`` control steps of random
actions (so the legs touch the floor and the contact rows are live). Each stage of one
``mjx.step`` (kinematics, com_pos, crb, factor_m, collision, make_constraint, transmission,
fwd_velocity, fwd_actuation, fwd_acceleration, solve, the Euler integration) runs as its own
jitted program on the state the stages before it produced; a program returns only the arrays
its stage wrote, so the time is the stage's and not a copy of the whole ``Data``. Each is the
median of ``--repeats`` calls. The sum of the stages beside the whole step (one program) says
how much XLA's fusion across stages saves. ``--physics`` names presets (``common.PRESETS``,
or ``NAME=k=v,...``); a preset with RK4 times the whole step only (RK4 runs ``forward`` four
times: the same stages).

Part 2, ``--envs-sweep E ...``: 8 Ants (``--sweep-pop``) in the Ant's own fitted template,
under ``--task`` (walk-ant-v4: RK4 as Gymnasium's), ``env.vmap_step`` (observation, reward,
auto-reset included) for K = ``--sweep-steps`` control steps in one scan, per E: ms per vector
step and env steps/s. It says what many envs a body cost, the parallel recipe's first question.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import jax
import jax.numpy as jnp
from mujoco import mjx
from mujoco.mjx._src import collision_driver, constraint, forward, smooth, solver

from evojax_morph import tasks
import evojax_morph as em
from evojax_morph.body import template as T
from evojax_morph.sim.env import make_env
from evojax_morph import EnvConfig

from common import device_line, make_physics, mixed_genomes, parse_preset, physics_label, versions

STAGES = (
    ("kinematics", smooth.kinematics),
    ("com_pos", smooth.com_pos),
    ("crb", smooth.crb),
    ("factor_m", smooth.factor_m),
    ("collision", collision_driver.collision),
    ("make_constraint", constraint.make_constraint),
    ("transmission", smooth.transmission),
    ("fwd_velocity", forward.fwd_velocity),
    ("fwd_actuation", forward.fwd_actuation),
    ("fwd_acceleration", forward.fwd_acceleration),
    ("solve", solver.solve),
    ("integrate", forward.euler),
)


def written(stage):
    """``stage`` (m, d) -> d as (m, d) -> the leaves of its output that it wrote (an unchanged
    leaf is the very input object while tracing), so timing it times no copy of the rest."""
    def f(m, d):
        out = stage(m, d)
        ids = {id(x) for x in jax.tree.leaves(d)}
        return [x for x in jax.tree.leaves(out) if id(x) not in ids]
    return f


def batched(fn, model_axis):
    """fn(m, d) over data (pop, envs, ...); the model batched over pop (axis 0) or one (None)."""
    return jax.vmap(jax.vmap(fn, in_axes=(None, 0)), in_axes=(model_axis, 0))


def median_ms(fn, *args, repeats: int) -> float:
    jax.block_until_ready(fn(*args))  # compile and warm
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        walls.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(walls)


def warm_state(model, model_axis, pop: int, envs: int, warm: int, frame_skip: int):
    """(pop, envs) Data after ``warm`` control steps of uniform random controls in [-1, 1]."""
    def init(m, key):
        return mjx.forward(m, mjx.make_data(m))

    keys = jax.random.split(jax.random.key(0), pop * envs).reshape(pop, envs)
    d = jax.jit(batched(init, model_axis))(model, keys)

    def control(d, key):
        a = jax.random.uniform(key, d.ctrl.shape, minval=-1.0, maxval=1.0)
        d = d.replace(ctrl=a)
        for _ in range(frame_skip):
            d = batched(mjx.step, model_axis)(model, d)
        return d, None

    d, _ = jax.jit(lambda d, ks: jax.lax.scan(control, d, ks))(d, jax.random.split(jax.random.key(1), warm))
    return d


def profile(kind: str, model, model_axis, args, frame_skip: int, euler: bool) -> dict:
    """One side's stage table: {stage: ms} (Euler) and the whole step's ms."""
    d = warm_state(model, model_axis, args.pop, args.envs, args.warm, frame_skip)
    nonfinite = int(jnp.sum(~jnp.all(jnp.isfinite(d.qvel), axis=-1)))
    row = {"population": kind, "nonfinite_envs_after_warm": nonfinite,
           "nv": int(d.qvel.shape[-1]), "nefc": int(d._impl.efc_J.shape[-2]), "ncon": int(d._impl.contact.dist.shape[-1])}
    if euler:
        stages = {}
        for name, stage in STAGES:
            stages[name] = median_ms(jax.jit(batched(written(stage), model_axis)), model, d, repeats=args.repeats)
            d = jax.jit(batched(stage, model_axis))(model, d)
        row["stages_ms"] = stages
        row["sum_of_stages_ms"] = sum(stages.values())
    row["step_ms"] = median_ms(jax.jit(batched(written(mjx.step), model_axis)), model, d, repeats=args.repeats)
    return row


def stage_rows(args) -> list[dict]:
    rows = []
    for label, knobs in args.physics:
        physics = make_physics(knobs)
        cfg = EnvConfig(physics=physics)
        env = make_env(cfg, T.fit(mixed_genomes(args.pop, args.seed) + [em.ant()], cfg.capacity))
        mixed = env.bodies(mixed_genomes(args.pop, args.seed)).model
        plain = mjx.put_model(em.compile_model(em.ant(), physics))
        euler = physics.integrator == "Euler"
        for kind, model, axis in (("mixed-padded", mixed, 0), ("plain-ant", plain, None)):
            t0 = time.perf_counter()
            row = profile(kind, model, axis, args, cfg.frame_skip, euler)
            row.update(config=label, physics=physics_label(physics), template=str(env.spec), P=args.pop,
                       E=args.envs, wall_s=time.perf_counter() - t0)
            rows.append(row)
            print(f"  {label} {kind}: step {row['step_ms']:.2f} ms ({row['wall_s']:.0f} s)", flush=True)
    return rows


def print_stages(rows: list[dict]) -> None:
    by = {(r["config"], r["population"]): r for r in rows if "stages_ms" in r}
    for label in dict.fromkeys(r["config"] for r in rows):
        mixed, plain = by.get((label, "mixed-padded")), by.get((label, "plain-ant"))
        if mixed is None or plain is None:
            continue
        print(f"\nstages of one physics step, {label} ({mixed['physics']}), {mixed['P']} x {mixed['E']} envs; "
              f"ms (share of the sum)")
        print(f"  mixed: nv {mixed['nv']}, nefc {mixed['nefc']}, ncon {mixed['ncon']}, template {mixed['template']}; "
              f"plain Ant: nv {plain['nv']}, nefc {plain['nefc']}, ncon {plain['ncon']}")
        print(f"{'stage':<18}{'mixed ms':>10}{'share':>8}{'ant ms':>10}{'share':>8}{'mixed/ant':>11}")
        sm, sp = mixed["sum_of_stages_ms"], plain["sum_of_stages_ms"]
        for name, _ in STAGES:
            m, p = mixed["stages_ms"][name], plain["stages_ms"][name]
            print(f"{name:<18}{m:>10.3f}{m / sm:>8.1%}{p:>10.3f}{p / sp:>8.1%}{m / p:>11.1f}")
        print(f"{'sum of stages':<18}{sm:>10.3f}{'':>8}{sp:>10.3f}{'':>8}{sm / sp:>11.1f}")
    print("\nwhole physics step (one program), ms; mixed/ant")
    for label in dict.fromkeys(r["config"] for r in rows):
        pair = {r["population"]: r for r in rows if r["config"] == label}
        m, p = pair["mixed-padded"], pair["plain-ant"]
        print(f"  {label:<14}{m['physics']:<26}{m['step_ms']:>9.3f}{p['step_ms']:>9.3f}  "
              f"{m['step_ms'] / p['step_ms']:.2f}x   non-finite envs after warm-up: {m['nonfinite_envs_after_warm']} "
              f"/ {p['nonfinite_envs_after_warm']}")


# -- part 2: the Ants' learning env at E envs a body ----------------------------------------


def sweep_rows(args) -> list[dict]:
    cfg = tasks.get(args.task).default_config()
    env = make_env(cfg, T.grow(None, [em.ant()], cfg.capacity, "fit"))
    bodies = env.bodies([em.ant()] * args.sweep_pop)
    rows = []
    for e in args.envs_sweep:
        keys = jax.random.split(jax.random.key(0), args.sweep_pop * e).reshape(args.sweep_pop, e)
        state = jax.jit(env.vmap_reset)(bodies, keys)

        def rollout(state, key):
            def body(s, k):
                a = jax.random.uniform(k, (args.sweep_pop, e, env.action_size), minval=-1.0, maxval=1.0)
                return env.vmap_step(bodies, s, a), None
            return jax.lax.scan(body, state, jax.random.split(key, args.sweep_steps))[0]

        run = jax.jit(rollout)
        t0 = time.perf_counter()
        jax.block_until_ready(run(state, jax.random.key(1)))
        compile_s = time.perf_counter() - t0
        ms = median_ms(run, state, jax.random.key(2), repeats=max(1, args.repeats // 4)) / args.sweep_steps
        rows.append({"task": args.task, "physics": physics_label(cfg.physics), "P": args.sweep_pop, "E": e,
                     "ms_per_vector_step": ms, "env_steps_per_s": args.sweep_pop * e / ms * 1e3,
                     "first_call_s": compile_s})
        print(f"  {args.task} P={args.sweep_pop} E={e}: {ms:.2f} ms per vector step", flush=True)
    return rows


def print_sweep(rows: list[dict]) -> None:
    if not rows:
        return
    print(f"\n{rows[0]['task']} ({rows[0]['physics']}), {rows[0]['P']} Ants in their own template: one control step "
          f"(5 physics steps, observation, reward, auto-reset)")
    print(f"{'E per body':>11}{'ms / vector step':>18}{'env steps/s':>14}{'x the first E':>15}")
    for r in rows:
        print(f"{r['E']:>11}{r['ms_per_vector_step']:>18.2f}{r['env_steps_per_s']:>14,.0f}"
              f"{r['env_steps_per_s'] / rows[0]['env_steps_per_s']:>15.1f}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--pop", type=int, default=256, help="bodies of the mixed population (and Ants tiled to match)")
    p.add_argument("--envs", type=int, default=32, help="envs per body")
    p.add_argument("--seed", type=int, default=0, help="numpy seed of the mixed population")
    p.add_argument("--physics", type=parse_preset, nargs="+", default=[parse_preset("default")],
                   help="presets (common.PRESETS) or NAME=k=v,...; RK4 ones time the whole step only")
    p.add_argument("--warm", type=int, default=20, help="control steps of random actions before timing")
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--no-stages", action="store_true", help="skip part 1")
    p.add_argument("--envs-sweep", type=int, nargs="*", default=[], help="part 2: envs per body to time")
    p.add_argument("--sweep-pop", type=int, default=8)
    p.add_argument("--sweep-steps", type=int, default=20)
    p.add_argument("--task", default="walk-ant-v4", choices=tasks.names())
    p.add_argument("--json", help="write every row and the run's metadata here")
    args = p.parse_args(argv)
    print(device_line())
    print(versions())
    rows = [] if args.no_stages else stage_rows(args)
    sweep = sweep_rows(args) if args.envs_sweep else []
    if rows:
        print_stages(rows)
    print_sweep(sweep)
    if args.json:
        meta = {"device": device_line(), "versions": versions(), "argv": sys.argv}
        with open(args.json, "w") as f:
            json.dump({"meta": meta, "stages": rows, "envs_sweep": sweep}, f, indent=1, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())
