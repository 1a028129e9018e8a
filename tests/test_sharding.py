"""Population sharding (evojax_morph.td3.sharding) on CPU fake devices.

The sharded runs need several devices, which XLA only fakes when
``XLA_FLAGS=--xla_force_host_platform_device_count=N`` is set before JAX starts, so they
run in a subprocess: this file is also the worker (``python tests/test_sharding.py toy``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def _worker(name: str, devices: int, timeout: int = 900) -> dict:
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONUNBUFFERED": "1",
           "XLA_FLAGS": f"--xla_force_host_platform_device_count={devices}",
           "PYTHONPATH": os.pathsep.join([ROOT, HERE, os.environ.get("PYTHONPATH", "")])}
    for k in ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID"):
        env.pop(k, None)
    out = subprocess.run([sys.executable, os.path.abspath(__file__), name], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-6000:]
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


# ---- in-process: no devices needed ------------------------------------------------------

def test_pad_population():
    from evojax_morph.td3 import sharding
    np.testing.assert_array_equal(sharding.pad_population(6, 4), [0, 1, 2, 3, 4, 5, 0, 0])
    np.testing.assert_array_equal(sharding.pad_population(8, 4), np.arange(8))
    np.testing.assert_array_equal(sharding.pad_population(3, 1), [0, 1, 2])
    np.testing.assert_array_equal(sharding.pad_population(1, 3), [0, 0, 0])
    with pytest.raises(ValueError, match="at least 1"):
        sharding.pad_population(0, 2)
    x = {"a": np.arange(8), "b": np.zeros((8, 3))}
    assert sharding.unpad(x, 6)["b"].shape == (6, 3)


def test_make_mesh_and_errors():
    import jax

    from evojax_morph.td3 import sharding
    n = len(jax.devices())
    mesh = sharding.make_mesh()
    assert mesh.axis_names == ("pop",) and mesh.size == n
    assert sharding.make_mesh(0).size == n
    with pytest.raises(ValueError, match=f"asked for {n + 1}, but {n} "):
        sharding.make_mesh(n + 1)
    with pytest.raises(ValueError, match="not a multiple"):
        sharding.shard_bodies({"x": np.zeros((n + 1, 2))}, mesh) if n > 1 else \
            sharding.shard_bodies({"x": np.zeros((3, 2))}, sharding.make_mesh(
                devices=[jax.devices()[0]] * 2))


def test_make_trainer_one_device_is_the_plain_trainer():
    from evojax_morph.td3 import sharding
    from evojax_morph.td3 import population
    from evojax_morph.td3.population import PopulationTrain
    from evojax_morph.td3.config import TD3Config
    from toy_env import ToyEnv
    t = population.make_trainer(ToyEnv(), TD3Config(buffer_size=1000), 1)
    assert type(t) is PopulationTrain and sharding.num_devices(t) == 1
    b = {"x": np.zeros((3, 2))}
    assert sharding.place_bodies(t, b) is b


def test_initialize_distributed_from_env_skips_or_complains():
    from evojax_morph.td3 import sharding
    assert sharding.initialize_distributed_from_env({}) is False
    assert sharding.initialize_distributed_from_env({"SLURM_NTASKS": "1"}) is False
    with pytest.raises(ValueError, match="JAX_PROCESS_ID"):
        sharding.initialize_distributed_from_env({"JAX_COORDINATOR_ADDRESS": "localhost:1234",
                                               "JAX_NUM_PROCESSES": "2"})
    with pytest.raises(ValueError, match="not integers"):
        sharding.initialize_distributed_from_env({"JAX_COORDINATOR_ADDRESS": "localhost:1234",
                                               "JAX_NUM_PROCESSES": "two",
                                               "JAX_PROCESS_ID": "0"})


# ---- subprocesses with fake devices ------------------------------------------------------

@pytest.fixture(scope="module")
def toy_result():
    return _worker("toy", devices=4)


def test_toy_population_sharded_over_4_devices_matches_unsharded(toy_result):
    r = toy_result
    # same seed -> same fitness, eval curves and final actor, sharded or not
    np.testing.assert_allclose(r["fitness_sharded"], r["fitness_plain"], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(r["returns_sharded"], r["returns_plain"], rtol=1e-5, atol=1e-5)
    assert r["actor_max_diff"] < 1e-4
    assert r["env_steps"] == [r["env_steps_expected"]] * 2
    assert r["updates_ran"] > 0
    # every per-body leaf split over the 4 devices, 2 bodies each; counters replicated
    assert r["pop_leaves"] > 50 and r["bad_pop_leaves"] == []
    assert r["counter_shardings"] == [[4, True], [4, True]]
    assert r["bodies_devices"] == 4 and r["fitness_replicated"]
    # a population of 6 padded to 8: the real 6 match the unsharded run, padding = genome 0
    np.testing.assert_allclose(r["fitness_padded"], r["fitness_plain"][:6], rtol=1e-5,
                               atol=1e-5)
    np.testing.assert_allclose(r["fitness_padding_slots"], [r["fitness_plain"][0]] * 2,
                               rtol=1e-5, atol=1e-5)
    assert r["not_multiple_error"]


def _free_port() -> int:
    import socket
    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        return sock.getsockname()[1]


def test_two_processes_share_one_mesh(toy_result):
    """Multi-controller JAX on one machine: 2 processes x 2 fake CPU devices joined by
    jax.distributed (initialize_distributed_from_env) into one 4-device mesh train the
    same population as one process; both see the same gathered fitness."""
    port = _free_port()
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONUNBUFFERED": "1",
           "XLA_FLAGS": "--xla_force_host_platform_device_count=2",
           "PYTHONPATH": os.pathsep.join([ROOT, HERE, os.environ.get("PYTHONPATH", "")]),
           "JAX_COORDINATOR_ADDRESS": f"localhost:{port}", "JAX_NUM_PROCESSES": "2"}
    procs = [subprocess.Popen([sys.executable, os.path.abspath(__file__), "toy_multihost"],
                              cwd=ROOT, env={**env, "JAX_PROCESS_ID": str(i)},
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in range(2)]
    results = []
    try:
        for p in procs:
            out, err = p.communicate(timeout=600)
            assert p.returncode == 0, out[-3000:] + err[-6000:]
            line = [ln for ln in out.splitlines() if ln.startswith("RESULT ")][-1]
            results.append(json.loads(line[len("RESULT "):]))
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    for i, r in enumerate(results):
        assert r["process"] == [i, 2] and r["devices"] == [4, 2] and r["local_shards"] == 2
        np.testing.assert_allclose(r["fitness"], toy_result["fitness_plain"], rtol=1e-5,
                                   atol=1e-5)
        np.testing.assert_allclose(r["returns"], toy_result["returns_plain"], rtol=1e-5,
                                   atol=1e-5)
    assert results[0]["fitness"] == results[1]["fitness"]


@pytest.mark.skipif(not os.environ.get("EVOJAX_SHARD_WALK"),
                    reason="compiles MJX TD3 twice: ~10 min on 2 CPU cores; "
                           "set EVOJAX_SHARD_WALK=1 to run")
def test_walk_env_sharded_over_2_devices_matches_unsharded():
    r = _worker("walk", devices=2)
    np.testing.assert_allclose(r["fitness_sharded"], r["fitness_plain"], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(r["returns_sharded"], r["returns_plain"], rtol=1e-4, atol=1e-4)
    assert r["bad_pop_leaves"] == [] and r["bodies_devices"] == 2
    assert all(np.isfinite(r["fitness_sharded"]))


def test_walk_env_sharded_over_2_devices_matches_unsharded_under_warp():
    # MJX's Warp impl: its contact pool has no population axis, so sharding the bodies must
    # not shard it (measured on CPU: fitness equal to 4e-6, 150 s on 2 cores)
    from evojax_morph.body import mjx_warp

    if not mjx_warp.available():
        pytest.skip("mujoco.mjx cannot use warp-lang here (pip install -e '.[warp]')")
    r = _worker("walk-warp", devices=2)
    np.testing.assert_allclose(r["fitness_sharded"], r["fitness_plain"], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(r["returns_sharded"], r["returns_plain"], rtol=1e-4, atol=1e-4)
    assert r["bad_pop_leaves"] == [] and r["bodies_devices"] == 2
    assert all(np.isfinite(r["fitness_sharded"]))


# ---- the workers ----------------------------------------------------------------------------

def _sharding_report(state, bodies, ndev: int) -> dict:
    import jax
    want = jax.sharding.NamedSharding(jax.sharding.Mesh(np.asarray(jax.devices()[:ndev]),
                                                        ("pop",)),
                                      jax.sharding.PartitionSpec("pop"))
    bad, n = [], 0
    for path, x in jax.tree_util.tree_leaves_with_path(state):
        name = jax.tree_util.keystr(path)
        if name in (".env_steps", ".num_updates"):
            continue
        n += 1
        shard0 = x.addressable_shards[0].data.shape[0]
        if len(x.sharding.device_set) != ndev or shard0 * ndev != x.shape[0] or \
                not x.sharding.is_equivalent_to(want, x.ndim):
            bad.append(f"{name} {x.shape} {x.sharding}")
    counters = [[len(x.sharding.device_set), bool(x.sharding.is_fully_replicated)]
                for x in (state.env_steps, state.num_updates)]
    bdev = {len(x.sharding.device_set) for x in jax.tree.leaves(bodies)}
    return {"pop_leaves": n, "bad_pop_leaves": bad[:10], "counter_shardings": counters,
            "bodies_devices": bdev.pop() if len(bdev) == 1 else sorted(bdev)}


def _train(trainer, keys, bodies, num_evals):
    state = trainer.init(keys, bodies)
    for _ in range(num_evals):
        state, m = trainer.step(state, bodies)
    return state, m


NUM_EVALS = 3


def _toy_setup():
    import jax

    from evojax_morph.td3.config import TD3Config
    from toy_env import ToyEnv, make_body, stack_bodies

    env = ToyEnv(episode_length=30)
    cfg = TD3Config(hidden=(32, 32), batch_size=32, buffer_size=1024, warmup_steps=100,
                    num_envs=2, eval_every=100, eval_episodes=2,
                    history_length=8, actor_lr=1e-3, critic_lr=1e-3)
    masks = [(1, 1, 1, 0), (1, 1, 0, 0), (1, 1, 1, 1), (1, 0, 1, 0)]
    bodies_list = [make_body(mask=masks[i % 4], mass=0.8 + 0.1 * i) for i in range(8)]
    bodies = stack_bodies(bodies_list)
    key = jax.random.key(0)
    keys = jax.random.split(key, 8)
    return env, cfg, bodies_list, bodies, key, keys


def _worker_toy() -> dict:
    import jax

    from evojax_morph.td3 import sharding
    from evojax_morph.td3.population import make_population_train
    from toy_env import stack_bodies

    assert len(jax.devices()) == 4, jax.devices()
    env, cfg, bodies_list, bodies, key, keys = _toy_setup()
    num_evals = NUM_EVALS
    plain = make_population_train(env, cfg)
    s1, _ = _train(plain, keys, bodies, num_evals)
    mesh = sharding.make_mesh(4)
    trainer = make_population_train(env, cfg, mesh=mesh)
    b4 = sharding.place_bodies(trainer, bodies)
    s4, m4 = _train(trainer, keys, b4, num_evals)
    f1, f4 = np.asarray(plain.fitness(s1)), np.asarray(trainer.fitness(s4))
    h1, h4 = sharding.gather(s1.history), sharding.gather(s4.history)
    a1, a4 = sharding.gather(s1.agent.actor_params), sharding.gather(s4.agent.actor_params)
    diff = max(float(np.max(np.abs(np.asarray(x) - np.asarray(y))))
               for x, y in zip(jax.tree.leaves(a1), jax.tree.leaves(a4)))
    out = {"fitness_plain": f1.tolist(), "fitness_sharded": f4.tolist(),
           "returns_plain": np.asarray(h1.returns)[:, :num_evals + 1].tolist(),
           "returns_sharded": np.asarray(h4.returns)[:, :num_evals + 1].tolist(),
           "actor_max_diff": diff,
           "env_steps": [int(s1.env_steps), int(s4.env_steps)],
           "env_steps_expected": num_evals * cfg.vector_steps_per_eval * cfg.num_envs,
           "updates_ran": int(s4.num_updates),
           "fitness_replicated": bool(m4["fitness"].sharding.is_fully_replicated),
           **_sharding_report(s4, b4, 4)}

    # population of 6 padded to 8 on the same compiled program
    idx = sharding.pad_population(6, mesh.size)
    bodies6 = stack_bodies([bodies_list[i] for i in idx])
    keys6 = jax.random.split(key, 6)[idx]
    s6, _ = _train(trainer, keys6, bodies6, num_evals)
    f6 = np.asarray(trainer.fitness(s6))
    out["fitness_padded"] = sharding.unpad(f6, 6).tolist()
    out["fitness_padding_slots"] = f6[6:].tolist()
    try:
        trainer.init(keys[:6], stack_bodies(bodies_list[:6]))
        out["not_multiple_error"] = False
    except ValueError as e:
        out["not_multiple_error"] = "pad_population" in str(e)
    return out


def _worker_toy_multihost() -> dict:
    from evojax_morph.td3 import sharding
    assert sharding.initialize_distributed_from_env()  # before any other JAX call
    import jax

    from evojax_morph.td3.population import make_population_train

    env, cfg, _, bodies, _, keys = _toy_setup()
    mesh = sharding.make_mesh()  # jax.devices() of both processes
    trainer = make_population_train(env, cfg, mesh=mesh)
    b = sharding.shard_bodies(bodies, mesh)
    s, _ = _train(trainer, keys, b, NUM_EVALS)
    leaf = jax.tree.leaves(s.agent)[0]
    return {"process": [jax.process_index(), jax.process_count()],
            "devices": [len(jax.devices()), len(jax.local_devices())],
            "local_shards": len(leaf.addressable_shards),
            "fitness": np.asarray(trainer.fitness(s)).tolist(),
            "returns": np.asarray(sharding.gather(s.history.returns))[:, :NUM_EVALS + 1].tolist()}


def _worker_walk(impl: str = "jax") -> dict:
    import dataclasses

    import jax

    from evojax_morph.evolve import operators
    from evojax_morph.evolve import config as evolve_config
    from evojax_morph.td3 import sharding
    from evojax_morph.body import genome as G
    from evojax_morph.tasks.config import EnvConfig
    from evojax_morph.sim.env import MorphEnv
    from evojax_morph.td3.config import TD3Config
    from evojax_morph.td3.population import make_population_train

    assert len(jax.devices()) == 2, jax.devices()
    cap = G.Capacity(max_legs=2, max_segments=2)
    env_cfg = EnvConfig(capacity=cap, episode_length=10)
    env = MorphEnv(dataclasses.replace(env_cfg, physics=dataclasses.replace(env_cfg.physics, impl=impl)))
    ecfg = evolve_config.EvolveConfig(population=4, breeds=1, init_legs=(1, 2), init_segments=(1, 2))
    genomes = operators.init_population(np.random.default_rng(0), ecfg)
    bodies = env.bodies(genomes)
    cfg = TD3Config(hidden=(16, 16), batch_size=16, buffer_size=256, warmup_steps=10,
                    num_envs=2, eval_every=20, eval_episodes=1,
                    history_length=4)
    keys = jax.random.split(jax.random.key(1), 4)
    plain = make_population_train(env, cfg)
    s1, _ = _train(plain, keys, bodies, 2)
    mesh = sharding.make_mesh(2)
    trainer = make_population_train(env, cfg, mesh=mesh)
    b2 = sharding.shard_bodies(bodies, mesh)
    s2, _ = _train(trainer, keys, b2, 2)
    return {"fitness_plain": np.asarray(plain.fitness(s1)).tolist(),
            "fitness_sharded": np.asarray(trainer.fitness(s2)).tolist(),
            "returns_plain": np.asarray(sharding.gather(s1.history.returns))[:, :3].tolist(),
            "returns_sharded": np.asarray(sharding.gather(s2.history.returns))[:, :3].tolist(),
            **_sharding_report(s2, b2, 2)}


if __name__ == "__main__":
    result = {"toy": _worker_toy, "toy_multihost": _worker_toy_multihost,
              "walk": _worker_walk, "walk-warp": lambda: _worker_walk("warp")}[sys.argv[1]]()
    print("RESULT " + json.dumps(result))
