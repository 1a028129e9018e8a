"""train_throughput.py --cohort (issue 41; parity.py cohort until 2026-12-25): a preset's first cohort
against as many Ants, at the same bodies x envs under the same env, and the rows' ratio. The timed run
itself compiles both templates (minutes on CPU), so here the sides are built but not run, and the
ratio is fed rows; parity.py ours --template paper."""

import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))
import common  # noqa: E402
import parity  # noqa: E402
import train_throughput as tt  # noqa: E402


def test_both_sides_train_the_paper_cohort_s_bodies_x_envs_under_one_env():
    from evojax_morph import config as C
    from evojax_morph.body import genome as G
    from evojax_morph.evolve.evolver import Evolver
    from evojax_morph.loop import evolution

    cfg = C.preset("paper")
    # the template train fits to generation 0, by the loop's own path
    state = evolution._fitted(Evolver(cfg.evolve, cfg.env.capacity).init(np.random.default_rng(cfg.run.seed)),
                              [G.ant()], cfg)
    sides = {s: common.build_cohort("paper", s, "parallel", {}) for s in ("ants", "mixed")}
    (ant_env, _, ant_bodies, ant_keys, ant_cfg), (mix_env, _, mix_bodies, mix_keys, mix_cfg) = sides.values()
    assert mix_env.spec == state.template and ant_env.layout.nv == 14 and mix_env.layout.nv > 14
    assert ant_keys.shape == mix_keys.shape == (len(state.population) + 1,)
    assert ant_cfg == mix_cfg and mix_cfg.num_envs == cfg.td3.num_envs == 256  # the preset's envs, not 1024
    assert ant_cfg == cfg.td3  # the paper preset's learner: TD3Config.parallel(num_envs=256)
    # task, physics (RK4; impl auto made concrete, as a run records it), fitness
    assert ant_env.cfg == mix_env.cfg == evolution.resolved_impl(cfg).env
    assert common.build_cohort("paper", "ants", "parallel", {"td3.num_envs": 64})[4].num_envs == 64


def test_the_rows_are_ants_then_mixed_and_their_quotient(monkeypatch, tmp_path, capsys):
    calls = []

    def fake(env, cfg, bodies, steps, deadline):
        calls.append((int(env.layout.nv), cfg.num_envs, steps, deadline is not None))
        s = {14: 15.0, 70: 51.0}.get(int(env.layout.nv), 30.0)  # s a chunk: the Ants' faster
        return {"pop": 11, "envs": cfg.num_envs, "seq_step_ms": 1e3 * s / steps,
                "agent_steps_s": 11 * cfg.num_envs * steps / s}

    monkeypatch.setattr(tt, "measure_train", fake)
    path = str(tmp_path / "cohort.json")
    argv = ["--cohort", "paper", "--envs", "64", "--steps", "100", "--max-wall", "480", "--json", path]
    assert tt.main(argv) == 0
    assert calls == [(14, 64, 100, True), (70, 64, 100, True)]  # the Ants first, --envs on both sides
    out = capsys.readouterr().out
    rows = [line.split()[0] for line in out.splitlines() if line.startswith(("ants ", "mixed "))]
    assert rows == ["ants", "mixed"]
    with open(path) as f:
        saved = json.load(f)
    by = {r["recipe"]: r["agent_steps_s"] for r in saved["rows"]}
    assert abs(saved["ratio"] - by["mixed"] / by["ants"]) < 1e-12 and abs(saved["ratio"] - 15 / 51) < 1e-9
    assert f"ratio mixed / ants agent-steps/s: {saved['ratio']:.3f}" in out


def test_cohort_refuses_an_unknown_preset_and_its_options_alone(capsys):
    import pytest

    for argv in (["--cohort", "nope"], ["--set", "td3.tau=0.01"], ["--max-wall", "10"]):
        with pytest.raises(SystemExit) as e:
            tt.main(argv)
        assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--preset: must be one of" in err and "go with --cohort" in err


def test_the_ant_alone_in_the_paper_cohort_s_template():
    # parity.py ours --template paper: the Ants alone in the template the population shares, so a
    # curve there tells what the template does to the Ant's learning from what the population does
    mix_env = common.build_cohort("paper", "mixed", "parallel", {})[0]
    env, _, bodies, keys, _ = common.build("walk-ant-v4", "parallel", "paper", [0, 1], {"td3.num_envs": 4})
    assert env.spec == mix_env.spec and (env.layout.nv, env.observation_size, env.action_size) == (70, 191, 20)
    assert keys.shape == (2,) and np.asarray(bodies.action_mask).sum(1).tolist() == [8, 8]
    assert np.asarray(bodies.obs_mask).sum(1).tolist() == [27, 27]  # the Ant's own 27 entries, the rest 0
    assert parity.parser().parse_args(["ours", "--template", "paper"]).template == "paper"
