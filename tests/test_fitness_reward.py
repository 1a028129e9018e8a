"""The fitness reward (``env.fitness``, issue 40): the same task, terms and episodes as the
training reward, other weights; both simulators give it per step alike, every evaluation
(sequential and in lanes) records both returns, and run.fitness ranks by the fitness return.

No physics is compiled: the twin steps MuJoCo and the batch's side judges the same states
eagerly (as tests/test_tasks.py); the learner runs on the toy env."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evojax_morph import config as C
from evojax_morph import fields
from evojax_morph.body import genome as G
from evojax_morph.body.padded import compile_padded
from evojax_morph.errors import ConfigError
from evojax_morph.sim import env as E
from evojax_morph.sim.cpu import CpuEnv
from evojax_morph.tasks import base, walk
from evojax_morph.tasks.config import PAPER_FITNESS, EnvConfig, FitnessWeights
from evojax_morph.td3 import population
from evojax_morph.td3.config import TD3Config
from test_tasks import CAP, _batch_step, _to_template
from toy_env import ToyEnv, make_body, stack_bodies


def test_fitness_weights_default_to_the_training_ones():
    cfg = walk.ant_v4_config()
    assert cfg.fitness == FitnessWeights() and not cfg.fitness_differs and cfg.fitness_config() == cfg
    scored = dataclasses.replace(cfg, fitness=PAPER_FITNESS)
    f = scored.fitness_config()
    assert (f.forward_weight, f.ctrl_cost_weight, f.contact_cost_weight, f.healthy_reward) == (1.0, 0.05, 5e-4, 0.0)
    assert scored.fitness_differs and (f.healthy_z, f.contact_forces, f.physics) == (cfg.healthy_z, False, cfg.physics)
    one = fields.from_dict(EnvConfig, {"fitness": {"healthy_reward": 0}}, cfg, "env").fitness_config()
    assert (one.healthy_reward, one.ctrl_cost_weight) == (0.0, 0.5)  # the null ones stay the training's
    with pytest.raises(ConfigError, match=r"^env\.fitness\.healthy_reward: must be a number, got 'x'$"):
        fields.from_dict(EnvConfig, {"fitness": {"healthy_reward": "x"}}, cfg, "env")


@pytest.mark.parametrize("task", ["walk-ant-v4", "walk-ant-v5", "jump"])
def test_batch_and_cpu_twin_give_the_same_fitness_reward(task):
    """The twin's per-step fitness reward (CpuEnv.fitness) is the batch's (outcome's
    terms["fitness"], what MorphEnv.step puts in info["fitness"]) on the same states; under
    the paper's weights it is the ``walk`` task's reward of the same step (with the contact
    cost only where the task computes contact forces), and it differs from the training
    reward by the healthy reward and the control cost's weight."""
    cfg = dataclasses.replace(C.task_env(task, EnvConfig(capacity=CAP)), fitness=PAPER_FITNESS)
    env = E.MorphEnv(cfg)
    genome = G.ant()
    body = jax.tree.map(lambda x: x[0], env.bodies([genome]))
    q0 = np.asarray(env.init_qpos(body.model), np.float64)
    twin, padded = CpuEnv(genome, cfg), compile_padded(genome, env.layout)
    paper = dataclasses.replace(cfg, **{k: getattr(EnvConfig(), k) for k in
                                        ("forward_weight", "ctrl_cost_weight", "contact_cost_weight",
                                         "healthy_reward")})
    rng = np.random.default_rng(0)
    twin.reset(rng)
    for step in range(5):
        action = rng.uniform(-1, 1, CAP.slots)
        before = twin.reading()
        _, r_cpu, terminated, _ = twin.step(action)
        after = twin.reading()
        *_, reward, healthy, _, terms = _batch_step(env, body, _to_template(before, twin, padded, q0),
                                                   _to_template(after, twin, padded, q0), action)
        a = base.controls(np, action, twin.hinge, twin.ball, twin.index, twin.model.nu)[0]
        want = walk.reward(np, before, after, a, healthy, paper)[0] if task != "jump" else None
        where = f"{task}, step {step}"
        assert float(terms[base.FITNESS]) == pytest.approx(twin.fitness, rel=1e-4, abs=1e-4), where
        if want is not None:
            assert twin.fitness == pytest.approx(float(want), rel=1e-6, abs=1e-6), where
        gap = cfg.healthy_reward * healthy - (cfg.ctrl_cost_weight - 0.05) * np.sum(a**2)
        assert r_cpu - twin.fitness == pytest.approx(gap, rel=1e-6, abs=1e-6), where
        assert reward == pytest.approx(r_cpu, rel=1e-4, abs=1e-4) and not terminated, where


@dataclasses.dataclass(frozen=True)
class ScoredToy(ToyEnv):
    """The toy whose fitness reward is minus its reward: the fitness ranks the evaluations
    the training return ranks last."""

    def reset(self, body, keys):
        s = super().reset(body, keys)
        return s.replace(info={**s.info, base.FITNESS: jnp.zeros_like(s.reward)})

    def step(self, body, state, action, auto_reset=True):
        s = super().step(body, state, action, auto_reset)
        return s.replace(info={**s.info, base.FITNESS: -s.reward})


@pytest.mark.parametrize("lanes", [False, True])
def test_every_evaluation_records_both_returns_and_ranks_by_the_fitness(lanes):
    env = ScoredToy(episode_length=30)
    cfg = TD3Config(hidden=(16, 16), batch_size=16, buffer_size=512, warmup_steps=40, num_envs=2, eval_every=40,
                    eval_episodes=2, history_length=8, eval_lanes=lanes)
    bodies = stack_bodies([make_body((1, 1, 1, 0)), make_body((1, 0, 1, 0), mass=2.0)])
    pt = population.make_population_train(env, cfg, donate=False)
    state, log = pt.train(jax.random.split(jax.random.PRNGKey(0), 2), bodies, 3)
    h = jax.device_get(state.history)
    n = 4  # t = 0 and three chunks
    np.testing.assert_array_equal(h.count, [n, n])
    train, fit = h.train_returns[:, :n], h.returns[:, :n]
    np.testing.assert_allclose(fit, -train, rtol=1e-6, atol=1e-6)
    assert np.all(np.isfinite(train)) and np.ptp(train, axis=1).min() > 0  # the evaluations differ
    np.testing.assert_allclose(np.asarray(pt.fitness(state)), (-train).max(axis=1), rtol=1e-6)
    np.testing.assert_allclose(h.best, (-train).max(axis=1), rtol=1e-6)
    if not lanes:  # each chunk's metrics: its evaluation's two returns
        np.testing.assert_allclose(np.stack([m["eval_return"] for m in log], 1), train[:, 1:], rtol=1e-6)
        np.testing.assert_allclose(np.stack([m["fitness_return"] for m in log], 1), fit[:, 1:], rtol=1e-6)
    both = pt.evaluate_both(state, bodies)
    np.testing.assert_allclose(np.asarray(both[1]), -np.asarray(both[0]), rtol=1e-6, atol=1e-6)


def test_the_paper_presets_train_shaped_and_rank_under_the_papers_reward():
    """Option (b) of issue 40: every ``paper*`` preset trains under walk-ant-v4 (healthy 1, ctrl
    0.5, the range fitted to each body) and ranks under the ``walk`` task's own weights; ``walk``
    named on top of a preset is the paper's exact reward, trained and ranked alike."""
    walk_cfg = EnvConfig()
    assert tuple(getattr(PAPER_FITNESS, k) for k in ("forward_weight", "ctrl_cost_weight", "contact_cost_weight",
                                                     "healthy_reward")) == (
        walk_cfg.forward_weight, walk_cfg.ctrl_cost_weight, walk_cfg.contact_cost_weight, walk_cfg.healthy_reward)
    assert walk_cfg.task == "walk" and not walk_cfg.fitness_differs  # walk's fitness is its reward
    for name in ("paper", "paper-micro", "paper-static", "paper-fast", "paper-seeded"):
        env = C.preset(name).env
        assert env.task == "walk-ant-v4" and env.fitness == PAPER_FITNESS and env.fitness_differs, name
        assert (env.healthy_reward, env.ctrl_cost_weight, env.healthy_z_mode) == (1.0, 0.5, "relative"), name
    exact = C.resolve("paper", None, {"env.task": "walk"}).env
    # walk's own physics (its integrator), with the preset's impl carried over: only that differs
    assert exact.physics.impl == "auto" and exact.physics.integrator == walk.default_config().physics.integrator
    assert dataclasses.replace(exact, physics=walk.default_config().physics) == walk.default_config()
    assert not exact.fitness_differs
    assert C.resolve("paper", None, {"env.fitness.healthy_reward": 0.5}).env.fitness_config().healthy_reward == 0.5


def test_standing_still_scores_the_healthy_reward_in_training_and_about_0_as_fitness():
    """Under the presets' env a policy of zero actions collects 1 per step of training reward
    and almost nothing of the paper's return: (b)'s fitness does not pay a body for standing
    (measured: training 998.5-1000.9, fitness -1.5 to 0.9 over these three starts)."""
    cfg = C.preset("paper").env
    twin = CpuEnv(G.ant(), cfg)
    for seed in range(3):
        train = twin.episode(lambda obs: np.zeros(twin.hinge.size), np.random.default_rng(seed))
        assert twin.steps == cfg.episode_length == 1000  # it stood the whole episode
        assert train == pytest.approx(1000.0, abs=5.0)  # healthy_reward 1 x 1000 steps (+ the settling's drift)
        assert abs(twin.fitness_return) < 5.0 and train - twin.fitness_return == pytest.approx(1000.0, abs=1e-6)
    same = CpuEnv(G.ant(), dataclasses.replace(cfg, fitness=FitnessWeights()))  # the default: one reward
    assert same.episode(lambda obs: np.zeros(same.hinge.size), np.random.default_rng(0)) == same.fitness_return


def test_both_returns_are_written_read_back_and_reported_and_older_curves_still_read(tmp_path):
    """curves.csv holds both returns per evaluation; load_generation, the queries and the
    report read them back; a curves.csv from before the fitness_return column reads its
    eval_return as both."""
    from evojax_morph.store import generation, run_config
    from evojax_morph.view import query, report

    run_config.write_config(tmp_path, C.preset("paper"))
    fit = np.array([[0.4, -50.0, 300.0], [0.3, 20.0, np.nan]])
    train = np.array([[990.0, 600.0, 1200.0], [980.0, 700.0, np.nan]])
    steps = np.array([[0, 5000, 10000], [0, 5000, np.nan]])
    lineage = [{"index": i, "parents": [], "ops": ["init"]} for i in range(2)]
    physics = C.preset("paper").env.physics
    record = generation.GenerationRecord(0, [G.ant(), G.ant()], [300.0, 20.0], None, fit, steps, lineage,
                                         [10000, 5000], [0.4, 0.3], actors={"w": np.zeros((2, 3))},
                                         train_curves=train)
    generation.write_generation(tmp_path, record, physics)
    path = tmp_path / "gen_000" / "curves.csv"
    lines = path.read_text().splitlines()
    assert lines[0] == "individual,eval_index,env_steps,eval_return,fitness_return"
    assert lines[2].split(",")[3:] == ["600.0", "-50.0"]  # eval_return the training's, fitness_return ranks
    g = generation.load_generation(tmp_path, 0)
    np.testing.assert_array_equal(g.curves, fit)
    np.testing.assert_array_equal(g.train_curves, train)
    pop = query.population(tmp_path, 0)
    assert [(r["fitness"], r["train_return"]) for r in pop] == [(300.0, 1200.0), (20.0, 700.0)]
    assert query.curves(tmp_path, 0)[1]["train_returns"] == [980.0, 700.0]
    assert "healthy_reward 0" in report._fitness_reward_text(run_config.read_config(tmp_path))
    assert "is the training return" in report._fitness_reward_text({"env": {"fitness": {}}})
    # as a run before the column wrote it
    path.write_text("".join(",".join(line.split(",")[:4]) + "\n" for line in lines))
    old = generation.load_generation(tmp_path, 0)
    np.testing.assert_array_equal(old.curves, train)
    np.testing.assert_array_equal(old.train_curves, train)


def test_a_kept_row_keeps_its_training_returns_beside_its_fitness_returns():
    """Cohort.rows: a kept survivor's Row brings both curves; a Row without training returns
    (an older run's) has its fitness returns as both."""
    from evojax_morph.body import mjcf, padded
    from evojax_morph.loop.cohort import Cohort, Row

    layout = padded.layout(CAP, mjcf.Physics())
    kept = {0: Row(5.0, np.array([0.4, 5.0]), np.array([0.0, 100.0]), {"w": np.zeros(3)}, np.array([990.0, 900.0])),
            1: Row(3.0, np.array([1.0, 3.0, 2.0]), np.array([0.0, 100.0, 200.0]), {"w": np.ones(3)})}
    rows = Cohort([G.ant(), G.ant()], ["evolved"] * 2, kept, layout).rows(None)
    np.testing.assert_array_equal(rows.fitness, [5.0, 3.0])
    np.testing.assert_array_equal(rows.train_curves[0, :2], [990.0, 900.0])
    np.testing.assert_array_equal(rows.train_curves[1], [1.0, 3.0, 2.0])
    np.testing.assert_array_equal(rows.row(0).trained_curve, [990.0, 900.0])


def test_the_generation_table_shows_the_training_return_where_the_fitness_scores_otherwise(tmp_path):
    """After a generation the console table gives each fitness's training return beside it
    (the same evaluation), only when env.fitness scores the episodes otherwise."""
    import io
    import re

    from rich.console import Console

    from evojax_morph.loop import progress
    from evojax_morph.store.generation import GenerationRecord

    lineage = [{"index": i, "parents": [], "ops": ["init"]} for i in range(2)]
    fit, steps = np.array([[0.4, 250.0], [0.3, -20.0]]), np.array([[0, 5000], [0, 5000]])

    def table(train):
        record = GenerationRecord(0, [G.ant()] * 2, [250.0, 0.3], None, fit, steps, lineage, [5000, 0], [0.4, 0.3],
                                  train_curves=train)
        buf = io.StringIO()
        with progress.Reporter(str(tmp_path), 1, Console(file=buf, width=120)) as report:
            report.start_generation(0, 1, 1)
            report.end_generation(record, 1.0, 5000)
        return buf.getvalue()

    out = table(np.array([[990.0, 1400.0], [980.0, 600.0]]))
    assert re.search(r"\bfitness\b.*\btraining\b.*\bat step\b", out), out
    assert re.search(r"250\.0 +│ +1400\.0 +│ +5,000", out) and re.search(r"0\.3 +│ +980\.0 +│ +0 ", out), out
    assert "training" not in table(None)  # one reward: no column of its own
