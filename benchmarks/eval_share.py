"""What the evaluations cost of the wall time, sequential against in lanes (issues 32, 41).

    python benchmarks/eval_share.py --pops 11 --recipe fast            # paper-fast's scale: 11 bodies x 32 envs
    python benchmarks/eval_share.py --pops 10 --recipe faithful        # the paper's recipe: 1 env per body
    python benchmarks/eval_share.py --pops 11 --recipe parallel --task walk-ant-v4 --eval-every 25600 \
        --warmup 2560 --set td3.num_envs=256 --set env.physics.impl=warp   # the paper preset's learner and schedule

P Ants (one a seed) in the Ant's own template, an evaluation (10 deterministic episodes of up to 1,000
steps) every ``--eval-every`` env steps. Timed in one process, after a call of each to compile:
``train`` a chunk without evaluations (td3.eval_lanes false), ``eval`` the sequential evaluation after
it, ``lanes`` a chunk whose evaluation rides along (td3.eval_lanes true), ``finish`` the generation's
tail in lanes (the last evaluations run to their end). Printed: the evaluations' share of the wall,
eval / (train + eval) and (lanes - train) / lanes, and a chunk's speed-up in lanes; then the same over a
generation of ``--chunks`` chunks, where lanes pay the tail once. Timing starts past ``--warmup``
(shortened: the update's cost matters here, not what it learns). Under ``walk`` every episode lasts
1,000 steps, the worst case.
"""

from __future__ import annotations

import argparse
import sys
import time

from common import build, device_line, parse_sets, timed, write_json


def measure(pop: int, a) -> dict:
    """One population size: train and eval sequentially, then in lanes -> one table row."""
    import jax
    import numpy as np

    row = {"pop": pop}
    for lanes in (False, True):
        knobs = {"td3.eval_every": a.eval_every, "td3.warmup_steps": a.warmup, **a.knobs, "td3.eval_lanes": lanes}
        env, trainer, bodies, keys, cfg = build(a.task, a.recipe, "fit", list(range(pop)), knobs)
        bodies = trainer.place(bodies)
        state = trainer.init(keys, bodies)
        while int(np.asarray(state.env_steps).min()) <= a.warmup:  # the timed chunks make updates
            state, _ = trainer.step_fn(state, bodies)
        # a chunk donates its input state (on a GPU): each call takes the last one's
        row["lanes_s" if lanes else "train_s"], _, (state, _), _ = timed(lambda c: trainer.step_fn(c[0], bodies),
                                                                         (state, None), a.repeats)
        if not lanes:
            row["eval_s"] = timed(lambda _: trainer.evaluate_fn(state, bodies), None, a.repeats)[0]
            continue
        state = jax.block_until_ready(trainer.finish_fn(state, bodies))  # compiled, then timed a chunk later
        state, _ = jax.block_until_ready(trainer.step_fn(state, bodies))
        t = time.perf_counter()
        jax.block_until_ready(trainer.finish_fn(state, bodies))
        row["finish_s"] = time.perf_counter() - t
    chunk, seq, n = trainer.vector_steps_per_eval * cfg.num_envs, row["train_s"] + row["eval_s"], a.chunks
    gen_seq, gen_lanes = n * seq, n * row["lanes_s"] + row["finish_s"]
    return {**row, "envs": cfg.num_envs, "chunk_steps": chunk, "share_sequential": row["eval_s"] / seq,
            "share_lanes": max(0.0, row["lanes_s"] - row["train_s"]) / row["lanes_s"], "speedup": seq / row["lanes_s"],
            "agent_steps_per_s_sequential": pop * chunk / seq, "agent_steps_per_s_lanes": pop * chunk / row["lanes_s"],
            "gen_chunks": n, "gen_sequential_s": gen_seq, "gen_lanes_s": gen_lanes,
            "gen_share_sequential": n * row["eval_s"] / gen_seq,
            "gen_share_lanes": max(0.0, gen_lanes - n * row["train_s"]) / gen_lanes, "gen_speedup": gen_seq / gen_lanes}


COLUMNS = (("P", "pop", "4d"), ("E", "envs", "3d"), ("train s", "train_s", "8.3f"), ("eval s", "eval_s", "7.3f"),
           ("lanes s", "lanes_s", "8.3f"), ("share seq", "share_sequential", "9.1%"),
           ("share lanes", "share_lanes", "11.1%"), ("speed-up", "speedup", "8.2f"),
           ("steps/s seq", "agent_steps_per_s_sequential", "11.0f"), ("lanes", "agent_steps_per_s_lanes", "9.0f"),
           ("finish s", "finish_s", "8.3f"), ("gen share seq", "gen_share_sequential", "13.1%"),
           ("lanes", "gen_share_lanes", "6.1%"), ("gen speed-up", "gen_speedup", "12.2f"))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pops", type=int, nargs="+", default=[11], help="population sizes (Ants), one row each")
    p.add_argument("--recipe", choices=("fast", "faithful", "parallel"), default="fast")
    p.add_argument("--task", default="walk", help="the reward (walk: episodes always last 1,000 steps)")
    p.add_argument("--eval-every", type=int, default=5000, help="env steps per body between evaluations")
    p.add_argument("--warmup", type=int, default=5000, help="td3.warmup_steps for the measurement")
    p.add_argument("--chunks", type=int, default=10, help="chunks a generation (paper-fast's generation 0: 10)")
    p.add_argument("--repeats", type=int, default=3, help="timed calls of each program (the median counts)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="a td3.* or env.* field, as parity.py takes it (td3.num_envs=4 for a CPU check)")
    p.add_argument("--json", help="write the rows here too, after each")
    a = p.parse_args(argv)
    a.knobs = parse_sets(p, a.set)
    print(f"{device_line()}\n{a.recipe} recipe, {a.task}, an evaluation every {a.eval_every} env steps; 'gen': a "
          f"generation of {a.chunks} chunks", flush=True)
    print(" ".join(f"{h:>{int(f.split('.')[0].rstrip('d%f'))}}" for h, _, f in COLUMNS), flush=True)
    rows = []
    for pop in a.pops:
        rows.append(measure(pop, a))
        print(" ".join(f"{rows[-1][k]:{f}}" for _, k, f in COLUMNS), flush=True)
        if a.json:  # after each row: a call cut short keeps the rows before
            write_json(a.json, argv, {"args": vars(a), "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
