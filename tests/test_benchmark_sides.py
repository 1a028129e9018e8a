"""The train benchmark's options and the peers' sides at tiny sizes on CPU: train_throughput.py's
--breakdown and --flops on a linear env (no MJX compile), its peers skipped without their packages,
and peers.py's curve loop and the seed's Ant env (no torch needed)."""

from __future__ import annotations

import argparse
import csv
import importlib.util
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

import peers  # noqa: E402
import train_throughput as tt  # noqa: E402


class LinearMorphEnv(tt.LinearEnv):
    """tt.LinearEnv with the batched env's interface that train_throughput.py times."""

    def bodies(self, genomes):
        return tt.linear_bodies(len(genomes), self.action_size)

    def vmap_reset(self, bodies, keys):
        import jax

        return jax.vmap(self.reset)(bodies, keys)

    def vmap_step(self, bodies, state, actions):
        import jax

        return jax.vmap(self.step)(bodies, state, actions)


def test_breakdown_and_flops_add_the_parts_and_the_learners_flops(capsys):
    a = tt.parser().parse_args(["--pop", "2", "--steps", "2", "--buffer", "500", "--bodies", "ant", "--breakdown",
                                "--flops"])
    rows, failed, costs = tt.measure(a, LinearMorphEnv(observation_size=6, action_size=2), peers)
    assert failed is None and [r["recipe"] for r in rows] == ["faithful", "env", "learner"], rows
    assert costs["faithful"]["flops"] > 0 and all(r["agent_steps_s"] > 0 and r["seq_step_ms"] > 0 for r in rows)
    faithful, env, learner = rows
    assert faithful["tflops"] == pytest.approx(faithful["agent_updates_s"] * costs["faithful"]["flops"] / 1e12)
    assert learner["tflops"] > 0 and "tflops" not in env and (learner["pop"], learner["envs"]) == (2, 1)
    tt.ratios(rows, ref=10.0)
    assert faithful["x_reference"] == pytest.approx(faithful["agent_steps_s"] / 10.0) and "x_reference" not in env
    capsys.readouterr()
    tt.table(rows)
    head, *lines = capsys.readouterr().out.strip().splitlines()
    assert head.split()[0] == "side" and "TFLOP/s" in head and "x reference" in head, head
    assert [line.split()[0] for line in lines] == ["faithful", "env", "learner"], lines


def test_absent_peers_are_skipped_before_anything_compiles(monkeypatch, capsys, tmp_path):
    missing = [p for p in ("torch", "rejax") if importlib.util.find_spec(p) is None]
    if len(missing) < 2:
        pytest.skip("a peer's package is installed here")
    seen, env = {}, argparse.Namespace(spec="linear", cfg=argparse.Namespace(physics=None), layout=argparse.Namespace(nv=0),
                                       observation_size=6, action_size=2)
    monkeypatch.setattr(tt, "train_env", lambda *a: env)
    monkeypatch.setattr(tt, "physics_label", lambda p: "-")
    monkeypatch.setattr(tt, "measure", lambda a, env, _: seen.update(vars(a)) or ([], None, {}))
    assert tt.main(["--reference-steps", "10", "--rejax", "--json", str(tmp_path / "t.json")]) == 0
    out = capsys.readouterr().out
    assert "skipped: --reference-steps needs torch" in out and "skipped: --rejax needs rejax" in out, out
    assert seen["reference_steps"] == 0 and not seen["rejax"]


def test_a_peers_curve_is_evaluated_at_zero_and_where_its_training_asks(tmp_path):
    out, seen = tmp_path / "c" / "side_ant_seed0.csv", []

    def train(record):  # a peer's loop: an evaluation every 10 of its 25 steps
        for step in (10, 20):
            seen.append(out.exists())  # the rows so far are on disk before the next chunk trains
            record(step)

    peers.curve(train, lambda: 1.5 * len(seen), argparse.Namespace(out=str(out)))
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert seen == [True, True] and [(int(r["step"]), float(r["eval_return"])) for r in rows] == [(0, 0), (10, 1.5),
                                                                                                    (20, 3.0)]


def test_the_seed_ant_steps_on_cpu_mujoco():
    import evojax_morph as em

    env = peers.SeedAnt(em.ant(), seed=0)
    obs = env.reset()
    assert obs.shape == (env.obs_dim,) and env.action_dim == 8
    ret = peers.mean_return(lambda e: env.reset(), env.step, lambda o: np.zeros(env.action_dim), 1)
    assert np.isfinite(ret) and env.t == 1000  # standing still lasts the episode under z in [0, 2]


@pytest.mark.skipif(importlib.util.find_spec("torch") is not None, reason="torch is installed")
def test_a_peer_without_its_package_is_one_line_and_exit_2():
    for args in (["reference", "--steps", "10"], ["sb3", "--steps", "10"]):
        p = subprocess.run([sys.executable, "benchmarks/peers.py", *args], cwd=ROOT, capture_output=True, text=True,
                           env={**os.environ, "PYTHONPATH": ROOT}, timeout=120)
        assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "torch" in p.stderr, p.stderr
