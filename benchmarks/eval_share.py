"""What the evaluations cost of the wall time, sequential against in lanes (issue 32).

    python benchmarks/eval_share.py --pops 11 --recipe fast            # paper-fast's scale: 11 bodies x 32 envs
    python benchmarks/eval_share.py --pops 10 --recipe faithful        # the paper's recipe: 1 env per body

P Ants (one per seed) in the Ant's own template, the paper's evaluation schedule (10 deterministic
episodes of up to 1,000 steps every 5,000 env steps; ``--eval-every``). In one process, after a first
call of each to compile, it times:

    train   a chunk of training without any evaluation (td3.eval_lanes false)
    eval    the sequential evaluation that follows it (its episodes one step after another)
    lanes   a chunk whose evaluation rides along in lanes (td3.eval_lanes true)
    finish  the generation's tail in lanes: the last evaluations run to their end (an episode)

and prints the evaluation's share of the wall, eval / (train + eval) sequential and
(lanes - train) / lanes in lanes, and the speed-up of a chunk with its evaluation; then the same
over a generation of ``--chunks`` chunks, where lanes pay the tail once (H200, 2026-12-24: paper-fast's
generation 0 spent 165 s after its last chunk, against 22 s a chunk). Timing starts
after the warm-up (``--warmup``, shortened: the update's cost matters here, not what it learns).
Under ``walk`` an episode always lasts 1,000 steps (no termination), the paper's worst case.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from common import build, parse_sets


def timed(fn, state, bodies, repeats: int, chained: bool):
    """(last output, median seconds per call) of ``fn(state, bodies)`` after one call to compile.
    ``chained``: ``fn`` returns (state, ...) and donates its input (the train step does, on a GPU),
    so each call takes the state the previous one returned."""
    import jax
    import numpy as np

    out = jax.block_until_ready(fn(state, bodies))
    times = []
    for _ in range(repeats):
        state = out[0] if chained else state
        t = time.perf_counter()
        out = jax.block_until_ready(fn(state, bodies))
        times.append(time.perf_counter() - t)
    return out, float(np.median(times))


def time_finish(trainer, state, bodies) -> float:
    """Seconds of the generation's tail in lanes: ``finish`` (the evaluations in flight, and the
    one after the last chunk, run to their end: an episode of steps that cannot ride along),
    timed on a state one chunk after a first (compiling) ``finish``."""
    import jax

    state = jax.block_until_ready(trainer.finish_fn(state, bodies))
    state, _ = jax.block_until_ready(trainer.step_fn(state, bodies))
    t = time.perf_counter()
    jax.block_until_ready(trainer.finish_fn(state, bodies))
    return time.perf_counter() - t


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
        (state, _), row[f"{name}_s"] = timed(trainer.step_fn, state, bodies, a.repeats, chained=True)
        if not lanes:
            _, row["eval_s"] = timed(trainer.evaluate_fn, state, bodies, a.repeats, chained=False)
        else:
            row["finish_s"] = time_finish(trainer, state, bodies)
    from evojax_morph.td3.learner import episode_length

    chunk = trainer.vector_steps_per_eval * cfg.num_envs  # env steps per body in a chunk
    seq = row["train_s"] + row["eval_s"]
    n = a.chunks  # a generation: n chunks, then (lanes) the tail
    gen_seq, gen_lanes = n * seq, n * row["lanes_s"] + row["finish_s"]
    row.update(envs=cfg.num_envs, chunk_steps=chunk, lane_slots=max(1, -(-episode_length(env) // trainer.vector_steps_per_eval)),
               share_sequential=row["eval_s"] / seq,
               share_lanes=max(0.0, row["lanes_s"] - row["train_s"]) / row["lanes_s"],
               speedup=seq / row["lanes_s"], agent_steps_per_s_lanes=pop * chunk / row["lanes_s"],
               agent_steps_per_s_sequential=pop * chunk / seq,
               gen_chunks=n, gen_sequential_s=gen_seq, gen_lanes_s=gen_lanes,
               gen_share_sequential=n * row["eval_s"] / gen_seq,
               gen_share_lanes=max(0.0, gen_lanes - n * row["train_s"]) / gen_lanes, gen_speedup=gen_seq / gen_lanes)
    return row


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--pops", type=int, nargs="+", default=[11], help="population sizes (Ants), one row each")
    p.add_argument("--recipe", choices=("fast", "faithful"), default="fast")
    p.add_argument("--task", default="walk", help="the reward (walk: episodes always last 1,000 steps)")
    p.add_argument("--eval-every", type=int, default=5000, help="env steps per body between evaluations")
    p.add_argument("--warmup", type=int, default=5000, help="td3.warmup_steps for the measurement")
    p.add_argument("--chunks", type=int, default=10,
                   help="chunks per generation for the whole-generation columns (paper-fast's generation 0: 10)")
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
          f"{'share lanes':>11} {'speed-up':>8} {'agent-steps/s seq':>17} {'lanes':>9} | {'finish s':>8} "
          f"{'gen share seq':>13} {'lanes':>6} {'gen speed-up':>12}", flush=True)
    rows = []
    for pop in a.pops:
        r = measure(pop, a)
        rows.append(r)
        print(f"{r['pop']:4d} {r['envs']:3d} {r['lane_slots']:2d} {r['train_s']:8.3f} {r['eval_s']:7.3f} "
              f"{r['lanes_s']:8.3f} {r['share_sequential']:9.1%} {r['share_lanes']:11.1%} {r['speedup']:7.2f}x "
              f"{r['agent_steps_per_s_sequential']:17.0f} {r['agent_steps_per_s_lanes']:9.0f} | {r['finish_s']:8.3f} "
              f"{r['gen_share_sequential']:13.1%} {r['gen_share_lanes']:6.1%} {r['gen_speedup']:11.2f}x", flush=True)
        if a.json:
            with open(a.json, "w") as f:
                json.dump({"device": jax.devices()[0].device_kind, "jax": jax.__version__, "args": vars(a),
                           "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
