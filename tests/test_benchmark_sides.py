"""The train benchmark's options and the peers' sides at tiny sizes on CPU: train_throughput.py's
--flops and its peers' ratios on a linear env (no MJX compile), its peers skipped without their
packages, and peers.py's seed Ant env (no torch needed)."""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

import evojax_morph as em

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))

import peers  # noqa: E402
import train_throughput as tt  # noqa: E402


@struct.dataclass
class LinearBody:
    action_mask: jax.Array
    gain: jax.Array


@struct.dataclass
class LinearState:
    obs: jax.Array
    reward: jax.Array
    done: jax.Array
    info: dict
    metrics: dict
    t: jax.Array


@dataclass(frozen=True)
class LinearEnv:
    """obs' = 0.9 obs + gain * pad(action); reward = obs'[0]; truncation every 1000: the learner's
    work at an env's sizes without compiling MJX, with the batched env's interface the trainer uses."""

    observation_size: int = 6
    action_size: int = 2
    episode_length: int = 1000  # the truncation period, read by evaluations and eval lanes

    def bodies(self, genomes):  # every slot moves, gains 0.5 to 1.5
        return LinearBody(jnp.ones((len(genomes), self.action_size)), jnp.linspace(0.5, 1.5, len(genomes))[:, None])

    def reset(self, body, keys):
        e = keys.shape[0]
        obs = jax.vmap(lambda k: 0.1 * jax.random.normal(k, (self.observation_size,)))(keys)
        z = jnp.zeros((e,))
        return LinearState(obs, z, z, {"truncation": z, "final_obs": obs}, {}, jnp.zeros((e,), int))

    def step(self, body, s, action):
        a = jnp.zeros_like(s.obs).at[:, : self.action_size].set(action * body.action_mask)
        obs = 0.9 * s.obs + body.gain * a
        t = s.t + 1
        done = (t >= self.episode_length).astype(jnp.float32)
        return LinearState(jnp.where(done[:, None] > 0, 0.0, obs), obs[:, 0], done,
                           {"truncation": done, "final_obs": obs}, {}, jnp.where(done > 0, 0, t))


class FakePeers:
    """peers.py's rejax side, as a row of fixed throughput (rejax need not be installed)."""

    @staticmethod
    def rejax_measure(agents, steps, envs, buffer):
        return {"pop": agents, "envs": envs, "agent_steps_s": 100.0, "seq_step_ms": 1.0}


def test_flops_and_the_peers_ratios_are_in_our_rows(capsys):
    a = tt.parser().parse_args(["--pop", "2", "--steps", "2", "--buffer", "500", "--bodies", "ant", "--flops",
                                "--rejax"])
    rows, failed, costs = tt.measure(a, LinearEnv(), FakePeers, ref=10.0)
    assert failed is None and [r["recipe"] for r in rows] == ["faithful", "rejax"], rows
    ours, peer = rows
    assert costs["faithful"]["flops"] > 0 and ours["agent_steps_s"] > 0 and ours["seq_step_ms"] > 0
    assert (ours["pop"], ours["envs"], ours["mem_source"]) == (2, 1, "compiled") and ours["mib_body"] > 0
    assert ours["tflops"] == pytest.approx(ours["agent_updates_s"] * costs["faithful"]["flops"] / 1e12)
    assert ours["x_reference"] == pytest.approx(ours["agent_steps_s"] / 10.0) and "x_reference" not in peer
    assert ours["x_rejax"] == pytest.approx(ours["agent_steps_s"] / 100.0) == peer["x_rejax"]
    *_, line_ours, line_peer = capsys.readouterr().out.strip().splitlines()
    assert line_ours.startswith("faithful") and "TFLOP/s" in line_ours and "x reference" in line_ours, line_ours
    assert line_peer.startswith("rejax") and "x rejax" in line_peer and "TFLOP/s" not in line_peer, line_peer


def test_absent_peers_are_skipped_before_anything_compiles(monkeypatch, capsys, tmp_path):
    missing = [p for p in ("torch", "rejax") if importlib.util.find_spec(p) is None]
    if len(missing) < 2:
        pytest.skip("a peer's package is installed here")
    seen, env = {}, argparse.Namespace(spec="linear", layout=argparse.Namespace(nv=0), observation_size=6)
    monkeypatch.setattr(em, "MorphEnv", lambda *a: env, raising=False)
    monkeypatch.setattr(tt, "measure", lambda a, env, _, ref: seen.update(vars(a), ref=ref) or ([], None, {}))
    assert tt.main(["--reference-steps", "10", "--rejax", "--json", str(tmp_path / "t.json")]) == 0
    out = capsys.readouterr().out
    assert "skipped: --reference-steps needs torch" in out and "skipped: --rejax needs rejax" in out, out
    assert seen["reference_steps"] == 0 and not seen["rejax"] and seen["ref"] is None


def test_the_seed_ant_steps_on_cpu_mujoco():
    env = peers.SeedAnt(em.ant(), seed=0)
    obs, done, total = env.reset(), False, 0.0
    assert obs.shape == (env.obs_dim,) and env.action_dim == 8
    while not done:
        obs, reward, terminated, truncated = env.step(np.zeros(env.action_dim))
        total, done = total + reward, terminated or truncated
    assert np.isfinite(total) and env.t == 1000  # standing still lasts the episode under z in [0, 2]
