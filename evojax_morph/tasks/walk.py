"""Walking forward on flat ground: the seed's task (a gym Ant-v3 subclass).

    r = forward_weight * torso x-velocity - ctrl_cost_weight * sum(a^2)
        - contact_cost_weight * sum(clip(cfrc_ext, -1, 1)^2) + healthy_reward * healthy

The x-velocity is the torso's displacement over the control step divided by its duration
(``cfg.dt``). An episode ends when the torso height leaves ``healthy_z`` or the state goes
non-finite. ``walk-ant-v5`` is the same task with Gymnasium Ant-v5's weights, ``walk-ant-v4``
with Ant-v4's defaults (no contact forces in the observation, no contact cost: the 27-wide
observation on which CleanRL's published TD3 curves were made).

Gymnasium's healthy range [0.2, 1] m is the Ant's: under it, 6 of the ``paper`` preset's first
10 bodies (seed 0) ended every episode within 7-187 steps under zero actions, their torsos
settling at 0.10-0.20 m, so selection would mostly have rewarded a rest height above 0.2 m.
``walk-ant-v5`` therefore fits the range to each body (``healthy_z_mode`` relative,
``cpu.healthy_range``): the Ant keeps exactly [0.2, 1].
"""

from __future__ import annotations

import dataclasses

from evojax_morph.tasks.config import EnvConfig
from evojax_morph.tasks import base

# Gymnasium's ant.xml steps RK4 (its <option>), so the tasks named after its Ant do too, with the
# batch's solver options. Under the batch's Euler the Ant's torso is thrown above the healthy
# range when its legs move (U(-0.5, 0.5) actions: 317-step episodes against 806 under RK4,
# benchmarks/termination.py until b7adbdb), which makes standing still a trap no TD3 here left (issue 31).
GYMNASIUM_PHYSICS = dataclasses.replace(EnvConfig().physics, integrator="RK4")


def reward(xp, before: base.Reading, after: base.Reading, a, healthy, cfg):
    forward = cfg.forward_weight * (after.qpos[0] - before.qpos[0]) / cfg.dt
    ctrl_cost = base.ctrl_cost(xp, a, cfg)
    contact_cost = base.contact_cost(xp, after, cfg)
    r = forward - ctrl_cost - contact_cost + cfg.healthy_reward * healthy
    return r, {"forward_reward": forward, "ctrl_cost": ctrl_cost, "contact_cost": contact_cost}


def default_config(**overrides) -> EnvConfig:
    """The seed's weights: forward 1, ctrl cost 0.05, contact cost 5e-4, no healthy reward."""
    return EnvConfig(**{"task": TASK.name, **overrides})


def ant_v5_config(**overrides) -> EnvConfig:
    """Gymnasium Ant-v5's weights: healthy reward 1, ctrl cost 0.5, torso z in [0.2, 1] for the
    Ant, fitted to every other body (relative); its integrator, RK4."""
    weights = dict(ctrl_cost_weight=0.5, contact_cost_weight=5e-4, healthy_reward=1.0, healthy_z=(0.2, 1.0),
                   healthy_z_mode="relative", physics=GYMNASIUM_PHYSICS)
    return EnvConfig(**{"task": ANT_V5.name, **weights, **overrides})


def ant_v4_config(**overrides) -> EnvConfig:
    """Gymnasium Ant-v4's defaults (``use_contact_forces=False``): healthy reward 1, ctrl cost 0.5,
    no contact forces in the observation and no contact cost, torso z in [0.2, 1] for the Ant,
    fitted to every other body (relative); its integrator, RK4."""
    weights = dict(ctrl_cost_weight=0.5, contact_cost_weight=0.0, contact_forces=False, healthy_reward=1.0,
                   healthy_z=(0.2, 1.0), healthy_z_mode="relative", physics=GYMNASIUM_PHYSICS)
    return EnvConfig(**{"task": ANT_V4.name, **weights, **overrides})


TASK = base.Task(
    name="walk",
    reward=reward,
    metrics=("forward_reward", "ctrl_cost", "contact_cost"),
    default_config=default_config,
    summary="torso x-velocity minus control and contact costs (the seed's weights)",
)
ANT_V5 = dataclasses.replace(
    TASK, name="walk-ant-v5", default_config=ant_v5_config,
    summary="walk with Gymnasium Ant-v5's weights (healthy reward 1, ctrl cost 0.5, z in [0.2, 1] for the Ant, "
            "fitted to each body; RK4)",
)
ANT_V4 = dataclasses.replace(
    TASK, name="walk-ant-v4", default_config=ant_v4_config,
    summary="walk with Gymnasium Ant-v4's defaults (healthy reward 1, ctrl cost 0.5, no contact forces in the "
            "observation or the cost; z in [0.2, 1] for the Ant, fitted to each body; RK4)",
)
