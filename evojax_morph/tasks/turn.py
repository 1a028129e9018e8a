"""Turning on the spot: the torso's yaw rate about the world vertical.

    r = forward_weight * yaw rate - ctrl_cost_weight * sum(a^2)
        - contact_cost_weight * sum(clip(cfrc_ext, -1, 1)^2) + healthy_reward * healthy

The yaw rate is the torso's rotation over the control step about the world z axis, divided
by its duration (``cfg.dt``), counter-clockwise seen from above positive (a negative
``forward_weight`` asks for clockwise). Like walk's x-velocity it is measured from the two
states, not read off the angular velocity at the end of the step, so a policy can't score
by swinging the torso back and forth in step with the control period. It is the z part of
the rotation vector of q_after * conj(q_before), well defined for any orientation (a body
rolling on its side, a heading pointing straight up), unlike a difference of heading
angles. Travel earns nothing; the costs and the termination are walk's.
"""

from __future__ import annotations

from evojax_morph.tasks.config import EnvConfig
from evojax_morph.tasks import base


def yaw_rate(xp, before: base.Reading, after: base.Reading, dt: float):
    """The torso's mean rotation rate about the world z axis over the step (rad/s)."""
    q = base.quat_mul(xp, after.qpos[3:7], base.quat_conj(xp, before.qpos[3:7]))  # the step's turn, world frame
    q = xp.where(q[0] < 0, -q, q)  # the same rotation, taken the short way (angle <= pi)
    s = xp.sqrt(xp.sum(q[1:] ** 2))
    # rotation vector = axis * angle = v / |v| * 2 atan2(|v|, w); for a tiny turn angle/|v| -> 2/w
    per_v = xp.where(s > 1e-6, 2.0 * xp.arctan2(s, q[0]) / xp.maximum(s, 1e-6), 2.0 / xp.maximum(q[0], 1e-6))
    return per_v * q[3] / dt


def reward(xp, before: base.Reading, after: base.Reading, a, healthy, cfg):
    turn = cfg.forward_weight * yaw_rate(xp, before, after, cfg.dt)
    ctrl_cost = base.ctrl_cost(xp, a, cfg)
    contact_cost = base.contact_cost(xp, after, cfg)
    r = turn - ctrl_cost - contact_cost + cfg.healthy_reward * healthy
    return r, {"turn_reward": turn, "ctrl_cost": ctrl_cost, "contact_cost": contact_cost}


def default_config(**overrides) -> EnvConfig:
    """Walk's weights and termination, the yaw rate in place of the x-velocity."""
    return EnvConfig(**{"task": TASK.name, **overrides})


TASK = base.Task(
    name="turn",
    reward=reward,
    metrics=("turn_reward", "ctrl_cost", "contact_cost"),
    default_config=default_config,
    summary="torso yaw rate about the vertical (counter-clockwise) minus control and contact costs",
)
