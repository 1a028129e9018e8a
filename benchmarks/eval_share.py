"""What the evaluations cost of the wall time, sequential against in lanes (issue 32).

    python benchmarks/eval_share.py --pops 11 --recipe fast            # paper-fast's scale: 11 bodies x 32 envs
    python benchmarks/eval_share.py --pops 10 --recipe faithful        # the paper's recipe: 1 env per body

P Ants (one per seed) in the Ant's own template, the paper's evaluation schedule (10 deterministic
episodes of up to 1,000 steps every 5,000 env steps; ``--eval-every``). In one process, after a first
call of each to compile, it times:

    train   a chunk of training without any evaluation (td3.eval_lanes false)
    eval    the sequential evaluation that follows it (its episodes one step after another)
    lanes   a chunk whose evaluation rides along in lanes (td3.eval_lanes true)

and prints the evaluation's share of the wall, eval / (train + eval) sequential and
(lanes - train) / lanes in lanes, and the speed-up of a chunk with its evaluation. Timing starts
after the warm-up (``--warmup``, shortened: the update's cost matters here, not what it learns).
Under ``walk`` an episode always lasts 1,000 steps (no termination), the paper's worst case.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # the other benchmarks

from parity import build, parse_sets  # noqa: E402


def timed(fn, *args, repeats: int):
    """(last output, median seconds per call) of ``fn(*args)`` after one call to compile."""
    import jax
    import numpy as np

    out = jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t)
    return out, float(np.median(times))


def past_warmup(trainer, state, bodies, warmup: int):
    """Chunks until every body has passed the warm-up, so the timed chunks make updates."""
    import numpy as np

    while int(np.asarray(state.env_steps).min()) <= warmup:
        state, _ = trainer.step_fn(state, bodies)
    return state


def measure(pop: int, a) -> dict:
    """One population size: the three programs timed -> one table row."""
    knobs = {"td3.eval_every": a.eval_every, "td3.warmup_steps": a.warmup, **a.knobs}
    row = {"pop": pop}
    for lanes in (False, True):
        env, trainer, bodies, keys, cfg = build(a.task, a.recipe, "fit", list(range(pop)),
                                                {**knobs, "td3.eval_lanes": lanes})
        bodies = trainer.place(bodies)
        state = past_warmup(trainer, trainer.init(keys, bodies), bodies, a.warmup)
        name = "lanes" if lanes else "train"
        (state, _), row[f"{name}_s"] = timed(trainer.step_fn, state, bodies, repeats=a.repeats)
        if not lanes:
            _, row["eval_s"] = timed(trainer.evaluate_fn, state, bodies, repeats=a.repeats)
    from evojax_morph.td3.learner import episode_length

    chunk = trainer.vector_steps_per_eval * cfg.num_envs  # env steps per body in a chunk
    seq = row["train_s"] + row["eval_s"]
    row.update(envs=cfg.num_envs, chunk_steps=chunk, lane_slots=max(1, -(-episode_length(env) // trainer.vector_steps_per_eval)),
               share_sequential=row["eval_s"] / seq,
               share_lanes=max(0.0, row["lanes_s"] - row["train_s"]) / row["lanes_s"],
               speedup=seq / row["lanes_s"], agent_steps_per_s_lanes=pop * chunk / row["lanes_s"],
               agent_steps_per_s_sequential=pop * chunk / seq)
    return row


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--pops", type=int, nargs="+", default=[11], help="population sizes (Ants), one row each")
    p.add_argument("--recipe", choices=("fast", "faithful"), default="fast")
    p.add_argument("--task", default="walk", help="the reward (walk: episodes always last 1,000 steps)")
    p.add_argument("--eval-every", type=int, default=5000, help="env steps per body between evaluations")
    p.add_argument("--warmup", type=int, default=5000, help="td3.warmup_steps for the measurement")
    p.add_argument("--repeats", type=int, default=3, help="timed calls of each program (the median counts)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="a td3.* or env.* field, as parity.py takes it (e.g. td3.num_envs=4 for a CPU check)")
    p.add_argument("--json", help="write the rows here too")
    a = p.parse_args(argv)
    a.knobs = parse_sets(p, a.set)
    import jax

    print(f"jax {jax.__version__} on {jax.devices()[0].device_kind}; {a.recipe} recipe, {a.task}, "
          f"an evaluation every {a.eval_every} env steps", flush=True)
    print(f"{'P':>4} {'E':>3} {'K':>2} {'train s':>8} {'eval s':>7} {'lanes s':>8} {'share seq':>9} "
          f"{'share lanes':>11} {'speed-up':>8} {'agent-steps/s seq':>17} {'lanes':>9}", flush=True)
    rows = []
    for pop in a.pops:
        r = measure(pop, a)
        rows.append(r)
        print(f"{r['pop']:4d} {r['envs']:3d} {r['lane_slots']:2d} {r['train_s']:8.3f} {r['eval_s']:7.3f} "
              f"{r['lanes_s']:8.3f} {r['share_sequential']:9.1%} {r['share_lanes']:11.1%} {r['speedup']:7.2f}x "
              f"{r['agent_steps_per_s_sequential']:17.0f} {r['agent_steps_per_s_lanes']:9.0f}", flush=True)
        if a.json:
            with open(a.json, "w") as f:
                json.dump({"device": jax.devices()[0].device_kind, "jax": jax.__version__, "args": vars(a),
                           "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
