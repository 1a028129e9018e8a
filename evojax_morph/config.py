"""Run configuration: nested frozen dataclasses, presets, JSON files and CLI overrides.

A run is configured by ``RunConfig`` = ``run`` fields + ``env`` (EnvConfig, with its
``capacity`` and ``physics``) + ``td3`` (TD3Config) + ``evolve`` (EvolveConfig). Every
leaf field can be set on the command line as ``--section.field VALUE`` (for example
``--td3.batch_size 512`` or ``--env.physics.integrator RK4``) and in a JSON config file
of the same nesting; the resolved config is saved with every run. What ``--help`` /
``--help-all`` say of a field, and what values it takes, is declared once beside it
(``fields.setting``, in the section's own module); :func:`choices` collects the allowed
values of every field that takes one of a few, ``PRESET_HELP`` is the presets' lines;
``RESUMABLE`` lists what ``--resume`` may change. Importing this module imports no JAX.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any

from evojax_morph import tasks
from evojax_morph.body import genome as G
from evojax_morph.body.template import MODES as TEMPLATE_MODES
from evojax_morph.errors import ConfigError
from evojax_morph.evolve.config import EvolveConfig, check_capacity
from evojax_morph.fields import check_fields, field_choices, from_dict, get_path, nest, setting, to_dict
from evojax_morph.tasks.config import PAPER_FITNESS, EnvConfig
from evojax_morph.td3 import fitness as F
from evojax_morph.td3.config import TD3Config


INHERIT = ("none", "parent")
BUDGETS = ("linear", "static")
SURVIVORS = ("keep", "retrain", "continue")
BASELINES = ("ant", "none")
BATCH_MODES = ("exact", "first")


@dataclass(frozen=True)
class Run:
    """What the evolution loop does (the other sections say how bodies train)."""

    generations: int = setting(9, "generations to evolve (--resume may raise it)", ge=1)
    budget: str = setting("linear", "env steps per body in a generation: linear = steps_per_generation x "
                                    "(generation + 1), as the paper; static = steps_per_generation", choices=BUDGETS)
    steps_per_generation: int = setting(50_000, "env steps per body in a generation (the linear budget multiplies "
                                                "it)", ge=1)
    survivors: str = setting("keep", "bodies kept into the next generation: keep their fitness and trained actor "
                                     "(the published code; not trained again), retrain them from scratch, or "
                                     "continue training them",
                             short="the bodies kept: keep their fitness (the published code), retrain, or continue",
                             choices=SURVIVORS)
    inherit: str = setting("none", "children: parent = start from the first parent's trained actor, critics and "
                                   "optimiser states (replay buffer empty, warm-up kept; where the policy shapes "
                                   "match), none = fresh",
                           short="children start from their first parent's trained agent, or fresh", choices=INHERIT)
    baseline: str = setting("ant", "ant: train the hand-designed Ant in the same batch, for best vs Ant; none "
                                   "(shortcut --baseline)", choices=BASELINES)
    template: str = setting("fit", "fit: the padded template sized to each generation's bodies (legs, segments, "
                                   "joint kinds, torso shapes; grown, never shrunk, so a run compiles a program "
                                   "per growth); full: always env.capacity's, with every part", choices=TEMPLATE_MODES)
    batch: str = setting("exact", "exact = a generation's batch holds only the bodies that train (kept survivors "
                                  "leave it: one more compile in generation 1); first = every generation pads to "
                                  "generation 0's batch size (the padding's results dropped): one compile per "
                                  "template, more compute per generation once survivors are kept", choices=BATCH_MODES)
    programs: int = setting(1, "the generation's trained bodies in K groups of similar bodies, each trained in its "
                               "own fitted template and programs, one group after another; more programs compile "
                               "more but step less padding (XLA FLOPs: benchmarks/physics.py --cost --programs). "
                               "K > 1: no pause state (a stopped generation trains again from its start), and "
                               "not with run.survivors continue or run.inherit parent", ge=1)
    pause_state: bool = setting(True, "a generation stopped between its evaluation chunks (--max-wall, Ctrl-C) saves "
                                      "its whole training state, the replay included, to gen_GGG/paused.npz, and "
                                      "--resume continues it from there; false = a resumed run trains that "
                                      "generation again from its start (the file can take GBs)")
    seed: int = setting(0, "seed of the evolution and of every JAX key")
    devices: int = setting(0, "devices the population is sharded over, 0 = every visible device (shortcut "
                              "--devices; --resume may change it)", ge=0)
    fitness: str = setting("max", "a body's fitness from its evaluations (every td3.eval_every env steps and one "
                                  "at t = 0, before any update): max = the maximum over all of them, t = 0 "
                                  "included (the seed's rule; reproduces the paper, but at short budgets ranks "
                                  "bodies by how well their untrained policy stands still: under the seed's reward"
                                  " the untrained Ant's -8.8 beat every later evaluation through 100k steps); max-"
                                  "trained = the maximum over the evaluations after td3.warmup_steps (learning "
                                  "started; for every body alike, continued and inheriting ones too): ranks what "
                                  "TD3 taught; mean-last = the mean of the last fitness_last evaluations: robust "
                                  "to one lucky evaluation, rewards where training ended",
                           short="max incl. t = 0 (the paper's; short budgets rank untrained policies), "
                                 "max-trained (what TD3 taught), mean-last (robust)", choices=F.MODES)
    fitness_last: int = setting(5, "evaluations run.fitness mean-last averages (all of them when there are fewer)",
                                ge=1)

    def __post_init__(self):
        check_fields(self, "run")

    def steps(self, generation: int) -> int:
        """Env steps per body in generation ``generation`` (0-based)."""
        factor = generation + 1 if self.budget == "linear" else 1
        return self.steps_per_generation * factor


@dataclass(frozen=True)
class RunConfig:
    """A whole run's settings: ``run`` (generations, budgets, survivors), ``env``, ``td3``
    and ``evolve``, checked together on construction (ConfigError naming the field)."""

    run: Run = field(default_factory=Run)
    env: EnvConfig = field(default_factory=EnvConfig)
    td3: TD3Config = field(default_factory=TD3Config)
    evolve: EvolveConfig = field(default_factory=EvolveConfig)

    @staticmethod
    def upgrade(data: dict, base: "RunConfig") -> dict:
        """A config file's fields that are no longer fields (``RETIRED``, ``RETIRED_FITNESS``)
        as the fields that replaced them (``fields.from_dict`` calls it first)."""
        return _retire(data, base)

    def __post_init__(self):
        tasks.get(self.env.task)  # ConfigError (env.task) naming the registered tasks
        check_capacity(self.evolve, self.env.capacity, "env.capacity")  # the operators get env.capacity
        run, td3 = self.run, self.td3
        if run.fitness == "max-trained" and run.steps(0) <= td3.warmup_steps:
            raise ConfigError("run.fitness", f"max-trained counts only evaluations after the warm-up, but generation "
                                             f"0 trains {run.steps(0)} env steps per body and td3.warmup_steps is "
                                             f"{td3.warmup_steps}: no evaluation would count")
        if run.programs > 1 and (run.survivors == "continue" or run.inherit == "parent"):
            raise ConfigError("run.programs", f"{run.programs} needs run.survivors keep or retrain and run.inherit "
                                              "none (a carried agent has one template's shapes)")
        if run.fitness == "mean-last" and run.fitness_last > td3.history_length:
            raise ConfigError("run.fitness_last", f"must be <= td3.history_length ({td3.history_length}), the "
                                                  f"evaluations kept per body, got {run.fitness_last}")


def fitness_rule(cfg: "RunConfig") -> F.FitnessRule:
    """The selection rule of ``cfg`` (``run.fitness``, with the learner's warm-up)."""
    return F.FitnessRule(cfg.run.fitness, cfg.run.fitness_last, cfg.td3.warmup_steps)


def _smoke() -> RunConfig:
    cap = G.Capacity(max_legs=4, max_segments=3)
    return RunConfig(
        # batch "first": on a CPU compiling is most of a smoke run, and one compile is half of two
        run=Run(generations=2, budget="static", steps_per_generation=600, baseline="ant", batch="first"),
        env=EnvConfig(capacity=cap, episode_length=100),
        td3=TD3Config(
            warmup_steps=200, batch_size=64, hidden=(64, 64), buffer_size=10_000, num_envs=2,
            eval_every=200, eval_episodes=2,
        ),
        evolve=EvolveConfig(population=4, breeds=1, init_legs=(1, 4), init_segments=(1, 3)),
    )


def _paper_env() -> EnvConfig:
    """The ``paper*`` presets' env (issue 40, docs/tasks.md): trained under Gymnasium Ant-v4's
    shaping (``walk-ant-v4``: healthy reward 1, ctrl cost 0.5, the healthy range fitted to each
    body, no contact forces, RK4), ranked under the paper's reward (``env.fitness``: the ``walk``
    task's weights, no healthy reward), so a body that only stands scores about 0, as in the
    paper. Under the paper's reward itself no TD3 tried here learnt to walk (docs/td3.md).
    Physics ``impl`` auto: MJX's Warp implementation on a GPU where warp-lang is installed, else
    JAX (the run's config.json records which). Under RK4 both follow CPU MuJoCo within 1 mm at
    0.5 s for generation 0 and the genome's limits (docs/padding.md); on an H100 Warp stepped the
    paper cohort 3.1x faster than JAX (benchmarks/RESULTS.md)."""
    cfg = tasks.get("walk-ant-v4").default_config(fitness=PAPER_FITNESS)
    return dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, impl="auto"))


# The paper* presets' learner: TD3Config.parallel() (FastTD3's recipe, docs/td3.md) sized for one
# population of 11 bodies (the paper's 10 and the Ant) in one padded template (the seed's first
# cohort: 5 x 4, observation 191, action 20) on one 80 GB GPU. 256 envs a body, as the recipe
# that learnt the Ant (8 Ants, one H100: 2,534 at 435k env steps); its default 1024 would need
# 11 x 1024 x 10,240 transitions x 817 B = 94 GB of replay, 256 needs 23.5 GB. The batch and
# the critic stay the recipe's (2 updates of 32,768 per vector step: 256 samples per env step,
# critics 1024-512-256): by XLA's cost analysis (CPU) the physics of the 5 x 4 template under
# RK4 (425 MFLOP, 124 MB per control step of one env, a floor) is 60 % of a vector step's bytes
# with that learner (229 GB against 350), 75 % with a 512-256 critic: the smaller critic would
# save at most a quarter of the step's traffic, and on the Ant it learnt less per wall second
# (docs/td3.md, "The presets against the paper").
PAPER_ENVS = 256
# Env steps per body in generation 0 (linear: x (generation + 1), the paper's schedule): 10
# evaluations of 100 vector steps, so the last 3 that judge whether a body learned
# (view/learned.py) come after the first 175k. The paper's 50,000 is 2 evaluations of this
# recipe. Provisional: the budget at which the Ant reaches 3,000 is measured on a GPU.
PAPER_STEPS = 256_000


def _paper_td3() -> TD3Config:
    return TD3Config.parallel(num_envs=PAPER_ENVS)


def _paper(**run) -> RunConfig:
    """A ``paper*`` preset: the paper's population and schedule, its env (:func:`_paper_env`),
    the parallel learner; ``run``: what the preset changes of the run section."""
    return RunConfig(run=Run(**{"steps_per_generation": PAPER_STEPS, **run}), env=_paper_env(), td3=_paper_td3())


PRESETS = {
    "smoke": _smoke,
    "paper": _paper,
    # the paper's other arm: its children get a micro mutation only (it reports 1100 here, 2100
    # with macro as well); everything else as `paper`
    "paper-micro": lambda: dataclasses.replace(_paper(), evolve=EvolveConfig(p_macro=0.0)),
    "paper-static": lambda: _paper(budget="static", steps_per_generation=500_000),
    # the paper's learner and budget: Fujimoto's TD3 (one update of 256 per env step), 50k x
    # (generation + 1) env steps per body, as the seed project trained every body
    "paper-faithful": lambda: RunConfig(env=_paper_env()),
    # The paper's population and env-step budget with the FastTD3-style recipe (32 envs per
    # body, 2 updates of batch 4096 per vector step): 1/16 of the sequential updates, the
    # route to running the whole experiment in minutes on one GPU. Its learning against the
    # faithful recipe is still to be measured on a GPU (benchmarks/RESULTS.md).
    "paper-fast": lambda: RunConfig(td3=TD3Config.fast(), env=_paper_env()),
    # the paper's named future work: the hand-made Ant against mutated copies of itself
    "paper-seeded": lambda: dataclasses.replace(_paper(), evolve=EvolveConfig(seed_genomes=("ant",))),
    "large": lambda: RunConfig(
        run=Run(generations=20, budget="static", steps_per_generation=200_000),
        # 256 bodies x 100k bfloat16 transitions x 1.6 kB = 40 GB of replay on one 80 GB card
        td3=TD3Config.fast(buffer_size=100_000),
        evolve=EvolveConfig(population=256, num_parents=64, breeds=64),
    ),
}


PRESET_HELP = {  # one line each in --help
    "smoke": "a few CPU minutes: 2 generations of 4 bodies + the Ant, tiny TD3",
    "paper": "10 bodies x 9 gens; Ant-v4 reward; parallel TD3",
    "paper-micro": "as paper, micro mutation only (evolve.p_macro 0)",
    "paper-static": "as paper, with the published code's static 500k steps per body",
    "paper-faithful": "as paper, with the paper's TD3 and 50k x gen",
    "paper-fast": "as paper, same env steps, fast TD3: 32 envs/body, 1/16 the updates",
    "paper-seeded": "as paper, the first population the Ant and 9 mutated copies of it",
    "large": "256 bodies, 20 generations of 200k steps, fast TD3 (one 80 GB GPU)",
}


def preset(name: str) -> RunConfig:
    """The RunConfig of preset ``name`` (a key of ``PRESETS``); another name is a ConfigError
    listing them."""
    if name not in PRESETS:
        raise ConfigError("--preset", f"must be one of {', '.join(PRESETS)}, got {name!r}")
    return PRESETS[name]()


def load_file(path: str) -> dict:
    """A ``--config`` file's data: a JSON object nested like a run's config.json. Every
    problem is a ConfigError naming the file."""
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except OSError as e:
        raise ConfigError(path, f"cannot read config file: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise ConfigError(path, f"not a UTF-8 text file (byte {e.start}: {e.reason})") from None
    except json.JSONDecodeError as e:
        raise ConfigError(path, f"malformed JSON: {e.msg} (line {e.lineno})") from None
    except (ValueError, RecursionError) as e:  # e.g. a 5000-digit integer, or nesting too deep
        raise ConfigError(path, f"malformed JSON: {' '.join(str(e).split())}") from None
    if not isinstance(data, dict):
        raise ConfigError(path, 'the top level must be a JSON object ({"section": {"field": value}}), '
                                f"got {_json_type(data)}")
    return data


def _json_type(value) -> str:
    """A decoded JSON value's kind, in JSON's words."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    return {dict: "an object", list: "a list", str: "a string"}.get(type(value), "a number")


# Fields that are no longer fields: each mirrored the env field named here, which the
# evolver and the learner now get from the env config instead. Config files written before
# (every run's config.json) still hold them: they are accepted when they agree with the env
# field, as they always did, and dropped; a file where they disagree is refused, naming both.
RETIRED = {"evolve.capacity": "env.capacity", "td3.episode_length": "env.episode_length"}
# td3.fitness (max | last | mean_last_k) and td3.fitness_k were the learner's until fitness
# became a selection rule, run.fitness: each old value is the run.fitness (and run.fitness_last)
# that computes the same number ("last" is the mean of the last 1). A file giving run.fitness
# too must agree.
RETIRED_FITNESS = {"max": ("max", None), "last": ("mean-last", 1), "mean_last_k": ("mean-last", "fitness_k")}


def _retire_fitness(out: dict) -> dict:
    td3 = out.get("td3")
    if not isinstance(td3, dict) or not ({"fitness", "fitness_k"} & set(td3)):
        return out
    old = td3.get("fitness", "max")  # TD3Config's default then
    if old not in RETIRED_FITNESS:
        raise ConfigError("td3.fitness", f"no longer a field (run.fitness is used); it was one of "
                                         f"{', '.join(RETIRED_FITNESS)}, got {json.dumps(old)}")
    mode, last = RETIRED_FITNESS[old]
    mapped = {"fitness": mode}
    if last is not None:
        mapped["fitness_last"] = td3.get("fitness_k", 5) if last == "fitness_k" else last
    run = out.get("run", {})
    run = run if isinstance(run, dict) else {}
    for name, value in mapped.items():
        if name in run and run[name] != value:
            given = f"td3.fitness {json.dumps(old)}" + (f" with td3.fitness_k {json.dumps(td3.get('fitness_k', 5))}"
                                                       if last == "fitness_k" else "")
            raise ConfigError("td3.fitness", f"no longer a field (run.fitness is used); this config has {given}, "
                                             f"which is run.{name} {json.dumps(value)}, but run.{name} is "
                                             f"{json.dumps(run[name])}: set run.fitness instead")
    out = dict(out)
    out["td3"] = {k: v for k, v in td3.items() if k not in ("fitness", "fitness_k")}
    out["run"] = {**run, **mapped}
    return out


def _retire(data: dict, base: "RunConfig") -> dict:
    out = _retire_fitness(dict(data))
    env = None
    for path, source in RETIRED.items():
        section, name = path.split(".")
        if not (isinstance(out.get(section), dict) and name in out[section]):
            continue
        if env is None:  # the env config this data resolves to
            env = from_dict(EnvConfig, out["env"], base.env, "env") if "env" in out else base.env
        out[section] = {k: v for k, v in out[section].items() if k != name}
        given, have = data[section][name], to_dict(get_path(env, source.split(".", 1)[1]))
        if not _agrees(given, have):
            raise ConfigError(path, f"no longer a field ({source} is used); this config has "
                                    f"{json.dumps(given)}, but {source} is {json.dumps(have)}: set {source} instead")
    return out


def task_env(task: str, preset_env: EnvConfig) -> EnvConfig:
    """``task``'s default env config with every field the preset set differently from its own
    task's defaults (capacity, episode length...) carried over. Not its fitness weights: they
    are its task's (the ``paper*`` presets': the paper's reward beside Ant-v4's shaping);
    another task is ranked by its own reward unless env.fitness is given."""
    base = tasks.get(task).default_config()  # ConfigError (env.task) for an unknown task
    own = tasks.get(preset_env.task).default_config()
    changed = {f.name: _carried(getattr(base, f.name), getattr(own, f.name), getattr(preset_env, f.name))
               for f in dataclasses.fields(EnvConfig)
               if f.name not in ("task", "fitness") and getattr(preset_env, f.name) != getattr(own, f.name)}
    return dataclasses.replace(base, **changed)


def _carried(base, own, preset):
    """The preset's value of one env field over the new task's: a section (physics) field by
    field, so that the paper presets' impl travels without their task's integrator."""
    if not (dataclasses.is_dataclass(preset) and type(base) is type(own) is type(preset)):
        return preset
    return dataclasses.replace(base, **{f.name: getattr(preset, f.name) for f in dataclasses.fields(preset)
                                        if getattr(preset, f.name) != getattr(own, f.name)})


def _agrees(given, have) -> bool:
    """``given`` (a value, or a partial dict of one) says nothing that ``have`` does not."""
    if isinstance(given, dict):
        return isinstance(have, dict) and all(k in have and _agrees(v, have[k]) for k, v in given.items())
    return given == have


def resolve(preset_name: str, file_data: dict | None, flat_overrides: dict[str, Any]) -> RunConfig:
    """preset, then config file, then CLI overrides; validated as a whole.

    A task named in the file or on the command line brings its own env defaults (e.g. jump's
    healthy reward and height limit), under what the preset changed and what is given."""
    cfg = preset(preset_name)
    task = flat_overrides.get("env.task", section(file_data or {}, "env").get("task"))
    if isinstance(task, str) and task != cfg.env.task:
        cfg = dataclasses.replace(cfg, env=task_env(task, cfg.env))
    if file_data:
        cfg = from_dict(RunConfig, file_data, cfg)
    return dataclasses.replace(apply(cfg, flat_overrides))  # validated as a whole


def choices() -> dict[str, tuple]:
    """{path: allowed values} of every field that takes one of a few: what each field's
    ``fields.setting`` lists, and env.task's, every task registered now."""
    return {**field_choices(RunConfig()), "env.task": tasks.names()}


# What ``--resume`` may change: more (or fewer, not below the done) generations, and where it runs.
RESUMABLE = ("run.generations", "run.devices", "run.pause_state")


def apply(cfg: RunConfig, flat_overrides: dict[str, Any]) -> RunConfig:
    """``cfg`` with ``--section.field`` overrides applied, validated."""
    if not flat_overrides:
        return cfg
    return from_dict(RunConfig, nest(flat_overrides), cfg)


def section(data: dict, name: str) -> dict:
    """The ``name`` section of a config dict (``{}`` when absent), for reading one part of a
    run's config.json with :func:`from_dict`; less the fields that are no longer fields
    (``RETIRED``, td3.fitness and td3.fitness_k), which a run's older config.json still holds
    and which only a read of the whole config checks."""
    value = data.get(name, {})
    if not isinstance(value, dict):
        raise ConfigError(name, f"must be an object, got {type(value).__name__}")
    gone = {p.split(".")[1] for p in RETIRED if p.split(".")[0] == name} | (
        {"fitness", "fitness_k"} if name == "td3" else set())
    return {k: v for k, v in value.items() if k not in gone}
