"""``EnvConfig``, the environment's settings (the task, the body template, physics, reward
weights): a module of its own, free of JAX and MJX, so the command line can read and
validate a config before anything heavy is imported. Below the task modules (their
``default_config`` builds one) and so below the registry, which it does not import."""

from __future__ import annotations

import dataclasses

from evojax_morph.body import genome as G
from evojax_morph.body import mjcf
from evojax_morph.errors import ConfigError

# env.healthy_z_mode: how env.healthy_z applies to a body (cpu.healthy_range)
HEALTHY_Z_MODES = ("absolute", "relative")


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Environment settings. Defaults are the seed's walking task; physics defaults are the
    fast MJX options (measured in benchmarks/RESULTS.md); ``physics=mjcf.Physics()`` gives
    the seed's RK4. ``task`` names a registered task (``evojax_morph.tasks``), whose
    ``default_config()`` gives its own defaults; the weights below are its reward's."""

    task: str = "walk"
    capacity: G.Capacity = G.Capacity()
    physics: mjcf.Physics = mjcf.Physics(integrator="Euler", iterations=4, ls_iterations=8)
    frame_skip: int = 5
    episode_length: int = 1000
    forward_weight: float = 1.0  # the task's main term (walk: x-velocity; turn: yaw rate; jump: height; goal: progress)
    ctrl_cost_weight: float = 0.05
    contact_cost_weight: float = 5e-4
    healthy_reward: float = 0.0
    healthy_z: tuple[float, float] = (0.0, 2.0)
    # "absolute": healthy_z for every body (the seed's walk); "relative": healthy_z is the Ant's
    # range, fitted to each body's rest and start heights (walk-ant-v5; cpu.healthy_range)
    healthy_z_mode: str = "absolute"
    reset_noise: float = 0.1
    contact_forces: bool = True  # in the observation and the contact cost (needs rne_postconstraint)
    max_velocity: float = 1e3  # |qvel| beyond this counts as a blown-up simulation, like NaN
    goal_distance: tuple[float, float] = (2.0, 5.0)  # goal: metres from the start, drawn per episode

    def __post_init__(self):
        # env.task is checked against the registry by its users (tasks.get, and RunConfig for a
        # whole config): the registry imports the task modules, which import this one
        if self.frame_skip < 1:
            raise ConfigError("env.frame_skip", f"must be >= 1, got {self.frame_skip}")
        if self.episode_length < 1:
            raise ConfigError("env.episode_length", f"must be >= 1, got {self.episode_length}")
        lo, hi = self.healthy_z
        if not lo < hi:
            raise ConfigError("env.healthy_z", f"lower must be < upper, got {self.healthy_z}")
        if self.healthy_z_mode not in HEALTHY_Z_MODES:
            raise ConfigError("env.healthy_z_mode", f"must be 'absolute' or 'relative', got {self.healthy_z_mode!r}")
        if self.healthy_z_mode == "relative" and not 0 <= lo:
            raise ConfigError("env.healthy_z", f"relative (env.healthy_z_mode) needs a lower end >= 0, got {lo:g}")
        if self.reset_noise < 0:
            raise ConfigError("env.reset_noise", f"must be >= 0, got {self.reset_noise}")
        lo, hi = self.goal_distance
        if not 0 <= lo <= hi:
            raise ConfigError("env.goal_distance", f"must be 0 <= lower <= upper, got {self.goal_distance}")

    @property
    def dt(self) -> float:
        return self.physics.timestep * self.frame_skip
