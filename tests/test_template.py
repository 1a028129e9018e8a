"""The template fitted to a generation's bodies (evojax_morph/template.py): the fit rule, growth,
the padded MJCF of a fitted template (CPU MuJoCo), the observation layouts of two templates and
an agent moved exactly from one into a grown one. No MJX program is compiled here."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from evojax_morph import tasks
from evojax_morph.body import padded
from evojax_morph.evolve import evolver as evolve
from evojax_morph.body import mjcf
from evojax_morph.loop import survivors
from evojax_morph import config as C
from evojax_morph.body import genome as G
from evojax_morph.loop.cohort import Row
from evojax_morph.sim.cpu import CpuEnv, init_qpos
from evojax_morph.tasks.config import EnvConfig
from evojax_morph.tasks.base import controls
from evojax_morph.body.template import slot_masks
from evojax_morph.td3.remap import Remap, remap
from evojax_morph.body.template import TemplateSpec, fit, grow, needs, round_up

CAP = G.Capacity()  # 6 x 4
ANT, CAPSULE_MIXED, SPHERE_HINGES, BALL_ONLY = G.examples()
SIX_LEGS = G.examples_many_legs()[1]


def _spec(legs, segments, joints="hinge+ball", shapes="sphere+capsule", pattern=None):
    """A template; ``pattern`` "xxb/hh-/...": its joint kinds per slot (None: every slot every kind)."""
    return TemplateSpec(legs, segments, "hinge" in joints, "ball" in joints, "sphere" in shapes, "capsule" in shapes,
                        None if pattern is None else tuple(pattern.split("/")))


# ---------------------------------------------------------------------------------------
# The fit rule and growth (pure)


def test_sizes_are_every_count_to_the_default_capacity_then_even():
    assert [round_up(n, 6) for n in range(1, 12)] == [2, 2, 3, 4, 5, 6, 8, 8, 10, 10, 12]
    assert [round_up(n, 4) for n in range(1, 8)] == [2, 2, 3, 4, 6, 6, 8]


def test_fit_takes_the_largest_counts_and_only_the_parts_in_use():
    assert fit([ANT], CAP) == _spec(4, 2, "hinge", "sphere", "hh/hh/hh/hh")
    assert fit([BALL_ONLY], CAP) == _spec(2, 3, "ball", "sphere", "bbb/---")  # 1 leg raised to 2, an empty one
    assert fit([CAPSULE_MIXED], CAP) == _spec(3, 2, "hinge+ball", "capsule", "bh/b-/hb")
    assert fit([ANT, BALL_ONLY], CAP) == _spec(4, 3, "hinge+ball", "sphere", "xxb/hh-/hh-/hh-")
    assert fit(G.examples() + [SIX_LEGS], CAP) == _spec(6, 3, pattern="xxb/xh-/hxh/xh-/hb-/bhh")
    assert needs([BALL_ONLY]) == _spec(1, 3, "ball", "sphere", "bbb")  # no rounding
    # the capacity is the upper bound of every size: 7 legs round to 8, capped at 7
    seven = G.Genome(ANT.body, ANT.legs + ANT.legs[:3])
    assert fit([seven], G.Capacity(7, 4)).legs == 7 and fit([seven], G.Capacity(8, 4)).legs == 8
    with pytest.raises(G.GenomeError, match="exceeds the capacity 6 x 4"):
        fit([G.Genome(ANT.body, ANT.legs * 2)], CAP)


@pytest.mark.parametrize("name", ["paper", "large"])
def test_the_presets_first_populations_fit_5x4(name):
    """Their seeds draw 5-legged bodies of 4 segments: 5 x 4 with both joints and shapes
    (rounding legs to even counts would have given the full 6 x 4)."""
    cfg = C.preset(name)
    state = evolve.Evolver(cfg.evolve, cfg.env.capacity).init(np.random.default_rng(cfg.run.seed))
    spec = grow(None, list(state.population) + [G.ant()], cfg.env.capacity)
    assert dataclasses.replace(spec, pattern=None) == _spec(5, 4)
    assert all(c in "hbx-" for leg in spec.pattern for c in leg) and "-" not in "".join(spec.pattern[:4])


def test_growth_never_shrinks_and_full_mode_is_the_capacity():
    a = grow(None, [ANT], CAP)
    b = grow(a, [BALL_ONLY], CAP)  # the next cohort needs a ball joint and 3 segments
    assert b == _spec(4, 3, "hinge+ball", "sphere", "xxb/hh-/hh-/hh-") and b.covers(a)
    assert grow(b, [ANT], CAP) == b  # a smaller cohort keeps the grown template
    assert grow(b, [CAPSULE_MIXED], CAP) == _spec(4, 3, pattern="xxb/xh-/hx-/hh-")
    assert b.union(_spec(4, 3)) == _spec(4, 3, "hinge+ball", "sphere+capsule")  # no pattern: every kind everywhere
    assert grow(None, [ANT], CAP, "full") == grow(b, [ANT], CAP, "full") == TemplateSpec.full(CAP)
    with pytest.raises(ValueError, match="run.template"):
        grow(None, [ANT], CAP, "tight")


def test_a_spec_is_a_small_frozen_key():
    s = _spec(4, 3, "hinge", "sphere")
    assert TemplateSpec.from_dict(s.to_dict()) == s and hash(s) == hash(_spec(4, 3, "hinge", "sphere"))
    assert (s.max_legs, s.max_segments, s.slots, s.capacity) == (4, 3, 12, G.Capacity(4, 3))
    assert str(s) == "4x3 hinge, sphere torso"
    for bad, match in [({"legs": 0, "segments": 2, "hinge": True, "ball": True, "sphere": True, "capsule": True}, "legs"),
                       ({**s.to_dict(), "hinge": False}, "hinge or a ball"),
                       ({**s.to_dict(), "sphere": False}, "sphere or a capsule"),
                       ({"legs": 4}, "missing"), ({**s.to_dict(), "x": 1}, "unknown x")]:
        with pytest.raises(ValueError, match=match):
            TemplateSpec.from_dict(bad)
    with pytest.raises(G.GenomeError, match=r"legs\[0\].segments\[0\].joint: ball, but the template 4x3 hinge"):
        s.check(BALL_ONLY)
    p = _spec(2, 3, "hinge+ball", "sphere", "hxb/b--")
    assert TemplateSpec.from_dict(p.to_dict()) == p and str(p) == "2x3 hinge+ball, sphere torso, slots hxb/b--"
    assert p.slot_joints(0, 1) == ("hinge", "ball") and p.slot_joints(1, 1) == () and s.slot_joints(1, 1) == ("hinge",)
    for bad, match in [(("hxb",), "2 strings of 3"), (("hxb", "b-b"), "used slots must come first"),
                       (("hxq", "b--"), "characters"), (("---", "b--"), "first leg")]:
        with pytest.raises(ValueError, match=match):
            TemplateSpec.from_dict({**p.to_dict(), "pattern": list(bad)})
    with pytest.raises(ValueError, match="uses ball joints, which the template leaves out"):
        _spec(2, 3, "hinge", "sphere", "hhb/h--")
    with pytest.raises(G.GenomeError, match=r"legs\[0\].segments\[0\].joint: ball, .* no ball joint in that slot"):
        _spec(4, 3, "hinge+ball", "sphere", "hhh/bbb/bbb/bbb").check(BALL_ONLY)
    with pytest.raises(G.GenomeError, match="body.shape: capsule"):
        _spec(4, 3, "hinge+ball", "sphere").check(CAPSULE_MIXED)


# ---------------------------------------------------------------------------------------
# The padded MJCF of a fitted template


def test_a_capacity_and_its_full_spec_write_the_same_mjcf():
    for g in G.examples() + [SIX_LEGS]:
        assert mjcf.to_mjcf(g, capacity=CAP) == mjcf.to_mjcf(g, capacity=TemplateSpec.full(CAP))


@pytest.mark.parametrize("spec, nv, nu, ngeom", [
    (_spec(4, 2, "hinge", "sphere"), 6 + 8, 8, 1 + 1 + 4 + 8),  # the Ant's: sizes of its own MJCF
    (_spec(2, 3, "ball", "sphere"), 6 + 3 * 6, 6, 1 + 1 + 2 + 6),
    (_spec(3, 2, "hinge+ball", "capsule"), 6 + 4 * 6, 12, 1 + 1 + 3 + 6),
    (TemplateSpec.full(CAP), 102, 48, 1 + 2 + 6 + 24),
])
def test_a_fitted_template_drops_what_no_body_uses(spec, nv, nu, ngeom):
    g = next(g for g in G.examples() if spec.holds(g))
    m = mjcf.compile_model(g, EnvConfig().physics, spec)
    assert (m.nv, m.nu, m.ngeom) == (nv, nu, ngeom)
    for kind in ("hinge", "ball"):
        present = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"leg0_seg0_{kind}") >= 0
        assert present == getattr(spec, kind)
    for other in G.examples():  # every genome the template holds gives the same structure
        if spec.holds(other):
            o = mjcf.compile_model(other, EnvConfig().physics, spec)
            assert (o.nv, o.nu, o.ngeom, list(o.jnt_type), list(o.geom_type)) == \
                (m.nv, m.nu, m.ngeom, list(m.jnt_type), list(m.geom_type))


def _paper_cohort() -> list[G.Genome]:
    """The paper preset's first cohort as train draws it (its population and the Ant)."""
    cfg = C.preset("paper")
    state = evolve.Evolver(cfg.evolve, cfg.env.capacity).init(np.random.default_rng(cfg.run.seed))
    return list(state.population) + [G.ant()]


def _slot_dofs(spec: TemplateSpec) -> int:
    """The dofs a template's slots carry by its pattern: 1 a hinge, 3 a ball."""
    return sum({"h": 1, "b": 3, "x": 4, "-": 0}[c] for leg in spec.pattern for c in leg)


@pytest.mark.parametrize("cohort", ["paper", "examples", "each"])
def test_a_cohorts_template_has_exactly_the_dofs_its_bodies_use(cohort):
    """Fitted to a cohort, a slot carries only the joint kinds some body uses there (a hinge:
    1 dof, a ball: 3, both: 4, the one a body lacks held), a slot no body uses nothing: no
    dof, geom or motor. Fitted to one body, the template is the body's own model in size
    (nv, nu, ngeom, njnt) and holds no joint."""
    groups = {"paper": [_paper_cohort()], "examples": [G.examples() + [SIX_LEGS]],
              "each": [[g] for g in _paper_cohort() + G.examples() + [SIX_LEGS]]}[cohort]
    for genomes in groups:
        spec = fit(genomes, CAP)
        used = [(i, j) for g in genomes for i, leg in enumerate(g.legs) for j in range(len(leg.segments))]
        legs = {i for i, _ in used}
        geoms = (spec.sphere + spec.capsule) + len(legs) + len(set(used))  # torso, connectors, segments
        for g in genomes:
            m = mjcf.compile_model(g, EnvConfig().physics, spec)
            assert m.nv == 6 + _slot_dofs(spec) and m.ngeom == 1 + geoms, (spec, m.nv, m.ngeom)
            assert m.nu == sum(len(spec.slot_joints(i, j)) for i, j in set(used))
        if len(genomes) == 1:
            own = mjcf.compile_model(genomes[0], EnvConfig().physics)
            assert (m.nv, m.nu, m.ngeom, m.njnt) == (own.nv, own.nu, own.ngeom, own.njnt)
            assert "x" not in "".join(spec.pattern)
    if cohort == "paper":  # the one 5-legged body's fifth leg has one segment: 3 slots of 5 x 4 left out
        assert fit(groups[0], CAP).pattern[4][1:] == "---"


def test_the_paper_cohorts_bodies_move_in_its_template_as_in_their_own_models():
    """CPU MuJoCo, float64, 0.5 s, the batch's physics: every body of the paper's first cohort
    in the cohort's fitted template (slots of both kinds hold the one a body lacks) against its
    own MJCF."""
    genomes = _paper_cohort()
    spec = fit(genomes, CAP)
    gaps = [_padded_vs_own(g, spec) for g in genomes]
    assert max(gaps) < 1e-3, gaps


def _padded_vs_own(g: G.Genome, spec: TemplateSpec, steps: int = 10, seed: int = 0) -> float:
    """Torso gap (m) over ``steps`` control steps between the genome in the padded template
    ``spec`` and its own MJCF, both in CPU MuJoCo (float64, the batch's physics), same actions."""
    cfg = EnvConfig(reset_noise=0.0)
    t = padded.layout(spec, cfg.physics)
    pm = padded.compile_padded(g, t)
    pd = mujoco.MjData(pm)
    pd.qpos[:] = init_qpos(pm)
    own = CpuEnv(g, cfg, spec)
    own.reset(None)
    hinge, ball = slot_masks(g, spec)
    rng, gap = np.random.default_rng(seed), 0.0
    for _ in range(steps):
        a = rng.uniform(-1, 1, spec.slots) * (hinge + ball)
        own.step(a)
        pd.ctrl[:] = controls(np, a, hinge, ball, t, pm.nu)[1]
        for _ in range(cfg.frame_skip):
            mujoco.mj_step(pm, pd)
        gap = max(gap, float(np.linalg.norm(pd.qpos[:3] - own.data.qpos[:3])))
    return gap


@pytest.mark.parametrize("g", G.examples() + [SIX_LEGS], ids=["ant", "capsule_mixed", "sphere_hinges", "ball_only",
                                                               "six_legs"])
def test_padding_in_the_fitted_template_moves_a_body_less_than_1mm(g):
    """CPU MuJoCo, float64, 0.5 s: the body in its fitted template against its own MJCF. The
    template fitted to one body is its own model (its slot pattern: no held joint, no unused
    slot): the same trajectory to rounding."""
    gap = _padded_vs_own(g, fit([g], CAP))
    assert gap < 1e-9, gap


# ---------------------------------------------------------------------------------------
# Layouts: one body's observation in two templates


@pytest.mark.parametrize("task, contact_forces", [("walk", True), ("goal", True), ("walk", False)])
def test_a_bodys_observation_in_a_grown_template_is_the_remapped_one(task, contact_forces):
    """The CPU twin builds the observation in either template's layout from the same state:
    the grown one holds the small one's entries at Remap.obs and zeros elsewhere; actions
    through Remap.act drive the same motors."""
    cfg = dataclasses.replace(tasks.get(task).default_config(), contact_forces=contact_forces)
    for g in G.examples():
        small = fit([g], CAP)
        for big in (small.union(_spec(4, 3)), TemplateSpec.full(CAP)):
            r = Remap.between(cfg, small, big)
            a, b = CpuEnv(g, cfg, small), CpuEnv(g, cfg, big)
            oa, ob = a.reset(np.random.default_rng(1)), b.reset(np.random.default_rng(1))
            assert oa.shape == (tasks.get(task).observation_size(cfg, small),) and ob.shape == (r.obs_size,)
            rng = np.random.default_rng(2)
            for _ in range(4):
                np.testing.assert_array_equal(r.obs_array(oa), ob)
                act = rng.uniform(-1, 1, small.slots)
                oa, ob = a.step(act)[0], b.step(r.act_array(act))[0]
            np.testing.assert_array_equal(r.obs_array(a.obs_mask), b.obs_mask)


def test_remap_refuses_a_shrink_and_is_none_for_the_same_template():
    cfg = EnvConfig()
    assert remap(cfg, _spec(4, 2), _spec(4, 2)) is None
    with pytest.raises(ValueError, match="never shrinks"):
        Remap.between(cfg, _spec(4, 3), _spec(4, 2))


# ---------------------------------------------------------------------------------------
# An agent and its replay moved into a grown template


def _trained_agent(cfg_env, spec, genome, td3, updates=2):
    """A TD3 agent in ``spec``'s layout after a few updates on a buffer of the body's own
    (masked) observations and actions, and that buffer."""
    from evojax_morph.td3 import networks
    from evojax_morph.td3 import replay
    from evojax_morph.td3.updates import Updates

    task = tasks.get(cfg_env.task)
    n_obs, n_act = task.observation_size(cfg_env, spec), spec.slots
    hinge, ball = slot_masks(genome, spec)
    obs_mask, act_mask = task.obs_mask(cfg_env, hinge, ball, spec), hinge + ball
    k = jax.random.split(jax.random.key(0), 6)
    nets = networks.make_networks(td3, n_act)
    agent = networks.init_agent(k[0], nets, n_obs)
    rows = 32
    data = replay.Transition(obs=jax.random.normal(k[1], (rows, n_obs)) * obs_mask,
                             action=jax.random.uniform(k[2], (rows, n_act), minval=-1, maxval=1) * act_mask,
                             reward=jax.random.normal(k[3], (rows,)),
                             next_obs=jax.random.normal(k[4], (rows, n_obs)) * obs_mask,
                             terminated=jnp.zeros((rows,), bool))
    buf = replay.add(replay.init_buffer(td3.buffer_size, n_obs, n_act), data)
    mask = jnp.asarray(act_mask)
    for i, key in enumerate(jax.random.split(k[5], updates)):
        agent, _ = Updates(nets, td3).update(agent, buf, key, mask, i)
    return agent, buf, mask, jnp.asarray(obs_mask)


@pytest.mark.parametrize("critic", ["mse", "c51"])
def test_an_agent_moved_into_a_grown_template_computes_the_same_functions(critic):
    """Actor, critics, targets, Adam moments and replay remapped from the Ant's 4 x 2 hinge
    template into a 5 x 4 hinge+ball one (the growth a 5-legged child brings): the policy's
    actions and both critics' values (c51: their logits over the atoms, which the template does
    not touch) on the same states are those of before; the new entries' weights and moments are
    exactly 0 and stay 0 through further updates."""
    from evojax_morph.td3.config import TD3Config
    from evojax_morph.td3.updates import Updates
    from evojax_morph.td3.networks import make_networks

    cfg, td3 = EnvConfig(), TD3Config(hidden=(32, 32), batch_size=16, buffer_size=64, policy_delay=1,
                                     critic=critic, num_atoms=11)
    old, new = fit([ANT], CAP), _spec(5, 4, "hinge+ball", "sphere+capsule")
    agent, buf, mask, obs_mask = _trained_agent(cfg, old, ANT, td3)
    r = Remap.between(cfg, old, new)
    moved_agent, moved_buf, key = r.tree((jax.device_get(agent), jax.device_get(buf), np.zeros(2, np.uint32)))
    assert moved_buf.data.obs.shape == (64, r.obs_size) and moved_buf.data.action.shape == (64, new.slots)
    np.testing.assert_array_equal(moved_buf.data.obs[:, r.obs], buf.data.obs)
    np.testing.assert_array_equal(moved_buf.data.action[:, r.act], buf.data.action)
    new_mask = jnp.asarray(r.act_array(mask))
    nets_old, nets_new = make_networks(td3, old.slots), make_networks(td3, new.slots)
    obs = jax.random.normal(jax.random.key(7), (20, r.obs.size)) * obs_mask
    act = jax.random.uniform(jax.random.key(8), (20, old.slots), minval=-1, maxval=1) * mask
    a_old = nets_old.actor.apply(agent.actor_params, obs, mask)
    a_new = nets_new.actor.apply(moved_agent.actor_params, r.obs_array(obs), new_mask)
    np.testing.assert_allclose(np.asarray(a_new)[:, r.act], a_old, rtol=1e-6, atol=1e-7)
    assert np.all(np.delete(np.asarray(a_new), r.act, axis=1) == 0)
    for params_old, params_new in ((agent.critic_params, moved_agent.critic_params),
                                   (agent.target_critic_params, moved_agent.target_critic_params)):
        q_old = nets_old.critic.apply(params_old, obs, act)
        q_new = nets_new.critic.apply(params_new, r.obs_array(obs), r.act_array(act))
        np.testing.assert_allclose(q_new, q_old, rtol=1e-5, atol=1e-5)
    fresh = np.setdiff1d(np.arange(r.obs_size), r.obs)

    def new_rows_zero(a):
        for path in ("actor_params", "target_actor_params"):
            k = getattr(a, path)["params"]["mlp"]["hidden_0"]["kernel"]
            assert np.all(np.asarray(k)[fresh] == 0), path
        mu = a.actor_opt_state[0].mu["params"]["mlp"]["hidden_0"]["kernel"]
        assert np.all(np.asarray(mu)[fresh] == 0)
        ck = np.asarray(a.critic_params["params"]["ensemble"]["mlp"]["hidden_0"]["kernel"])
        assert np.all(ck[:, fresh] == 0) and np.all(np.delete(ck[:, r.obs_size:], r.act, axis=1) == 0)

    new_rows_zero(moved_agent)
    # training goes on in the new layout: the weights of the parts the body lacks stay 0
    moved_agent = jax.tree.map(jnp.asarray, moved_agent)
    moved_buf = jax.tree.map(jnp.asarray, moved_buf)
    for i, k in enumerate(jax.random.split(jax.random.key(9), 2)):
        moved_agent, _ = Updates(nets_new, td3).update(moved_agent, moved_buf, k, new_mask, 2 + i)
    new_rows_zero(moved_agent)


def test_survivors_grow_moves_kept_and_continued_rows(tmp_path):
    """keep: a kept row's actor is remapped; continue: the carried rows (agent, replay) are,
    and saved again as the next generation's (what a resumed run reads)."""
    cfg = EnvConfig()
    old, new = fit([ANT], CAP), fit([ANT, CAPSULE_MIXED], CAP)
    r = Remap.between(cfg, old, new)
    n_obs = tasks.get(cfg.task).observation_size(cfg, old)
    actor = {"params/mlp/hidden_0/kernel": np.ones((n_obs, 4), np.float32), "params/mlp/hidden_0/bias": np.ones(4),
             "params/mlp/out/kernel": np.ones((4, old.slots), np.float32), "params/mlp/out/bias": np.ones(old.slots)}
    keep = survivors.policy("keep", str(tmp_path), writer=True)
    keep.kept = {1: Row(2.0, np.zeros(1), np.zeros(1), actor)}
    survivors.grow(keep, r, 3)
    moved = keep.kept[1].actor
    assert moved["params/mlp/hidden_0/kernel"].shape == (r.obs_size, 4) and moved["params/mlp/out/bias"].shape == (new.slots,)
    np.testing.assert_array_equal(moved["params/mlp/hidden_0/bias"], actor["params/mlp/hidden_0/bias"])
    cont = survivors.policy("continue", str(tmp_path), writer=True)
    buf = {"obs": np.ones((5, n_obs), np.float32), "action": np.ones((5, old.slots), np.float32)}
    cont.carried = {0: ({"actor_params": {"params": actor}}, buf, np.zeros(2, np.uint32))}
    survivors.grow(cont, r, 3)
    agent, moved_buf, _ = cont.carried[0]
    assert moved_buf["obs"].shape == (5, r.obs_size) and moved_buf["action"].shape == (5, new.slots)
    assert agent["actor_params"]["params"]["params/mlp/hidden_0/kernel"].shape == (r.obs_size, 4)
    with np.load(tmp_path / "survivors_gen003.npz", allow_pickle=False) as z:
        assert sorted(z[f].shape for f in z.files if z[f].ndim == 2 and z[f].shape[0] == 5) == \
            [(5, new.slots), (5, r.obs_size)]
    survivors.grow(keep, None)  # the same template: nothing to do


# ---------------------------------------------------------------------------------------
# The loop (training stubbed, as in tests/test_train.py: no MJX program is compiled)

GROWING = {"run.generations": 4, "run.baseline": "none", "evolve.init_legs": [1, 1], "evolve.init_segments": [1, 1],
           "evolve.p_add_leg": 1.0, "evolve.p_append_segment": 1.0}


def _stub_training(monkeypatch, seen):
    """train_cohort stubbed: records the env, trainer and cohort of every generation and
    returns rows and a TrainState-like state in the env's layout (an actor's first and last
    layers, a replay buffer's observations), each entry the generation's number + 1. The
    bodies with the most segments are the fittest, so the template grows."""
    from flax import struct

    from evojax_morph.loop import evolution
    from evojax_morph.loop.cohort import Rows

    @struct.dataclass
    class FakeState:
        agent: dict
        buffer: dict
        key: jax.Array

    def fake_cohort(trainer, env, cohort, steps, key, progress=None, carried=None, pause=None):
        n, g, n_obs, n_act = len(cohort.trained), len(seen), env.observation_size, env.action_size
        state = FakeState(agent={"actor_params": {"params": {"mlp": {"hidden_0": {"kernel": jnp.full((n, n_obs, 3), g + 1.0)}}}}},
                          buffer={"obs": jnp.full((n, 2, n_obs), g + 1.0)}, key=jax.random.split(jax.random.key(g), n))
        seen.append({"spec": env.spec, "cohort_spec": cohort.layout.spec, "obs": n_obs, "trainer_obs": trainer.obs_size,
                     "trainer_act": trainer.action_size, "act": n_act, "genomes": list(cohort.genomes),
                     "carried": carried(state) if callable(carried) else carried})
        actors = {"params/mlp/hidden_0/kernel": np.full((n, n_obs, 3), g + 1.0, np.float32),
                  "params/mlp/out/kernel": np.full((n, 3, n_act), g + 1.0, np.float32)}
        fitness = np.array([cohort.genomes[i].num_segments for i in cohort.trained], np.float64)  # big bodies win
        return Rows(fitness + np.arange(n) / 10, np.zeros((n, 1)), np.zeros((n, 1)), actors), state

    monkeypatch.setattr(evolution, "train_cohort", fake_cohort)


def _templates(run_dir):
    from evojax_morph.store import rundir
    from evojax_morph.store import generation

    return [generation.load_template(run_dir, g) for g in rundir.generations(run_dir)]


def _checkpoint_template(run_dir):
    import json

    with open(f"{run_dir}/checkpoint.json") as f:
        return TemplateSpec.from_dict(json.load(f)["template"])


@pytest.mark.parametrize("mode", ["keep", "continue"])
def test_the_template_grows_never_shrinks_and_a_resume_rebuilds_it(tmp_path, monkeypatch, mode):
    """Each generation trains in grow(the last template, its cohort): recorded in gen_GGG/
    template.json and the checkpoint, the env and the learner built for it, every actor saved
    in its layout (kept rows remapped: keep); carried rows (continue) arrive in the grown
    layout, their old entries where Remap puts them. The same run resumed after every
    generation builds the same templates."""
    from evojax_morph.store import generation
    from evojax_morph.loop import evolution

    cfg = C.resolve("smoke", None, {**GROWING, "run.survivors": mode})
    seen = []
    _stub_training(monkeypatch, seen)
    a = str(tmp_path / "a")
    assert evolution.run(cfg, a) == 0
    specs = _templates(a)
    assert [s["spec"] for s in seen] == [s["cohort_spec"] for s in seen] == specs
    assert all(s["obs"] == s["trainer_obs"] and s["act"] == s["trainer_act"] for s in seen)
    prev = None
    for g, s in enumerate(seen):
        assert specs[g] == grow(prev, s["genomes"], cfg.env.capacity)
        assert prev is None or specs[g].covers(prev)
        prev = specs[g]
    assert len(set(specs)) > 1, specs  # the config is chosen to grow
    from evojax_morph.store import checkpoint

    nxt = checkpoint.load(a, cfg.env.capacity)  # the bred generation 4 (no baseline), in its grown template
    assert _checkpoint_template(a) == nxt.template == grow(specs[-1], list(nxt.population), cfg.env.capacity)
    for g, spec in enumerate(specs):  # every actor of a generation is in its template's layout
        n_obs = tasks.get(cfg.env.task).observation_size(cfg.env, spec)
        for i in range(generation.load_generation(a, g).size):
            assert generation.load_actor_arrays(a, g, i)["params/mlp/hidden_0/kernel"].shape == (n_obs, 3)
    if mode == "continue":
        for g in range(1, len(seen)):
            r = Remap.between(cfg.env, specs[g - 1], specs[g])
            assert seen[g]["carried"]
            for i, (agent, buffer, _) in seen[g]["carried"].items():
                kernel = agent["actor_params"]["params"]["mlp"]["hidden_0"]["kernel"]
                assert kernel.shape == (seen[g]["obs"], 3) and buffer["obs"].shape == (2, seen[g]["obs"])
                np.testing.assert_array_equal(kernel[r.obs], float(g))  # generation g - 1's, moved
                assert np.all(np.delete(kernel, r.obs, axis=0) == 0)

    b = str(tmp_path / "b")
    resumed = []
    _stub_training(monkeypatch, resumed)
    for n in range(1, 5):
        assert evolution.run(dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, generations=n)), b, resume=n > 1) == 0
    assert _templates(b) == specs and _checkpoint_template(b) == _checkpoint_template(a)
    if mode == "continue":
        for x, y in zip(seen[1:], resumed[1:]):
            assert sorted(x["carried"]) == sorted(y["carried"])
            for i in x["carried"]:
                for u, v in zip(jax.tree.leaves(x["carried"][i]), jax.tree.leaves(y["carried"][i])):
                    np.testing.assert_array_equal(u, v)


def test_full_mode_and_runs_from_before_fitting_use_the_capacity_template(tmp_path, monkeypatch):
    """--run.template full: every generation in the capacity's template. A run directory from
    before fitted templates (no template in the checkpoint nor in gen_GGG/, no run.template in
    config.json) resumes in the full template too, its kept rows as they were saved."""
    import json
    import os

    from evojax_morph.store import rundir
    from evojax_morph.store import generation
    from evojax_morph.store import run_config
    from evojax_morph.loop import evolution

    cfg = C.resolve("smoke", None, {**GROWING, "run.generations": 1, "run.template": "full"})
    seen = []
    _stub_training(monkeypatch, seen)
    d = str(tmp_path / "old")
    assert evolution.run(cfg, d) == 0
    full = TemplateSpec.full(cfg.env.capacity)
    assert _templates(d) == [full] and seen[0]["spec"] == full
    os.remove(os.path.join(d, "gen_000", rundir.TEMPLATE))  # as a run from before wrote it
    for name, section, key in ((rundir.CHECKPOINT, None, "template"), (rundir.CONFIG, "run", "template")):
        path = os.path.join(d, name)
        data = json.load(open(path))
        (data[section] if section else data).pop(key)
        open(path, "w").write(json.dumps(data))
    assert run_config.load_config(d).run.template == "fit" and generation.load_template(d, 0) == full
    old = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, generations=2, template="fit"))
    assert evolution.run(old, d, resume=True) == 0
    assert seen[1]["spec"] == full and _templates(d) == [full, full]
