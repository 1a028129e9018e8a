"""Jumping: the torso's height above its rest height, every step.

    r = forward_weight * (torso z - rest z) - ctrl_cost_weight * sum(a^2)
        - contact_cost_weight * sum(clip(cfrc_ext, -1, 1)^2) + healthy_reward * healthy

Height, not upward velocity: the upward velocity summed over an episode telescopes to the
final height minus the first (a jump and its landing cancel, so hopping scores nothing),
and its positive part alone pays for vibrating in step with the control period as much as
for jumping. The height pays for time spent up, so repeated high jumps score most; rising
taller than the rest pose (standing up on the legs) is the first step towards them, which
gives the learner a gradient long before the first real jump.

The rest height is the torso height of the body's noiseless start pose (``mjcf.start_height``:
0.75 m, or what the legs need), drawn into the episode's info at reset so that each body of
a mixed batch is measured against its own. Most bodies settle below it, so the height term
is usually negative: ``healthy_reward`` 1 by default keeps a step alive worth more than
that, because a blown-up step ends the episode with zero reward and a negative return
would make ending early pay. ``healthy_z`` goes up to 10 m, so that a high jump is not
counted as leaving the healthy range (``max_velocity`` still catches a body thrown by a
blown-up simulation).
"""

from __future__ import annotations

from evojax_morph.tasks.config import EnvConfig
from evojax_morph.tasks import base


def reset_info(xp, rng, qpos0, cfg) -> dict:
    """{"rest_z": ()}: the torso height of the start pose (nothing is random)."""
    return {"rest_z": xp.asarray(qpos0[2])}


def reward(xp, before: base.Reading, after: base.Reading, a, healthy, cfg):
    height = cfg.forward_weight * (after.qpos[2] - after.info["rest_z"])
    ctrl_cost = base.ctrl_cost(xp, a, cfg)
    contact_cost = base.contact_cost(xp, after, cfg)
    r = height - ctrl_cost - contact_cost + cfg.healthy_reward * healthy
    return r, {"height_reward": height, "ctrl_cost": ctrl_cost, "contact_cost": contact_cost}


def default_config(**overrides) -> EnvConfig:
    """Walk's costs; healthy reward 1, torso z in [0, 10] (see the module docstring)."""
    return EnvConfig(**{"task": TASK.name, "healthy_reward": 1.0, "healthy_z": (0.0, 10.0), **overrides})


TASK = base.Task(
    name="jump",
    reward=reward,
    metrics=("height_reward", "ctrl_cost", "contact_cost"),
    default_config=default_config,
    summary="torso height above its rest height, plus 1 per step alive, minus control and contact costs",
    reset_info=reset_info,
)
