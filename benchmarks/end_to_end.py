"""End to end: the wall clock of whole ``evojax_morph.run`` runs of presets, against the paper's loop.

    python benchmarks/end_to_end.py --preset smoke --reference-steps 200        # CPU, ~8 min
    python3 benchmarks/end_to_end.py --preset paper paper-static --reference-steps 1000 --max-wall 330 150

Each preset runs the real loop in this process (JAX's caches cleared before each, so each pays its
compile), its config resolved as the train command's: the preset, ``--generations``,
``--steps-per-generation`` and any ``--section.field V``. The loop's Reporter is swapped for one that
also stamps every evaluation, the end of a chunk of td3.eval_every env steps a body; metrics.csv gives
each generation's wall and steps. Compile s (an estimate) = generation 0's first chunk less generation
1's (one generation: less its second chunk). ``--max-wall S [S ...]`` stops a preset before a chunk that
would end past S s (if it took as long as the last). The reference estimate = env steps of all bodies
trained / ``peers.reference_steps_per_s`` (measured here; one update every step, no evaluations),
against our wall, which counts everything. A run stopped or shorter than its preset is PARTIAL; its
full schedule (the preset's generations, same overrides) is extrapolated: the compile, every chunk at
the median warm-up or learning chunk, and the mean per-generation overhead of the completed ones.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import gc
import importlib.util
import math
import os
import statistics
import sys
import tempfile
import time
from unittest import mock

import jax

import evojax_morph as em
from evojax_morph.cli import train as cli
from evojax_morph.loop import progress

from common import device_line, write_json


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


def leaves(cfg, path: str = "") -> dict:
    """{"td3.tau": 0.005, ...}: a config's leaf fields by path."""
    if not dataclasses.is_dataclass(cfg):
        return {path: cfg}
    return {k: v for f in dataclasses.fields(cfg)
            for k, v in leaves(getattr(cfg, f.name), f"{path}.{f.name}".lstrip(".")).items()}


def n_bodies(cfg: em.RunConfig, generation: int = 0) -> int:
    """Bodies trained in ``generation``: everyone in generation 0; afterwards, in keep mode,
    only the children and the Ant (kept survivors are not trained again, as in the published
    code, so the reference estimate does not count them either)."""
    ant = cfg.run.baseline == "ant"
    if generation > 0 and cfg.run.survivors == "keep":
        return 2 * cfg.evolve.breeds + ant
    return cfg.evolve.population + ant


def run_preset(name: str, overrides: dict, run_dir: str, max_wall: float | None) -> tuple:
    """Run one preset through ``em.run`` -> (cfg, evaluation log, metrics.csv rows, stopped)."""
    cfg = em.resolve(name, None, overrides)
    log: list = []
    deadline = time.perf_counter() + (max_wall or math.inf)
    jax.clear_caches()
    gc.collect()
    stopped = False
    with mock.patch.object(progress, "Reporter", lambda *a, **k: TimedReporter(log, deadline, *a, **k)):
        try:
            em.run(cfg, run_dir)
        except OutOfTime:
            stopped = True
    path, metrics = os.path.join(run_dir, "metrics.csv"), []
    if os.path.exists(path):
        with open(path, newline="") as f:
            metrics = [{"generation": int(r["generation"]), "env_steps": int(r["env_steps"]), "wall_s": float(r["wall_s"])}
                       for r in csv.DictReader(f)]
    return cfg, log, metrics, stopped


def generation_rows(cfg: em.RunConfig, log: list, metrics: list) -> list[dict]:
    """Per generation run: its bodies, chunks, steps and wall (metrics.csv's; a stopped generation's
    to its last evaluation), its first chunk (init, the t = 0 evaluation, gen 0's compile) and the rest."""
    chunk = cfg.td3.vector_steps_per_eval * cfg.td3.num_envs  # env steps per body in one chunk
    done = {m["generation"]: m for m in metrics}
    return [{"gen": g["gen"], "bodies": g["bodies"], "chunks": len(t) - 1, "n_evals": g["n_evals"],
             "complete": m is not None,
             "steps": m["env_steps"] if m else min((len(t) - 1) * chunk, cfg.run.steps(g["gen"])),
             "wall_s": m["wall_s"] if m else t[-1] - t[0], "first_chunk_s": t[1] - t[0] if len(t) > 1 else None,
             "chunk_s": [b - a for a, b in zip(t[1:], t[2:])]}
            for g in log for t, m in [(g["t"], done.get(g["gen"]))]]


def extrapolate(cfg: em.RunConfig, gens: list[dict], compile_s: float | None, full: em.RunConfig) -> float | None:
    """Our wall for ``full``'s schedule: the compile, every chunk at the median warm-up or learning
    chunk measured, and the mean overhead a completed generation had beyond its chunks (None: no
    learning chunk was measured)."""
    td3, chunk = cfg.td3, cfg.td3.vector_steps_per_eval * cfg.td3.num_envs
    warm, learn = [], []  # chunks 2.. by phase
    for g in gens:
        for i, d in enumerate(g["chunk_s"], start=2):
            (warm if i * chunk <= td3.warmup_steps else learn).append(d)
    if not learn:
        return None
    t_learn = statistics.median(learn)
    t_warm = statistics.median(warm) if warm else t_learn

    def chunks_s(steps: int) -> float:
        n = -(-steps // td3.eval_every)
        w = min(n, td3.warmup_steps // chunk)
        return w * t_warm + (n - w) * t_learn

    c = compile_s or 0.0
    over = [g["wall_s"] - chunks_s(g["steps"]) - (c if g["gen"] == 0 else 0.0) for g in gens if g["complete"]]
    overhead = statistics.mean(over) if over else 0.0
    return c + sum(chunks_s(full.run.steps(g)) + overhead for g in range(full.run.generations))


def summarize(name: str, cfg: em.RunConfig, log: list, metrics: list, stopped: bool, ref: float | None) -> dict:
    """Everything the tables and the JSON give of one preset (the module docstring)."""
    gens = generation_rows(cfg, log, metrics)
    compile_s = None
    if len(gens) > 1 and gens[1]["first_chunk_s"] is not None:
        compile_s = gens[0]["first_chunk_s"] - gens[1]["first_chunk_s"]
    elif gens and gens[0]["chunk_s"]:
        compile_s = gens[0]["first_chunk_s"] - gens[0]["chunk_s"][0]
    # the full schedule: the preset with the same overrides (a recipe given as --td3.* too), its generations
    preset = em.preset(name)
    base = leaves(preset)
    full = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, generations=preset.run.generations))
    steps_all = sum(g["steps"] * g["bodies"] for g in gens)
    full_steps_all = sum(full.run.steps(g) * n_bodies(full, g) for g in range(full.run.generations))
    later = [g["wall_s"] for g in gens if g["complete"] and g["gen"] > 0]
    return {
        "preset": name, "generations": gens, "stopped": stopped, "differs": {k: v for k, v in leaves(cfg).items()
                                                                              if base.get(k) != v},
        "partial": stopped or sum(g["complete"] for g in gens) < full.run.generations,
        "preset_generations": full.run.generations, "compile_s_est": compile_s,
        "gen0_s": gens[0]["wall_s"] if gens else None, "later_mean_s": statistics.mean(later) if later else None,
        "total_s": sum(g["wall_s"] for g in gens), "steps_per_body": sum(g["steps"] for g in gens),
        "env_steps_all": steps_all, "reference_s": steps_all / ref if ref else None,
        "full_steps_per_body": sum(full.run.steps(g) for g in range(full.run.generations)),
        "full_env_steps_all": full_steps_all, "full_reference_s": full_steps_all / ref if ref else None,
        "full_ours_s_extrapolated": extrapolate(cfg, gens, compile_s, full),
    }


def _s(x: float | None, width: int, digits: int = 1) -> str:
    return f"{'-':>{width}}" if x is None else f"{x:>{width},.{digits}f}"


def report(r: dict) -> None:
    """One preset: its generations, then its totals and ratios (the reference estimate / our wall)."""
    print(f"\n{'preset':14} {'gen':>3} {'bodies':>6} {'steps/body':>11} {'chunks':>7} {'wall s':>9} {'chunk s':>8} "
          f"{'agent-steps/s':>14}  status (wall from metrics.csv; a stopped generation to its last evaluation)")
    for g in r["generations"]:
        med = statistics.median(g["chunk_s"]) if g["chunk_s"] else None
        status = "done" if g["complete"] else f"stopped after chunk {g['chunks']} of {g['n_evals']}"
        print(f"{r['preset']:14} {g['gen']:>3} {g['bodies']:>6} {g['steps']:>11,} {g['chunks']:>7} {g['wall_s']:>9.1f} "
              f"{_s(med, 8)} {g['steps'] * g['bodies'] / g['wall_s']:>14,.1f}  {status}")
    done = sum(g["complete"] for g in r["generations"])
    print(f"{r['preset']}: {done}/{r['preset_generations']} generations{' (stopped by --max-wall)' * r['stopped']}, "
          f"gen 0 {_s(r['gen0_s'], 0)} s, later {_s(r['later_mean_s'], 0)} s, compile ~{_s(r['compile_s_est'], 0)} s, "
          f"total {r['total_s']:.1f} s, {r['env_steps_all']:,} env steps of all bodies, reference {_s(r['reference_s'], 0)} s")
    why = (["stopped by --max-wall"] * r["stopped"]
           + [f"differs from the preset: {', '.join(f'{k}={v}' for k, v in r['differs'].items())}"] * bool(r["differs"]))
    x = f"x {r['reference_s'] / r['total_s']:.2f}" if r["reference_s"] and r["total_s"] else "x -"
    print(f"ratio {x}: " + (f"PARTIAL ({'; '.join(why) or 'fewer generations'})" if r["partial"]
                            else "the preset's full experiment"))
    if r["partial"]:
        h = [x and x / 3600 for x in (r["full_reference_s"], r["full_ours_s_extrapolated"])]
        x = f"x {h[0] / h[1]:.2f}" if h[0] and h[1] else "x -"
        print(f"full experiment ({r['preset_generations']} generations, {r['full_env_steps_all']:,} env steps): "
              f"ours {_s(h[1], 0, 2)} h extrapolated, reference {_s(h[0], 0, 2)} h, ratio {x}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                                allow_abbrev=False)  # what it does not know goes to the train command's parser
    p.add_argument("--preset", nargs="+", default=["smoke"], help="preset names (smoke, paper, paper-fast, ...)")
    p.add_argument("--generations", type=int, help="= --run.generations (cut a run short)")
    p.add_argument("--steps-per-generation", type=int, help="= --run.steps_per_generation")
    p.add_argument("--max-wall", type=float, nargs="+", metavar="S", help="seconds a preset (one for all, or one each)")
    p.add_argument("--reference-steps", type=int, default=500, help="0 skips the reference loop")
    p.add_argument("--reference-device", default="cuda" if jax.default_backend() == "gpu" else "cpu")
    p.add_argument("--keep", metavar="DIR", help="write the run directories under DIR and keep them")
    p.add_argument("--json", metavar="OUT", help="write every row (and run metadata) as JSON, after each preset")
    args, rest = p.parse_known_args(argv)
    ns = cli.build_parser().parse_args(rest)  # the train command's --section.field V, checked by its parser
    unsupported = [k for k in ("config", "run_dir", "resume", "baseline", "devices") if getattr(ns, k) is not None]
    if unsupported:
        p.error(f"--{unsupported[0].replace('_', '-')} is not supported here; set --run.* fields instead")
    overrides = cli.field_overrides(ns)
    for path, v in (("run.generations", args.generations), ("run.steps_per_generation", args.steps_per_generation)):
        if v is not None:
            overrides[path] = v
    try:
        for name in args.preset:
            em.resolve(name, None, overrides)  # a bad preset or value fails before anything runs
    except ValueError as e:  # em.ConfigError
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.max_wall and len(args.max_wall) not in (1, len(args.preset)):
        p.error(f"--max-wall: give 1 or {len(args.preset)} values, got {len(args.max_wall)}")
    if args.reference_steps and importlib.util.find_spec("torch") is None:
        print("skipped: --reference-steps needs torch (pip install -e .[bench])")
        args.reference_steps = 0
    print(f"{device_line()}\npersistent compilation cache: {os.environ.get('JAX_COMPILATION_CACHE_DIR') or 'off'}",
          flush=True)
    ref = None
    if args.reference_steps:
        import peers  # the paper's loop, measured in this process

        ref = peers.reference_steps_per_s(args.reference_steps, args.reference_device)
        print(f"reference loop: {ref:.1f} steps/s (torch on {args.reference_device})", flush=True)
    budgets = args.max_wall * len(args.preset) if args.max_wall and len(args.max_wall) == 1 else args.max_wall
    rows = []
    with tempfile.TemporaryDirectory(prefix="end_to_end-") as tmp:
        for name, budget in zip(args.preset, budgets or [None] * len(args.preset)):
            run_dir = os.path.join(args.keep or tmp, f"{name}-{time.strftime('%Y%m%d-%H%M%S')}")
            print(f"\n== {name}: run directory {run_dir}", flush=True)
            rows.append(summarize(name, *run_preset(name, overrides, run_dir, budget), ref))
            report(rows[-1])  # now, so a killed call keeps what finished
            if args.json:
                write_json(args.json, argv, {"rows": rows}, overrides=overrides, reference_steps_per_s=ref,
                           reference_device=args.reference_device)
    return 0


if __name__ == "__main__":
    sys.exit(main())
