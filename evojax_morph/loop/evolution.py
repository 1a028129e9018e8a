"""The evolution loop: every body of a generation trains at once, then the host evolves them.

    state = evolver.init(rng)                               # or the checkpoint's, on --resume
    while state.generation < generations:
        cohort = Cohort(population + [Ant], kept survivors)  # compiled once, padded for the devices
        rows = cohort.rows(train_cohort(...))               # TD3 on MJX, jitted + vmapped over bodies
        write gen_GGG/ and metrics.csv
        state = policy.next(evolver.ask(evolver.tell(state, fitness)))
        checkpoint.save(state)                              # atomically; --resume continues from it

The compiled programs take the bodies as an argument, so every generation reuses them (a
new batch size compiles once more: with ``--run.survivors keep`` the survivors are not
trained again, so generations after the first train a smaller batch, unless ``--run.batch
first`` pads it to generation 0's size). Each generation trains
in a padded template fitted to its bodies (``evojax_morph.body.template``; ``--run.template
full``: the capacity's), which only grows: a growth builds a new env and learner, one more
compile, and moves the survivors' rows into the new layout (``survivors.grow``). With
``--run.programs K`` > 1 the trained rows train in K groups of similar bodies instead, one
after another, each in its own fitted template (``_train_programs``); their actors are moved
into the generation's template, so the rows written are the same kind. The command line is
``cli/train.py``; ``python -m evojax_morph.train`` runs it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import time
from typing import Callable

import jax
import numpy as np

from evojax_morph import config as C
from evojax_morph import errors, fields
from evojax_morph.body import genome as G
from evojax_morph.body import mjx_warp, template
from evojax_morph.evolve.diversity import diversity
from evojax_morph.evolve.evolver import Evolver
from evojax_morph.loop import progress, survivors
from evojax_morph.loop.cohort import Cohort, Rows
from evojax_morph.stop import Interrupted, StopRequest
from evojax_morph.sim.env import make_env
from evojax_morph.store import checkpoint, rundir, lock, metrics, paused, run_config
from evojax_morph.store.generation import (OBS_MEAN, OBS_STD, GenerationRecord, SoFar, load_template, remove_so_far,
                                           write_generation, write_so_far)
from evojax_morph.store.summary import summarize
from evojax_morph.td3 import fitness, population, pytrees, remap, sharding
from evojax_morph.td3 import rows as state_rows


def run(cfg: C.RunConfig, run_dir: str, resume: bool = False, console=None, stop: StopRequest | None = None) -> int:
    """Run (or resume) the evolution in ``run_dir``. Returns 0, or 130 once ``stop`` was
    requested (Ctrl-C, or its wall-time budget: ``stop.by_budget``): the checkpoint stays at the
    last completed generation, and the one being trained keeps its training state
    (``gen_GGG/paused.npz``, ``run.pause_state``) for a resume to continue it. A resumed run that is complete returns 0 at
    once and writes nothing; otherwise a resume writes ``cfg`` into config.json when it
    changed (``--resume`` may change ``C.RESUMABLE`` fields). Another run on ``run_dir``
    is refused (rundir.RunDirError)."""
    stop = stop or StopRequest()
    check_devices(cfg.run.devices)  # before anything is written: a bad count is a ConfigError
    cfg = resolved_impl(cfg)  # what config.json records, and so what a resume and a replay step with
    # Every process of a multi-host run runs this same loop (same seed, same genomes, the same
    # gathered fitness); process 0 alone writes the run directory and reports.
    writer = jax.process_index() == 0
    os.makedirs(run_dir, exist_ok=True)
    with lock.lock(run_dir) if writer else contextlib.nullcontext():
        evolver = Evolver(cfg.evolve, cfg.env.capacity)
        if resume:
            state = checkpoint.load(run_dir, cfg.env.capacity)
        else:
            state = evolver.init(np.random.default_rng(cfg.run.seed))
        baseline = [G.ant()] if cfg.run.baseline == "ant" else []
        state = _fitted(state, baseline, cfg)
        if state.generation >= cfg.run.generations:
            return 0
        if writer:
            _start(run_dir, cfg, state, resume)
        policy = survivors.policy(cfg.run.survivors, run_dir, writer, state if resume else None, cfg.run.inherit)
        if resume and state.generation > 0:  # kept rows come back in the layout they were trained in
            survivors.grow(policy, _remap(cfg, load_template(run_dir, state.generation - 1), state.template))
        env = trainer = None  # built for each generation's template: a new template is a new program
        roles = [rundir.ROLE_EVOLVED] * len(state.population) + [rundir.ROLE_ANT] * len(baseline)
        with progress.Reporter(run_dir, cfg.run.generations, console, quiet=not writer, stop=stop) as report:
            session = _Session(cfg, report, stop, compiled=set(), run_dir=run_dir if writer else "")
            while state.generation < cfg.run.generations:
                if stop.boundary(state.generation):
                    return errors.EXIT_INTERRUPTED
                t0 = time.time()
                if env is None or env.spec != state.template:
                    env = make_env(cfg.env, state.template)
                    trainer = population.make_trainer(env, cfg.td3, cfg.run.devices, fitness_rule=C.fitness_rule(cfg))
                    report.print(f"template {state.template} (nv {env.layout.nv}, observation "
                                 f"{env.observation_size}, action {env.action_size})")
                cohort = Cohort(list(state.population) + baseline, roles, policy.kept, env.layout,
                                sharding.num_devices(trainer), len(roles) if cfg.run.batch == "first" else 0)
                try:
                    trained, train_state = _train(session, trainer, env, cohort, state.generation, policy.carried)
                except Interrupted:
                    return errors.EXIT_INTERRUPTED
                results = cohort.rows(trained)
                lineage = list(state.lineage) + [{"index": i, "parents": [], "ops": [roles[i]]}
                                                 for i in range(len(state.population), len(roles))]
                with stop.writing():  # a stop waits until the generation and the checkpoint are written
                    wall, steps = time.time() - t0, cfg.run.steps(state.generation)
                    spread = diversity(state.population)  # of the evolved bodies (the Ant is not one)
                    record = _record(state.generation, cohort, results, lineage, cfg)
                    if writer:
                        _write_generation(run_dir, record, cfg, wall, spread, report.print)
                    report.end_generation(record, wall, steps, spread, trained=cohort.trained, rule=cfg.run.fitness)
                    told = evolver.tell(state, record.fitness[: len(state.population)])
                    state = policy.next(told, evolver.ask(told)[0], results, train_state)
                    state = _grown(state, told.template, baseline, cfg, policy)
                    del train_state  # its device memory, before the next generation allocates its own
                    if writer:
                        checkpoint.save(run_dir, state)
                        rundir.remove_survivors_before(run_dir, state.generation)
    return 0


def resolved_impl(cfg: C.RunConfig) -> C.RunConfig:
    """``cfg`` with env.physics.impl "auto" made the impl it picks here (``mjx_warp.resolve``);
    a ConfigError for "warp" where warp-lang is absent (a resumed Warp run included)."""
    physics = mjx_warp.resolved(cfg.env.physics)
    if physics is cfg.env.physics:
        return cfg
    return dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, physics=physics))


def check_devices(devices: int) -> None:
    """ConfigError (run.devices) when more devices are asked than JAX sees, said before a
    run directory is created or written. Brings up the distributed system first (a
    multi-host run's devices are every host's; it must precede any other JAX call)."""
    sharding.initialize_distributed_from_env()
    visible = _visible_devices()
    if devices > len(visible):
        n = len(visible)
        raise errors.ConfigError("run.devices", f"asks for {devices} devices, but {n} {visible[0].platform} "
                                                f"device{' is' if n == 1 else 's are'} visible (0: every visible one)")


def _visible_devices() -> list:
    """jax.devices(), or a ConfigError naming JAX_PLATFORMS when the platform it asks for cannot
    start here (an unknown name is JAX's RuntimeError; ``cuda`` without a GPU or without JAX's
    CUDA plugin, a bare AssertionError in JAX 0.10)."""
    try:
        return jax.devices()
    except (RuntimeError, AssertionError) as e:
        asked = os.environ.get("JAX_PLATFORMS", "").strip()
        if not asked:
            raise
        why = str(e).split(" (set JAX_PLATFORMS=")[0].rstrip(". ") or f"no {asked} device, or no JAX plugin for it, here"
        raise errors.ConfigError("JAX_PLATFORMS", f"{asked!r} cannot be used on this machine ({why}); unset "
                                                  "JAX_PLATFORMS to let JAX choose, or set it to cpu") from None


@dataclasses.dataclass(frozen=True)
class _Session:
    """What every generation of one process's run shares."""

    cfg: C.RunConfig
    report: progress.Reporter
    stop: StopRequest
    compiled: set  # (template, batch size) pairs this process has compiled the programs for
    run_dir: str = ""  # where a generation's evaluations so far are written ("": not by this process)
    programs: dict = dataclasses.field(default_factory=dict)  # run.programs > 1: {template: (env, trainer)}


def _train(session: _Session, trainer, env, cohort, generation: int, carried):
    """One generation's training with its progress: evaluation chunks reported, a stop
    requested raising Interrupted between them. Returns train_cohort's results."""
    cfg, report, stop, compiled = session.cfg, session.report, session.stop, session.compiled
    if cfg.run.programs > 1:
        return _train_programs(session, cohort, generation)
    steps, n_evals = _budget(cfg, generation)
    report.start_generation(generation, n_evals, len(cohort.trained))
    if not cohort.trained:
        return None, None
    program = (cohort.layout.spec, len(cohort.order))  # a new template or batch size compiles
    if program not in compiled:
        grew = compiled and all(spec != program[0] for spec, _ in compiled)
        # a resumed process compiles its programs again, whatever generation it starts at
        first = "first generation" if generation == 0 else "resumed: this process's first compile"
        report.compiling(first if not compiled else f"the template grew to {program[0]}" if grew
                         else f"{len(cohort.trained)} bodies: kept survivors are not trained again")
        compiled.add(program)
    so_far, evolved = _so_far(cohort)

    def progress(evals, env_steps, fitness, ended=None):
        if ended is not None and session.run_dir:  # gen_GGG/so_far.csv: what a stop leaves of the generation
            write_so_far(session.run_dir, generation, SoFar(list(cohort.trained),
                                                            [cohort.roles[i] for i in cohort.trained], *ended))
        so_far[cohort.trained] = fitness
        report.eval_done(evals, env_steps, so_far, evolved)
        if stop.boundary(generation, evals, n_evals) and evals < n_evals:  # after the last chunk it is written
            raise Interrupted

    return train_cohort(trainer, env, cohort, steps, _key(cfg, generation), progress, carried,
                        pause=_pause(session, cohort, generation))


def _budget(cfg, generation: int) -> tuple[int, int]:
    """(env steps a body, evaluation chunks) of ``generation``."""
    steps = cfg.run.steps(generation)
    return steps, max(1, -(-steps // cfg.td3.eval_every))


def _so_far(cohort):
    """(each row's fitness so far: a kept row's, -inf for one that trains; how many evolve)."""
    so_far = np.array([cohort.kept[i].fitness if i in cohort.kept else -np.inf for i in range(len(cohort.genomes))])
    return so_far, cohort.roles.count(rundir.ROLE_EVOLVED)


def _key(cfg, generation: int):
    """The PRNG key of ``generation``'s training."""
    return jax.random.fold_in(jax.random.key(cfg.run.seed), generation)


def _train_programs(session: _Session, cohort, generation: int):
    """``run.programs`` K > 1: the cohort's trained rows in K groups of similar bodies
    (``template.partition``), each trained as its own cohort in its own fitted template (the
    same rule, ``template.grow`` from nothing), env, trainer and programs, one after another,
    with the key of the generation folded with the group's index. Each group's actors are
    moved into the generation's template (``cohort.layout.spec``, which covers every group's)
    and the rows put back in ``cohort.trained`` order: (Rows, None: no TrainState, so nothing
    is carried). No pause state: a stop between chunks trains the generation again."""
    cfg, report, stop = session.cfg, session.report, session.stop
    steps, n_evals = _budget(cfg, generation)
    genomes = [cohort.genomes[i] for i in cohort.trained]
    groups = template.partition(genomes, cfg.run.programs, cfg.env.capacity) if genomes else []
    total = n_evals * len(groups)
    report.start_generation(generation, max(total, 1), len(cohort.trained))
    if not genomes:
        return None, None
    so_far, evolved = _so_far(cohort)
    key = _key(cfg, generation)
    parts, before = [], 0  # before: env steps of the groups trained, summed over their bodies
    for g, members in enumerate(groups):
        rows = [cohort.trained[j] for j in members]
        env, trainer, sub = _program(session, [cohort.genomes[i] for i in rows], [cohort.roles[i] for i in rows], g)

        def progress(evals, env_steps, fitness, ended=None, rows=rows, done=g * n_evals, before=before):
            so_far[rows] = fitness  # the report's steps per body: the mean over every trained body
            report.eval_done(done + evals, (before + len(rows) * env_steps) // len(genomes), so_far, evolved)
            if stop.boundary(generation, done + evals, total) and done + evals < total:
                raise Interrupted

        trained, _ = train_cohort(trainer, env, sub, steps, jax.random.fold_in(key, g), progress)
        moved = remap.remap(cfg.env, env.layout.spec, cohort.layout.spec)
        got = sub.rows(trained)
        before += len(rows) * int(np.nanmax(got.steps, initial=0))
        parts.append((members, got if moved is None else dataclasses.replace(got, actors=moved.actor(got.actors))))
    return _merged(parts, len(genomes)), None


def _program(session: _Session, genomes, roles, g: int):
    """(env, trainer, Cohort) of one group of ``run.programs``: its fitted template's env and
    trainer, built once per template in a session."""
    cfg, report = session.cfg, session.report
    spec = template.grow(None, genomes, cfg.env.capacity, cfg.run.template)
    if spec not in session.programs:
        env = make_env(cfg.env, spec)
        session.programs[spec] = env, population.make_trainer(env, cfg.td3, cfg.run.devices,
                                                              fitness_rule=C.fitness_rule(cfg))
        report.print(f"program {g}: {len(genomes)} bodies in template {spec} (nv {env.layout.nv}, observation "
                     f"{env.observation_size}, action {env.action_size})")
    env, trainer = session.programs[spec]
    sub = Cohort(genomes, roles, {}, env.layout, sharding.num_devices(trainer))
    if (spec, len(sub.order)) not in session.compiled:
        report.compiling(f"program {g} of {cfg.run.programs}: {len(genomes)} bodies in {spec}")
        session.compiled.add((spec, len(sub.order)))
    return env, trainer, sub


def _merged(parts, n: int) -> Rows:
    """One Rows of ``n`` rows from groups' [(indices into the n, their Rows)], curves padded
    with NaN to the longest; actors in one template's shapes."""
    width = max(r.curves.shape[1] for _, r in parts)
    curves, steps, train = (np.full((n, width), np.nan) for _ in range(3))
    fitness = np.full(n, -np.inf)
    actors = {k: np.zeros((n, *v.shape[1:]), np.float32) for k, v in parts[0][1].actors.items()}
    for members, r in parts:
        fitness[members] = r.fitness
        k = r.curves.shape[1]
        curves[members, :k], steps[members, :k], train[members, :k] = r.curves, r.steps, r.trained_curves
        for name, leaf in r.actors.items():
            actors[name][members] = leaf
    return Rows(fitness, curves, steps, actors, train)


@dataclasses.dataclass(frozen=True)
class Pause:
    """Where a generation stopped between its chunks keeps its whole training state
    (``gen_GGG/paused.npz``, store/paused.py), and ``match``: a digest of what a later process
    must train the same to continue from it (the bodies, the template, the settings)."""

    path: str
    match: str
    say: Callable[[str], None]


def _pause(session: _Session, cohort, generation: int) -> Pause | None:
    """The generation's Pause, or None: not this process's to write (``run_dir`` empty), off
    (``run.pause_state``), or a multi-host run (each host holds only its shards)."""
    cfg = session.cfg
    if not session.run_dir or not cfg.run.pause_state or jax.process_count() > 1:
        return None
    what = {"generation": generation, "template": str(cohort.layout.spec), "roles": cohort.roles,
            "genomes": [G.dumps(g) for g in cohort.genomes], "trained": list(cohort.trained),
            "steps": cfg.run.steps(generation), "seed": cfg.run.seed,
            "td3": fields.to_dict(cfg.td3), "env": fields.to_dict(cfg.env)}
    digest = hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()
    return Pause(rundir.paused_path(session.run_dir, generation), digest, session.report.print)


def _continue_paused(pause: Pause | None, state):
    """(state, chunks done): the paused state where ``pause``'s file matches, else (state, 0)."""
    if pause is None or not os.path.exists(pause.path):
        return state, 0
    if paused.read_meta(pause.path).get("match") != pause.match:
        pause.say(f"{pause.path}: trained with other bodies or settings; the generation starts over")
        return state, 0
    state, meta = paused.load(pause.path, state)
    pause.say(f"continuing the generation after its chunk {meta['chunks']} ({pause.path})")
    return state, int(meta["chunks"])


def _keep_paused(pause: Pause | None, state, chunks: int) -> None:
    if pause is not None:
        pause.say(f"saving the generation's training state after chunk {chunks}, for --resume ...")
        size = paused.save(pause.path, state, {"match": pause.match, "chunks": chunks})
        pause.say(f"saved {pause.path} ({size / 1e9:.2f} GB)")


def train_cohort(trainer, env, cohort, steps: int, key, progress=None, carried=None, pause: Pause | None = None):
    """Train the cohort's trained rows at once, ``steps`` env steps each.

    ``carried`` (survivors.Continue): rows that start from the training state they ended the
    last generation with, or a function that reads them given a TrainState like this one.
    ``progress(evals, env_steps, fitness, ended=(curves, env_steps, train_curves))`` is called
    after each evaluation chunk, ``ended`` every evaluation that has ended ((n, k) each, fitness
    and training returns, NaN past a row's). Returns (cohort.Rows of the trained rows, in
    ``cohort.trained`` order; the TrainState). ``pause``: a stop raised by ``progress`` first
    saves the state there, and a matching state saved there is continued from. Under impl "warp"
    Python's garbage collector runs only between the programs (``mjx_warp.PausedGc``)."""
    with mjx_warp.PausedGc(getattr(env, "warp", False)) as gc_pause:
        bodies = sharding.place_bodies(trainer, cohort.bodies(env.obs_mask, env.healthy_range))
        state = _started(trainer, cohort, key, bodies, carried)
        n = len(cohort.trained)
        state, done = _continue_paused(pause, state)
        for e in range(done, max(1, -(-steps // trainer.cfg.eval_every))):
            state, m = trainer.step(state, bodies)
            if progress is not None:
                try:
                    progress(e + 1, int(np.asarray(m["env_steps"]).max()), np.asarray(m["fitness"])[:n],
                             ended=_ended(state, n))
                except Interrupted:
                    _keep_paused(pause, state, e + 1)
                    raise
            gc_pause.between(m)
        state = trainer.finish(state, bodies)  # eval_lanes: the last evaluations end here
        h = sharding.unpad(sharding.gather(state.history), n)
        count = int(np.asarray(h.count).max())
        actors = acting_arrays(state.agent, n)
        out = Rows(np.asarray(trainer.fitness(state), np.float64)[:n], np.asarray(h.returns)[:, :count],
                   np.asarray(h.steps)[:, :count], actors, np.asarray(h.train_returns)[:, :count])
    return out, state


def _started(trainer, cohort, key, bodies, carried):
    """The cohort's fresh TrainState, with ``carried``'s rows (train_cohort) merged in."""
    state = trainer.init(cohort.keys(key), bodies)
    if callable(carried):
        carried = carried(state)
    if carried:
        state = state_rows.merge(state, carried)
        if not trainer.cfg.eval_lanes:  # init evaluated the fresh agents at t = 0: evaluate the carried ones
            train, fit = trainer.evaluate_both(state, bodies)
            state = state_rows.redo_first_eval(state, list(carried), fit, train)
    return state


def _ended(state, n: int):
    """(fitness returns, env steps, training returns), (n, k) each, of the evaluations the first
    ``n`` rows' histories hold (NaN past a row's count: with evaluation lanes, rows end theirs at
    different steps)."""
    h = sharding.unpad(sharding.gather(state.history), n)
    counts = np.minimum(np.asarray(h.count), np.asarray(h.returns).shape[-1])
    k = int(counts.max()) if counts.size else 0
    held = np.arange(k)[None] < counts[:, None]
    pick = lambda x: np.where(held, np.asarray(x, np.float64)[:, :k], np.nan)  # noqa: E731
    return pick(h.returns), pick(h.steps), pick(h.train_returns)


def acting_arrays(agent, n: int) -> dict:
    """What actors.npz keeps of the first ``n`` rows of a population's agent (AgentState):
    {'/'-joined path: (n, ...) array} of the actors' params and, with td3.obs_norm, the mean and
    std they read observations through (store.generation.OBS_STATS), so that a replay acts as
    the batch did."""
    actors = pytrees.flat_arrays(sharding.unpad(sharding.gather(agent.actor_params), n))
    if agent.obs_stats is not None:
        stats = sharding.unpad(sharding.gather(agent.obs_stats), n)
        actors |= {OBS_MEAN: np.asarray(stats.mean), OBS_STD: np.asarray(stats.std)}
    return actors


def _fitted(state, baseline, cfg: C.RunConfig):
    """``state`` with its generation's template: a checkpoint's as it recorded it, a new run's
    fitted to its first cohort (the population and the baselines)."""
    if state.template is not None:
        return state
    spec = template.grow(None, list(state.population) + baseline, cfg.env.capacity, cfg.run.template)
    return dataclasses.replace(state, template=spec)


def _grown(state, current, baseline, cfg: C.RunConfig, policy):
    """The bred ``state`` with the template its generation trains in: ``current`` grown by
    what its cohort (the population and the baselines) needs; the survivor policy's rows are
    moved into it."""
    spec = template.grow(current, list(state.population) + baseline, cfg.env.capacity, cfg.run.template)
    survivors.grow(policy, _remap(cfg, current, spec), state.generation)
    return dataclasses.replace(state, template=spec)


def _remap(cfg: C.RunConfig, old, new):
    """The ``td3.remap.Remap`` of ``cfg``'s task from template ``old`` to ``new`` (None: the same)."""
    return remap.remap(cfg.env, old, new)


def _start(run_dir: str, cfg: C.RunConfig, state, resume: bool) -> None:
    """config.json, and a new run's checkpoint of generation 0 (so a kill before the first
    generation is done resumes too)."""
    if not resume:
        run_config.write_config(run_dir, cfg)
        checkpoint.save(run_dir, state)
    elif run_config.load_config(run_dir) != cfg:  # --resume changed a C.RESUMABLE field
        run_config.write_config(run_dir, cfg)


def _record(generation: int, cohort, rows, lineage, cfg: C.RunConfig) -> GenerationRecord:
    """The generation whole, as the store writes it. Its fitness is the learner's; where each
    came from under run.fitness (mean-last: the first evaluation averaged; NaN where none did)
    and its t = 0 evaluation are read off the rows' curves (a kept survivor's: the training
    that earned it)."""
    _, at = fitness.of_curves(rows.curves, rows.steps, C.fitness_rule(cfg))
    return GenerationRecord(generation, cohort.genomes, rows.fitness, cohort.roles, rows.curves, rows.steps, lineage,
                            np.where(np.isfinite(rows.fitness), at, np.nan),
                            fitness.t0_returns(rows.curves, rows.steps), cohort.layout.spec, rows.actors,
                            train_curves=rows.trained_curves)


def _write_generation(run_dir, record: GenerationRecord, cfg: C.RunConfig, wall: float, spread, say) -> None:
    """gen_GGG/, its metrics.csv row and the run's figures (skipped, said, without matplotlib)."""
    write_generation(run_dir, record, cfg.env.physics)
    remove_so_far(run_dir, record.generation)  # the generation's curves.csv holds it all now
    rundir.remove_paused(run_dir, record.generation)
    s = summarize(record.fitness, record.roles)
    metrics.write_metrics(run_dir, record.generation, s.best, s.mean, s.ant, wall, cfg.run.steps(record.generation),
                          spread)
    try:  # here, not at the top: matplotlib is optional (a bare GPU image may lack it)
        from evojax_morph.store import figures
    except ImportError as e:  # matplotlib missing (e.g. a bare GPU image): the data is saved
        say(f"plots skipped: {e}")
        return
    figures.fitness_curves(run_dir, record.generation)
    figures.best_vs_ant(run_dir)
