"""End to end: wall clock of whole ``evojax_morph.train`` runs, against the reference pipeline.

    python benchmarks/end_to_end.py --preset smoke --reference-steps 200        # CPU, ~8 min
    python benchmarks/end_to_end.py --preset paper --generations 1 --steps-per-generation 400 \\
        --td3.eval_every 200 --td3.warmup_steps 200 --td3.buffer_size 10000 --td3.eval_episodes 2 \\
        --env.episode_length 100 --reference-steps 0                            # CPU, cut-down paper
    python3 benchmarks/end_to_end.py --preset paper paper-static --reference-steps 1000 --max-wall 330 150

Each preset runs the real loop, ``evojax_morph.loop.evolution.run(cfg, run_dir)``, in this process,
into a temporary run directory (``--keep DIR`` keeps them). The config is resolved as the
train CLI resolves it: the preset, then ``--generations``, ``--steps-per-generation`` and any
``--section.field V`` of the train CLI. JAX's in-memory caches are cleared before every
preset, so each one pays its own compile.

Per generation, wall_s and env steps per body come from the run's metrics.csv. The loop's
Reporter is swapped for a subclass that also stamps every evaluation. Each evaluation ends
one chunk of td3.eval_every env steps per body. The stamps give:

* compile s (an estimate) = the first chunk of generation 0 minus the first chunk of
  generation 1. Both hold the init, the t = 0 evaluation and one chunk, and generation 1
  compiles nothing. With one generation only, a later chunk of generation 0 is subtracted
  instead, so the init and the t = 0 evaluation count as compile.
* ``--max-wall S [S ...]``: a preset stops before a chunk or generation that would end more
  than S s after the preset's start, if it took as long as the last chunk. The stopped
  generation counts up to its last evaluation.

Reference estimate = env steps of all bodies / the steps/s of
``reference_td3.measure_steps_per_s`` (one body, CPU MuJoCo + PyTorch TD3, measured in this
run). All bodies means the bodies trained in each generation (the population plus the Ant
baseline; after generation 0 in keep mode only the children and the Ant, since kept survivors
are not trained again), Run.steps(g) each, summed over the generations run. The estimate counts one update for every step, though the reference's
warm-up does none. It counts no evaluation episodes, though the reference runs 10 every 5k
steps. Our wall counts everything: compile, warm-up, evaluations, evolution and writing the
run directory. Ratio = reference estimate / our wall, at the same env steps.

A run that stopped, or ran fewer generations than its preset, is PARTIAL: its ratio covers
only the steps it ran. The full experiment is then extrapolated: the preset with the same
overrides (a recipe given as ``--td3.*`` fields included) at the preset's generation count. The extrapolation adds the compile, every chunk of the
full schedule and a per-generation overhead. Each chunk is priced at the median measured
warm-up or learning chunk time; a warm-up chunk is one whose steps all lie within
td3.warmup_steps. The overhead is the mean over completed generations of wall minus
modelled chunks (init, t = 0 evaluation, writing the run directory); 0 if none completed.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import math
import os
import statistics
import sys
import tempfile
import time
from unittest import mock

import jax

from evojax_morph.cli import train as cli
from evojax_morph import config as C
from evojax_morph import fields
from evojax_morph import errors
from evojax_morph.loop import progress
from evojax_morph.store import rundir
from evojax_morph.store import metrics as store_metrics
from evojax_morph.loop import evolution


class OutOfTime(Exception):
    """--max-wall reached. Raised between chunks, where the run directory is consistent."""


class TimedReporter(progress.Reporter):
    """The loop's Reporter, also stamping (perf_counter s) into ``log``: per generation
    {"gen", "bodies", "n_evals", "t": [start, end of chunk 1, end of chunk 2, ...]}."""

    def __init__(self, log: list, deadline: float, *args, **kw):
        super().__init__(*args, **kw)
        self.log, self.deadline = log, deadline

    def _stop_if_late(self) -> None:
        t = self.log[-1]["t"] if self.log else []
        if len(t) > 1 and time.perf_counter() + (t[-1] - t[-2]) > self.deadline:
            raise OutOfTime  # the next chunk would end past the deadline if it took as long as the last

    def start_generation(self, gen: int, n_evals: int, n_bodies: int) -> None:
        self._stop_if_late()
        super().start_generation(gen, n_evals, n_bodies)
        self.log.append({"gen": gen, "bodies": n_bodies, "n_evals": n_evals, "t": [time.perf_counter()]})

    def eval_done(self, evals, env_steps, fitness, n_evolved) -> None:
        super().eval_done(evals, env_steps, fitness, n_evolved)
        self.log[-1]["t"].append(time.perf_counter())
        if evals < self.log[-1]["n_evals"]:
            self._stop_if_late()


def differences(cfg: C.RunConfig, base: C.RunConfig) -> dict:
    """{field path: value} of every leaf field where ``cfg`` differs from ``base``."""
    return {p: v for (p, v, _), (_, b, _) in zip(fields.leaf_fields(cfg), fields.leaf_fields(base)) if v != b}


def n_bodies(cfg: C.RunConfig, generation: int = 0) -> int:
    """Bodies trained in ``generation``: everyone in generation 0; afterwards, in keep mode,
    only the children and the Ant (kept survivors are not trained again, as in the published
    code, so the reference estimate does not count them either)."""
    ant = cfg.run.baseline == "ant"
    if generation > 0 and cfg.run.survivors == "keep":
        return 2 * cfg.evolve.breeds + ant
    return cfg.evolve.population + ant


def run_preset(name: str, overrides: dict, run_dir: str, max_wall: float | None) -> tuple:
    """Run one preset through train.run. -> (cfg, evaluation log, metrics.csv rows, stopped)."""
    cfg = C.resolve(name, None, overrides)
    log: list = []
    deadline = time.perf_counter() + (max_wall or math.inf)
    jax.clear_caches()
    gc.collect()
    stopped = False
    with mock.patch.object(progress, "Reporter", lambda *a, **k: TimedReporter(log, deadline, *a, **k)):
        try:
            evolution.run(cfg, run_dir)
        except OutOfTime:
            stopped = True
    metrics = store_metrics.read_metrics(run_dir) if os.path.exists(os.path.join(run_dir, rundir.METRICS)) else []
    return cfg, log, metrics, stopped


def summarize(name: str, cfg: C.RunConfig, log: list, metrics: list, stopped: bool, ref: float | None) -> dict:
    """Everything the tables print for one preset (see the module docstring)."""
    td3 = cfg.td3
    chunk = td3.vector_steps_per_eval * td3.num_envs  # env steps per body in one chunk
    done = {m["generation"]: m for m in metrics}
    gens = []
    for g in log:
        t, m = g["t"], done.get(g["gen"])
        gens.append({
            "gen": g["gen"], "bodies": g["bodies"], "chunks": len(t) - 1, "n_evals": g["n_evals"],
            "complete": m is not None,
            "steps": m["env_steps"] if m else min((len(t) - 1) * chunk, cfg.run.steps(g["gen"])),
            "wall_s": m["wall_s"] if m else t[-1] - t[0],  # a stopped generation: up to its last evaluation
            "first_chunk_s": t[1] - t[0] if len(t) > 1 else None,  # + init, t = 0 eval (+ compile in gen 0)
            "chunk_s": [b - a for a, b in zip(t[1:], t[2:])],  # chunks 2, 3, ...
        })
    warm, learn = [], []  # durations of chunks 2.. by phase
    for g in gens:
        for i, d in enumerate(g["chunk_s"], start=2):
            (warm if i * chunk <= td3.warmup_steps else learn).append(d)
    compile_s = None
    if len(gens) > 1 and gens[1]["first_chunk_s"] is not None:
        compile_s = gens[0]["first_chunk_s"] - gens[1]["first_chunk_s"]
    elif gens and gens[0]["chunk_s"]:
        compile_s = gens[0]["first_chunk_s"] - gens[0]["chunk_s"][0]
    steps_all = sum(g["steps"] * g["bodies"] for g in gens)
    wall = sum(g["wall_s"] for g in gens)
    later = [g["wall_s"] for g in gens if g["complete"] and g["gen"] > 0]

    # The full schedule: the preset with the same overrides, at the preset's generation count
    # (so a recipe given as --td3.* overrides is extrapolated too).
    preset = C.preset(name)
    diff = differences(cfg, preset)
    full = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, generations=preset.run.generations))
    full_steps_all = sum(full.run.steps(g) * n_bodies(full, g) for g in range(full.run.generations))
    ours_full = None
    if learn:
        t_learn = statistics.median(learn)
        t_warm = statistics.median(warm) if warm else t_learn

        def chunks_s(steps: int) -> float:  # a generation's chunks at the median chunk times
            n = -(-steps // td3.eval_every)
            w = min(n, td3.warmup_steps // chunk)
            return w * t_warm + (n - w) * t_learn

        c = compile_s or 0.0
        over = [g["wall_s"] - chunks_s(g["steps"]) - (c if g["gen"] == 0 else 0.0) for g in gens if g["complete"]]
        overhead = statistics.mean(over) if over else 0.0
        ours_full = c + sum(chunks_s(full.run.steps(g)) + overhead for g in range(full.run.generations))
    partial = stopped or sum(g["complete"] for g in gens) < full.run.generations
    return {
        "preset": name, "generations": gens, "stopped": stopped, "partial": partial, "differs": diff,
        "preset_generations": full.run.generations, "compile_s_est": compile_s,
        "gen0_s": gens[0]["wall_s"] if gens else None, "later_mean_s": statistics.mean(later) if later else None,
        "total_s": wall, "steps_per_body": sum(g["steps"] for g in gens), "env_steps_all": steps_all,
        "reference_s": steps_all / ref if ref else None,
        "full_steps_per_body": sum(full.run.steps(g) for g in range(full.run.generations)), "full_env_steps_all": full_steps_all,
        "full_reference_s": full_steps_all / ref if ref else None, "full_ours_s_extrapolated": ours_full,
    }


def _s(x: float | None, width: int) -> str:
    return f"{'-':>{width}}" if x is None else f"{x:>{width},.1f}"


def report(rows: list[dict], ref: float | None, ref_device: str) -> None:
    print("\nper generation (wall from metrics.csv; a stopped generation up to its last evaluation)")
    print(f"{'preset':14} {'gen':>3} {'bodies':>6} {'steps/body':>11} {'chunks':>7} {'wall s':>9} "
          f"{'chunk s':>8} {'agent-steps/s':>14}  status")
    for r in rows:
        for g in r["generations"]:
            med = statistics.median(g["chunk_s"]) if g["chunk_s"] else None
            status = "done" if g["complete"] else f"stopped after chunk {g['chunks']} of {g['n_evals']}"
            print(f"{r['preset']:14} {g['gen']:>3} {g['bodies']:>6} {g['steps']:>11,} {g['chunks']:>7} "
                  f"{g['wall_s']:>9.1f} {_s(med, 8)} {g['steps'] * g['bodies'] / g['wall_s']:>14,.1f}  {status}")
    print("\nper preset (the generations run; chunk s = median of chunks 2.., the first holds init + t=0 eval)")
    print(f"{'preset':14} {'gens':>7} {'gen 0 s':>9} {'later s':>9} {'compile s*':>10} {'total s':>9} "
          f"{'steps/body':>11} {'env steps, all':>15} {'reference s':>12}")
    for r in rows:
        gens = f"{sum(g['complete'] for g in r['generations'])}/{r['preset_generations']}" + ("+" * r["stopped"])
        print(f"{r['preset']:14} {gens:>7} {_s(r['gen0_s'], 9)} {_s(r['later_mean_s'], 9)} "
              f"{_s(r['compile_s_est'], 10)} {r['total_s']:>9.1f} {r['steps_per_body']:>11,} "
              f"{r['env_steps_all']:>15,} {_s(r['reference_s'], 12)}")
    print("* estimate: first chunk of gen 0 - first chunk of gen 1 (one generation: - its second chunk)")
    print("gens: completed / the preset's; + = stopped by --max-wall")
    if any(r["partial"] for r in rows):
        print("\nfull experiment of each partial preset (its own schedule)")
        print(f"{'preset':14} {'gens':>5} {'steps/body':>11} {'env steps, all':>15} {'reference h':>12} "
              f"{'ours h (extrapolated)':>22}")
        for r in filter(lambda r: r["partial"], rows):
            h = [None if x is None else x / 3600 for x in (r["full_reference_s"], r["full_ours_s_extrapolated"])]
            print(f"{r['preset']:14} {r['preset_generations']:>5} {r['full_steps_per_body']:>11,} "
                  f"{r['full_env_steps_all']:>15,} {_s(h[0], 12)} {_s(h[1], 22)}")
    if ref:
        print(f"\nreference loop (reference_td3.py, torch on {ref_device}): {ref:.1f} steps/s")
    print("\nratios: reference estimate / our wall, same env steps")
    for r in rows:
        why = []
        if r["stopped"]:
            why.append("stopped by --max-wall")
        if r["differs"]:
            why.append("differs from the preset: " + ", ".join(f"{k}={v}" for k, v in r["differs"].items()))
        tag = f"PARTIAL ({'; '.join(why) or 'fewer generations'})" if r["partial"] else "the preset's full experiment"
        x = f"x {r['reference_s'] / r['total_s']:.2f}" if r["reference_s"] and r["total_s"] else "x -"
        print(f"{r['preset']:20} {x:>10}  {tag}")
        if r["partial"] and r["full_reference_s"] and r["full_ours_s_extrapolated"]:
            x = f"x {r['full_reference_s'] / r['full_ours_s_extrapolated']:.2f}"
            print(f"{r['preset'] + ' (full)':20} {x:>10}  extrapolated to the preset's {r['preset_generations']} generations")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                                allow_abbrev=False)  # what it does not know goes to the train CLI's parser
    p.add_argument("--preset", nargs="+", default=["smoke"], help=f"any of {', '.join(C.PRESETS)}")
    p.add_argument("--generations", type=int, help="= --run.generations (cut a run short)")
    p.add_argument("--steps-per-generation", type=int, help="= --run.steps_per_generation")
    p.add_argument("--max-wall", type=float, nargs="+", metavar="S",
                   help="seconds per preset (one for all, or one per preset); stops before a chunk that would pass it")
    p.add_argument("--reference-steps", type=int, default=500, help="0 skips the reference loop")
    p.add_argument("--reference-device", default="cuda" if jax.default_backend() == "gpu" else "cpu")
    p.add_argument("--keep", metavar="DIR", help="write the run directories under DIR and keep them")
    p.add_argument("--json", metavar="OUT", help="write every row (and run metadata) as JSON")
    args, rest = p.parse_known_args(argv)
    # the rest are the train CLI's --section.field V, parsed and validated by its own parser
    ns = cli.build_parser().parse_args(rest)
    unsupported = [k for k in ("config", "run_dir", "resume", "baseline", "devices") if getattr(ns, k) is not None]
    if unsupported:
        p.error(f"--{unsupported[0].replace('_', '-')} is not supported here; set --run.* fields instead")
    overrides = cli.field_overrides(ns)
    for path, v in (("run.generations", args.generations), ("run.steps_per_generation", args.steps_per_generation)):
        if v is not None:
            overrides[path] = v
    try:
        for name in args.preset:
            C.resolve(name, None, overrides)  # fail on a bad preset or value before anything runs
        if args.max_wall and len(args.max_wall) not in (1, len(args.preset)):
            raise errors.ConfigError("--max-wall", f"give 1 or {len(args.preset)} values, got {len(args.max_wall)}")
    except errors.ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    import mujoco

    print(f"device: {jax.devices()[0].device_kind} | jax {jax.__version__} | mujoco {mujoco.__version__} | "
          f"persistent compilation cache: {os.environ.get('JAX_COMPILATION_CACHE_DIR') or 'off'}", flush=True)
    ref = None
    if args.reference_steps:
        import reference_td3  # the peer, a sibling script: measured in this process

        ref = reference_td3.measure_steps_per_s(args.reference_steps, args.reference_device)
        print(f"reference loop: {ref:.1f} steps/s (torch on {args.reference_device})", flush=True)

    meta = {"device": jax.devices()[0].device_kind, "jax": jax.__version__, "mujoco": mujoco.__version__,
            "argv": sys.argv[1:] if argv is None else list(argv), "overrides": overrides,
            "reference_steps_per_s": ref, "reference_device": args.reference_device}
    budgets = args.max_wall if args.max_wall and len(args.max_wall) > 1 else (args.max_wall or [None]) * len(args.preset)
    rows = []
    with tempfile.TemporaryDirectory(prefix="end_to_end-") as tmp:
        for name, budget in zip(args.preset, budgets):
            run_dir = os.path.join(args.keep or tmp, f"{name}-{time.strftime('%Y%m%d-%H%M%S')}")
            print(f"\n== {name}: run directory {run_dir}", flush=True)
            rows.append(summarize(name, *run_preset(name, overrides, run_dir, budget), ref))
            report(rows[-1:], ref, args.reference_device)  # now, so a killed call keeps what finished
            if args.json:
                with open(args.json, "w") as f:
                    json.dump({"meta": meta, "rows": rows}, f, indent=1)
    if len(rows) > 1:
        print("\n== all presets")
        report(rows, ref, args.reference_device)
    if args.json:
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
