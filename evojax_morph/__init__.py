"""evojax-morph: evolve robot bodies for walking, a whole population trained at once on MJX.

The public API is the names of ``__all__`` (one line each in ``PUBLIC`` below; the page is
docs/api.md): what the benchmarks, the notebook and a script of yours build a run from.

    import evojax_morph as em
    cfg = em.resolve("smoke", None, {"run.generations": 1})
    em.run(cfg, "runs/mine")
    record = em.load_generation("runs/mine", em.generations("runs/mine")[-1])

They are looked up when first used (a module ``__getattr__``), so importing the package
imports neither JAX nor MuJoCo: the command line parses and checks its arguments before
either loads, and a name from ``body`` or ``config`` costs only its own module.

The sub-packages are the pipeline, each importing only those below it (checked by the
import-linter contracts in pyproject.toml): ``body`` (genome, template, MJCF, the padded
batch) -> ``tasks`` -> ``sim`` (the MJX env, the CPU twin, the Brax env) -> ``td3`` (the
learner) -> ``evolve`` -> ``config`` -> ``store`` (the run directory) -> ``loop`` (the
evolution loop) -> ``view`` (queries, pictures, the report) -> ``cli``; ``errors``,
``files`` and ``fields`` below them all.
"""

from importlib import import_module as _import_module

from evojax_morph.sim import _xla_cpu

# Batched Cholesky / triangular solves (MJX's solver, vmapped) deadlock XLA:CPU's thread
# pool in jax 0.10.x; see sim/_xla_cpu.py. Lowering rules are read at lowering time, so
# registering them once jax is imported covers every program compiled in this process;
# importing the package does not import jax itself.
_xla_cpu.apply_once_jax_is_imported()

# name: (module, attribute there, what it is), in the pipeline's order. Imported by name when
# used, so import-linter sees no import here (this module is the layers' container, in none of
# them). None of these names is a module of the package: ``run`` is the train command's loop,
# not ``train``, the module of ``python -m evojax_morph.train``, which, once imported, would
# take that attribute's place.
PUBLIC = {
    "Genome": ("evojax_morph.body.genome", "Genome", "a body: a torso and its legs of segments (frozen)"),
    "ant": ("evojax_morph.body.genome", "ant", "Gymnasium's Ant as a Genome"),
    "Capacity": ("evojax_morph.body.genome", "Capacity", "the most legs and segments per leg a body may have"),
    "to_mjcf": ("evojax_morph.body.mjcf", "to_mjcf", "a Genome's MuJoCo model as MJCF text"),
    "compile_model": ("evojax_morph.body.mjcf", "compile_model", "a Genome compiled by MuJoCo (an MjModel)"),
    "Physics": ("evojax_morph.body.mjcf", "Physics", "the simulation options every MJCF gets (timestep, solver)"),
    "EnvConfig": ("evojax_morph.tasks.config", "EnvConfig", "the env settings: task, capacity, physics, episodes"),
    "MorphEnv": ("evojax_morph.sim.env", "MorphEnv", "the batched MJX env of a task, (bodies, envs) at once"),
    "TD3Config": ("evojax_morph.td3.config", "TD3Config", "every setting of the learner"),
    "make_population_train": ("evojax_morph.td3.population", "make_population_train",
                              "the population trainer: TD3 jitted and vmapped over the bodies"),
    "EvolveConfig": ("evojax_morph.evolve.config", "EvolveConfig", "every setting of the evolution"),
    "init_population": ("evojax_morph.evolve.operators", "init_population", "a first population of random Genomes"),
    "Evolver": ("evojax_morph.evolve.evolver", "Evolver", "the evolution: init (generation 0), ask (bred genomes), tell (fitness)"),
    "RunConfig": ("evojax_morph.config", "RunConfig", "a whole run's settings: run, env, td3, evolve"),
    "preset": ("evojax_morph.config", "preset", "a preset's RunConfig by name (smoke, paper, ...)"),
    "resolve": ("evojax_morph.config", "resolve", "a preset, a config file and overrides as one RunConfig"),
    "ConfigError": ("evojax_morph.errors", "ConfigError", "a bad config value: its field's dotted path and what is wrong"),
    "run": ("evojax_morph.loop.evolution", "run", "train: evolve and train a RunConfig into a run directory"),
    "generations": ("evojax_morph.store.rundir", "generations", "the complete generations of a run directory"),
    "load_generation": ("evojax_morph.store.generation", "load_generation",
                        "one generation of a run read back (a GenerationRecord)"),
    "summarize": ("evojax_morph.store.summary", "summarize",
                  "one generation's best evolved body, the evolved mean and the Ant's fitness"),
    "RunDirError": ("evojax_morph.store.rundir", "RunDirError", "a folder that is not a run directory, or a damaged file of one"),
}

__all__ = list(PUBLIC)


def __getattr__(name: str):
    """A public name, read from its module on every access (not cached, so a test that
    patches the module's attribute patches this name too)."""
    if name not in PUBLIC:
        raise AttributeError(f"module 'evojax_morph' has no attribute {name!r}")
    module, attribute, _ = PUBLIC[name]
    return getattr(_import_module(module), attribute)


def __dir__() -> list:
    return sorted({*globals(), *__all__})
