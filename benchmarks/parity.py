"""Learning parity: the Ant, the same TD3 settings and env steps as independent TD3s.

    python benchmarks/parity.py ours --task walk --steps 200000 --seeds 0 1 2     # grows over several runs
    python benchmarks/parity.py ours --task walk --recipe fast --steps 200000     # FastTD3-style recipe
    python benchmarks/parity.py ours --task walk-ant-v4 --recipe parallel --seeds 0 1 2 3 4 5 6 7 \
        --steps 20000000 --max-wall 480 --save-every 0                           # 1024 envs a body (issue 39)
    python benchmarks/parity.py cohort --preset paper --episode-length 100 --max-wall 480  # issue 41's ratio
    python benchmarks/parity.py compare --task walk                               # the table + verdicts
    python benchmarks/parity.py plot --out parity.png                             # every curve, both rewards
    python benchmarks/parity.py render --dir DIR --out docs/img --name ant-parallel  # a GIF of the best seed's actor
    python benchmarks/parity.py replay --dir DIR --template paper   # the actors on the Ant padded into a template

Curves live in ``benchmarks/parity/<task>/<side>_ant_seedS.csv`` (``step,eval_return,wall_s``,
one row per evaluation, t = 0 included; ours also ``fitness_return``, the same episodes' return
under ``env.fitness``). Ours is ``ours``, ``ours-fast`` or ``ours-parallel`` (``TD3Config()``,
``.fast()``, ``.parallel()``): every seed's Ant in one batch, in the Ant's own fitted template
(``--template fit``: 4 x 2 hinges, nv 14), the 6 x 4 capacity one (``full``) or the one the
``paper`` preset fits to its generation 0 (``paper``: 5 x 4, nv 70, the Ant's there). The peers'
curves (``reference``, ``sb3``, ``sb3-*``) come from peers.py; benchmarks/README.md says which is
which.

``ours`` saves its whole TrainState beside the CSVs (``<side>_state.npz``, git-ignored, PRNG keys
included) every ``--save-every`` evaluations, so a later call with a larger ``--steps`` continues
the same curve; ``--max-wall S`` stops after the last chunk that fits S seconds (exit 3).

``cohort`` times generation 0 of ``train --preset P`` (its evolved bodies and the Ant, in the
template fitted to them) against as many Ants in their own template, both under the preset's env,
``--recipe``'s TD3 and the preset's envs a body: per side ``--chunks`` calls of the trainer's
step, the first holding the compile; it prints ms per vector step and agent-steps/s of the median
later chunk and the ratio mixed / Ants (issue 41: >= 0.5). ``--episode-length 100`` keeps the
lanes' last evaluation within a chunk.

``compare`` prints each side's seed-mean and range at every evaluation step, then per peer the
verdict by a rule fixed in advance over ONE window for every side (the last LAST evaluations all
have): a side whose seed-mean there beats its own untrained score by less than
``LEARN_MARGIN[task]`` has **not learned**; two that learned are at **parity** when their
seed-means differ by at most ``EQUIV`` times the peer's gain, else ours is **below** or
**above**. ``--window LO HI`` adds an exact permutation test over seeds (:func:`window_test`),
``--column fitness_return`` compares the fitness returns (by walk's margin). The blocks of
``benchmarks/RESULTS.md`` that quote it are written by ``benchmarks/results_doc.py``.
"""

from __future__ import annotations

import argparse
import csv
import glob
import json
import os
import sys
import time

import numpy as np

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "parity")
TASKS = ("walk", "walk-ant-v5", "walk-ant-v4")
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
ALIASES = {"fitness_return": ("fitness_return", "paper_return")}  # the SB3 anchors' name for it
# TrainState leaves a state saved before issue 40 lacks, and the saved leaf that holds their value
# (the fitness returns were the training returns then)
SAVED_AS = {".history.train_returns": ".history.returns", ".lanes.fitness_ret": ".lanes.ret"}
CHECK_KNOBS = ("warmup_steps", "eval_every", "eval_episodes", "episode_length", "buffer_size")


def task_dir(out: str | None, task: str) -> str:
    return out or os.path.join(HERE, task)


# ---------------------------------------------------------------------------------------
# Our side (its env, trainer, bodies and keys: common.build)


def save_state(path: str, state, meta: dict) -> None:
    """The whole TrainState (the package's store.paused: the replay cut to its filled rows, PRNG
    keys as their raw data), written atomically."""
    from evojax_morph.store import paused

    paused.save(path, state, meta)


def load_state(path: str, fresh):
    """(state, meta): ``fresh`` with every leaf replaced by the saved one (store.paused.load)."""
    from evojax_morph.store import paused

    return paused.load(path, fresh, SAVED_AS)


def save_actors(path: str, state, meta: dict) -> None:
    """Only what acting needs, leaves (seeds, ...): the actors' parameters and, with
    ``td3.obs_norm``, their observation statistics (a few MB where the whole state with its
    replay is GBs); written atomically. What a GPU call brings back to render the policies."""
    import jax

    agent = jax.device_get(state.agent)
    from evojax_morph.store.paused import named_leaves

    names, leaves = named_leaves({"actor_params": agent.actor_params, "obs_stats": agent.obs_stats})
    tmp = path + ".tmp.npz"
    np.savez(tmp, __meta__=np.array(json.dumps(meta)), **{n: np.asarray(x) for n, x in zip(names, leaves)})
    os.replace(tmp, path)


def write_curves(out_dir: str, side: str, seeds: list[int], state, walls: list[float]) -> None:
    import jax

    h = jax.device_get(state.history)
    os.makedirs(out_dir, exist_ok=True)
    for k, s in enumerate(seeds):
        path = os.path.join(out_dir, f"{side}_ant_seed{s}.csv")
        with open(path + ".tmp", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["step", "eval_return", "fitness_return", "wall_s"])
            for j in range(int(h.count[k])):  # the history's returns are the fitness ones (env.fitness)
                w.writerow([int(h.steps[k, j]), f"{float(h.train_returns[k, j]):.4f}", f"{float(h.returns[k, j]):.4f}",
                            f"{walls[j]:.3f}"])
        os.replace(path + ".tmp", path)


def resume(path: str, fresh_state, meta: dict, eval_every: int):
    """(state, walls: the wall clock at t = 0 and after each evaluation chunk done) of the state
    saved at ``path``; SystemExit when it was trained with other settings than ``meta``'s."""
    state, saved = load_state(path, fresh_state)
    mismatch = {k: (saved.get(k), v) for k, v in meta.items() if saved.get(k) != v}
    if mismatch:
        raise SystemExit(f"error: {path} was trained with other settings {mismatch} (saved, now); --fresh starts over")
    done = len(saved["walls"]) - 1
    print(f"resumed {path}: {done} evaluations done ({done * eval_every} env steps), {saved['walls'][-1]:.0f} s of "
          "training so far", flush=True)
    return state, saved["walls"]


def progress(state, m: dict) -> str:
    """A chunk's line: its env steps, the latest evaluation that ended (with eval_lanes, of the
    policy at the chunk's start), and the chunk's own learning without the lanes' lag: Q1 of the
    sampled batches (a c51 critic's expected value) beside the return of the training episodes
    that ended in it (``m``: the chunk's metrics, one per seed)."""
    import jax

    h = jax.device_get(state.history)
    last = int(h.count[0]) - 1
    latest = (f"return at step {int(h.steps[0, last])} {np.round(h.returns[:, last], 1)}" if last >= 0
              else "no evaluation ended yet")
    q1, ret = (np.round(np.asarray(m[k]), 0) for k in ("q1", "train_return"))
    return f"env steps {int(np.asarray(m['env_steps']).max())}, {latest}; Q1 {q1}, training return {ret}"


def run_ours(task: str, recipe: str, template: str, steps: int, seeds: list[int], out_dir: str,
             max_wall: float | None = None, fresh: bool = False, knobs: dict | None = None,
             save_every: int = 1, fan_in: str = "template") -> int:
    """Train (or continue) our side to ``steps`` env steps per seed; 0 when it got there, 3 when
    ``max_wall`` stopped it first (run it again to continue). The state is saved every
    ``save_every`` evaluations and at the end (0: never, e.g. a GPU call whose disk is gone after).
    ``fan_in`` "body": the first layers drawn by the Ant's own inputs (``common.body_fan_in``)."""
    from common import body_fan_in, build  # JAX and the package: not imported by compare and plot

    from evojax_morph.body import mjx_warp

    t_start = time.time()
    knobs = knobs or {}
    env, trainer, bodies, keys, cfg = build(task, recipe, template, seeds, knobs)
    side = "ours" if recipe == "faithful" else f"ours-{recipe}"  # the CSVs' and the state's names
    path = os.path.join(out_dir, f"{side}_state.npz")
    meta = {"task": task, "recipe": recipe, "template": template, "seeds": seeds, "knobs": knobs,
            "spec": str(env.spec), "nv": int(env.layout.nv)} | ({"fan_in": fan_in} if fan_in != "template" else {})
    evals = -(-steps // cfg.eval_every)
    if evals > cfg.history_length:
        raise SystemExit(f"error: --steps {steps} needs {evals} evaluations, more than td3.history_length "
                         f"{cfg.history_length}")
    state = trainer.init(keys, bodies)  # evaluates at t = 0 (with lanes: in the first chunk, of this state)
    if fan_in == "body":
        state = body_fan_in(state, bodies)
    walls = [time.time() - t_start]
    if os.path.exists(path) and not fresh:
        state, walls = resume(path, state, meta, cfg.eval_every)
    done = len(walls) - 1
    print(f"{side} on {task}: {len(seeds)} Ants in template {env.spec} (nv {env.layout.nv}, observation "
          f"{env.observation_size}, action {env.action_size}), {evals} evaluations of {cfg.eval_every} steps",
          flush=True)
    offset = walls[-1] - (time.time() - t_start)  # a resumed run's clock continues the saved one
    # as train_cohort: under Warp, Python collects only between the programs (a resumed Warp run)
    with mjx_warp.PausedGc(getattr(env, "warp", False)) as gc_pause:
        chunk_s = []
        for i in range(done, evals):
            # the first chunk's time holds the compile: judge by the later ones once there are some
            if max_wall is not None and chunk_s and time.time() - t_start + max(chunk_s[1:] or chunk_s) > max_wall:
                if save_every and (i - done) % save_every:
                    save_state(path, state, {**meta, "walls": walls})
                print(f"stopped by --max-wall {max_wall:g}: {i}/{evals} evaluations; run again to continue", flush=True)
                return 3
            t = time.time()
            state, m = trainer.step(state, bodies)
            if i + 1 == evals:  # eval_lanes: the evaluation after the last chunk (a no-op otherwise)
                state = trainer.finish(state, bodies)
            walls.append(time.time() - t_start + offset)
            write_curves(out_dir, side, seeds, state, walls)
            save_actors(os.path.join(out_dir, f"{side}_actors.npz"), state, {**meta, "env_steps": int(state.env_steps)})
            if save_every and ((i + 1 - done) % save_every == 0 or i + 1 == evals):
                save_state(path, state, {**meta, "walls": walls})
            chunk_s.append(time.time() - t)
            print(f"chunk {i + 1}/{evals}: {progress(state, m)} ({walls[-1]:.0f} s)", flush=True)
            gc_pause.between(m)
        if done >= evals:
            write_curves(out_dir, side, seeds, state, walls)
            print(f"{side}: already at {done * cfg.eval_every} env steps", flush=True)
    return 0


# ---------------------------------------------------------------------------------------
# A preset's first cohort against as many Ants (issue 41): ms per training vector step


COHORT_SIDES = ("ants", "mixed")  # the Ants first: their compile is short, the padded one is not


def time_side(preset: str, side: str, recipe: str, knobs: dict, chunks: int, deadline: float | None) -> dict:
    """One side of :func:`run_cohort`: ``trainer.init`` (t = 0) then up to ``chunks`` calls of
    ``trainer.step`` (a chunk of training vector steps with its evaluation lanes), each timed to
    the end of its device work. The first holds the compile; a later chunk starts only while it
    would end by ``deadline`` (time.time()), judged by the last one. -> the side's row."""
    import jax

    from common import build_cohort

    t0 = time.time()
    env, trainer, bodies, keys, cfg = build_cohort(preset, side, recipe, knobs)
    n, vsteps = int(keys.shape[0]), cfg.vector_steps_per_eval
    print(f"{side}: {n} bodies in template {env.spec} (nv {env.layout.nv}, observation {env.observation_size}, "
          f"action {env.action_size}), {cfg.num_envs} envs a body, chunks of {vsteps} vector steps", flush=True)
    state = jax.block_until_ready(trainer.init(keys, bodies))
    walls = []
    for i in range(chunks):
        if walls and i >= 2 and deadline is not None and time.time() + walls[-1] > deadline:
            print(f"{side}: stopped by --max-wall after {i} chunks", flush=True)
            break
        t = time.perf_counter()
        state, _ = trainer.step(state, bodies)
        jax.block_until_ready(state)
        walls.append(time.perf_counter() - t)
        print(f"{side} chunk {i + 1}: {walls[-1]:.2f} s ({time.time() - t0:.0f} s since the build)", flush=True)
    steady = float(np.median(walls[1:])) if len(walls) > 1 else float("nan")
    print(f"{side}: {1e3 * steady / vsteps:.1f} ms a vector step, {n * cfg.num_envs * vsteps / steady:.0f} "
          f"agent-steps/s (the median of chunks 2..{len(walls)})", flush=True)  # a call cut short keeps it
    return {"side": side, "bodies": n, "envs": cfg.num_envs, "spec": str(env.spec), "nv": int(env.layout.nv),
            "vsteps": vsteps, "first_s": walls[0], "chunks_s": walls, "ms_vstep": 1e3 * steady / vsteps,
            "agent_steps_s": n * cfg.num_envs * vsteps / steady}


def cohort_table(rows: list[dict]) -> tuple[str, float]:
    """(the table, agent-steps/s of the mixed row over the Ants'; nan without both)."""
    lines = [f"{'side':6} {'bodies':>6} {'envs':>5} {'nv':>4} {'first chunk s':>13} {'steady chunks':>13} "
             f"{'ms/vstep':>9} {'agent-steps/s':>14}  template"]
    for r in rows:
        lines.append(f"{r['side']:6} {r['bodies']:6d} {r['envs']:5d} {r['nv']:4d} {r['first_s']:13.1f} "
                     f"{len(r['chunks_s']) - 1:13d} {r['ms_vstep']:9.1f} {r['agent_steps_s']:14.0f}  {r['spec']}")
    by = {r["side"]: r["agent_steps_s"] for r in rows}
    ratio = by["mixed"] / by["ants"] if {"mixed", "ants"} <= set(by) else float("nan")
    lines.append(f"ratio mixed / ants agent-steps/s: {ratio:.3f} (issue 41: >= 0.5)")
    return "\n".join(lines), ratio


def run_cohort(preset: str, recipe: str, knobs: dict, chunks: int, max_wall: float | None,
               json_path: str | None) -> int:
    """Both sides of the cohort benchmark, the table and the ratio; 0 when both have a steady
    chunk, 3 when --max-wall left one without."""
    deadline = None if max_wall is None else time.time() + max_wall
    rows = []
    for side in COHORT_SIDES:
        rows.append(time_side(preset, side, recipe, knobs, chunks, deadline))
    table, ratio = cohort_table(rows)
    print(table, flush=True)
    if json_path:
        from common import write_json

        write_json(json_path, None, {"preset": preset, "recipe": recipe, "knobs": knobs, "rows": rows, "ratio": ratio})
    return 0 if np.isfinite(ratio) else 3


# ---------------------------------------------------------------------------------------
# Rendering a side's saved actors, by the project's renderer (view/render.py)


def run_dir_names(keystrs: list[str]) -> dict[str, str]:
    """{save_actors' name (a jax keystr, ``['actor_params']['params']['mlp']...``): the name a run
    directory's actors.npz gives the same leaf (``params/mlp/...``; ``obs_stats/mean``, ``/std``)}
    for the leaves acting needs; the statistics' other leaves (count, ...) are left out."""
    import re

    from evojax_morph.store.generation import OBS_STATS

    out = {}
    for k in keystrs:
        parts = [a or b or c for a, b, c in re.findall(r"\['([^']*)'\]|\.(\w+)|\[(\d+)\]", k)]
        name = "/".join(parts)
        if parts[:1] == ["actor_params"]:
            out[k] = name.removeprefix("actor_params/")
        elif name in OBS_STATS:
            out[k] = name
    return out


def saved_actor(path: str, seed: int) -> tuple[dict, dict]:
    """(meta, {run-directory actors.npz name: (1, ...) array}) of one seed of ``save_actors``'
    file ``path``: that Ant's actor and, with td3.obs_norm, its observation statistics."""
    with np.load(path) as z:
        meta = json.loads(str(z["__meta__"]))
        if seed not in meta["seeds"]:
            raise ValueError(f"{path}: no seed {seed} (seeds {meta['seeds']})")
        k = meta["seeds"].index(seed)
        names = run_dir_names([f for f in z.files if f != "__meta__"])
        return meta, {name: z[key][k:k + 1] for key, name in names.items()}


def best_seed(directory: str, side: str) -> int:
    """The seed whose last evaluation in ``{side}_ant_seed*.csv`` is the highest."""
    curves = read(side, directory)
    if not curves:
        raise ValueError(f"no {side}_ant_seed*.csv in {directory}")
    return max(curves, key=lambda s: (curves[s][max(curves[s])], -s))


def write_run_dir(run_dir: str, meta: dict, actor: dict, curve: dict[int, float]) -> None:
    """A one-generation run directory of the Ant with ``actor`` (its config the side's: task,
    recipe, knobs; its curves.csv the seed's CSV), which ``render`` reads as it reads a run's."""
    from common import ant_template, configs
    import evojax_morph as em
    from evojax_morph.store import generation, run_config
    from evojax_morph.store.rundir import ROLE_ANT

    env_cfg, cfg = configs(meta["task"], meta["recipe"], meta["knobs"])
    spec = ant_template(env_cfg, meta["template"])
    if str(spec) != meta["spec"]:
        raise ValueError(f"the Ant's template is {spec} here, the actors were trained in {meta['spec']}")
    run_config.write_config(run_dir, {"env": env_cfg, "td3": cfg, "evolve": {}, "run": {"seed": 0}})
    steps = sorted(curve)
    generation.write_generation(run_dir, generation.GenerationRecord(
        0, [em.ant()], [curve[steps[-1]]], [ROLE_ANT], np.array([[curve[t] for t in steps]]), steps,
        [{"index": 0, "parents": [], "ops": []}], template=spec, actors=actor), env_cfg.physics)


def run_replay(directory: str, template: str, seeds: list[int] | None, episodes: int, noise: float) -> int:
    """The saved actors of ``directory`` (trained in the Ant's own template) replayed in CPU MuJoCo
    (float64) on the Ant's own model and on its model padded into ``template``, the same episodes
    (reset noise) each: what the padded physics alone does to a policy. Prints per seed the mean
    return, fitness return and length of both."""
    from common import PaddedAnt, ant_template, configs, numpy_actor

    paths = sorted(glob.glob(os.path.join(directory, "*_actors.npz")))
    if len(paths) != 1:
        raise ValueError(f"{directory}: expected one *_actors.npz, found {len(paths)}")
    with np.load(paths[0]) as z:
        meta = json.loads(str(z["__meta__"]))
    if meta["template"] != "fit":
        raise ValueError(f"{paths[0]}: trained in template {meta['template']!r}; replay reads actors of the Ant's own")
    env_cfg, _ = configs(meta["task"], meta["recipe"], meta["knobs"])
    sides = PaddedAnt(env_cfg, ant_template(env_cfg, "fit")), PaddedAnt(env_cfg, ant_template(env_cfg, template))
    print(f"{paths[0]}: {episodes} episodes a seed, noise {noise:g}; own {sides[0].layout.spec} against "
          f"{sides[1].layout.spec} (nv {sides[0].layout.nv}, {sides[1].layout.nv})")
    for seed in seeds or meta["seeds"]:
        act = numpy_actor(saved_actor(paths[0], seed)[1])
        cells = []
        for side in sides:
            ret, fit, length = np.mean([side.episode(act, 1000 + i, noise) for i in range(episodes)], axis=0)
            cells.append(f"return {ret:7.1f} fitness {fit:7.1f} length {length:5.0f}")
        print(f"seed {seed}: own {cells[0]} | padded {cells[1]}", flush=True)
    return 0


def render_side(directory: str, seed: int | None, out: str, name: str | None, video, allow_mismatch=False) -> int:
    """Render one seed's saved actor (``*_actors.npz`` in ``directory``; default seed: the best
    by the CSVs' last evaluation) by ``view.render.render_individual``: the deterministic policy
    replayed in CPU MuJoCo, through its observation statistics where it has them. Writes
    OUT/NAME.gif and OUT/NAME.png; prints every replayed episode's return and the replay check."""
    import shutil
    import tempfile

    from evojax_morph.view.gl import setup_gl

    setup_gl()  # before anything imports mujoco, which reads MUJOCO_GL once
    from evojax_morph.cli import command, xla_cache

    found = sorted(glob.glob(os.path.join(directory, "*_actors.npz")))
    if len(found) != 1:
        raise ValueError(f"{directory}: {len(found)} *_actors.npz files, expected one")
    side = os.path.basename(found[0]).removesuffix("_actors.npz")
    seed = best_seed(directory, side) if seed is None else seed
    meta, actor = saved_actor(found[0], seed)
    curve = read(side, directory).get(seed)
    if not curve:
        raise ValueError(f"no {side}_ant_seed{seed}.csv in {directory}")
    xla_cache.enable()  # before JAX compiles the replay check's program
    from evojax_morph.view.render import render_individual

    name = name or f"ant-{meta['recipe']}-seed{seed}"
    with tempfile.TemporaryDirectory() as tmp:
        write_run_dir(os.path.join(tmp, "run"), meta, actor, curve)
        res = render_individual(os.path.join(tmp, "run"), 0, 0, os.path.join(tmp, "out"), video,
                                progress=lambda m: print(m, flush=True))
        os.makedirs(out, exist_ok=True)
        paths = [os.path.join(out, f"{name}{os.path.splitext(f)[1]}") for f in (res.still, res.video)]
        for src, dst in zip((res.still, res.video), paths):
            shutil.copyfile(src, dst)
    last = max(curve)
    print(f"{meta['task']}, {side}, seed {seed}: the actor saved at {meta['env_steps']:,} env steps; the CSV's last "
          f"evaluation {curve[last]:.1f} (of the policy at {last:,} env steps)")
    print("replayed returns, CPU MuJoCo (float64), deterministic policy: "
          + ", ".join(f"{r:.1f}" for r in res.cpu_returns) + f" (mean {res.cpu_return:.1f} of {len(res.cpu_returns)})")
    for p in paths:
        print(f"wrote {p} ({os.path.getsize(p) / 1e6:.2f} MB)")
    print(f"{res.frames} frames")
    if res.ended is not None:
        print(res.ending())
    return command.replay_verdict(res.check, allow_mismatch)


# ---------------------------------------------------------------------------------------
# Comparing and plotting


def read(side: str, directory: str, column: str = "eval_return") -> dict[int, dict[int, float]]:
    """{seed: {step: return}} from ``{side}_ant_seed*.csv``'s ``column`` (or its ``ALIASES``);
    a file with none of them is left out."""
    out = {}
    for path in sorted(glob.glob(os.path.join(directory, f"{side}_ant_seed*.csv"))):
        seed = int(path.rsplit("seed", 1)[1].split(".")[0])
        with open(path) as f:
            rows = csv.DictReader(f)
            name = next((c for c in ALIASES.get(column, (column,)) if c in (rows.fieldnames or ())), None)
            if name is not None:
                out[seed] = {int(r["step"]): float(r[name]) for r in rows}
    return out


def sides_in(directory: str) -> list[str]:
    names = {os.path.basename(p).split("_ant_seed")[0] for p in glob.glob(os.path.join(directory, "*_ant_seed*.csv"))}
    order = ["ours", "ours-fast", *PEERS]
    return sorted(names, key=lambda n: (order.index(n) if n in order else len(order), n))


def common_steps(curves: list[dict[int, dict[int, float]]]) -> list[int]:
    sets = [set(c) for d in curves for c in d.values()]
    return sorted(set.intersection(*sets)) if sets else []


def snap(side: dict[int, dict[int, float]], grid: list[int]) -> dict[int, dict[int, float]]:
    """``side`` read at the steps of ``grid``: each grid step takes the side's evaluation at the
    nearest step within half the grid's spacing, or none. The fast recipe evaluates every 157
    vector steps of 32 envs (5,024 env steps), the others every 5,000: by 200k the two grids are
    960 steps apart, a fifth of an interval, so its evaluations are compared at the nearest 5k."""
    if len(grid) < 2:
        return side
    tol = np.min(np.diff(grid)) / 2
    out = {}
    for seed, curve in side.items():
        steps = np.array(sorted(curve))
        near = steps[np.abs(steps[None, :] - np.array(grid)[:, None]).argmin(axis=1)]
        out[seed] = {t: curve[int(s)] for t, s in zip(grid, near) if abs(int(s) - t) <= tol}
    return out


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


def window_test(ours: dict, peer: dict, lo: int, hi: int) -> dict:
    """Per-seed means of both sides over their evaluations in [lo, hi], and an exact
    permutation test over seeds of the difference of the seed-means: every way of splitting
    the pooled per-seed means into groups of the two sides' sizes, p the share of splits whose
    |difference| is at least the observed one. The rule of :func:`verdict` compares a mean with
    a range; this says whether the seeds could tell the two sides apart at all (with three
    seeds a side there are 20 splits, so p is never below 0.1)."""
    from itertools import combinations

    def means(side):
        return np.array([np.mean([v for t, v in c.items() if lo <= t <= hi]) for c in side.values()
                         if any(lo <= t <= hi for t in c)])

    a, b = means(ours), means(peer)
    if len(a) == 0 or len(b) == 0:
        return {"ours": a, "peer": b, "diff": float("nan"), "p": float("nan"), "splits": 0}
    pooled, observed = np.concatenate([a, b]), abs(a.mean() - b.mean())
    diffs = []
    for idx in combinations(range(len(pooled)), len(a)):
        mask = np.zeros(len(pooled), bool)
        mask[list(idx)] = True
        diffs.append(abs(pooled[mask].mean() - pooled[~mask].mean()))
    p = float(np.mean(np.array(diffs) >= observed - 1e-9 * max(1.0, observed)))
    return {"ours": a, "peer": b, "diff": float(a.mean() - b.mean()), "p": p, "splits": len(diffs)}


def print_window(data: dict, names: list[str], lo: int, hi: int) -> None:
    print(f"window {lo}-{hi}: per-seed means, the difference of seed-means, the permutation test over seeds")
    for ours in (n for n in names if n.startswith("ours")):
        for peer in (n for n in names if not n.startswith("ours")):
            w = window_test(data[ours], data[peer], lo, hi)
            if not w["splits"]:
                print(f"  {ours} vs {peer}: no evaluation of one side in the window")
                continue
            print(f"  {ours} {np.round(w['ours'], 1).tolist()} vs {peer} {np.round(w['peer'], 1).tolist()}: "
                  f"{w['diff']:+.1f}, p = {w['p']:.2f} ({w['splits']} splits)")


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


def crossing(curve: dict[int, float], level: float) -> tuple[int | None, int | None]:
    """(the first evaluation step above ``level``, the step from which every later one is
    above it), None for either that does not happen."""
    steps = sorted(curve)
    first = next((t for t in steps if curve[t] > level), None)
    stays = None
    for t in reversed(steps):
        if curve[t] <= level:
            break
        stays = t
    return first, stays


def compare(directory: str, task: str = "walk", windows=(), table: bool = True, rows=None, above=None,
            column: str = "eval_return") -> int:
    """Print the sides' extents, the table (every common step, or ``rows``), the verdicts,
    then per window of ``windows`` the permutation test, and per ``above`` level when each
    seed first scores above it and from when it stays above it; every curve read from
    ``column`` (``fitness_return``: judged by walk's margin)."""
    names = sides_in(directory)
    if not names:
        print(f"error: no *_ant_seed*.csv in {directory}", file=sys.stderr)
        return 2
    data = {n: read(n, directory, column) for n in names}
    if column != "eval_return":
        gone = [n for n in names if not data[n]]
        names = [n for n in names if data[n]]
        if not names:
            print(f"error: no curve in {directory} has a {column} column", file=sys.stderr)
            return 2
        data = {n: data[n] for n in names}
        task = "walk"  # the fitness return is on the paper's reward's scale: walk's margin
        print(f"{column}" + (f" (left out, without the column: {', '.join(gone)})" if gone else ""))
    print(f"{shown_path(directory)}: " + ", ".join(f"{n} {extent(d)}" for n, d in data.items()))
    raw = data
    # every side on the first side's evaluation steps (the nearest within half an interval)
    grid = sorted(set().union(*(set(c) for c in data[names[0]].values())))
    data = {n: snap(d, grid) for n, d in data.items()}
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
    if "ours" in data and "ours-fast" in data:
        word, why = verdict(data["ours-fast"], data["ours"], task, window)
        print(f"ours-fast vs ours (faithful): {word} ({why})")
    for lo, hi in windows or ():
        print_window(data, names, lo, hi)
    if above is not None:
        print(f"above {above:g}: the first evaluation above it, and the step from which every later one is")
        for n, side in raw.items():
            for seed, curve in sorted(side.items()):
                first, stays = crossing(curve, above)
                if first is None:
                    print(f"  {n} seed {seed}: never (to {max(curve)})")
                else:
                    since = f"above it from {stays} on" if stays is not None else "not above it at the end"
                    print(f"  {n} seed {seed}: first at {first}, {since} (to {max(curve)})")
    return 0


COLORS = {"ours": "C0", "ours-fast": "C2", "reference": "C1", "sb3": "C3", "sb3-elliptic": "C4", "sb3-our-mjcf": "C5",
          "sb3-batch-physics": "C6", "sb3-our-mjcf-batch": "C7", "sb3-mjx": "C8"}


def plot(root: str, path: str) -> None:
    """One figure, a panel per reward: every side's seed-mean (line) and range (band)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = [t for t in TASKS if sides_in(os.path.join(root, t))]
    fig, axes = plt.subplots(1, len(tasks), figsize=(6.5 * len(tasks), 4.2), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        d = os.path.join(root, task)
        # the x axis ends where our curves end (a peer's longer seed would squeeze them)
        xmax = max(max(c) for c in read("ours", d).values()) if "ours" in sides_in(d) else np.inf
        for name in sides_in(d):
            curves = read(name, d)
            steps = common_steps([curves])
            v = np.array([[c[t] for t in steps] for c in curves.values()])
            seeds = f"{len(curves)} seed" + ("s" if len(curves) > 1 else "")
            ax.plot(steps, v.mean(0), color=COLORS.get(name), label=f"{name} ({seeds})")
            ax.fill_between(steps, v.min(0), v.max(0), color=COLORS.get(name), alpha=0.2)
            for c in curves.values():  # a seed that goes further than the others: a thin line
                more = sorted(t for t in c if t >= steps[-1] and t <= xmax)
                if len(more) > 1 and len(curves) > 1:
                    ax.plot(more, [c[t] for t in more], color=COLORS.get(name), lw=0.8, ls="--")
        if np.isfinite(xmax):
            ax.set_xlim(right=xmax * 1.02)
        ax.set_title(f"the Ant, reward '{task}'")
        ax.set_xlabel("env steps")
        ax.set_ylabel("evaluation return (10 episodes)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    print(f"wrote {path}")


def size(text: str) -> tuple[int, int]:
    """``240x180`` -> (240, 180) (argparse names the option and the value when it fails)."""
    w, h = (int(v) for v in text.lower().split("x"))
    return w, h


def knob_options(sub, set_help: str) -> None:
    """The options that only check the script at tiny sizes (default: the recipe's), and --set."""
    for name in CHECK_KNOBS:
        sub.add_argument(f"--{name.replace('_', '-')}", type=int, dest=name)
    sub.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help=set_help)


def parser() -> argparse.ArgumentParser:
    """The six commands and their options (the module docstring says what each does)."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    o = sub.add_parser("ours", help="train (or continue) our side, one Ant per seed at once")
    o.add_argument("--task", choices=TASKS, default="walk")
    o.add_argument("--recipe", choices=("faithful", "fast", "parallel"), default="faithful",
                   help="TD3Config(), TD3Config.fast() or TD3Config.parallel() (FastTD3's massively parallel recipe)")
    o.add_argument("--template", choices=("fit", "full", "paper"), default="fit",
                   help="fit: the Ant's own 4x2 template (default); full: the 6x4 capacity template; paper: "
                        "the template the paper preset fits to its generation 0 (5x4, nv 70)")
    o.add_argument("--fan-in", choices=("template", "body"), default="template",
                   help="the first layers' init bound 1/sqrt(fan_in) by the template's width (the package's) or "
                        "by the Ant's own inputs (as in its own template; a padded template's test)")
    o.add_argument("--steps", type=int, default=200_000)
    o.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    o.add_argument("--out", help="directory of the CSVs and the state (default benchmarks/parity/TASK)")
    o.add_argument("--max-wall", type=float, metavar="S", help="stop after the last chunk that ends within S s")
    o.add_argument("--fresh", action="store_true", help="ignore a saved state and start over")
    o.add_argument("--save-every", type=int, default=1, metavar="K",
                   help="save the state every K evaluations and at the end (0: never)")
    knob_options(o, "override a td3.* or env.* field of the recipe (VALUE as JSON), e.g. "
                    "--set td3.updates_per_env_step=0.5 --set env.physics.integrator=RK4; repeatable")
    h = sub.add_parser("cohort", help="ms per training vector step of a preset's first cohort against as many Ants")
    h.add_argument("--preset", default="paper", help="the train preset whose generation 0 is timed (default paper)")
    h.add_argument("--recipe", choices=("faithful", "fast", "parallel"), default="parallel")
    h.add_argument("--envs", type=int, help="envs a body on both sides (default: the preset's td3.num_envs)")
    h.add_argument("--chunks", type=int, default=3, help="chunks a side, the first the compile's (default 3)")
    h.add_argument("--max-wall", type=float, metavar="S",
                   help="no chunk past the second of a side that would end after S s")
    h.add_argument("--json", metavar="PATH", help="write both rows and the ratio")
    knob_options(h, "as ours' --set, on both sides (e.g. --set td3.num_envs=256)")
    c = sub.add_parser("compare", help="print every side and the verdicts")
    c.add_argument("--task", choices=TASKS, default="walk")
    c.add_argument("--dir", help="default benchmarks/parity/TASK")
    c.add_argument("--window", type=int, nargs=2, metavar=("LO", "HI"), action="append", default=[],
                   help="also per-seed means over the evaluations in [LO, HI] and a permutation test over seeds "
                        "(repeatable)")
    c.add_argument("--no-table", dest="table", action="store_false", help="leave out the table")
    c.add_argument("--rows", type=int, nargs="+", metavar="STEP", help="the table at these steps only")
    c.add_argument("--above", type=float, metavar="X",
                   help="per seed, the first evaluation above X and the step from which every later one is")
    c.add_argument("--column", choices=COLUMNS, default="eval_return",
                   help="the return compared: the training one, or the fitness one (env.fitness; a peer's "
                        "paper_return), judged by walk's margin")
    g = sub.add_parser("plot", help="one PNG of every curve under both rewards")
    g.add_argument("--root", default=HERE)
    g.add_argument("--out", default=os.path.join(HERE, "parity.png"))
    r = sub.add_parser("render", help="a GIF and a still of one seed's saved actor (*_actors.npz), its CPU replay")
    r.add_argument("--dir", required=True, help="the directory of the CSVs and the *_actors.npz")
    r.add_argument("--seed", type=int, help="default: the seed with the best last evaluation in the CSVs")
    r.add_argument("--out", required=True, help="output directory")
    r.add_argument("--name", help="file names NAME.gif, NAME.png (default ant-RECIPE-seedS)")
    r.add_argument("--frames", type=int, default=250, help="most frames (default 250)")
    r.add_argument("--every", type=int, default=2, help="a frame every N control steps (default 2)")
    r.add_argument("--size", type=size, default=(320, 240), help="WIDTHxHEIGHT (default 320x240)")
    r.add_argument("--episodes", type=int, default=10, help="episodes replayed for the returns (default 10)")
    r.add_argument("--replay-seed", type=int, default=0, help="the replay's reset-noise seed (default 0)")
    r.add_argument("--allow-mismatch", action="store_true", help="exit 0 when the open-loop check fails")
    y = sub.add_parser("replay", help="saved actors in CPU MuJoCo on the Ant's own model and padded into a template")
    y.add_argument("--dir", required=True, help="the directory of the *_actors.npz (trained in the Ant's own template)")
    y.add_argument("--template", choices=("full", "paper"), default="paper", help="the padded template (default paper)")
    y.add_argument("--seeds", type=int, nargs="+", help="default: every seed of the file")
    y.add_argument("--episodes", type=int, default=10, help="episodes a seed and template (default 10)")
    y.add_argument("--noise", type=float, default=0.0, help="std of Gaussian noise on the actions (default 0)")
    return p


def main(argv=None) -> int:
    p = parser()
    a = p.parse_args(argv)
    if a.cmd in ("ours", "cohort"):
        from common import parse_sets
        from evojax_morph import ConfigError

        knobs = {k: getattr(a, k) for k in CHECK_KNOBS if getattr(a, k) is not None} | parse_sets(p, a.set)
        try:
            if a.cmd == "ours":
                return run_ours(a.task, a.recipe, a.template, a.steps, a.seeds, task_dir(a.out, a.task),
                                a.max_wall, a.fresh, knobs, a.save_every, a.fan_in)
            if a.chunks < 2:
                p.error("--chunks: at least 2 (the first holds the compile)")
            knobs |= {} if a.envs is None else {"td3.num_envs": a.envs}
            return run_cohort(a.preset, a.recipe, knobs, a.chunks, a.max_wall, a.json)
        except ConfigError as e:  # an unknown preset, a --set of a field that is not one or a value it refuses
            p.error(f"--set: {e}" if a.cmd == "ours" else str(e))
    if a.cmd == "replay":
        from evojax_morph.cli import command

        try:
            return run_replay(a.dir, a.template, a.seeds, a.episodes, a.noise)
        except ValueError as e:  # no actors file, or one trained in a padded template: one line, exit 2
            return command.fail(e)
    if a.cmd == "render":
        from evojax_morph import RunDirError
        from evojax_morph.cli import command
        from evojax_morph.view.render import RenderError, Video

        try:
            video = Video("gif", a.frames, a.replay_seed, a.every, a.size, a.episodes)
            return render_side(a.dir, a.seed, a.out, a.name, video, a.allow_mismatch)
        except (RunDirError, RenderError, ValueError) as e:  # a bad directory, seed or option: one line, exit 2
            return command.fail(e)
        except OSError as e:
            return command.fail(e, code=1)
    if a.cmd == "plot":
        plot(a.root, a.out)
        return 0
    return compare(task_dir(a.dir, a.task), a.task, a.window, a.table, a.rows, a.above, a.column)


if __name__ == "__main__":
    sys.exit(main())
