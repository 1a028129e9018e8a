"""benchmarks/parity.py: its saved training state (store.paused) reads back leaf for leaf, whatever
the dtype (the fast recipe stores its replay in bfloat16, which .npz keeps as raw 2-byte void); its
curves and run directory; compare's verdicts and table."""

import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))
import parity  # noqa: E402

from evojax_morph.store import paused  # noqa: E402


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
    paused.save(path, saved, {"evals": 3})
    fresh = _state(1, filled=0)  # same shapes and dtypes, other values
    back, meta = paused.load(path, fresh)
    assert meta == {"evals": 3}
    assert back.buffer.data["obs"].dtype == jnp.bfloat16
    np.testing.assert_array_equal(np.asarray(back.buffer.data["obs"][:, :5], np.float32),
                                  np.asarray(saved.buffer.data["obs"][:, :5], np.float32))
    # rows past every body's count are not saved: they keep the fresh state's
    np.testing.assert_array_equal(np.asarray(back.buffer.data["obs"][:, 5:], np.float32),
                                  np.asarray(fresh.buffer.data["obs"][:, 5:], np.float32))
    np.testing.assert_array_equal(back.weights, saved.weights)
    np.testing.assert_array_equal(jax.random.key_data(back.key), jax.random.key_data(saved.key))


def test_sides_on_other_grids_have_no_common_window():
    """The fast recipe evaluates every 5,024 env steps, the others every 5,000: compare reads every
    side at its own steps (the nearest-step alignment went on 2026-12-25), so the two share only
    t = 0 and the verdict is "too short" rather than a window of steps one side never evaluated."""
    grid = [0, 5000, 10000, 15000, 20000]
    fast = {0: {0: 1.0, 5024: 2.0, 10048: 3.0, 15072: 4.0}, 1: {0: 0.0, 5024: 1.0, 10048: 2.0, 15072: 9.0}}
    faithful = {0: {t: 2.0 for t in grid}, 1: {t: 5.0 for t in grid}}
    assert parity.common_steps([fast, faithful]) == [0]
    assert parity.verdict(fast, faithful)[0] == "too short"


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
class _History:
    returns: jax.Array
    steps: jax.Array
    count: jax.Array
    train_returns: jax.Array


@struct.dataclass
class _Trained:
    history: _History
    agent: _Agent = None


def test_the_actors_make_a_run_directory_that_the_package_renders(tmp_path):
    """``write_run``: the seeds' actors (with their observation statistics) and evaluations as a
    run directory: each row's actor rebuilds in the network ``render`` builds, its statistics are
    the ones it trained with, its latest evaluation is the training return (what a replay sums),
    a row whose evaluations ended earlier (eval_lanes) has NaN past them, the fittest row (render's
    default) is the seed with the best last training return, and before any evaluation ended
    (eval_lanes' first chunk) nothing is written."""
    from common import ant_template, configs
    from evojax_morph.store import generation
    from evojax_morph.td3 import obsnorm
    from evojax_morph.td3.networks import make_networks
    from evojax_morph.view.replay import SavedActor

    env_cfg, cfg = configs("walk-ant-v4", "parallel", {"td3.hidden": [16, 16]})
    spec = ant_template(env_cfg, "fit")
    saved = SavedActor(cfg, env_cfg, spec)
    nets = make_networks(cfg, spec.slots)
    obs = jnp.zeros((1, saved.obs_size))
    params = jax.vmap(lambda k: nets.actor.init(k, obs, jnp.ones((spec.slots,))))(jax.random.split(jax.random.key(0), 2))
    rng = np.random.default_rng(0)
    stats = jax.vmap(lambda _: obsnorm.init(saved.obs_size))(jnp.arange(2))
    stats = stats.replace(mean=jnp.asarray(rng.normal(size=(2, saved.obs_size)), jnp.float32),
                          std=jnp.asarray(rng.uniform(0.5, 2, (2, saved.obs_size)), jnp.float32))
    h = _History(returns=jnp.asarray([[1.0, 2.0, 0.0], [3.0, 4.0, 5.0]]), steps=jnp.asarray([[0, 100, 0], [0, 100, 200]]),
                 count=jnp.asarray([2, 3]), train_returns=jnp.asarray([[9.0, 8.0, 0.0], [7.0, 6.0, 5.0]]))
    d = str(tmp_path / "run")
    parity.write_run(d, env_cfg, cfg, spec, _Trained(h, _Agent(params, stats)))

    p = generation.load_actor(d, 0, 1, saved.template())
    jax.tree.map(lambda a, b: np.testing.assert_array_equal(a, np.asarray(b)[1]), p, params)
    mean, std = generation.load_obs_stats(d, 0, 1)
    np.testing.assert_array_equal(mean, np.asarray(stats.mean)[1])
    np.testing.assert_array_equal(std, np.asarray(stats.std)[1])
    g = generation.load_generation(d, 0)
    assert g.latest_eval(0) == (100.0, 8.0) and g.latest_eval(1) == (200.0, 5.0)
    np.testing.assert_array_equal(g.curves[0], [1.0, 2.0, np.nan])
    assert g.best() == 0 and g.roles == ["baseline:ant"] * 2 and g.template == spec
    none_yet = _History(h.returns, h.steps, jnp.zeros(2, int), h.train_returns)  # eval_lanes, first chunk
    parity.write_run(str(tmp_path / "none"), env_cfg, cfg, spec, _Trained(none_yet, _Agent(params, stats)))
    assert not (tmp_path / "none").exists()


def test_both_returns_are_written_and_compared_by_column(tmp_path, capsys):
    """Issue 40: ours' CSVs hold the training return (eval_return) and the fitness return;
    compare --column fitness_return reads them and leaves out a side without the column (a peer's
    paper_return is not read as it since 2026-12-25: no committed curve has one)."""
    h = _History(returns=np.asarray([[0.4, 30.0]]), steps=np.asarray([[0, 5000]]), count=np.asarray([2]),
                 train_returns=np.asarray([[990.0, 700.0]]))
    parity.write_curves(str(tmp_path), "ours", [0], h, [1.0, 2.0])
    lines = (tmp_path / "ours_ant_seed0.csv").read_text().splitlines()
    assert lines == ["step,eval_return,fitness_return,wall_s", "0,990.0000,0.4000,1.000", "5000,700.0000,30.0000,2.000"]
    (tmp_path / "sb3_ant_seed0.csv").write_text("step,eval_return,paper_return,wall_s\n0,1000,0.5,1\n5000,600,-20,2\n")
    (tmp_path / "reference_ant_seed0.csv").write_text("step,eval_return,wall_s\n0,-7,1\n5000,-100,2\n")
    assert parity.read("ours", str(tmp_path)) == {0: {0: 990.0, 5000: 700.0}}
    assert parity.read("ours", str(tmp_path), "fitness_return") == {0: {0: 0.4, 5000: 30.0}}
    assert parity.read("sb3", str(tmp_path), "fitness_return") == {}
    assert parity.read("reference", str(tmp_path), "fitness_return") == {}
    assert parity.compare(str(tmp_path), "walk-ant-v4", column="fitness_return") == 0
    out = capsys.readouterr().out
    assert out.startswith("fitness_return\n") and "ours seeds [0]" in out and "more than 25 over" in out
    assert "sb3" not in out and "reference" not in out
    assert parity.compare(str(tmp_path / "none"), column="fitness_return") == 2


def test_a_set_of_no_td3_field_is_one_line_and_exit_2(capsys):
    """``ours --set td3.NOPE=1``: the config's one-line error (exit 2), not the recipe's TypeError."""
    with pytest.raises(SystemExit) as e:
        parity.main(["ours", "--set", "td3.nope=1", "--set", "td3.tau=0.01"])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert e.value.code == 2 and "--set: td3.nope: unknown field (allowed: warmup_steps," in err, err


def test_every_queue_line_s_learn_options_are_ours():
    """The GPU queues are the contract: each ``python3 -m benchmarks learn ... -- OPTS`` line's OPTS
    parse as ``parity.py ours`` options (a retired flag fails here)."""
    folder = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks", "queues")
    seen = 0
    for name in sorted(os.listdir(folder)):
        with open(os.path.join(folder, name), encoding="utf-8") as f:
            for words in (line.split() for line in f if line.startswith("python3 -m benchmarks learn ")):
                if "--" in words:
                    a = parity.parser().parse_args(["ours", *words[words.index("--") + 1:]])
                    assert a.cmd == "ours" and a.steps > 0, (name, words)
                    seen += 1
    assert seen >= 5
