"""Where one training step's time goes: ours on the Ant's own model against rejax on Brax's Ant.

    python benchmarks/breakdown.py --pop 1 8                    # CPU: ~10 minutes, mostly compiling
    python benchmarks/breakdown.py --pop 1 8 --physics newton1  # our physics at Brax's Ant's solver settings

For each population size P (E = 1, the faithful recipe: one update of batch 256 per env step)
it times, in ms per sequential step of the whole population (the fastest of ``--repeats``
calls of ``--steps`` steps, after a compile call; the whole step is train_throughput.py's row,
``common.measure_train``):

* ``ours``: the whole ``train_chunk`` (collect + update), the Ant in its own fitted template;
* ``ours env``: the env alone, ``env.step`` of the same template under ``lax.scan`` with the
  actor's output replaced by zeros (physics, observation and reward: what collection costs
  beyond the policy);
* ``ours learner``: ``train_chunk`` on ``common.LinearEnv`` at the Ant's observation
  and action sizes (the env is a few vector ops, so this is the learner: sampling, critic and
  delayed actor steps, Adam, Polyak, the non-finite guards);
* ``ours learner @27``: the same at Brax's Ant's observation size (27), i.e. what the
  observation's size alone costs;
* ``rejax``: rejax_td3.py's ``measure`` (rejax TD3 on Brax's Ant, MJX);
* ``brax env``: Brax's Ant (``brax.envs.get_environment("ant", backend="mjx")``) stepped alone
  under ``lax.scan`` with zero actions.

and XLA's cost analysis of one update of one agent (``common.update_cost``: FLOPs averaged
over a policy-delay cycle) at both observation sizes. The sums need not add up exactly (the
parts are separate programs), but they say which part to work on. Needs the peer extra
(``pip install -e .[peer]``) for the rejax and Brax rows.

``--split E ...`` times instead the massively parallel recipe (``TD3Config.parallel()``) on
``--task`` (default walk-ant-v4, its own physics), ``--pop`` Ants at each E envs a body: the
whole vector step, the env alone (zero actions) and the learner alone on ``LinearEnv`` at the
Ant's sizes, in ms per vector step. ``--set td3.FIELD=VALUE`` changes the recipe (as parity.py).

``--hlo`` adds, per P, the optimised HLO of the two ``train_chunk`` programs (ours, and the
learner on ``LinearEnv``): instructions, fusions, copies and custom calls (LAPACK and the like),
and XLA's FLOPs and bytes for one chunk. Counts do not depend on the machine's load, so they
show on a busy CPU what a change does; the copies tell whether the replay is copied per step
(its bytes would then grow with ``--buffer``).
"""

from __future__ import annotations

import argparse
import re
import time

import evojax_morph  # noqa: F401  (XLA:CPU workarounds)
import jax
import jax.numpy as jnp

from evojax_morph import TD3Config

from common import PRESETS, LinearEnv, linear_bodies, measure_train, population, time_chunks, train_env, update_cost


def time_scan(step, state, steps: int, repeats: int) -> float:
    """ms per step of ``lax.scan(step)`` over ``steps`` steps (compile call first)."""
    run = jax.jit(lambda s: jax.lax.scan(lambda c, _: (step(c), None), s, None, length=steps)[0])
    # committed as jit's outputs are, or the first timed call is another cache entry (a compile)
    state = jax.block_until_ready(run(jax.device_put(state, jax.devices()[0])))
    walls = []
    for _ in range(repeats):
        t = time.perf_counter()
        state = jax.block_until_ready(run(state))
        walls.append(time.perf_counter() - t)
    return 1e3 * min(walls) / steps


def ours_env_ms(env, pop: int, steps: int, repeats: int) -> float:
    bodies = env.bodies(population(pop, "ant"))
    keys = jax.random.split(jax.random.key(0), pop)
    state = env.vmap_reset(bodies, keys[:, None])
    zeros = jnp.zeros((pop, 1, env.action_size))
    return time_scan(lambda s: env.vmap_step(bodies, s, zeros), state, steps, repeats)


def brax_env_ms(pop: int, steps: int, repeats: int) -> float:
    from brax import envs

    env = envs.get_environment("ant", backend="mjx")
    state = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), pop))
    zeros = jnp.zeros((pop, env.action_size))
    return time_scan(lambda s: jax.vmap(env.step)(s, zeros), state, steps, repeats)


def learner_ms(cfg: TD3Config, pop: int, obs: int, act: int, steps: int, repeats: int) -> float:
    env = LinearEnv(observation_size=obs, action_size=act)
    bodies = linear_bodies(pop, act)
    _, _, _, _, walls = time_chunks(env, cfg, bodies, steps, repeats)
    return 1e3 * min(walls) / steps


_INSTRUCTION = re.compile(r"^\s*(ROOT\s+)?%?[\w.\-]+ = ")


def hlo_stats(env, cfg: TD3Config, bodies, steps: int) -> dict:
    """Counts of the optimised HLO of ``train_chunk`` over ``bodies`` and XLA's cost of a call."""
    chunk, state, *_ = time_chunks(env, cfg, bodies, steps, 0)
    compiled = chunk.lower(state, bodies).compile()
    lines = [ln for ln in compiled.as_text().splitlines() if _INSTRUCTION.match(ln)]
    ca = compiled.cost_analysis()
    ca = ca[0] if isinstance(ca, (list, tuple)) else ca
    count = lambda op: sum(1 for ln in lines if re.search(rf"\s{op}\(", ln))  # noqa: E731
    return {"instructions": len(lines), "fusions": count("fusion"), "copies": count("copy"),
            "custom-calls": count("custom-call"), "MFLOP": float(ca["flops"]) / 1e6,
            "MB": float(ca.get("bytes accessed", float("nan"))) / 1e6}


def print_hlo(env, cfg: TD3Config, pop: int, steps: int) -> None:
    obs, act = env.observation_size, env.action_size
    programs = {"ours": (env, env.bodies(population(pop, "ant"))),
                "learner": (LinearEnv(observation_size=obs, action_size=act),
                            linear_bodies(pop, act))}
    cols = ("instructions", "fusions", "copies", "custom-calls", "MFLOP", "MB")
    print(f"  optimised HLO of train_chunk ({steps} vector steps, P = {pop}):")
    print(f"  {'program':>8} " + " ".join(f"{c:>12}" for c in cols))
    for name, (e, bodies) in programs.items():
        st = hlo_stats(e, cfg, bodies, steps)
        print(f"  {name:>8} " + " ".join(f"{st[c]:>12.0f}" for c in cols), flush=True)


def split_rows(task: str, pop: int, envs: list[int], knobs: dict, steps: int, repeats: int) -> None:
    """The parallel recipe's vector step split into env and learner, per E (``--split``)."""
    from common import build

    print(f"{'E':>6} {'whole':>8} {'env':>8} {'learner':>8} {'compile s':>9}   ms per vector step of {pop} "
          f"Ants on {task}, TD3Config.parallel() {knobs or ''}", flush=True)
    for e in envs:
        env, _, bodies, _, cfg = build(task, "parallel", "fit", list(range(pop)), {**knobs, "num_envs": e})
        cfg = cfg.replace(warmup_steps=0)  # timed chunks update from their first step
        _, _, _, compile_s, walls = time_chunks(env, cfg, bodies, steps, repeats)
        whole = 1e3 * min(walls) / steps
        state = env.vmap_reset(bodies, jax.random.split(jax.random.key(0), pop * e).reshape(pop, e))
        zeros = jnp.zeros((pop, e, env.action_size))
        env_ms = time_scan(lambda s: env.vmap_step(bodies, s, zeros), state, steps, repeats)
        lrn = learner_ms(cfg, pop, env.observation_size, env.action_size, steps, repeats)
        print(f"{e:>6} {whole:>8.2f} {env_ms:>8.2f} {lrn:>8.2f} {compile_s:>9.1f}", flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pop", type=int, nargs="+", default=[1, 8])
    p.add_argument("--steps", type=int, default=200, help="vector steps per timed call (ours)")
    p.add_argument("--rejax-steps", type=int, default=1000, help="env steps per agent per timed rejax call")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--buffer", type=int, default=50_000, help="replay per agent, both sides")
    p.add_argument("--physics", default="default", choices=sorted(PRESETS), help="our physics (common.PRESETS)")
    p.add_argument("--no-rejax", action="store_true", help="only our rows (no peer extra needed)")
    p.add_argument("--hlo", action="store_true", help="also the optimised HLO's counts of our two programs, per P")
    p.add_argument("--split", type=int, nargs="+", metavar="E", help="the parallel recipe at E envs a body")
    p.add_argument("--task", default="walk-ant-v4", help="--split's task")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help="--split's recipe")
    a = p.parse_args()
    if a.split:
        from common import parse_sets

        for pop in a.pop:
            split_rows(a.task, pop, a.split, parse_sets(p, a.set), a.steps, a.repeats)
        return

    cfg = TD3Config(warmup_steps=0, num_envs=1, buffer_size=a.buffer)
    env = train_env("ant", None, a.pop, PRESETS[a.physics] or None)
    obs, act = env.observation_size, env.action_size
    print(f"device: {jax.default_backend()} | jax {jax.__version__} | our physics {a.physics} "
          f"(Ant template nv {env.layout.nv}, observation {obs}, action {act}) | buffer {a.buffer}")
    flops = {n: update_cost(cfg, n, act)["flops"] / 1e6 for n in (obs, 27)}
    print(f"one update of one agent (XLA cost analysis): {flops[obs]:.1f} MFLOP at observation {obs}, "
          f"{flops[27]:.1f} at 27 ({flops[obs] / flops[27]:.2f}x)")
    print(f"{'P':>4} {'ours':>8} {'ours env':>9} {'learner':>8} {'lrn @27':>8} {'rejax':>8} {'brax env':>9} "
          f"{'x rejax':>8}   ms per sequential step of all P bodies")
    for pop in a.pop:
        row = {"ours": measure_train(env, cfg, pop, a.steps, "ant")["seq_step_ms"]}  # train_throughput's own row
        row["ours env"] = ours_env_ms(env, pop, a.steps, a.repeats)
        row["learner"] = learner_ms(cfg, pop, obs, act, a.steps, a.repeats)
        row["lrn @27"] = learner_ms(cfg, pop, 27, act, a.steps, a.repeats)
        if not a.no_rejax:
            import rejax_td3  # needs the peer extra; --no-rejax runs without it

            row["rejax"] = rejax_td3.measure(pop, a.rejax_steps, 1, a.buffer, repeats=a.repeats)["seq_step_ms"]
            row["brax env"] = brax_env_ms(pop, a.steps, a.repeats)
        cells = " ".join(f"{row[k]:>{w}.2f}" if k in row else f"{'-':>{w}}"
                         for k, w in (("ours", 8), ("ours env", 9), ("learner", 8), ("lrn @27", 8),
                                      ("rejax", 8), ("brax env", 9)))
        ratio = f"{row['rejax'] / row['ours']:>8.2f}" if "rejax" in row else f"{'-':>8}"
        print(f"{pop:>4} {cells} {ratio}", flush=True)
        if a.hlo:
            print_hlo(env, cfg, pop, a.steps)


if __name__ == "__main__":
    main()
