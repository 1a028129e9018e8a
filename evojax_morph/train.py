"""``python -m evojax_morph.train``: evolve bodies, training every body of a generation at once.

The loop (one screen):

    population = Evolver.init(rng)                       # host, numpy
    for generation g:
        bodies = env.bodies(population [+ Ant])          # one batched mjx.Model, same structure
        state = trainer.init(keys, bodies)               # jitted + vmapped over bodies
        for each evaluation: state = trainer.step(state, bodies)   # eval_every env steps + eval
        fitness = trainer.fitness(state)                 # max over the evaluation history
        write the generation's artifacts; checkpoint atomically
        population, lineage = Evolver.ask(population, fitness, rng)

The compiled programs take the bodies as an argument, so every generation reuses them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys
import time

import numpy as np

from evojax_morph import config as C
from evojax_morph import genome as G

CHECKPOINT = "checkpoint.json"


# ---------------------------------------------------------------------------------------
# checkpoints: JSON only (no pickle), written atomically


def write_json_atomic(path: str, obj) -> None:
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def save_checkpoint(run_dir, generation, population, fitness, rng, lineage) -> None:
    """Everything the next generation needs: the population about to be trained, the
    survivors' fitness, the numpy Generator's state (JAX keys derive from the seed)."""
    write_json_atomic(
        os.path.join(run_dir, CHECKPOINT),
        {
            "format": "evojax-morph/checkpoint@1",
            "generation": generation,
            "population": [G.to_dict(g) for g in population],
            "fitness": [None if f is None else float(f) for f in fitness],
            "rng": rng.bit_generator.state,
            "lineage": lineage,
        },
    )


def load_checkpoint(run_dir: str, capacity: G.Capacity):
    path = os.path.join(run_dir, CHECKPOINT)
    try:
        with open(path) as f:
            ck = json.load(f)
        if ck.get("format") != "evojax-morph/checkpoint@1":
            raise ValueError("unknown format")
        population = [G.from_dict(g, capacity) for g in ck["population"]]
        rng = np.random.default_rng()
        rng.bit_generator.state = ck["rng"]
        fitness = [None if f is None else float(f) for f in ck["fitness"]]
        return int(ck["generation"]), population, fitness, rng, ck["lineage"]
    except FileNotFoundError:
        raise C.ConfigError(f"{run_dir}: not a run directory (no {CHECKPOINT})") from None
    except (ValueError, KeyError, TypeError, G.GenomeError) as e:
        raise C.ConfigError(f"{path}: damaged checkpoint ({e})") from None


# ---------------------------------------------------------------------------------------
# one generation


def train_generation(trainer, env, genomes, steps: int, key, progress=None, carried=None):
    """Train every genome at once for ``steps`` env steps each.

    ``carried`` ({index: rows}, see :mod:`evojax_morph.continuation`): survivors that
    continue from where they stopped instead of starting afresh.
    Returns (fitness (P,), curves (P, evals), curve_steps (P, evals), actor_params, metrics,
    state). A genome that MuJoCo can't compile is replaced by a stand-in and gets fitness -inf.
    """
    import jax

    from evojax_morph import batch, continuation, shard

    ok = []
    for g in genomes:
        try:
            batch.compile_padded(g, env.template)
            ok.append(True)
        except G.GenomeError:
            ok.append(False)
    n = len(genomes)
    # pad to a multiple of the device count with copies of genome 0 (results dropped)
    idx = shard.pad_population(n, shard.num_devices(trainer))
    genomes, ok = [genomes[i] for i in idx], [ok[i] for i in idx]
    stand_in = next((g for g, good in zip(genomes, ok) if good), G.ant())
    bodies = shard.place_bodies(trainer, env.bodies([g if good else stand_in for g, good in zip(genomes, ok)]))
    keys = jax.random.split(key, n)[idx]
    state = trainer.init(keys, bodies)
    if callable(carried):  # resumed run: rows saved on disk, structured like this state
        carried = carried(state)
    if carried:  # init evaluated the fresh agents at t = 0: evaluate the carried ones instead
        state = continuation.merge(state, carried)
        state = continuation.redo_first_eval(state, list(carried), trainer.evaluate(state, bodies))
    n_evals = max(1, -(-steps // trainer.cfg.eval_every))
    for e in range(n_evals):
        state, m = trainer.step(state, bodies)
        if progress is not None:
            progress(e + 1, int(np.asarray(m["env_steps"]).max()), np.asarray(m["fitness"])[:n])
    fitness = np.asarray(trainer.fitness(state), np.float64)[:n]
    fitness = np.where(np.isfinite(fitness) & np.asarray(ok[:n]), fitness, -np.inf)
    h = shard.unpad(shard.gather(state.history), n)
    count = int(np.asarray(h.count).max())
    curves = np.asarray(h.returns)[:, :count]
    curve_steps = np.asarray(h.steps)[:, :count]
    actors = shard.unpad(shard.gather(state.agent.actor_params), n)
    return fitness, curves, curve_steps, actors, {"compiled_ok": ok[:n]}, state


# ---------------------------------------------------------------------------------------
# the run


def run(cfg: C.RunConfig, run_dir: str, resume: bool = False, console=None) -> int:
    """Run (or resume) the evolution in ``run_dir``; see the module docstring."""
    import jax

    from evojax_morph import continuation, rundir, shard

    shard.initialize_distributed_from_env()  # multi-host: before any other JAX computation
    from evojax_morph.env import WalkEnv
    from evojax_morph.evolve import Evolver
    from evojax_morph.progress import Reporter

    # Every process of a multi-host run runs this same loop (same seed, same genomes, the
    # same gathered fitness); process 0 alone writes the run directory and reports.
    writer = jax.process_index() == 0
    os.makedirs(run_dir, exist_ok=True)
    evolver = Evolver(cfg.evolve)
    if resume:
        generation, population, fitness_prev, rng, lineage = load_checkpoint(run_dir, cfg.env.capacity)
    else:
        rng = np.random.default_rng(cfg.run.seed)
        population = evolver.init(rng)
        generation, fitness_prev = 0, [None] * len(population)
        lineage = [{"index": i, "parents": [], "ops": ["init"]} for i in range(len(population))]
        if writer:
            rundir.write_config(run_dir, C.to_dict(cfg))
            save_checkpoint(run_dir, 0, population, fitness_prev, rng, lineage)

    env = WalkEnv(cfg.env)
    trainer = shard.make_trainer(env, cfg.td3, cfg.run.devices)
    baseline = [G.ant()] if cfg.run.baseline == "ant" else []
    roles = ["evolved"] * len(population) + ["baseline:ant"] * len(baseline)
    carried = None  # survivors' training state, when they continue (continuation.py)
    if resume and cfg.run.survivors == "continue" and os.path.exists(continuation.path(run_dir, generation)):
        carried = lambda like, g=generation: continuation.load(run_dir, g, like)  # noqa: E731
    with Reporter(run_dir, cfg.run.generations, console, quiet=not writer) as report:
        while generation < cfg.run.generations:
            t0 = time.time()
            genomes, steps = population + baseline, cfg.run.steps(generation)
            key = jax.random.fold_in(jax.random.key(cfg.run.seed), generation)
            report.start_generation(generation, max(1, -(-steps // cfg.td3.eval_every)), len(genomes))

            def progress(evals, env_steps, fit):
                report.eval_done(evals, env_steps, fit, len(population))

            fitness, curves, curve_steps, actors, _, state = train_generation(
                trainer, env, genomes, steps, key, progress, carried)
            if cfg.run.survivors == "keep":  # survivors keep the fitness they earned
                for i, f in enumerate(fitness_prev):
                    if f is not None:
                        fitness[i] = f
            wall = time.time() - t0
            full_lineage = lineage + _baseline_lineage(baseline, len(population))
            evolved = fitness[: len(population)]
            ant = float(fitness[len(population)]) if baseline else float("nan")
            finite = evolved[np.isfinite(evolved)]
            if writer:
                rundir.write_generation(run_dir, generation, genomes, fitness, curves, curve_steps, full_lineage,
                                        actors, roles, cfg.env.physics)
                rundir.write_metrics(run_dir, generation, float(np.max(evolved)),
                                     float(np.mean(finite)) if finite.size else float("-inf"), ant, wall, steps)
                _plots(run_dir, generation, report.print)
            report.end_generation(generation, fitness, roles, full_lineage, wall, steps)
            population, lineage = evolver.ask(population, evolved, rng)
            survivors = {i for i, e in enumerate(lineage) if not e["parents"]}
            fitness_prev = [float(evolved[i]) if i in survivors else None for i in range(len(population))]
            generation += 1
            if cfg.run.survivors == "continue":  # the Ant baseline continues too, for a fair ratio
                keep = sorted(survivors) + list(range(len(population), len(genomes)))
                carried = continuation.take(state, keep)
                if writer:
                    continuation.save(run_dir, generation, carried)
            del state
            if writer:
                save_checkpoint(run_dir, generation, population, fitness_prev, rng, lineage)
                continuation.remove_older(run_dir, generation)
    return 0


def _plots(run_dir, generation, say) -> None:
    try:
        from evojax_morph import plots
    except ImportError as e:  # matplotlib missing (e.g. a bare GPU image): the data is saved
        say(f"plots skipped: {e}")
        return
    plots.fitness_curves(run_dir, generation)
    plots.best_vs_ant(run_dir)


def _baseline_lineage(baseline, offset):
    return [{"index": offset + k, "parents": [], "ops": ["baseline:ant"]} for k in range(len(baseline))]


# ---------------------------------------------------------------------------------------
# command line


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m evojax_morph.train",
        description="Evolve walking bodies; every body of a generation trains at once with TD3 on MJX.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--preset", default="smoke", help=f"starting configuration: {', '.join(C.PRESETS)}")
    p.add_argument("--config", help="JSON file of overrides, nested like config.json of a run")
    p.add_argument("--run-dir", help="where the run is written (default: runs/<preset>-<time>)")
    p.add_argument("--resume", metavar="RUN_DIR", help="continue the run in RUN_DIR from its checkpoint")
    p.add_argument("--baseline", choices=["ant", "none"], help="shortcut for --run.baseline")
    p.add_argument("--devices", type=int, help="shortcut for --run.devices (0 = all visible devices)")
    fields = p.add_argument_group("config fields (defaults shown are the smoke preset's)")
    for path, value, hint in C.leaf_fields(C.preset("smoke")):
        fields.add_argument(f"--{path}", dest=f"field:{path}", metavar="V", default=None,
                            help=f"(default: {json.dumps(C.to_dict(value))})")
    return p


def field_overrides(args: argparse.Namespace) -> dict:
    """{field path: parsed value} of the ``--section.field V`` options given on the command line."""
    hints = {path: hint for path, _, hint in C.leaf_fields(C.preset("smoke"))}
    given = {k[len("field:"):]: v for k, v in vars(args).items() if k.startswith("field:") and v is not None}
    return {path: C.parse_cli_value(v, hints[path], path) for path, v in given.items()}


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        overrides = field_overrides(args)
        if args.baseline:
            overrides["run.baseline"] = args.baseline
        if args.devices is not None:
            overrides["run.devices"] = args.devices
        if args.resume:
            run_dir = args.resume
            path = os.path.join(run_dir, "config.json")
            if not os.path.isfile(path):
                raise C.ConfigError(f"{run_dir}: not a run directory (no config.json)")
            cfg = C.from_dict(C.RunConfig, C.load_file(path), C.RunConfig())
        else:
            file_data = C.load_file(args.config) if args.config else None
            cfg = C.resolve(args.preset, file_data, overrides)
            run_dir = args.run_dir or os.path.join("runs", f"{args.preset}-{time.strftime('%Y%m%d-%H%M%S')}")
            if os.path.exists(os.path.join(run_dir, CHECKPOINT)):
                raise C.ConfigError(f"{run_dir}: already holds a run (use --resume {run_dir} to continue it)")
    except (C.ConfigError, G.GenomeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"run directory: {run_dir}")
    try:
        return run(cfg, run_dir, resume=bool(args.resume))
    except KeyboardInterrupt:
        print(f"\ninterrupted: the last completed generation is saved; continue with "
              f"python -m evojax_morph.train --resume {run_dir}", file=sys.stderr)
        return 130
    except C.ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
