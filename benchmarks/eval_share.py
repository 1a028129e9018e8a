"""What the evaluations cost of the wall time, sequential against in lanes (issues 32, 41).

    python benchmarks/eval_share.py --pops 11 --recipe parallel --task walk-ant-v4 --eval-every 25600 \
        --warmup 2560 --set td3.num_envs=256 --set env.physics.impl=warp   # the paper preset's schedule

P Ants (one a seed) in their own template, an evaluation every ``--eval-every`` env steps, each program
timed past ``--warmup`` after a call to compile (the median of 3): ``train`` a chunk, ``eval`` the
sequential evaluation after it, ``lanes`` a chunk whose evaluation rides along, ``finish`` the tail in
lanes. The row: the evaluations' share and a chunk's speed-up in lanes, then over ``--chunks`` chunks.
"""

from __future__ import annotations

import argparse
import sys
import time

import jax
import numpy as np

from common import build, device_line, parse_sets, timed, write_json


def measure(pop: int, a) -> dict:
    """One population size: train and eval sequentially, then in lanes -> one row."""
    row = {"pop": pop}
    for lanes in (False, True):
        knobs = {"td3.eval_every": a.eval_every, "td3.warmup_steps": a.warmup, **a.knobs,
                 "td3.eval_lanes": lanes}
        _, trainer, bodies, keys, cfg = build(a.task, a.recipe, "fit", list(range(pop)), knobs)
        state = trainer.init(keys, bodies)
        while int(np.asarray(state.env_steps).min()) <= a.warmup:  # the timed chunks make updates
            state, _ = trainer.step_fn(state, bodies)
        # a chunk donates its input state (on a GPU): each call takes the last one's
        step = lambda c: trainer.step_fn(c[0], bodies)  # noqa: E731
        row["lanes_s" if lanes else "train_s"], _, (state, _), _ = timed(step, (state, None), 3)
        if not lanes:
            row["eval_s"] = timed(lambda _: trainer.evaluate_fn(state, bodies), None, 3)[0]
            continue
        state = jax.block_until_ready(trainer.finish_fn(state, bodies))  # compiled, then timed a chunk later
        state, _ = jax.block_until_ready(trainer.step_fn(state, bodies))
        t = time.perf_counter()
        jax.block_until_ready(trainer.finish_fn(state, bodies))
        row["finish_s"] = time.perf_counter() - t
    seq, lane, n = row["train_s"] + row["eval_s"], row["lanes_s"], a.chunks
    gen_seq, gen_lanes = n * seq, n * lane + row["finish_s"]  # a generation: lanes pay the tail once
    chunk = cfg.vector_steps_per_eval * cfg.num_envs  # env steps a body
    return {**row, "envs": cfg.num_envs, "chunk_steps": chunk, "share_sequential": row["eval_s"] / seq,
            "share_lanes": max(0.0, lane - row["train_s"]) / lane, "speedup": seq / lane,
            "agent_steps_per_s_sequential": pop * chunk / seq, "agent_steps_per_s_lanes": pop * chunk / lane,
            "gen_share_sequential": n * row["eval_s"] / gen_seq, "gen_speedup": gen_seq / gen_lanes,
            "gen_share_lanes": max(0.0, gen_lanes - n * row["train_s"]) / gen_lanes}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pops", type=int, nargs="+", default=[11], help="population sizes (Ants), one row each")
    p.add_argument("--recipe", choices=("fast", "faithful", "parallel"), default="fast")
    p.add_argument("--task", default="walk", help="the reward (walk: episodes always last 1,000 steps)")
    p.add_argument("--eval-every", type=int, default=5000, help="env steps per body between evaluations")
    p.add_argument("--warmup", type=int, default=5000, help="td3.warmup_steps for the measurement")
    p.add_argument("--chunks", type=int, default=10, help="chunks a generation (paper-fast's gen 0: 10)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="a td3.* or env.* field, as parity.py takes it (td3.num_envs=4 for a CPU check)")
    p.add_argument("--json", help="write the rows here too, after each")
    a = p.parse_args(argv)
    a.knobs = parse_sets(p, a.set)
    print(f"{device_line()}\n{a.recipe} recipe, {a.task}, an evaluation every {a.eval_every} env steps; "
          f"'gen': a generation of {a.chunks} chunks", flush=True)
    rows = []
    for pop in a.pops:
        rows.append(measure(pop, a))
        print(", ".join(f"{k} {v:.4g}" for k, v in rows[-1].items()), flush=True)  # shares as fractions
        if a.json:  # after each row: a call cut short keeps the rows before
            write_json(a.json, argv, {"args": vars(a), "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
