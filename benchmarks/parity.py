"""Learning parity: the Ant, the same TD3 settings and env steps as independent TD3s.

    python benchmarks/parity.py ours --task walk --steps 200000 --seeds 0 1 2     # grows over several runs
    python benchmarks/parity.py ours --task walk-ant-v4 --recipe parallel --seeds 0 1 2 3 4 5 6 7 \
        --steps 20000000 --max-wall 480 --save-every 0                           # 1024 envs a body (issue 39)
    python benchmarks/parity.py compare --task walk                               # the table + verdicts
    python benchmarks/parity.py share --seeds 0 1 2 3 4 5 6 7 8 9 10 --recipe fast  # evaluations' share

``ours`` trains every seed's Ant in one batch (side ``ours``, ``ours-fast`` or ``ours-parallel``)
and writes into ``--out`` (default ``benchmarks/parity/<task>``) after every chunk the curves,
``<side>_ant_seedS.csv`` (``step,eval_return,fitness_return,wall_s``, a row per evaluation, t = 0
included), and ``<side>_run/``, a one-generation run directory of the actors (row K: the K-th seed)
that ``python -m evojax_morph render`` draws and replays; every ``--save-every`` evaluations the
whole TrainState (``<side>_state.npz``), which a later call with a larger ``--steps`` continues.
``compare`` prints each side's seed-mean and range at every evaluation step, then per peer the
verdict by a rule fixed in advance (:func:`verdict`); the blocks of ``benchmarks/RESULTS.md`` that
quote it are written by ``benchmarks/results_doc.py``. ``share`` times what the evaluations cost of
the wall, sequential against in lanes (:func:`run_share`). benchmarks/README.md, "parity.py", says more.
"""

from __future__ import annotations

import argparse
import csv
import glob
import os
import sys
import time

import numpy as np

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "parity")
TASKS = ("walk", "walk-ant-v5", "walk-ant-v4")
RECIPES = ("faithful", "fast", "parallel")
PEERS = ("reference", "sb3")  # outside the project's TD3 (peers.py reference is a separate PyTorch loop)
LAST = 3  # evaluations in the verdict's window
# The verdict's rule, fixed before the curves are read (issue 31). A side has LEARNED when its
# seed-mean over the window beats its own t = 0 seed-mean by LEARN_MARGIN (reward per episode:
# under `walk` about a third of the per-episode spread of the trained seeds, under the healthy-
# reward tasks a quarter of the t = 0 score of ~1000). Two sides that both learned are at PARITY
# when their seed-means over the window differ by at most EQUIV x the peer's gain over its t = 0.
WARMUP = 25_000  # env steps of random actions before TD3's first update, on every side
LEARN_MARGIN = {"walk": 25.0, "walk-ant-v5": 250.0, "walk-ant-v4": 250.0}
EQUIV = 0.2
# compare --column: the return a curve is read from. The fitness return is on the paper's
# reward's scale (no healthy term: about 0 untrained), so it takes walk's margin.
COLUMNS = ("eval_return", "fitness_return")
CHECK_KNOBS = ("warmup_steps", "eval_every", "eval_episodes", "episode_length", "buffer_size")


# -- our side (its env, trainer, bodies and keys: common.build) ---------------------------


def write_curves(out_dir: str, side: str, seeds: list[int], h, walls: list[float]) -> None:
    """Per seed ``<side>_ant_seedS.csv`` of the history ``h`` (host arrays (seeds, evals)), atomically."""
    for k, s in enumerate(seeds):
        path = os.path.join(out_dir, f"{side}_ant_seed{s}.csv")
        with open(path + ".tmp", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["step", "eval_return", "fitness_return", "wall_s"])
            for j in range(int(h.count[k])):  # the history's returns are the fitness ones (env.fitness)
                w.writerow([int(h.steps[k, j]), f"{h.train_returns[k, j]:.4f}", f"{h.returns[k, j]:.4f}",
                            f"{walls[j]:.3f}"])
        os.replace(path + ".tmp", path)


def write_run(run_dir: str, env_cfg, cfg, spec, state) -> None:
    """A one-generation run directory of the Ant, a row per seed, which the package's ``render``
    reads as a run's: the actors of ``state`` (its agent's parameters and, with ``td3.obs_norm``,
    the observation statistics they read through: a few MB where the state with its replay is GBs),
    its evaluations, and as fitness the last training return (render's default: the best seed)."""
    import jax

    import evojax_morph as em
    from evojax_morph.store import generation, run_config
    from evojax_morph.store.rundir import ROLE_ANT

    h, agent = jax.device_get((state.history, state.agent))
    count = np.asarray(h.count)
    n, k = len(count), int(count.max())
    if k == 0:  # eval_lanes: the t = 0 evaluations end in a later chunk; until then nothing to replay
        return
    actors = {"/".join(str(p.key) for p in path): np.asarray(x)
              for path, x in jax.tree_util.tree_leaves_with_path(agent.actor_params)}  # params/mlp/...
    if agent.obs_stats is not None:
        actors |= {generation.OBS_MEAN: agent.obs_stats.mean, generation.OBS_STD: agent.obs_stats.std}
    train, returns, steps = (np.where(np.arange(k) < count[:, None], np.asarray(x, np.float64)[:, :k], np.nan)
                             for x in (h.train_returns, h.returns, h.steps))
    run_config.write_config(run_dir, {"env": env_cfg, "td3": cfg, "evolve": {}, "run": {"seed": 0}})
    generation.write_generation(run_dir, generation.GenerationRecord(
        0, [em.ant()] * n, train[np.arange(n), count - 1], [ROLE_ANT] * n, returns, steps,
        [{"index": i, "parents": [], "ops": []} for i in range(n)], template=spec, actors=actors,
        train_curves=train), env_cfg.physics)


def resume(path: str, fresh_state, meta: dict, eval_every: int):
    """(state, walls: the wall clock at t = 0 and after each evaluation chunk done) of the state
    saved at ``path``; SystemExit when it was trained with other settings than ``meta``'s."""
    from evojax_morph.store import paused

    state, saved = paused.load(path, fresh_state)
    mismatch = {k: (saved.get(k), v) for k, v in meta.items() if saved.get(k) != v}
    if mismatch:
        raise SystemExit(f"error: {path} was trained with other settings {mismatch} (saved, now); "
                         "--fresh starts over")
    done = len(saved["walls"]) - 1
    print(f"resumed {path}: {done} evaluations done ({done * eval_every} env steps), "
          f"{saved['walls'][-1]:.0f} s of training so far", flush=True)
    return state, saved["walls"]


def progress(h, m: dict) -> str:
    """A chunk's line: its env steps, the latest evaluation that ended (with eval_lanes, of the
    policy at the chunk's start), and the chunk's own learning without the lanes' lag: Q1 of the
    sampled batches beside the return of the training episodes that ended in it (``m``: the
    chunk's metrics, one per seed)."""
    last, (q1, ret) = int(h.count[0]) - 1, (np.round(np.asarray(m[k]), 0) for k in ("q1", "train_return"))
    latest = (f"return at step {int(h.steps[0, last])} {np.round(h.returns[:, last], 1)}" if last >= 0
              else "no evaluation ended yet")
    return f"env steps {int(np.asarray(m['env_steps']).max())}, {latest}; Q1 {q1}, training return {ret}"


def run_ours(a, knobs: dict) -> int:
    """Train (or continue) our side to ``a.steps`` env steps per seed (``a``: ours' options); 0 when
    it got there, 3 when ``--max-wall`` stopped it first (run it again to continue). The state is
    saved every ``--save-every`` evaluations and at the end (0: never, e.g. a GPU call whose disk is
    gone after)."""
    import jax
    from common import build, configs  # JAX and the package: not imported by compare

    from evojax_morph.body import mjx_warp
    from evojax_morph.store import paused

    t_start, out_dir = time.time(), a.out or os.path.join(HERE, a.task)
    env, trainer, bodies, keys, cfg = build(a.task, a.recipe, a.template, a.seeds, knobs)
    env_cfg = configs(a.task, a.recipe, knobs)[0]  # as given: "auto" physics stays auto for a CPU replay
    side = "ours" if a.recipe == "faithful" else f"ours-{a.recipe}"  # the CSVs' and the state's names
    path = os.path.join(out_dir, f"{side}_state.npz")
    meta = {"task": a.task, "recipe": a.recipe, "template": a.template, "seeds": a.seeds, "knobs": knobs,
            "spec": str(env.spec), "nv": int(env.layout.nv)}
    evals = -(-a.steps // cfg.eval_every)
    if evals > cfg.history_length:
        raise SystemExit(f"error: --steps {a.steps} needs {evals} evaluations, more than td3.history_length "
                         f"{cfg.history_length}")
    state = trainer.init(keys, bodies)  # evaluates at t = 0 (with lanes: in the first chunk, of this state)
    walls = [time.time() - t_start]
    if os.path.exists(path) and not a.fresh:
        state, walls = resume(path, state, meta, cfg.eval_every)
    done = len(walls) - 1
    print(f"{side} on {a.task}: {len(a.seeds)} Ants in template {env.spec} (nv {env.layout.nv}, observation "
          f"{env.observation_size}, action {env.action_size}), {evals} evaluations of {cfg.eval_every} steps",
          flush=True)
    offset = walls[-1] - (time.time() - t_start)  # a resumed run's clock continues the saved one

    def write(state):  # the curves and the run directory of the actors, after every chunk
        h = jax.device_get(state.history)
        os.makedirs(out_dir, exist_ok=True)
        write_curves(out_dir, side, a.seeds, h, walls)
        write_run(os.path.join(out_dir, f"{side}_run"), env_cfg, cfg, env.spec, state)
        return h

    # as train_cohort: under Warp, Python collects only between the programs (a resumed Warp run)
    with mjx_warp.PausedGc(getattr(env, "warp", False)) as gc_pause:
        chunk_s = []
        for i in range(done, evals):
            # the first chunk's time holds the compile: judge by the later ones once there are some
            late = max(chunk_s[1:] or chunk_s, default=0.0)
            if a.max_wall is not None and chunk_s and time.time() - t_start + late > a.max_wall:
                print(f"stopped by --max-wall {a.max_wall:g}: {i}/{evals} evaluations; run again to continue")
                break
            t = time.time()
            state, m = trainer.step(state, bodies)
            if i + 1 == evals:  # eval_lanes: the evaluation after the last chunk (a no-op otherwise)
                state = trainer.finish(state, bodies)
            walls.append(time.time() - t_start + offset)
            h = write(state)
            if a.save_every and (i + 1 - done) % a.save_every == 0:
                paused.save(path, state, {**meta, "walls": walls})
            chunk_s.append(time.time() - t)
            print(f"chunk {i + 1}/{evals}: {progress(h, m)} ({walls[-1]:.0f} s)", flush=True)
            gc_pause.between(m)
    if a.save_every and (len(walls) - 1 - done) % a.save_every:  # the last chunks, not saved yet
        paused.save(path, state, {**meta, "walls": walls})
    if done >= evals:
        print(f"{side}: already at {done * cfg.eval_every} env steps", flush=True)
    return 3 if len(walls) - 1 < evals else 0


# -- the evaluations' share of the wall (issues 32, 41; eval_share.py until 2026-12-25) -------------


def run_share(a, knobs: dict) -> int:
    """``share``: the seeds' Ants as ``ours`` builds them, an evaluation every td3.eval_every env
    steps, each program timed past td3.warmup_steps after a call to compile (the median of 3):
    ``train`` a chunk, ``eval`` the sequential evaluation after it, ``lanes`` a chunk whose
    evaluation rides along, ``finish`` the lanes' tail (once a generation). Prints (and --json
    writes) the row: the evaluations' share and a chunk's speed-up in lanes."""
    import jax
    from common import build, device_line, timed, write_json

    print(f"{device_line()}\n{a.recipe} recipe, {a.task}, {len(a.seeds)} Ants, {knobs}", flush=True)
    row = {"pop": len(a.seeds)}
    for lanes in (False, True):
        lanes_knobs = knobs | {"eval_lanes": lanes}
        _, trainer, bodies, keys, cfg = build(a.task, a.recipe, a.template, a.seeds, lanes_knobs)
        state = trainer.init(keys, bodies)
        while int(np.asarray(state.env_steps).min()) <= cfg.warmup_steps:  # the timed chunks make updates
            state, _ = trainer.step_fn(state, bodies)
        # a chunk donates its input state (on a GPU): each call takes the last one's
        step = lambda c: trainer.step_fn(c[0], bodies)  # noqa: E731
        row["lanes_s" if lanes else "train_s"], _, (state, _), _ = timed(step, (state, None), 3)
        if not lanes:
            row["eval_s"] = timed(lambda _: trainer.evaluate_fn(state, bodies), None, 3)[0]
    # the lanes' tail (finish donates the state too): compiled on one chunk's state, timed on the next's
    state, _ = jax.block_until_ready(trainer.step_fn(trainer.finish_fn(state, bodies), bodies))
    t = time.perf_counter()
    jax.block_until_ready(trainer.finish_fn(state, bodies))
    row["finish_s"], seq, lane = time.perf_counter() - t, row["train_s"] + row["eval_s"], row["lanes_s"]
    pop, chunk = row["pop"], cfg.vector_steps_per_eval * cfg.num_envs  # a chunk's env steps a body
    row |= {"envs": cfg.num_envs, "chunk_steps": chunk, "share_sequential": row["eval_s"] / seq,
            "share_lanes": max(0.0, lane - row["train_s"]) / lane, "speedup": seq / lane,
            "agent_steps_per_s_sequential": pop * chunk / seq, "agent_steps_per_s_lanes": pop * chunk / lane}
    print(", ".join(f"{k} {v:.4g}" for k, v in row.items()), flush=True)  # shares as fractions
    if a.json:
        write_json(a.json, None, {"knobs": knobs, "rows": [row]})
    return 0


# -- comparing the sides' curves ----------------------------------------------------------


def read(side: str, directory: str, column: str = "eval_return") -> dict[int, dict[int, float]]:
    """{seed: {step: return}} from ``{side}_ant_seed*.csv``'s ``column``; a file without it is left out."""
    out = {}
    for path in sorted(glob.glob(os.path.join(directory, f"{side}_ant_seed*.csv"))):
        with open(path) as f:
            rows = csv.DictReader(f)
            seed = int(path.rsplit("seed", 1)[1].split(".")[0])
            if column in (rows.fieldnames or ()):
                out[seed] = {int(r["step"]): float(r[column]) for r in rows}
    return out


def sides_in(directory: str) -> list[str]:
    found = glob.glob(os.path.join(directory, "*_ant_seed*.csv"))
    names = {os.path.basename(p).split("_ant_seed")[0] for p in found}
    order = ["ours", "ours-fast", *PEERS]
    return sorted(names, key=lambda n: (order.index(n) if n in order else len(order), n))


def common_steps(curves: list[dict[int, dict[int, float]]]) -> list[int]:
    sets = [set(c) for d in curves for c in d.values()]
    return sorted(set.intersection(*sets)) if sets else []


def window_of(data: dict[str, dict]) -> list[int]:
    """One window for every side: the last LAST evaluation steps that every seed of ours and of
    the main peers (PEERS) has. A diagnostic peer that ends before it is judged "too short"."""
    main = [d for n, d in data.items() if n.startswith("ours") or n in PEERS] or list(data.values())
    return common_steps(main)[-LAST:]


def gain(side: dict[int, dict[int, float]], window: list[int]) -> tuple[float, float]:
    """(seed-mean over ``window``, that minus the side's untrained score): the untrained score is
    the seed-mean of its evaluations before WARMUP env steps (t = 0 and the warm-up's, which
    every side makes with its initial policy; SB3's seed 0 under walk has no t = 0 row)."""
    mean = float(np.mean([np.mean([c[t] for t in window]) for c in side.values()]))
    untrained = float(np.mean([np.mean([v for t, v in c.items() if t < WARMUP]) for c in side.values()]))
    return mean, mean - untrained


def verdict(ours: dict, peer: dict, task: str = "walk", window: list[int] | None = None) -> tuple[str, str]:
    """(word, the line that says why) by the rule stated in advance (module docstring):

    * ``not learned``: ours' seed-mean over the window beats its own t = 0 by less than
      LEARN_MARGIN[task] (a curve held flat at its t = 0 fails here);
    * ``peer not learned``: the same for the peer (then no parity can be told);
    * ``parity`` when |ours - peer| <= EQUIV x the peer's gain over its own t = 0, else
      ``below`` or ``above`` (a symmetric equivalence margin);
    * ``too short`` when fewer than LAST common evaluations (t = 0 among them) exist.

    ``window``: the evaluation steps to average (default the pair's last LAST common ones;
    ``compare`` passes one window for every side)."""
    steps = common_steps([ours, peer])
    window = window or steps[-LAST:]
    if len(window) < LAST or not set(window) <= set(steps):
        return "too short", f"the window {window[:1]}-{window[-1:]} is not in every seed of both"
    if any(min(c) >= WARMUP for side in (ours, peer) for c in side.values()):
        return "too short", f"a seed without an evaluation before {WARMUP} env steps (the untrained score)"
    (o, o_gain), (p, p_gain) = gain(ours, window), gain(peer, window)
    need, margin = LEARN_MARGIN[task], EQUIV * p_gain
    why = (f"steps {window[0]}-{window[-1]}: ours {o:.1f} ({o_gain:+.1f} over untrained), peer {p:.1f} "
           f"({p_gain:+.1f}); parity within +-{max(margin, 0):.1f}")
    if o_gain < need:
        return "not learned", why
    if p_gain < need:
        return "peer not learned", why
    word = "parity" if abs(o - p) <= margin else ("below" if o < p else "above")
    return word, why


def table_cell(side: dict[int, dict[int, float]], step: int) -> str:
    """One side's seed-mean and [min, max] at ``step``, over the seeds that reached it: a side
    still growing (a partial curve) keeps its place in the table, marked with how many of its
    seeds the cell holds, instead of cutting every other side's rows short."""
    v = np.array([c[step] for c in side.values() if step in c])
    if len(v) == 0:
        return f"{'-':>16} {'':>24}"
    of = f" {len(v)}/{len(side)}" if len(v) < len(side) else ""
    return f"{v.mean():16.1f} {f'[{v.min():.1f}, {v.max():.1f}]{of}':>24}"


def shown_path(directory: str) -> str:
    """``directory`` relative to the repository when inside it (output that is the same on
    every checkout, for the blocks of RESULTS.md that benchmarks/results_doc.py writes)."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    rel = os.path.relpath(os.path.abspath(directory), root)
    return directory if rel.startswith("..") else rel


def extent(side: dict[int, dict[int, float]]) -> str:
    """``seeds [0, 1, 2] to 200000 steps`` (``to 190000, 200000, 200000 steps`` where they differ)."""
    ends = [max(c) for _, c in sorted(side.items())]
    to = str(ends[0]) if len(set(ends)) == 1 else ", ".join(map(str, ends))
    return f"seeds {sorted(side)} to {to} steps"


def compare(directory: str, task: str = "walk", table: bool = True, rows=None,
            column: str = "eval_return") -> int:
    """Print the sides' extents, the table (every common step, or ``rows``) and the verdicts, every
    curve read from ``column`` (``fitness_return``: judged by walk's margin)."""
    data = {n: d for n in sides_in(directory) if (d := read(n, directory, column))}  # sides with the column
    if not data:
        print(f"error: no *_ant_seed*.csv with a {column} column in {directory}", file=sys.stderr)
        return 2
    names = list(data)
    if column != "eval_return":
        task = "walk"  # the fitness return is on the paper's reward's scale: walk's margin
        print(column)
    print(f"{shown_path(directory)}: " + ", ".join(f"{n} {extent(d)}" for n, d in data.items()))
    if table:
        print(f"{'step':>7} " + " ".join(f"{n + ' mean':>16} {'[min, max]':>24}" for n in names))
        for t in common_steps([data[names[0]]]):
            if rows is None or t in rows:
                print(f"{t:7d} " + " ".join(table_cell(data[n], t) for n in names))
    window = window_of(data)
    print(f"verdicts over steps {window} for every side: learned = more than {LEARN_MARGIN[task]:g} over its "
          f"untrained score (before {WARMUP} steps); parity = within {EQUIV:g} x the peer's gain")
    for ours in (n for n in names if n.startswith("ours")):
        for peer in (n for n in names if not n.startswith("ours")):
            word, why = verdict(data[ours], data[peer], task, window)
            print(f"{ours} vs {peer}: {word} ({why})")
    return 0


def parser() -> argparse.ArgumentParser:
    """The two commands and their options (the module docstring says what each does)."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    ants = argparse.ArgumentParser(add_help=False)  # what ours and share build by (common.build)
    ants.add_argument("--task", choices=TASKS, default="walk")
    ants.add_argument("--recipe", choices=RECIPES, default="faithful",
                      help="TD3Config(), .fast() or .parallel() (FastTD3's massively parallel recipe)")
    ants.add_argument("--template", choices=("fit", "full", "paper"), default="fit",
                      help="fit: the Ant's own 4x2 template (default); full: the 6x4 capacity template; "
                           "paper: the template the paper preset fits to its generation 0 (5x4, nv 70)")
    ants.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="one Ant each")
    for name in CHECK_KNOBS:  # default: the recipe's (they check the script at tiny sizes)
        ants.add_argument(f"--{name.replace('_', '-')}", type=int, dest=name)
    ants.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                      help="override a td3.* or env.* field of the recipe (VALUE as JSON), e.g. --set "
                           "td3.updates_per_env_step=0.5 --set env.physics.integrator=RK4; repeatable")
    o = sub.add_parser("ours", parents=[ants], help="train (or continue) our side, one Ant per seed at once")
    o.add_argument("--steps", type=int, default=200_000)
    o.add_argument("--out", help="directory of the CSVs, the run directory and the state (default "
                                 "benchmarks/parity/TASK)")
    o.add_argument("--max-wall", type=float, metavar="S", help="stop after the last chunk that ends in S s")
    o.add_argument("--fresh", action="store_true", help="ignore a saved state and start over")
    o.add_argument("--save-every", type=int, default=1, metavar="K",
                   help="save the state every K evaluations and at the end (0: never)")
    e = sub.add_parser("share", parents=[ants], help="the evaluations' share of the wall: sequential, lanes")
    e.add_argument("--json", metavar="PATH", help="write the row")
    c = sub.add_parser("compare", help="print every side and the verdicts")
    c.add_argument("--task", choices=TASKS, default="walk")
    c.add_argument("--dir", help="default benchmarks/parity/TASK")
    c.add_argument("--no-table", dest="table", action="store_false", help="leave out the table")
    c.add_argument("--rows", type=int, nargs="+", metavar="STEP", help="the table at these steps only")
    c.add_argument("--column", choices=COLUMNS, default="eval_return",
                   help="the return compared: the training one, or the fitness one (env.fitness), judged "
                        "by walk's margin; a side without the column is left out")
    return p


def main(argv=None) -> int:
    p = parser()
    a = p.parse_args(argv)
    if a.cmd == "compare":
        return compare(a.dir or os.path.join(HERE, a.task), a.task, a.table, a.rows, a.column)
    from common import parse_sets
    from evojax_morph import ConfigError

    knobs = {k: getattr(a, k) for k in CHECK_KNOBS if getattr(a, k) is not None} | parse_sets(p, a.set)
    try:
        return run_ours(a, knobs) if a.cmd == "ours" else run_share(a, knobs)
    except ConfigError as e:  # a --set of a field that is not one or a value it refuses
        p.error(f"--set: {e}")


if __name__ == "__main__":
    sys.exit(main())
