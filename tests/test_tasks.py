"""The task registry; each task's reward on scripted motions; the batch and the CPU twin
reading one state through the same task functions.

Apart from one small program for the batch's per-episode task state, no physics is compiled
here: the CPU twin steps its own MJCF in MuJoCo (or is put in scripted poses), its state is
copied into the padded template's layout, and the batch's side (``env.reading``,
``controls``, ``outcome`` on ``jax.numpy``, exactly what ``MorphEnv._step_one`` calls)
judges it eagerly.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from evojax_morph.body.padded import compile_padded
from evojax_morph.sim import env as E
from evojax_morph.body import genome as G
from evojax_morph import fields, tasks
from evojax_morph.body._mjx import mjx
from evojax_morph.sim.cpu import CpuEnv
from evojax_morph.sim.cpu import init_qpos as cpu_init_qpos
from evojax_morph.config import RunConfig
from evojax_morph.tasks.config import EnvConfig
from evojax_morph.tasks import walk
from evojax_morph.tasks import base
from evojax_morph.tasks.base import Reading, controls, outcome

CAP = G.Capacity(max_legs=4, max_segments=3)  # every example genome fits; a small template


def test_registry():
    names = tasks.names()
    assert names[0] == "walk" and len(set(names)) == len(names) and {"walk-ant-v5", "turn", "jump", "goal"} <= set(names)
    for name in tasks.names():
        task = tasks.get(name)
        assert task.name == name and task.summary
        assert task.default_config().task == name
        assert task.default_config(episode_length=7).episode_length == 7
        cfg = task.default_config(capacity=CAP)
        assert task.observation_size(cfg) == base.proprioception_size(cfg) + task.extra_size
    with pytest.raises(ValueError, match=rf"^env\.task: must be one of {', '.join(names)}, got 'fly'$"):
        tasks.get("fly")
    with pytest.raises(ValueError, match=r"^env\.task: must be one of"):
        RunConfig(env=EnvConfig(task="fly"))  # a whole config checks its task (EnvConfig sits below the registry)
    with pytest.raises(ValueError, match=r"^env\.goal\.distance: must satisfy low <= high, got \(3\.0, 1\.0\)$"):
        fields.from_dict(EnvConfig, {"task": "goal", "goal": {"distance": [3, 1]}}, path="env")
    assert EnvConfig(task="jump").task == "jump"  # any registered name validates
    v5 = walk.ant_v5_config()
    assert v5 == tasks.get("walk-ant-v5").default_config()
    assert (v5.healthy_reward, v5.ctrl_cost_weight, v5.healthy_z) == (1.0, 0.5, (0.2, 1.0))
    assert v5.healthy_z_mode == "relative" and EnvConfig().healthy_z_mode == "absolute"
    assert tasks.get("walk").default_config() == EnvConfig()  # the seed's task is the default
    with pytest.raises(ValueError, match=r"^env\.healthy_z_mode: must be 'absolute' or 'relative', got 'fitted'$"):
        EnvConfig(healthy_z_mode="fitted")


def test_a_task_only_setting_is_its_tasks_section_and_old_files_still_load():
    """env.goal.distance, which only the goal task reads, is the goal task's section; a config
    file from when it was env.goal_distance (every run's config.json) still loads, and one
    giving both differently is refused naming both."""
    from evojax_morph import errors
    from evojax_morph.tasks.config import GoalConfig

    assert EnvConfig().goal == GoalConfig() and GoalConfig().distance == (2.0, 5.0)
    old = fields.from_dict(EnvConfig, {"task": "goal", "goal_distance": [1, 3]}, path="env")
    assert old.goal.distance == (1.0, 3.0) and "goal_distance" not in fields.to_dict(old)
    agreeing = {"goal_distance": [1, 3], "goal": {"distance": [1.0, 3.0]}}
    assert fields.from_dict(EnvConfig, agreeing, path="env") == fields.from_dict(EnvConfig, {"goal_distance": [1, 3]})
    with pytest.raises(errors.ConfigError, match=r"^env\.goal_distance: no longer a field \(env\.goal\.distance is "
                                                 r"used\); this config has \[1, 3\], but env\.goal\.distance is "
                                                 r"\[2, 4\]: set env\.goal\.distance alone$"):
        fields.from_dict(EnvConfig, {"goal_distance": [1, 3], "goal": {"distance": [2, 4]}}, path="env")


def test_reward_terms_are_the_metrics():
    """Every task's reward returns exactly the terms it declares (the env's metrics)."""
    cfg = EnvConfig(capacity=CAP)
    rng = np.random.default_rng(0)
    for name in tasks.names():
        task = tasks.get(name)
        info = task.reset_info(np, rng, rng.normal(size=40), cfg)
        r0, r1 = (Reading(rng.normal(size=40), rng.normal(size=40), rng.normal(size=(20, 6)), info) for _ in range(2))
        _, terms = task.reward(np, r0, r1, rng.uniform(-1, 1, CAP.slots), True, dataclasses.replace(cfg, task=name))
        assert tuple(terms) == task.metrics, name


def _by_name(twin: CpuEnv, padded: mujoco.MjModel):
    """Joint (own id, padded id, nq, nv), body and actuator (own id, padded id) pairs, matched
    by name: the test's own map from the genome's MJCF to the padded template, independent
    of the index maps under test (the padded model names each slot's joints and motors
    ``leg{i}_seg{j}_hinge`` / ``_ball``)."""
    own, J, B, A = twin.model, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_ACTUATOR
    joints, acts = [], []
    for j in range(1, own.njnt):  # joint 0: the torso's free joint, first in both
        kind = "hinge" if own.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE else "ball"
        name = own.joint(j).name
        joints.append((j, mujoco.mj_name2id(padded, J, f"{name}_{kind}"), *((1, 1) if kind == "hinge" else (4, 3))))
        acts.append((mujoco.mj_name2id(own, A, name), mujoco.mj_name2id(padded, A, f"{name}_{kind}"), name))
    bodies = [(b, mujoco.mj_name2id(padded, B, own.body(b).name)) for b in range(own.nbody)]
    assert min(p for _, p, *_ in joints + bodies + acts) >= 0
    return joints, bodies, acts


def _to_template(r: Reading, twin: CpuEnv, padded: mujoco.MjModel, q0: np.ndarray) -> Reading:
    """The twin's state written into the padded template's arrays (held joints at rest)."""
    joints, bodies, _ = _by_name(twin, padded)
    own = twin.model
    qpos, qvel, cfrc = q0.copy(), np.zeros(padded.nv), np.zeros((padded.nbody, 6))
    qpos[:7], qvel[:6] = r.qpos[:7], r.qvel[:6]
    for j, p, nq, nv in joints:
        qpos[padded.jnt_qposadr[p]:padded.jnt_qposadr[p] + nq] = r.qpos[own.jnt_qposadr[j]:own.jnt_qposadr[j] + nq]
        qvel[padded.jnt_dofadr[p]:padded.jnt_dofadr[p] + nv] = r.qvel[own.jnt_dofadr[j]:own.jnt_dofadr[j] + nv]
    for b, p in bodies:
        cfrc[p] = r.cfrc_ext[b]
    return Reading(qpos, qvel, cfrc, r.info)


def _batch_step(env, body, before: Reading, after: Reading, action):
    """The batch's judgement of one step between two states, as MorphEnv._step_one makes it."""
    data = mjx.make_data(body.model)

    def put(r):
        d = data.replace(qpos=jnp.asarray(r.qpos, jnp.float32), qvel=jnp.asarray(r.qvel, jnp.float32))
        return d.replace(_impl=d._impl.replace(cfrc_ext=jnp.asarray(r.cfrc_ext, jnp.float32)))

    a, ctrl = controls(jnp, jnp.asarray(action, jnp.float32), body.slot_hinge, body.slot_ball, env.layout,
                       env.layout.nu)
    info = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), before.info)  # the episode's draws, the twin's
    hz = env.healthy_z(body)  # the body's own range in relative mode, as _step_one reads it
    obs, reward, healthy, finite, terms = outcome(env.task, jnp, E.reading(put(before), info, hz),
                                                  E.reading(put(after), info, hz), a, env.layout, body.obs_mask,
                                                  env.cfg)
    return np.asarray(ctrl), np.asarray(obs), float(reward), bool(healthy), bool(finite), terms


@pytest.mark.parametrize("task", tasks.names())
def test_batch_and_cpu_twin_agree_on_the_same_state(task):
    """Same state, same action: the same observation (layout, masks, values), controls,
    reward terms and termination, for every example body and a small one resting at 0.1 m,
    a healthy, a low (just above the body's own lower end, below walk-ant-v5's 0.2 m for the
    small body), a fallen and a blown-up step; the same healthy range; and the same
    per-episode task state drawn from both start poses."""
    cfg = tasks.get(task).default_config(capacity=CAP)
    env = E.MorphEnv(cfg)
    genomes = G.examples() + [G.ant(), small_ant()]
    bodies = env.bodies(genomes)
    rng = np.random.default_rng(1)
    for i, g in enumerate(genomes):
        body = jax.tree.map(lambda x: x[i], bodies)
        q0 = np.asarray(env.init_qpos(body.model), np.float64)
        twin = CpuEnv(g, cfg)
        padded = compile_padded(g, env.layout)
        # both start poses give the same episode (rng None: the fixed middle draw, on either backend)
        twin_q0 = cpu_init_qpos(twin.model)
        info_np = env.task.reset_info(np, None, twin_q0, cfg)
        info_jnp = env.task.reset_info(jnp, None, jnp.asarray(q0, jnp.float32), cfg)
        assert set(info_np) == set(info_jnp), task
        for k in info_np:
            np.testing.assert_allclose(np.asarray(info_jnp[k]), info_np[k], rtol=1e-6, atol=1e-6, err_msg=task)
        assert twin_q0[2] == pytest.approx(q0[2])
        low, high = twin.healthy_z if twin.healthy_z is not None else cfg.healthy_z
        np.testing.assert_array_equal(np.asarray(bodies.healthy_z[i]), np.float32([low, high]))
        for case in ("healthy", "low", "fallen", "blown up"):
            twin.reset(rng)
            for _ in range(5):
                twin.step(rng.uniform(-1, 1, CAP.slots))
            action = rng.uniform(-1.5, 1.5, CAP.slots)  # out of range: clipped alike
            action[np.asarray(body.action_mask) == 0] = 7.0  # absent slots: ignored alike
            before = twin.reading()
            obs_cpu, r_cpu, terminated, _ = twin.step(action)
            after = twin.reading()
            if case != "healthy":
                after.qpos[2] = {"fallen": -1.0, "low": low + 0.005}.get(case, after.qpos[2])
                after.qvel[0] = 1e4 if case == "blown up" else after.qvel[0]
                twin.data.qpos[:], twin.data.qvel[:] = after.qpos, after.qvel
                obs_cpu = twin.obs()
                terminated = twin.termination() is not None
                r_cpu = float(outcome(twin.task, np, before, after, controls(np, action, twin.hinge, twin.ball,
                                      twin.index, twin.model.nu)[0], twin.index, twin.obs_mask, cfg)[1])
            ctrl, obs, reward, healthy, finite, terms = _batch_step(
                env, body, _to_template(before, twin, padded, q0), _to_template(after, twin, padded, q0), action)
            where = f"{task}, body {i}, {case}"
            if finite:
                np.testing.assert_allclose(obs, obs_cpu, rtol=1e-5, atol=1e-6, err_msg=where)
                assert np.array_equal(obs == 0, obs_cpu == 0) or case != "healthy", where
            else:
                assert not np.any(obs) and reward == 0.0, where
            assert reward == pytest.approx(r_cpu, rel=1e-4, abs=1e-4), where
            assert (not healthy) == terminated == (case in ("fallen", "blown up")), where
            assert finite == (case != "blown up"), where
            # each motor of the twin and its namesake in the batch get the slot's clipped action
            for own_a, pad_a, name in _by_name(twin, padded)[2]:
                leg, seg = (int(x) for x in name.removeprefix("leg").split("_seg"))
                want = np.clip(action[leg * CAP.max_segments + seg], -1, 1)
                assert ctrl[pad_a] == pytest.approx(want) and twin.data.ctrl[own_a] == pytest.approx(want), where
            assert np.count_nonzero(ctrl) == np.count_nonzero(twin.data.ctrl), where
            assert set(terms) == {*env.task.metrics, base.FITNESS}, where
            assert float(terms[base.FITNESS]) == reward, where  # env.fitness null: the reward itself


def small_ant(scale: float = 0.2, torso: float = 0.04) -> G.Genome:
    """The Ant at ``scale`` of its size on a torso of radius ``torso``: it rests at about 0.1 m,
    propped up on its legs."""
    legs = tuple(G.Leg(tuple(scale * a for a in leg.attach),
                       tuple(dataclasses.replace(s, length=scale * s.length, radius=scale * s.radius)
                             for s in leg.segments)) for leg in G.ant().legs)
    return G.Genome(G.Body("sphere", torso), legs)


def test_walk_ant_v5_fits_the_healthy_range_to_each_body():
    """Gymnasium's [0.2, 1] is the Ant's, exactly, under any physics; a body resting at 0.1 m
    on its legs is not ended at once (the absolute range ends it within a second), while the
    same body collapsed onto its torso or lying on its back still is."""
    from evojax_morph.sim import cpu
    from evojax_morph.body import mjcf

    v5 = walk.ant_v5_config(capacity=CAP)
    for physics in (v5.physics, mjcf.Physics()):  # the batch's Euler, the seed's RK4
        assert cpu.healthy_range(G.ant(), dataclasses.replace(v5, physics=physics)) == (0.2, 1.0)
    np.testing.assert_array_equal(CpuEnv(G.ant(), v5).healthy_z, [0.2, 1.0])
    absolute = dataclasses.replace(v5, healthy_z_mode="absolute")
    body = small_ant()
    rest = cpu.rest_height(body, v5.physics)
    low, high = cpu.healthy_range(body, v5)
    assert 0.09 < rest < 0.11 and low == pytest.approx(0.2 * rest / cpu.rest_height(G.ant(), v5.physics))
    assert 0.045 < low < 0.055 and high == 1.0 and cpu.healthy_range(body, absolute) == (0.2, 1.0)

    def rest_for(cfg, seconds=3.0):
        """Zero actions from the start pose: the step at which the episode ended (None: it did not)."""
        twin = CpuEnv(body, cfg)
        twin.reset(None)
        for t in range(round(seconds / cfg.dt)):
            if twin.step(np.zeros(CAP.slots))[2]:
                return t, twin.termination()
        return None, float(twin.data.qpos[2])

    t, why = rest_for(absolute)
    assert t is not None and t < 20 and why.startswith("torso height z = 0.") and "env.healthy_z [0.2, 1]" in why
    assert rest_for(v5) == (None, pytest.approx(rest, abs=0.005))

    twin = CpuEnv(body, v5)
    twin.reset(None)
    q0 = twin.data.qpos.copy()

    def judged(z, quat=None):
        q = q0.copy()
        q[2] = z
        if quat is not None:
            q[3:7] = quat
        twin.set_state(q)
        healthy = bool(outcome(twin.task, np, twin.reading(), twin.reading(), np.zeros(CAP.slots), twin.index,
                               twin.obs_mask, v5)[2])
        assert healthy == (twin.termination() is None)
        return healthy

    assert judged(rest) and judged(0.06) and judged(0.75)  # at rest, sagging a little, at the start height
    assert not judged(body.body.radius)  # collapsed: the torso down on the floor
    assert not judged(body.body.radius, _roll(np.pi))  # flipped: on its back, legs up
    assert not judged(1.05)  # thrown up
    assert "this body's healthy range [0.05" in twin.termination() and "relative" in twin.termination()


# ---------------------------------------------------------------------------------------
# Each task's reward on scripted motions: the CPU twin put in poses, judged with zero action


def _yaw(angle: float) -> np.ndarray:
    """The quaternion of a rotation by ``angle`` about the world z axis."""
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def _roll(angle: float) -> np.ndarray:
    return np.array([np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0])


def _terms(task: str, motion, genome: G.Genome | None = None, start=None) -> dict[str, float]:
    """The reward terms (and "reward") of one control step from the rest pose (or
    ``start(qpos)`` of it) to ``motion(that qpos)``, under zero action, the episode being
    the twin's fixed middle one."""
    twin = CpuEnv(genome or G.ant(), tasks.get(task).default_config(capacity=CAP))
    twin.reset(None)
    q0 = twin.data.qpos.copy() if start is None else start(twin.data.qpos.copy())
    twin.set_state(q0)
    before = twin.reading()
    twin.set_state(motion(q0.copy()))
    _, reward, healthy, finite, terms = outcome(twin.task, np, before, twin.reading(), np.zeros(CAP.slots),
                                                twin.index, twin.obs_mask, twin.cfg)
    assert healthy and finite
    return {"reward": float(reward), **{k: float(v) for k, v in terms.items()}}


def _moved(dx=0.0, dy=0.0, dz=0.0, quat=None):
    def motion(q):
        q[:3] += (dx, dy, dz)
        if quat is not None:
            q[3:7] = base.quat_mul(np, quat, q[3:7])
        return q
    return motion


def test_walk_scores_travel_along_x_only():
    dt = EnvConfig().dt
    assert _terms("walk", _moved(dx=0.1))["forward_reward"] == pytest.approx(0.1 / dt)
    assert _terms("walk", _moved(dx=-0.1))["forward_reward"] == pytest.approx(-0.1 / dt)
    assert _terms("walk", _moved(quat=_yaw(0.3)))["forward_reward"] == 0.0  # rotated in place
    assert _terms("walk", _moved(dz=0.2))["forward_reward"] == 0.0  # raised


def test_turn_scores_rotation_about_the_vertical_only():
    dt = EnvConfig().dt
    for angle in (0.3, -0.3, 2.5):  # counter-clockwise, clockwise, more than a right angle per step
        assert _terms("turn", _moved(quat=_yaw(angle)))["turn_reward"] == pytest.approx(angle / dt, rel=1e-9)
    # about the world vertical whatever the torso's orientation: a body on its side turning
    lying = _terms("turn", _moved(quat=_yaw(0.3)), start=_moved(quat=_roll(np.pi / 2)))["turn_reward"]
    assert lying == pytest.approx(0.3 / dt, rel=1e-9)
    assert _terms("turn", _moved(quat=_roll(0.3)))["turn_reward"] == pytest.approx(0.0, abs=1e-12)  # rolling
    assert _terms("turn", _moved(dx=0.1, dz=0.2))["turn_reward"] == 0.0  # travelling, rising
    assert _terms("turn", _moved(quat=_yaw(0.3)))["reward"] > _terms("walk", _moved(quat=_yaw(0.3)))["reward"]


def test_jump_scores_height_above_the_rest_pose():
    rest = _terms("jump", _moved())
    assert rest["height_reward"] == 0.0 and rest["reward"] == 1.0  # alive at rest: the healthy reward
    assert _terms("jump", _moved(dz=0.2))["height_reward"] == pytest.approx(0.2)
    assert _terms("jump", _moved(dz=-0.2))["height_reward"] == pytest.approx(-0.2)
    assert _terms("jump", _moved(dx=0.3, quat=_yaw(0.3)))["height_reward"] == 0.0
    # the rest height is each body's own start height (legs reaching 0.9 m down start higher)
    tall = G.Genome(G.Body("sphere", 0.2), tuple(
        G.Leg((0.2 * c, 0.2 * s, -0.9), (G.Segment(0.3, 0.05, "hinge", (0, 0, 1)),))
        for c, s in ((1, 0), (-1, 0), (0, 1), (0, -1))))
    twin = CpuEnv(tall, tasks.get("jump").default_config(capacity=CAP))
    assert float(twin.info["rest_z"]) > 0.9 and _terms("jump", _moved(dz=0.2), tall)["height_reward"] == \
        pytest.approx(0.2)


def test_goal_scores_progress_towards_the_goal_it_observes():
    dt = EnvConfig().dt
    twin = CpuEnv(G.ant(), tasks.get("goal").default_config(capacity=CAP))
    obs = twin.reset(None)  # the middle draw: 3.5 m straight ahead along +x
    np.testing.assert_allclose(twin.info["goal"], [3.5, 0.0])
    np.testing.assert_allclose(obs[-4:], [1.0, 0.0, 0.0, 3.5], atol=1e-6)
    assert _terms("goal", _moved(dx=0.1))["progress_reward"] == pytest.approx(0.1 / dt)  # towards
    assert _terms("goal", _moved(dx=-0.1))["progress_reward"] == pytest.approx(-0.1 / dt)  # away
    assert abs(_terms("goal", _moved(dy=0.1))["progress_reward"]) < 0.03  # across: nearly nothing
    assert _terms("goal", _moved(quat=_yaw(0.3)))["progress_reward"] == 0.0
    # the goal in the torso frame: turned 90 degrees left, the goal is on the right (-y)
    turned = twin.set_state(_moved(quat=_yaw(np.pi / 2))(twin.data.qpos.copy()))
    np.testing.assert_allclose(turned[-4:], [0.0, -1.0, 0.0, 3.5], atol=1e-6)
    # goals drawn per episode: a direction all round, a distance within env.goal.distance
    rng = np.random.default_rng(0)
    goals = []
    for _ in range(50):
        twin.reset(rng)
        goals.append(twin.info["goal"])
    d = np.linalg.norm(np.asarray(goals), axis=1)
    angles = np.arctan2(*np.asarray(goals).T[::-1])
    assert np.all((d >= 2.0) & (d <= 5.0)) and np.ptp(d) > 2.0 and np.ptp(angles) > 5.0


def test_the_batch_keeps_and_redraws_the_episode_state():
    """MorphEnv carries the task's draws in State.info["task"]: one per env, seen in the
    observation, kept through an episode and drawn anew when the env resets. One small
    program (a one-leg template)."""
    cap = G.Capacity(max_legs=1, max_segments=1)
    env = E.make_env(tasks.get("goal").default_config(capacity=cap, episode_length=2))
    leg = lambda joint: G.Leg((0.25, 0.0, 0.0), (G.Segment(0.4, 0.08, joint, (0, 0, 1) if joint == "hinge" else None),))  # noqa: E731
    bodies = env.bodies([G.Genome(G.Body("sphere", 0.25), (leg(j),)) for j in ("hinge", "ball")])
    reset, step = jax.jit(env.vmap_reset), jax.jit(env.vmap_step)
    state = reset(bodies, jax.random.split(jax.random.key(0), 6).reshape(2, 3))
    goals = [np.asarray(state.info["task"]["goal"])]
    action = jnp.zeros((2, 3, env.action_size))
    for _ in range(2):
        state = step(bodies, state, action)
        goals.append(np.asarray(state.info["task"]["goal"]))
    d = np.linalg.norm(goals[0], axis=-1)
    assert goals[0].shape == (2, 3, 2) and np.all((d >= 2.0) & (d <= 5.0)) and len(np.unique(d)) == 6
    np.testing.assert_array_equal(goals[1], goals[0])  # kept through the episode
    assert np.all(np.asarray(state.done) == 1) and np.all(goals[2] != goals[0])  # redrawn at the reset
    torso_xy = np.asarray(state.pipeline_state.qpos[..., :2])
    np.testing.assert_allclose(np.asarray(state.obs[..., -1]), np.linalg.norm(goals[2] - torso_xy, axis=-1), rtol=1e-5)
