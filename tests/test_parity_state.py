"""benchmarks/parity.py's saved training state reads back leaf for leaf, whatever the dtype:
the fast recipe stores its replay in bfloat16, which .npz keeps as raw 2-byte void."""

import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))
import parity  # noqa: E402


@struct.dataclass
class _Buffer:
    data: dict
    count: jax.Array


@struct.dataclass
class _State:
    buffer: _Buffer
    weights: jax.Array
    key: jax.Array


def _state(seed: int, filled: int) -> _State:
    rng = np.random.default_rng(seed)
    obs = jnp.asarray(rng.normal(size=(2, 8, 3)), jnp.bfloat16)  # (P, N, obs)
    reward = jnp.asarray(rng.normal(size=(2, 8)), jnp.float32)
    return _State(_Buffer({"obs": obs, "reward": reward}, jnp.asarray([filled, filled - 1], jnp.int32)),
                  jnp.asarray(rng.normal(size=(2, 4)), jnp.float32),
                  jax.random.split(jax.random.key(seed), 2))


def test_a_bfloat16_replay_and_keys_round_trip(tmp_path):
    saved = _state(0, filled=5)
    path = str(tmp_path / "state.npz")
    parity.save_state(path, saved, {"evals": 3})
    fresh = _state(1, filled=0)  # same shapes and dtypes, other values
    back, meta = parity.load_state(path, fresh)
    assert meta == {"evals": 3}
    assert back.buffer.data["obs"].dtype == jnp.bfloat16
    np.testing.assert_array_equal(np.asarray(back.buffer.data["obs"][:, :5], np.float32),
                                  np.asarray(saved.buffer.data["obs"][:, :5], np.float32))
    # rows past every body's count are not saved: they keep the fresh state's
    np.testing.assert_array_equal(np.asarray(back.buffer.data["obs"][:, 5:], np.float32),
                                  np.asarray(fresh.buffer.data["obs"][:, 5:], np.float32))
    np.testing.assert_array_equal(back.weights, saved.weights)
    np.testing.assert_array_equal(jax.random.key_data(back.key), jax.random.key_data(saved.key))


def test_the_fast_recipe_s_evaluations_meet_the_5k_grid():
    """The fast recipe evaluates every 5,024 env steps, the others every 5,000: compare reads
    each side at the first side's steps, the nearest evaluation within half an interval, so
    the verdict has common steps; a step with no evaluation near it stays out."""
    grid = [0, 5000, 10000, 15000, 20000]
    fast = {0: {0: 1.0, 5024: 2.0, 10048: 3.0, 15072: 4.0}, 1: {0: 0.0, 5024: 1.0, 10048: 2.0, 15072: 9.0}}
    snapped = parity.snap(fast, grid)
    assert snapped[0] == {0: 1.0, 5000: 2.0, 10000: 3.0, 15000: 4.0}  # nothing near 20000
    assert parity.common_steps([snapped]) == [0, 5000, 10000, 15000]
    faithful = {0: {t: 2.0 for t in grid}, 1: {t: 5.0 for t in grid}}
    assert parity.verdict(fast, faithful)[0] == "too short"  # unaligned: one common step
    assert parity.snap(fast, [0]) is fast  # one step: no spacing to snap within


def _curve(untrained: float, end: float, steps=range(0, 200_001, 5000)) -> dict[int, float]:
    """Flat at ``untrained`` through the 25k warm-up, then a straight line up to ``end``."""
    return {t: untrained if t <= 25_000 else untrained + (end - untrained) * (t - 25_000) / 175_000
            for t in steps}


def test_the_verdict_fails_a_curve_held_at_its_untrained_score():
    """Issue 31: a side must beat its own untrained score by LEARN_MARGIN before parity can be
    said; then parity is a symmetric margin of EQUIV x the peer's gain over its own untrained
    score, on one window for both."""
    peer = {s: _curve(-10.0, 300.0 + 20 * s) for s in range(3)}  # gains ~310-350 at the end
    flat = {s: _curve(-8.0, -8.0) for s in range(3)}
    word, why = parity.verdict(flat, peer, "walk")
    assert word == "not learned" and "steps 190000-200000" in why
    assert parity.verdict(peer, flat, "walk")[0] == "peer not learned"
    near = {s: _curve(-8.0, 290.0 + 20 * s) for s in range(3)}  # 10 below the peer: inside +-0.2 x ~300
    assert parity.verdict(near, peer, "walk")[0] == "parity"
    assert parity.verdict(peer, near, "walk")[0] == "parity"  # symmetric
    assert parity.verdict({s: _curve(-8.0, 150.0) for s in range(3)}, peer, "walk")[0] == "below"
    assert parity.verdict({s: _curve(-8.0, 500.0) for s in range(3)}, peer, "walk")[0] == "above"
    # one window for every side: a peer that stops early is too short on it, not judged on its own
    short = {s: {t: v for t, v in c.items() if t <= 100_000} for s, c in peer.items()}
    window = parity.window_of({"ours": near, "sb3": peer, "sb3-mjx": short})
    assert window == [190_000, 195_000, 200_000]
    assert parity.verdict(near, short, "walk", window)[0] == "too short"


def test_the_window_test_enumerates_every_split_of_the_seeds():
    """Three seeds a side make 20 splits: sides apart in every seed give the smallest p, 2/20
    (the observed split and its mirror); equal sides give p = 1; the window keeps only its
    evaluations (the late 100s of ``ours`` seed 0 are outside [0, 10000])."""
    grid = [0, 5000, 10000]
    low = {s: {t: float(s) for t in grid} for s in range(3)}  # per-seed means 0, 1, 2
    high = {s: {t: 10.0 + s for t in grid} for s in range(3)}
    w = parity.window_test(low, high, 0, 10000)
    assert w["splits"] == 20 and w["p"] == 0.1 and w["diff"] == -10.0
    assert parity.window_test(low, low, 0, 10000)["p"] == 1.0
    late = {s: dict(c) for s, c in low.items()}
    late[0][15000] = 100.0
    np.testing.assert_array_equal(parity.window_test(late, high, 0, 10000)["ours"], [0.0, 1.0, 2.0])
    assert parity.window_test(late, high, 20000, 30000)["splits"] == 0  # nothing in that window


def test_a_partial_side_keeps_its_place_in_the_table():
    """A peer whose seeds stop at different steps shows the seeds it has, marked k/n, and a
    dash past its last evaluation, instead of cutting the table at the shortest curve."""
    side = {0: {0: 1.0, 5000: 3.0, 10000: 5.0}, 1: {0: 3.0, 5000: 7.0}, 2: {0: 2.0}}
    assert parity.table_cell(side, 0).split() == ["2.0", "[1.0,", "3.0]"]
    assert parity.table_cell(side, 5000).split() == ["5.0", "[3.0,", "7.0]", "2/3"]
    assert parity.table_cell(side, 10000).split() == ["5.0", "[5.0,", "5.0]", "1/3"]
    assert parity.table_cell(side, 15000).split() == ["-"]


@struct.dataclass
class _Agent:
    actor_params: dict
    obs_stats: object


@struct.dataclass
class _AgentState:
    agent: _Agent


def test_saved_actors_render_as_a_run_directory_s_with_their_statistics(tmp_path):
    """``save_actors``' file (leaves (seeds, ...), jax keystr names) read back for one seed into
    a run directory (``render``'s input): its actor rebuilds in the network render builds, and
    its observation statistics are the ones it was trained with; the best seed is the CSVs'."""
    from common import ant_template, configs
    from evojax_morph.store import generation
    from evojax_morph.td3 import obsnorm
    from evojax_morph.td3.networks import make_networks
    from evojax_morph.view.replay import SavedActor

    knobs = {"td3.hidden": [16, 16]}
    env_cfg, cfg = configs("walk-ant-v4", "parallel", knobs)
    spec = ant_template(env_cfg, "fit")
    saved = SavedActor(cfg, env_cfg, spec)
    nets = make_networks(cfg, spec.slots)
    obs = jnp.zeros((1, saved.obs_size))
    params = jax.vmap(lambda k: nets.actor.init(k, obs, jnp.ones((spec.slots,))))(jax.random.split(jax.random.key(0), 2))
    rng = np.random.default_rng(0)
    stats = jax.vmap(lambda _: obsnorm.init(saved.obs_size))(jnp.arange(2))
    stats = stats.replace(mean=jnp.asarray(rng.normal(size=(2, saved.obs_size)), jnp.float32),
                          std=jnp.asarray(rng.uniform(0.5, 2, (2, saved.obs_size)), jnp.float32))
    meta = {"task": "walk-ant-v4", "recipe": "parallel", "template": "fit", "seeds": [3, 5], "knobs": knobs,
            "spec": str(spec), "nv": 14}
    path = str(tmp_path / "ours-parallel_actors.npz")
    parity.save_actors(path, _AgentState(_Agent(params, stats)), {**meta, "env_steps": 200})

    back, actor = parity.saved_actor(path, 5)
    assert back["env_steps"] == 200 and set(generation.OBS_STATS) <= set(actor)
    d = str(tmp_path / "run")
    parity.write_run_dir(d, back, actor, {0: 1.0, 100: 2.0})
    p = generation.load_actor(d, 0, 0, saved.template())
    jax.tree.map(lambda a, b: np.testing.assert_array_equal(a, np.asarray(b)[1]), p, params)
    mean, std = generation.load_obs_stats(d, 0, 0)
    np.testing.assert_array_equal(mean, np.asarray(stats.mean)[1])
    np.testing.assert_array_equal(std, np.asarray(stats.std)[1])
    assert generation.load_generation(d, 0).latest_eval(0) == (100.0, 2.0)

    for seed, last in ((3, 5.0), (5, 7.0), (6, 6.0)):
        (tmp_path / f"ours-parallel_ant_seed{seed}.csv").write_text(f"step,eval_return,wall_s\n0,9,0\n100,{last},1\n")
    assert parity.best_seed(str(tmp_path), "ours-parallel") == 5


@struct.dataclass
class _History:
    returns: jax.Array
    steps: jax.Array
    count: jax.Array


@struct.dataclass
class _ScoredHistory(_History):
    train_returns: jax.Array


@struct.dataclass
class _Trained:
    history: _History
    buffer: _Buffer = None


def test_both_returns_are_written_compared_by_column_and_an_older_state_still_loads(tmp_path, capsys):
    """Issue 40: ours' CSVs hold the training return (eval_return) and the fitness return;
    compare --column fitness_return reads them, a peer's paper_return (the SB3 anchors'), and
    leaves out a side with neither; a state saved before the history held training returns
    loads with its returns as both."""
    h = _ScoredHistory(returns=jnp.asarray([[0.4, 30.0]]), steps=jnp.asarray([[0, 5000]]), count=jnp.asarray([2]),
                       train_returns=jnp.asarray([[990.0, 700.0]]))
    parity.write_curves(str(tmp_path), "ours", [0], _Trained(h), [1.0, 2.0])
    lines = (tmp_path / "ours_ant_seed0.csv").read_text().splitlines()
    assert lines == ["step,eval_return,fitness_return,wall_s", "0,990.0000,0.4000,1.000", "5000,700.0000,30.0000,2.000"]
    (tmp_path / "sb3_ant_seed0.csv").write_text("step,eval_return,paper_return,wall_s\n0,1000,0.5,1\n5000,600,-20,2\n")
    (tmp_path / "reference_ant_seed0.csv").write_text("step,eval_return,wall_s\n0,-7,1\n5000,-100,2\n")
    assert parity.read("ours", str(tmp_path)) == {0: {0: 990.0, 5000: 700.0}}
    assert parity.read("ours", str(tmp_path), "fitness_return") == {0: {0: 0.4, 5000: 30.0}}
    assert parity.read("sb3", str(tmp_path), "fitness_return") == {0: {0: 0.5, 5000: -20.0}}
    assert parity.read("reference", str(tmp_path), "fitness_return") == {}
    assert parity.compare(str(tmp_path), "walk-ant-v4", column="fitness_return") == 0
    out = capsys.readouterr().out
    assert "left out, without the column: reference" in out and "more than 25 over" in out
    old = str(tmp_path / "old.npz")
    buffer = _Buffer({"reward": jnp.zeros((1, 4))}, jnp.asarray([2], jnp.int32))
    parity.save_state(old, _Trained(_History(h.returns, h.steps, h.count), buffer), {})
    back, _ = parity.load_state(old, _Trained(jax.tree.map(jnp.zeros_like, h), buffer))
    np.testing.assert_array_equal(back.history.train_returns, h.returns)
    np.testing.assert_array_equal(back.history.returns, h.returns)


def test_a_set_of_no_td3_field_is_one_line_and_exit_2(capsys):
    """``ours --set td3.NOPE=1``: the config's one-line error (exit 2), not the recipe's TypeError."""
    with pytest.raises(SystemExit) as e:
        parity.main(["ours", "--set", "td3.nope=1", "--set", "td3.tau=0.01"])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert e.value.code == 2 and "--set: td3.nope: unknown field (allowed: warmup_steps," in err, err


def _saved_actors(tmp_path, template="fit"):
    """A save_actors file of two random Ant actors (16-16) with statistics, 10-step episodes."""
    from common import ant_template, configs
    from evojax_morph.td3 import obsnorm
    from evojax_morph.td3.networks import make_networks

    knobs = {"td3.hidden": [16, 16], "episode_length": 10}
    env_cfg, cfg = configs("walk-ant-v4", "parallel", knobs)
    spec = ant_template(env_cfg, "fit")
    nets = make_networks(cfg, spec.slots)
    params = jax.vmap(lambda k: nets.actor.init(k, jnp.zeros((1, 27)), jnp.ones((8,))))(jax.random.split(jax.random.key(1), 2))
    stats = jax.vmap(lambda _: obsnorm.init(27))(jnp.arange(2))
    meta = {"task": "walk-ant-v4", "recipe": "parallel", "template": template, "seeds": [0, 1], "knobs": knobs,
            "spec": str(spec), "nv": 14}
    parity.save_actors(str(tmp_path / "ours-parallel_actors.npz"), _AgentState(_Agent(params, stats)), meta)
    return env_cfg


def test_replay_runs_saved_actors_on_the_ant_s_own_and_its_padded_model(tmp_path, capsys):
    # the padded template's physics alone, CPU MuJoCo: over 10 steps (0.5 s, the padding's
    # sub-millimetre range) one episode's returns agree; its own template through the same path is exact
    from common import PaddedAnt, ant_template, numpy_actor

    env_cfg = _saved_actors(tmp_path)
    act = numpy_actor(parity.saved_actor(str(tmp_path / "ours-parallel_actors.npz"), 1)[1])
    own, again = (PaddedAnt(env_cfg, ant_template(env_cfg, "fit")) for _ in range(2))
    pad = PaddedAnt(env_cfg, ant_template(env_cfg, "paper"))
    assert pad.layout.nv == 70 and own.layout.nv == 14 and pad.own_obs.shape == (27,)
    assert np.array_equal(own.reset(4), pad.reset(4))  # one start state in both layouts
    r_own, r_again, r_pad = own.episode(act, 4), again.episode(act, 4), pad.episode(act, 4)
    assert r_own == r_again and r_own[2] == r_pad[2] == 10
    assert abs(r_own[0] - r_pad[0]) < 0.01 * abs(r_own[0]) and abs(r_own[1] - r_pad[1]) < 0.05
    assert parity.main(["replay", "--dir", str(tmp_path), "--episodes", "1"]) == 0
    out = capsys.readouterr().out
    assert "nv 14, 70" in out and out.count("seed ") == 2


def test_replay_refuses_actors_of_a_padded_template_in_one_line(tmp_path, capsys):
    _saved_actors(tmp_path, template="paper")
    assert parity.main(["replay", "--dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "trained in template 'paper'" in err and "\n" not in err
