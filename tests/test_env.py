"""The batched walking environment: mixed populations in one compiled program."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evojax_morph.body import genome as G
from evojax_morph.sim.cpu import CpuEnv
from evojax_morph.tasks.config import EnvConfig
from evojax_morph.sim.env import POPULATION, MorphEnv

POP, ENVS = 4, 2
# The mixed population fits the smoke preset's 4 x 3 template (what CPU runs train in),
# which compiles in about 2/3 of the default 6 x 4's time; the fidelity fixture below
# keeps the default template (its six-legged body fills it).
CAP = G.Capacity(max_legs=4, max_segments=3)


def _mixed_population() -> list[G.Genome]:
    """Hinge and ball joints, sphere and capsule bodies, restricted and free ranges, the Ant."""
    return G.examples()


@pytest.fixture(scope="module")
def setup():
    env = MorphEnv(EnvConfig(episode_length=6, capacity=CAP))
    genomes = _mixed_population()
    bodies = env.bodies(genomes)
    reset = jax.jit(env.vmap_reset)
    step = jax.jit(env.vmap_step)
    # committed, as the keys a state carries are: a reset of a state's keys then reuses the
    # program instead of compiling it again for the other argument placement (45 s)
    keys = jax.device_put(jax.random.split(jax.random.key(0), POP * ENVS).reshape(POP, ENVS), jax.devices()[0])
    return env, genomes, bodies, reset, step, keys


def _actions(seed, env):
    return jax.random.uniform(jax.random.key(seed), (POP, ENVS, env.action_size), minval=-1, maxval=1)


def test_mixed_population_steps(setup):
    env, genomes, bodies, reset, step, keys = setup
    state = reset(bodies, keys)
    assert state.obs.shape == (POP, ENVS, env.observation_size)
    for t in range(3):
        state = step(bodies, state, _actions(t, env))
    assert np.all(np.isfinite(state.obs)) and np.all(np.isfinite(state.reward))
    # bodies differ, so do their trajectories
    z = np.asarray(state.pipeline_state.qpos[:, 0, 2])
    assert len(set(np.round(z, 6))) == POP
    # masked observation entries are exactly zero
    assert np.all(np.asarray(state.obs) * (1 - np.asarray(bodies.obs_mask))[:, None] == 0)


def test_new_genomes_do_not_recompile(setup):
    env, genomes, bodies, reset, step, keys = setup
    state = step(bodies, reset(bodies, keys), _actions(0, env))
    before = step._cache_size(), reset._cache_size()
    rng = np.random.default_rng(3)
    from evojax_morph.evolve import operators
    from evojax_morph.evolve import config as evolve_config

    others = operators.init_population(rng, evolve_config.EvolveConfig(init_legs=(1, 4), init_segments=(1, 3)))[:POP]
    new_bodies = env.bodies(others)
    state = step(new_bodies, reset(new_bodies, keys), _actions(1, env))
    jax.block_until_ready(state)
    assert (step._cache_size(), reset._cache_size()) == before


def test_padded_actions_have_no_effect(setup):
    env, genomes, bodies, reset, step, keys = setup
    a = _actions(5, env)
    mask = bodies.action_mask[:, None, :]
    garbage = jax.random.uniform(jax.random.key(9), a.shape, minval=-1, maxval=1)
    s1 = s2 = reset(bodies, keys)
    for _ in range(3):
        s1 = step(bodies, s1, a * mask)
        s2 = step(bodies, s2, a * mask + garbage * (1 - mask))
    np.testing.assert_array_equal(s1.pipeline_state.qpos, s2.pipeline_state.qpos)
    np.testing.assert_array_equal(s1.reward, s2.reward)


def test_reward_terms_add_up(setup):
    env, genomes, bodies, reset, step, keys = setup
    state = reset(bodies, keys)
    a = _actions(2, env) * bodies.action_mask[:, None, :]
    x0 = state.pipeline_state.qpos[..., 0]
    nxt = step(bodies, state, a)
    m = nxt.metrics
    np.testing.assert_allclose(m["forward_reward"], (nxt.pipeline_state.qpos[..., 0] - x0) / env.cfg.dt, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(m["ctrl_cost"], 0.05 * jnp.sum(a**2, -1), rtol=1e-5)
    assert np.all(np.asarray(m["contact_cost"]) >= 0)
    np.testing.assert_allclose(nxt.reward, m["forward_reward"] - m["ctrl_cost"] - m["contact_cost"], rtol=1e-5, atol=1e-6)


def test_termination_truncation_and_auto_reset(setup):
    env, genomes, bodies, reset, step, keys = setup
    state = reset(bodies, keys)
    # lift body 1's torso above the healthy range: it terminates (not truncates) and resets
    qpos = state.pipeline_state.qpos.at[1, :, 2].set(5.0)
    state = state.replace(pipeline_state=state.pipeline_state.replace(qpos=qpos))
    zero = jnp.zeros((POP, ENVS, env.action_size))
    nxt = step(bodies, state, zero)
    assert np.all(nxt.done[1] == 1) and np.all(nxt.info["truncation"][1] == 0)
    assert np.all(nxt.pipeline_state.qpos[1, :, 2] < 2.0)  # reset happened
    assert np.all(nxt.info["final_obs"][1, :, 0] > 4.0)  # the true next obs is kept
    # the others run to the time limit (6 steps) and are truncated, not terminated
    s = nxt
    for t in range(5):
        s = step(bodies, s, zero)
    healthy = np.array([0, 2, 3])
    assert np.all(s.done[healthy] == 1) and np.all(s.info["truncation"][healthy] == 1)
    assert np.all(s.info["steps"][healthy] == 0)


def _close(x, y):
    if jnp.issubdtype(x.dtype, jax.dtypes.prng_key):  # the envs' keys: exactly equal
        return np.testing.assert_array_equal(jax.random.key_data(x), jax.random.key_data(y))
    np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-6)


def _pick(tree, i):
    return jax.tree.map(lambda x: x[i], tree)


def test_resets_are_computed_only_when_an_episode_ended(setup):
    """vmap_step names the population's axis, so its reset is a real branch (a cond on a flag
    shared by the population, not a select of both sides as under a plain vmap), taken only on a step where some env ended. Whether it is taken must
    change no body's numbers: the bodies that did not end step to the same states on a step
    where another body ended (branch taken) as on one where none did (not taken), up to
    float32 rounding (XLA fuses inside a branch differently); and an env that ended gets
    exactly the reset that ``reset`` gives for its key. Only the fixture's two programs run,
    and the branch is read off the step program's own trace."""
    env, genomes, bodies, reset, step, keys = setup
    OTHERS = np.array([0, 2, 3])  # the bodies that are not lifted
    state = reset(bodies, keys)
    # the step program's own trace (cached by jit): one cond at the population's level, on a
    # scalar predicate; a predicate batched over bodies would have made it a select of both
    top = [e for e in step.trace(bodies, state, _actions(0, env)).jaxpr.eqns if e.primitive.name == "cond"]
    assert len(top) == 1 and top[0].invars[0].aval.shape == ()
    # an evaluation's step (auto_reset=False) has no reset to compile
    no_reset = jax.vmap(lambda b, s, a: env.step(b, s, a, auto_reset=False), axis_name=POPULATION)
    assert "cond" not in [e.primitive.name for e in jax.make_jaxpr(no_reset)(bodies, state, _actions(0, env)).eqns]
    lifted = state.replace(pipeline_state=state.pipeline_state.replace(
        qpos=state.pipeline_state.qpos.at[1, :, 2].set(5.0)))  # body 1 terminates at once
    taken, not_taken = step(bodies, lifted, _actions(0, env)), step(bodies, state, _actions(0, env))
    assert np.all(taken.done[1] == 1) and not np.any(taken.done[OTHERS]) and not np.any(not_taken.done)
    for i in OTHERS:
        jax.tree.map(_close, _pick(taken, i), _pick(not_taken, i))
    # the ended body's envs: the reset of the key the step split (reset splits it the same way)
    fresh = reset(bodies, state.info["key"])
    jax.tree.map(_close, _pick(taken.pipeline_state, 1), _pick(fresh.pipeline_state, 1))
    jax.tree.map(_close, _pick(taken.obs, 1), _pick(fresh.obs, 1))
    jax.tree.map(_close, _pick(taken.info["task"], 1), _pick(fresh.info["task"], 1))
    # the time limit (6 steps): every other body truncates on the same step and is reset as
    # reset gives it; the steps before end nothing
    s = taken
    for t in range(1, 6):
        assert not np.any(s.done[OTHERS]), t
        before, s = s, step(bodies, s, _actions(t, env))
    assert np.all(s.done[OTHERS] == 1) and np.all(s.info["truncation"][OTHERS] == 1)
    fresh = reset(bodies, before.info["key"])
    for i in OTHERS:
        jax.tree.map(_close, _pick(s.pipeline_state, i), _pick(fresh.pipeline_state, i))
        jax.tree.map(_close, _pick(s.obs, i), _pick(fresh.obs, i))


def test_nonfinite_body_is_isolated(setup):
    env, genomes, bodies, reset, step, keys = setup
    state = reset(bodies, keys)
    a = _actions(4, env) * bodies.action_mask[:, None, :]
    clean = step(bodies, state, a)
    qvel = state.pipeline_state.qvel.at[2, 0, 0].set(jnp.nan)
    poisoned = state.replace(pipeline_state=state.pipeline_state.replace(qvel=qvel))
    out = step(bodies, poisoned, a)
    assert out.metrics["nonfinite"][2, 0] == 1 and out.done[2, 0] == 1
    assert np.all(np.isfinite(out.obs)) and np.all(np.isfinite(out.reward))
    assert np.all(np.isfinite(out.pipeline_state.qpos))
    others = np.array([0, 1, 3])
    np.testing.assert_array_equal(out.pipeline_state.qpos[others], clean.pipeline_state.qpos[others])
    np.testing.assert_array_equal(out.reward[others], clean.reward[others])
    # the other env of the same body is untouched too
    np.testing.assert_array_equal(out.pipeline_state.qpos[2, 1], clean.pipeline_state.qpos[2, 1])


# Bodies with more legs than the mixed population, each with its own action sequence
# (default_rng(seed)): the six-legged example (hinge and ball joints, 1-3 segments a leg, so
# unused slots at leg tips) on the sequence where the unused slots' capsules once touched the
# floor (9.5 mm at 0.5 s before mjcf.PAD_MARGIN).
MANY_LEGS = ((G.examples_many_legs()[1], 1),)


def _batch_vs_cpu(cfg, genomes, actions, spec=None):
    """Torso positions (steps, n, 3) of the genomes stepped in one padded batch (MJX, float32;
    template ``spec``, default the full capacity's) and the largest torso gap (m) per genome
    against its own MJCF in CPU MuJoCo, under ``actions`` (steps, n, slots of the template)."""
    from mujoco import mjx

    env = MorphEnv(cfg, spec)
    bodies = env.bodies(genomes)

    def start(body):  # qpos alone: each physics step recomputes all it reads from qpos and qvel
        # (MJX's forward first; the solver's warm start is set by a step, never by a forward), so
        # a reset's forward would change no trajectory, only compile (~30 s a template, cold)
        return mjx.make_data(body.model).replace(qpos=env.init_qpos(body.model))

    data = jax.jit(jax.vmap(start))(bodies)
    step = jax.jit(jax.vmap(env._step_one))
    walkers = [CpuEnv(g, cfg, spec) for g in genomes]
    for w in walkers:
        w.reset()
    gaps, torso = np.zeros(len(genomes)), []
    for a in actions:
        a = a * np.asarray(bodies.action_mask)
        data, *_ = step(bodies, data, jnp.asarray(a, jnp.float32))
        torso.append(np.asarray(data.qpos[:, :3]))
        for i, w in enumerate(walkers):
            w.step(a[i])
            gaps[i] = max(gaps[i], np.linalg.norm(torso[-1][i] - w.data.qpos[:3]))
    return np.stack(torso), gaps


# A fitted template's bodies: the Ant and the two-legged hinge body, whose template (4 x 2
# hinges, a sphere: template.fit) has no ball joint, no capsule torso and no unused slot.
FITTED = (0, 2)  # rows of the mixed population


@pytest.fixture(scope="module")
def fidelity():
    """Torso-position gap (m) per genome over the first 0.5 s (10 control steps) between the
    padded batch (MJX, float32) and the genome's own MJCF in CPU MuJoCo, same actions, same
    physics options (the batch's defaults): the mixed population and MANY_LEGS in one batch
    of the full template, and FITTED in its fitted template under the same actions (through
    remap.Remap); with both batches' torso trajectories."""
    from evojax_morph.body import template
    from evojax_morph.td3 import remap

    cfg = EnvConfig(reset_noise=0.0)
    slots = cfg.capacity.slots
    genomes = _mixed_population() + [g for g, _ in MANY_LEGS]
    rng = np.random.default_rng(0)
    extra = [np.random.default_rng(seed) for _, seed in MANY_LEGS]
    actions = np.stack([np.concatenate([rng.uniform(-1, 1, (POP, slots))] + [r.uniform(-1, 1, (1, slots)) for r in extra])
                        for _ in range(10)])
    full, gaps = _batch_vs_cpu(cfg, genomes, actions)
    fitted = [genomes[i] for i in FITTED]
    spec = template.fit(fitted, cfg.capacity)
    assert spec == template.TemplateSpec(4, 2, hinge=True, ball=False, sphere=True, capsule=False,
                                       pattern=("hh", "hh", "hh", "hh"))
    to_full = remap.Remap.between(cfg, spec, template.TemplateSpec.full(cfg.capacity))
    fit_torso, fit_gaps = _batch_vs_cpu(cfg, fitted, actions[:, FITTED][..., to_full.act], spec)
    # every genome in the template fitted to all of them: one joint kind in the slots only
    # one kind of body uses, none in the slots no body uses
    mixed = template.fit(genomes, cfg.capacity)
    to_full = remap.Remap.between(cfg, mixed, template.TemplateSpec.full(cfg.capacity))
    _, mixed_gaps = _batch_vs_cpu(cfg, genomes, actions[..., to_full.act], mixed)
    return {"gaps": gaps, "full": full, "fitted_gaps": fit_gaps, "fitted": fit_torso, "mixed_gaps": mixed_gaps,
            "mixed_spec": mixed}


def test_fidelity_against_cpu_mujoco(fidelity):
    """The Ant, ball and hinge joints, sphere and capsule bodies, restricted and free ranges,
    a six-legged body: each genome inside the padded batch follows its own MJCF within 1 mm
    over 0.5 s; so do the bodies of a fitted template."""
    gaps_mm = fidelity["gaps"] * 1000
    fitted_mm = fidelity["fitted_gaps"] * 1000
    print("torso gap (mm) at most, 0.5 s: full template", np.round(gaps_mm, 4).tolist(), "fitted",
          np.round(fitted_mm, 4).tolist())
    assert np.all(gaps_mm < 1.0), f"torso gap (mm) within 0.5 s: {gaps_mm}"
    assert np.all(fitted_mm < 1.0), f"fitted template: torso gap (mm) within 0.5 s: {fitted_mm}"


def test_fidelity_in_the_template_fitted_to_the_mixed_population(fidelity):
    """The same genomes in the template fitted to them (its slot pattern: per slot only the
    joint kinds some genome uses there, unused slots left out): each follows its own MJCF
    within 1 mm over 0.5 s."""
    mixed_mm = fidelity["mixed_gaps"] * 1000
    print("torso gap (mm) at most, 0.5 s, template", fidelity["mixed_spec"], np.round(mixed_mm, 4).tolist())
    assert "-" in "".join(fidelity["mixed_spec"].pattern) and "h" in "".join(fidelity["mixed_spec"].pattern)
    assert np.all(mixed_mm < 1.0), f"torso gap (mm) within 0.5 s: {mixed_mm}"


def test_a_fitted_template_steps_a_body_as_the_full_one(fidelity):
    """The same bodies under the same actions in their fitted template and in the full one
    (MJX, float32): the same torso trajectory within float32 noise over the first 0.15 s;
    by 0.5 s the full template's held ball joints (the padding the fitted one drops) have
    moved it at most a few tenths of a millimetre."""
    gap = np.linalg.norm(fidelity["fitted"] - fidelity["full"][:, FITTED], axis=-1)  # (steps, bodies)
    print("fitted vs full torso gap per step (mm):", np.round(gap * 1000, 5).tolist())
    assert gap[:3].max() < 1e-5, gap
    assert gap.max() < 5e-4, gap
