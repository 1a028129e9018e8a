"""Reaching a point on the floor, drawn anew for every episode.

    r = forward_weight * (previous distance - distance) / dt - ctrl_cost_weight * sum(a^2)
        - contact_cost_weight * sum(clip(cfrc_ext, -1, 1)^2) + healthy_reward * healthy

The distance is horizontal, from the torso to the goal; the progress term is the torso's
velocity towards the goal over the control step. At reset the goal is drawn at a uniform
direction and a distance uniform in ``cfg.goal.distance`` from the start position (the
twin's reset without an rng puts it straight ahead along +x at the middle distance). The
body sees it: 4 entries after its proprioception, the horizontal direction to the goal in
the torso frame (a unit vector, 3) and the distance (m).

Summed over an episode the progress term telescopes to (start distance - final distance) /
dt, so a return measures how close the body got (standing on the goal earns nothing more),
and episodes with farther goals can earn more: an evaluation over several episodes averages
that out. Costs and termination are walk's.
"""

from __future__ import annotations

import math

from evojax_morph.tasks.config import EnvConfig
from evojax_morph.tasks import base


def reset_info(xp, rng, qpos0, cfg) -> dict:
    """{"goal": (2,)}: the goal's world x, y, drawn around the start position qpos0[:2]."""
    k_angle, k_dist = base.split(rng, 2)
    angle = base.uniform(xp, k_angle, (), -math.pi, math.pi)
    dist = base.uniform(xp, k_dist, (), *cfg.goal.distance)
    return {"goal": qpos0[:2] + dist * xp.stack([xp.cos(angle), xp.sin(angle)])}


def _to_goal(xp, r: base.Reading):
    """(the horizontal world vector from the torso to the goal (2,), its length)."""
    d = r.info["goal"] - r.qpos[:2]
    return d, xp.sqrt(xp.sum(d**2))


def reward(xp, before: base.Reading, after: base.Reading, a, healthy, cfg):
    progress = cfg.forward_weight * (_to_goal(xp, before)[1] - _to_goal(xp, after)[1]) / cfg.dt
    ctrl_cost = base.ctrl_cost(xp, a, cfg)
    contact_cost = base.contact_cost(xp, after, cfg)
    r = progress - ctrl_cost - contact_cost + cfg.healthy_reward * healthy
    return r, {"progress_reward": progress, "ctrl_cost": ctrl_cost, "contact_cost": contact_cost}


def observation(xp, r: base.Reading, cfg):
    """(4,): the direction to the goal in the torso frame (unit, 3), then its distance."""
    d, dist = _to_goal(xp, r)
    unit = xp.concatenate([d / xp.maximum(dist, 1e-6), xp.zeros(1, dtype=d.dtype)])
    return xp.concatenate([base.to_torso_frame(xp, r.qpos[3:7], unit), dist[None]])


def default_config(**overrides) -> EnvConfig:
    """Walk's weights and termination; goals 2-5 m away."""
    return EnvConfig(**{"task": TASK.name, **overrides})


TASK = base.Task(
    name="goal",
    reward=reward,
    metrics=("progress_reward", "ctrl_cost", "contact_cost"),
    default_config=default_config,
    summary="velocity towards a goal on the floor drawn per episode (seen in the torso frame) minus the costs",
    reset_info=reset_info,
    extra_observation=observation,
    extra_size=4,
)
