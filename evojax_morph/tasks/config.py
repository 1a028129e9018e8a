"""``EnvConfig``, the environment's settings (the task, the body template, physics, reward
weights, and what only one task reads in that task's own section: ``GoalConfig``, env.goal):
a module of its own, free of JAX and MJX, so the command line can read and validate a config
before anything heavy is imported. Below the task modules (their ``default_config`` builds
one) and so below the registry, which it does not import."""

from __future__ import annotations

import dataclasses
import functools
import json
from typing import Optional

from evojax_morph.body import genome as G
from evojax_morph.body import mjcf
from evojax_morph.errors import ConfigError
from evojax_morph.fields import check_fields, setting

# env.healthy_z_mode: how env.healthy_z applies to a body (cpu.healthy_range)
HEALTHY_Z_MODES = ("absolute", "relative")


@dataclasses.dataclass(frozen=True)
class GoalConfig:
    """The goal task's own settings (``env.goal``): no other task reads them."""

    distance: tuple[float, float] = setting((2.0, 5.0), "[low, high] metres from the start of the goal task's "
                                                        "target, drawn per episode", ge=0, order="<=")

    def __post_init__(self):
        check_fields(self, "goal")


# The reward weights every task reads (its terms: the main one, the two costs, the healthy bonus)
WEIGHTS = ("forward_weight", "ctrl_cost_weight", "contact_cost_weight", "healthy_reward")


@dataclasses.dataclass(frozen=True)
class FitnessWeights:
    """``env.fitness``: the weights of the fitness reward, the second reward every step is
    scored by beside the training reward: the same task, the same terms and the same episodes
    (they end where training's end), other weights. Evaluations record both returns; run.fitness
    ranks bodies by the fitness return. A weight left null is the training's (``env.X``), so
    the default section makes the fitness the training return itself."""

    forward_weight: Optional[float] = setting(None, "fitness weight of the task's main term; null = env.forward_weight")
    ctrl_cost_weight: Optional[float] = setting(None, "fitness cost weight of sum(action^2); null = "
                                                      "env.ctrl_cost_weight")
    contact_cost_weight: Optional[float] = setting(None, "fitness cost weight of the contact forces; null = "
                                                         "env.contact_cost_weight (0 either way without "
                                                         "env.contact_forces: they are not computed)")
    healthy_reward: Optional[float] = setting(None, "fitness reward per healthy step; null = env.healthy_reward")

    def __post_init__(self):
        check_fields(self, "fitness")


# The paper's reward (the ``walk`` task's weights) as the fitness of a run that trains under another
PAPER_FITNESS = FitnessWeights(forward_weight=1.0, ctrl_cost_weight=0.05, contact_cost_weight=5e-4,
                               healthy_reward=0.0)


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Environment settings. Defaults are the seed's walking task; physics defaults are the
    fast MJX options (measured in benchmarks/RESULTS.md); ``physics=mjcf.Physics()`` gives
    the seed's RK4. ``task`` names a registered task (``evojax_morph.tasks``), whose
    ``default_config()`` gives its own defaults; the weights below are its reward's. What
    only one task reads is that task's own section, named after it (``goal``)."""

    # its --help text ends with every registered task's summary (cli/help.py)
    task: str = setting("walk", "the task every body learns (evojax_morph/tasks; it brings its own env defaults)",
                        short="what every body learns, with its own env defaults (docs/tasks.md)")
    capacity: G.Capacity = G.Capacity()
    physics: mjcf.Physics = mjcf.Physics(integrator="Euler", iterations=4, ls_iterations=8)
    frame_skip: int = setting(5, "physics steps per control step", ge=1)
    episode_length: int = setting(1000, "control steps per episode, in training and evaluation", ge=1)
    forward_weight: float = setting(1.0, "reward weight of the task's main term (walk: the torso's x-velocity; "
                                         "turn: yaw rate; jump: height; goal: progress)")
    ctrl_cost_weight: float = setting(0.05, "cost weight of sum(action^2)")
    contact_cost_weight: float = setting(5e-4, "cost weight of sum(clip(cfrc_ext, -1, 1)^2)")
    healthy_reward: float = setting(0.0, "reward per step while the torso is within healthy_z (Gymnasium Ant-v5: "
                                         "1)")
    healthy_z: tuple[float, float] = setting((0.0, 2.0), "[low, high]: an episode ends when the torso height "
                                                         "leaves it (healthy_z_mode relative: the Ant's range, "
                                                         "fitted to each body)", order="<")
    healthy_z_mode: str = setting("absolute", "absolute = every body's episode ends outside env.healthy_z (the "
                                              "seed's); relative = env.healthy_z is the Ant's range and each body "
                                              "gets it fitted to its own size: the lower end scaled by its rest "
                                              "height over the Ant's (the torso heights both settle at under zero "
                                              "actions), the upper end by its start height over the Ant's (walk-"
                                              "ant-v5's default: Gymnasium's [0.2, 1] is the Ant's)",
                                  choices=HEALTHY_Z_MODES)
    reset_noise: float = setting(0.1, "scale of the random perturbation of the initial joint positions and "
                                      "velocities", ge=0)
    contact_forces: bool = setting(True, "external contact forces in the observation and the contact cost")
    max_velocity: float = setting(1e3, "a |qvel| beyond this counts as a blown-up simulation, like NaN")
    goal: GoalConfig = GoalConfig()
    fitness: FitnessWeights = FitnessWeights()

    @staticmethod
    def upgrade(data: dict, base: "EnvConfig") -> dict:
        """An older file's fields that moved into their task's section (``MOVED``) where they
        are now (``fields.from_dict`` calls it first)."""
        return _moved(data)

    def __post_init__(self):
        # env.task is checked against the registry by its users (tasks.get, and RunConfig for a
        # whole config): the registry imports the task modules, which import this one
        check_fields(self, "env")
        if self.healthy_z_mode == "relative" and not 0 <= self.healthy_z[0]:
            raise ConfigError("env.healthy_z", f"relative (env.healthy_z_mode) needs a lower end >= 0, got "
                                               f"{self.healthy_z[0]:g}")

    @property
    def dt(self) -> float:
        return self.physics.timestep * self.frame_skip

    def fitness_config(self) -> "EnvConfig":
        """This config with ``env.fitness``'s weights in place of the training's (null ones
        kept): the task's reward called with it is the fitness reward."""
        return self._fitness[0]

    @property
    def fitness_differs(self) -> bool:
        """Whether the fitness reward differs from the training reward (some weight set otherwise)."""
        return self._fitness[1]

    @functools.cached_property
    def _fitness(self) -> tuple["EnvConfig", bool]:
        # cached on the (frozen) instance: the CPU twin asks every step, and a replace costs ~0.1 ms
        given = {name: getattr(self.fitness, name) for name in WEIGHTS if getattr(self.fitness, name) is not None}
        scored = dataclasses.replace(self, **given) if given else self
        return scored, any(getattr(scored, name) != getattr(self, name) for name in WEIGHTS)


# Fields that moved into their task's section: a config file written before (every run's
# config.json) holds them at the old place; read, they go to the new one. A file giving both,
# differently, is refused naming both.
MOVED = {"goal_distance": ("goal", "distance")}


def _moved(data: dict) -> dict:
    out = dict(data)
    for old, (task, name) in MOVED.items():
        if old not in out:
            continue
        value, section = out.pop(old), out.get(task, {})
        if not isinstance(section, dict):  # from_dict refuses it, naming env.TASK
            continue
        if name in section and section[name] != value:
            raise ConfigError(f"env.{old}", f"no longer a field (env.{task}.{name} is used); this config has "
                                            f"{json.dumps(value)}, but env.{task}.{name} is "
                                            f"{json.dumps(section[name])}: set env.{task}.{name} alone")
        out[task] = {**section, name: value}
    return out
