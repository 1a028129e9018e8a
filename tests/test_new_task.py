"""Adding a task is one file and one registry line: here a task defined in this test module
(``crawl``: backwards along x) and registered with ``tasks.register`` is what
``--env.task crawl`` trains, with the task's own defaults under the command line's values
(training stubbed: no MJX compile); ``--help-all`` lists it by its own summary; the CPU twin
scores a step with its reward."""

from __future__ import annotations

import numpy as np
import pytest

from evojax_morph import tasks
from evojax_morph.body import genome as G
from evojax_morph.tasks import base
from evojax_morph.tasks.config import EnvConfig

CAP = G.Capacity(max_legs=4, max_segments=3)


def _reward(xp, before: base.Reading, after: base.Reading, a, healthy, cfg):
    backward = -cfg.forward_weight * (after.qpos[0] - before.qpos[0]) / cfg.dt
    ctrl_cost = base.ctrl_cost(xp, a, cfg)
    return backward - ctrl_cost, {"backward_reward": backward, "ctrl_cost": ctrl_cost}


def _default_config(**overrides) -> EnvConfig:
    return EnvConfig(**{"task": CRAWL.name, "ctrl_cost_weight": 0.2, **overrides})


CRAWL = base.Task(name="crawl", reward=_reward, metrics=("backward_reward", "ctrl_cost"),
                  default_config=_default_config, summary="the torso's x-velocity backwards minus control costs")


@pytest.fixture
def crawl(monkeypatch):
    monkeypatch.setattr(tasks, "_TASKS", dict(tasks._TASKS))  # after the test, the registry as it was
    return tasks.register(CRAWL)


def _stub_training(monkeypatch, seen):
    """train_cohort stubbed: records the task of the env it was handed; plausible rows."""
    from evojax_morph.loop import evolution
    from evojax_morph.loop.cohort import Rows

    def fake_cohort(trainer, env, cohort, steps, key, progress=None, carried=None, pause=None):
        seen.append(env.cfg.task)
        n, k = len(cohort.trained), max(1, steps // trainer.cfg.eval_every)
        curves = np.arange(n)[:, None] + np.arange(k)[None] / 10
        actors = {"layer/w": curves[:, :1] * np.ones((n, 3)), "layer/b": np.zeros((n, 2))}
        return Rows(curves.max(axis=1), curves, np.tile(200.0 * np.arange(k), (n, 1)), actors), None

    monkeypatch.setattr(evolution, "train_cohort", fake_cohort)


def test_a_task_registered_from_a_test_module_runs_through_the_command_line(crawl, tmp_path, monkeypatch, capsys):
    from evojax_morph.cli import main as cli
    from evojax_morph.store import rundir, run_config

    assert cli.main(["train", "--help-all"]) == 0
    full = capsys.readouterr().out
    assert "--env.task {" + ",".join(tasks.names()) + "}" in full and tasks.names()[-1] == "crawl"
    assert f"crawl = {CRAWL.summary}" in " ".join(full.split())

    seen: list = []
    _stub_training(monkeypatch, seen)
    d = str(tmp_path / "run")
    assert cli.main(["train", "--run-dir", d, "--env.task", "crawl", "--run.generations", "1",
                     "--env.forward_weight", "2"]) == 0
    assert seen == ["crawl"]  # the loop built its env for the task
    env = run_config.env_config(run_config.read_config(d))
    assert (env.task, env.ctrl_cost_weight, env.forward_weight) == ("crawl", 0.2, 2.0)  # its defaults, then the flag
    assert env.episode_length == 100  # what the smoke preset set is kept
    assert rundir.generations(d) == [0]
    capsys.readouterr()

    tasks._TASKS.pop("crawl")  # not registered: refused in one line, nothing written
    other = tmp_path / "other"
    assert cli.main(["train", "--run-dir", str(other), "--env.task", "crawl"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: env.task: must be one of walk") and "'crawl'" in err and len(err.splitlines()) == 1
    assert not other.exists()


def test_the_cpu_twin_scores_a_step_with_the_registered_task(crawl):
    from evojax_morph.sim.cpu import CpuEnv

    cfg = tasks.get("crawl").default_config(capacity=CAP)
    twin = CpuEnv(G.ant(), cfg)
    twin.reset()
    x0 = float(twin.data.qpos[0])
    _, reward, _, _ = twin.step(np.zeros(CAP.slots))  # no action: no control cost
    assert reward == pytest.approx(-(float(twin.data.qpos[0]) - x0) / cfg.dt, rel=1e-6, abs=1e-9)
